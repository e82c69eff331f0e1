//! `cargo xtask subjects`: the simulated-subject population and its interaction trials
//! (issue 23 section 5, docs/fidelity-plan.md section 9, docs/fidelity.md).

use clap::Subcommand;
use std::path::PathBuf;

use crate::Res;

/// The subcommands of `cargo xtask subjects`.
#[derive(Subcommand)]
pub enum SubjectsCmd {
    /// Draw a population from a spec (size, seed, ranges) and write the population file.
    Draw {
        /// The spec (docs/configs/subjects.toml).
        #[arg(long, default_value = "docs/configs/subjects.toml")]
        spec: PathBuf,
        /// The population file to write (TOML).
        #[arg(long)]
        out: PathBuf,
    },
    /// Run the protocol's trials 1-3 for every subject x selected model (6 pairings each) as
    /// the sweep's simulate job does, one cell (subject, seed, profile) at a time; cells
    /// already written are skipped (rerun the same command to continue).
    Run {
        /// The population file (`subjects draw`).
        #[arg(long)]
        population: PathBuf,
        /// The sweep's output directory (its `sim/<job>/manifest.json` and `train/<id>/run/`).
        #[arg(long)]
        sweep: PathBuf,
        /// A grid value the jobs must have, `KEY=VALUE` (repeatable), e.g.
        /// `network.gradient=nrl`.
        #[arg(long = "select", value_name = "KEY=VALUE")]
        select: Vec<String>,
        /// Training seeds: a list and ranges, e.g. `21-30` or `21,22,25-27`.
        #[arg(long)]
        seeds: String,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
        /// Worker threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
    },
}

/// `21-30` or `1,3,5-7` as a list of seeds.
fn parse_seeds(s: &str) -> Result<Vec<u64>, String> {
    let mut out = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let num = |x: &str| {
            x.trim()
                .parse::<u64>()
                .map_err(|_| format!("--seeds: `{x}` is not a seed"))
        };
        match part.split_once('-') {
            Some((a, b)) => {
                let (a, b) = (num(a)?, num(b)?);
                if a > b {
                    return Err(format!("--seeds: `{part}` is an empty range"));
                }
                out.extend(a..=b);
            }
            None => out.push(num(part)?),
        }
    }
    if out.is_empty() {
        return Err("--seeds: no seed given".into());
    }
    Ok(out)
}

/// `KEY=VALUE` arguments of `--select` as pairs.
pub fn parse_select(select: &[String]) -> Result<Vec<(String, String)>, String> {
    select
        .iter()
        .map(|kv| {
            kv.split_once('=')
                .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
                .ok_or_else(|| format!("--select `{kv}`: must be KEY=VALUE"))
        })
        .collect()
}

/// Runs one `subjects` subcommand.
pub fn subjects(cmd: SubjectsCmd) -> Res {
    use experiment::sim::human::population::PopulationSpec;
    match cmd {
        SubjectsCmd::Draw { spec, out } => {
            let p = PopulationSpec::load(&spec)?.draw()?;
            let text = format!(
                "# Drawn by `cargo xtask subjects draw --spec {} --out {}`; do not edit.\n{}",
                spec.display(),
                out.display(),
                p.to_toml()
            );
            experiment::io::atomic::write_atomic(&out, text.as_bytes())
                .map_err(|e| format!("{}: {e}", out.display()))?;
            println!("wrote {} ({} subjects)", out.display(), p.subject.len());
        }
        SubjectsCmd::Run {
            population,
            sweep,
            select,
            seeds,
            out,
            threads,
        } => {
            use experiment::sweep::subjects::{run_subjects, SubjectsConfig};
            let select = parse_select(&select)?;
            let cfg = SubjectsConfig {
                population,
                sweep,
                select,
                seeds: parse_seeds(&seeds)?,
                out,
                threads,
            };
            let t0 = std::time::Instant::now();
            let r = run_subjects(&cfg)?;
            println!(
                "{} cells run, {} already done; wrote {} ({:.0} s)",
                r.ran,
                r.skipped,
                r.out.display(),
                t0.elapsed().as_secs_f64()
            );
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::parse_seeds;

    #[test]
    fn seeds_parse_as_lists_and_ranges() {
        assert_eq!(parse_seeds("21-23").unwrap(), vec![21, 22, 23]);
        assert_eq!(parse_seeds("1, 4-5,9").unwrap(), vec![1, 4, 5, 9]);
        for bad in ["", "3-1", "x", "2-y"] {
            assert!(parse_seeds(bad).is_err(), "{bad}");
        }
    }
}
