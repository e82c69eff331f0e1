//! `cargo xtask sweep`: run, summarise and inspect sweeps (docs/sweeps.md).

use clap::Subcommand;
use std::path::PathBuf;

use crate::Res;

/// The subcommands of `cargo xtask sweep`.
#[derive(Subcommand)]
pub enum SweepCmd {
    /// Run (or continue) the jobs of a grid: train each training config once, then the
    /// simulation study of every cell; finished jobs are skipped. Summarises at the end.
    Run {
        /// The grid file (docs/sweeps.md).
        #[arg(long)]
        grid: PathBuf,
        /// Jobs at a time (default: SLURM_CPUS_PER_TASK, else all cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Output directory (default: `runs/sweeps/<grid file stem>`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Run shard I of N (0-based), e.g. 0/4: a stable partition of the trainings.
        #[arg(long)]
        shard: Option<String>,
        /// Print the jobs and trainings (per shard) and what is already done; run nothing.
        #[arg(long)]
        dry_run: bool,
        /// Do not summarise at the end (array tasks: the dependent merge job does it once).
        #[arg(long)]
        no_summary: bool,
    },
    /// Write per_seed.csv, summary.csv, summary.md and compliance_vs_w.{png,svg} of a sweep
    /// directory (missing jobs are listed).
    Summarize {
        /// The sweep's output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Counts of done, running, failed and missing jobs per stage.
    Status {
        /// The sweep's output directory.
        #[arg(value_name = "DIR", required_unless_present = "out")]
        dir: Option<PathBuf>,
        /// The same, as an option.
        #[arg(long, conflicts_with = "dir")]
        out: Option<PathBuf>,
    },
    /// Merge a sweep directory into DIR/merged/: results.csv (one row per job and metric),
    /// summary.csv and summary.md (per grid cell over training seeds: mean, sd, 95 % CI),
    /// missing.csv and the figures. A partial directory merges; the missing jobs are listed.
    Merge {
        /// The sweep's output directory.
        #[arg(value_name = "DIR")]
        dir: PathBuf,
        /// Exit with an error if any job has no results.
        #[arg(long)]
        strict: bool,
    },
    /// The regression-time predictors of compliance of every finished simulate job (issue 23
    /// section 3): the prior's sigma where the evidence changes and the mean size of the
    /// a-updates over the first window after it, with each job's own simulate settings, as CSV.
    Predictors {
        /// The sweep's output directory (its `sim/<job>/manifest.json` and `train/<id>/run/`).
        #[arg(value_name = "DIR")]
        dir: PathBuf,
        /// A grid value the jobs must have, `KEY=VALUE` (repeatable).
        #[arg(long = "select", value_name = "KEY=VALUE")]
        select: Vec<String>,
        /// The CSV to write.
        #[arg(long)]
        out: PathBuf,
        /// Worker threads.
        #[arg(long, default_value_t = 2)]
        threads: usize,
    },
}

/// Runs one `sweep` subcommand.
pub fn sweep(cmd: SweepCmd) -> Res {
    use experiment::sweep::{jobs, run_grid, summarize, Grid, RunOptions};
    match cmd {
        SweepCmd::Run {
            grid,
            jobs: k,
            out,
            shard,
            dry_run,
            no_summary,
        } => {
            let g = Grid::load(&grid)?;
            g.check_inputs()?;
            let out = out.unwrap_or_else(|| {
                let stem = grid
                    .file_stem()
                    .map_or("sweep".into(), |s| s.to_string_lossy().into_owned());
                PathBuf::from("runs/sweeps").join(stem)
            });
            let mut opts = RunOptions::new(&out);
            if let Some(k) = k {
                opts.jobs = k;
            }
            if let Some(s) = shard {
                opts.shard = jobs::parse_shard(&s)?;
            }
            println!(
                "{}: {} jobs, {} trainings; shard {}/{}, {} at a time -> {}",
                grid.display(),
                g.cells.len(),
                jobs::shard_train_ids(&g, (0, 1)).len(),
                opts.shard.0,
                opts.shard.1,
                opts.jobs,
                out.display()
            );
            jobs::SweepIndex::of(&g).check_replaces(&out)?;
            if dry_run {
                let ids = jobs::shard_train_ids(&g, opts.shard);
                let cells: Vec<_> = g
                    .cells
                    .iter()
                    .filter(|c| ids.binary_search(&c.train_id()).is_ok())
                    .collect();
                let done = |d: std::path::PathBuf| {
                    jobs::read_manifest(&d).is_some_and(|m| m.status == jobs::JobStatus::Done)
                };
                let t_done = ids
                    .iter()
                    .filter(|id| done(jobs::train_dir(&out, id)))
                    .count();
                let s_done = cells
                    .iter()
                    .filter(|c| done(jobs::sim_dir(&out, &c.job_id())))
                    .count();
                println!(
                    "dry run: this shard has {} trainings ({t_done} done) and {} jobs ({s_done} \
                     done); grid keys {:?}",
                    ids.len(),
                    cells.len(),
                    g.keys()
                );
                for c in cells {
                    let v: Vec<String> = g
                        .keys()
                        .iter()
                        .map(|k| format!("{k}={}", c.value_of(k)))
                        .collect();
                    println!("{} train {} {}", c.job_id(), c.train_id(), v.join(" "));
                }
                return Ok(());
            }
            let r = run_grid(&g, &opts)?;
            println!(
                "shard: {} trainings ({} trained, {} already \
                 done), {} jobs ({} run, {} already \
                 done, {} waiting for a training), {} failed, {:.1} s",
                r.trainings,
                r.trained,
                r.train_skipped,
                r.jobs,
                r.simulated,
                r.sim_skipped,
                r.pending,
                r.failed.len(),
                r.wall_s
            );
            for (id, e) in &r.failed {
                eprintln!("failed: {id}: {e}");
            }
            if let Some(sig) = experiment::io::signals::received() {
                // no summary of a shard cut short; the next run continues it
                return Err(format!(
                    "{}: interrupted by {}",
                    out.display(),
                    experiment::io::signals::name(sig)
                )
                .into());
            }
            if !no_summary {
                let s = summarize(&out)?;
                println!("{}", s.markdown);
                for f in &s.files {
                    println!("wrote {}", f.display());
                }
            }
            if !r.failed.is_empty() {
                return Err(format!("{} job(s) failed", r.failed.len()).into());
            }
        }
        SweepCmd::Summarize { out } => {
            let s = summarize(&out)?;
            println!("{}", s.markdown);
            for f in &s.files {
                println!("wrote {}", f.display());
            }
        }
        SweepCmd::Status { dir, out } => {
            let dir = dir.or(out).ok_or("sweep status: give the directory")?;
            println!("{}", jobs::status(&dir)?)
        }
        SweepCmd::Predictors {
            dir,
            select,
            out,
            threads,
        } => {
            let select = crate::subjects::parse_select(&select)?;
            let t0 = std::time::Instant::now();
            let n = experiment::sweep::predictors::run_predictors(&dir, &select, &out, threads)?;
            println!(
                "wrote {} ({n} jobs, {:.0} s)",
                out.display(),
                t0.elapsed().as_secs_f64()
            );
        }
        SweepCmd::Merge { dir, strict } => {
            let r = experiment::sweep::merge(&dir)?;
            println!("{}", r.markdown);
            println!(
                "{}: {} of {} jobs merged, {} rows",
                dir.display(),
                r.done,
                r.jobs,
                r.rows
            );
            for f in &r.files {
                println!("wrote {}", f.display());
            }
            if !r.missing.is_empty() {
                eprintln!("{} job(s) missing:", r.missing.len());
                for m in &r.missing {
                    let v: Vec<String> = m.values.iter().map(|(k, v)| format!("{k}={v}")).collect();
                    eprintln!(
                        "  {} ({} {}{}) {}",
                        m.job_id,
                        m.stage,
                        m.status,
                        if m.error.is_empty() {
                            String::new()
                        } else {
                            format!(": {}", m.error)
                        },
                        v.join(" ")
                    );
                }
                if strict {
                    return Err(format!("{} job(s) missing", r.missing.len()).into());
                }
            }
        }
    }
    Ok(())
}
