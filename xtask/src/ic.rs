//! The instruction counts of `cargo xtask bench --ic`: gungraun's (callgrind's) report parsed into
//! rows, compared with the committed reference counts (`docs/ic-reference.json`).

use serde::{Deserialize, Serialize};
use std::path::Path;

/// A change of the instruction count beyond which the summary flags it (counts of one build are
/// exact; a different compiler or dependency version moves them by a little).
pub const IC_TOLERANCE: f64 = 0.01;

/// One gungraun bench: its id and counts, and the reference it is compared with.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IcRow {
    /// gungraun's id, e.g. `hot_paths_ic::hot_paths::er_step paper`.
    pub id: String,
    /// Instructions executed (callgrind `Ir`).
    pub instructions: u64,
    /// gungraun's estimate of cycles from the cache hits.
    pub estimated_cycles: Option<u64>,
    /// The reference count of the same id.
    pub reference: Option<u64>,
    /// `instructions / reference`.
    pub ratio: Option<f64>,
    /// `same`, `more` or `fewer` against the reference (beyond [`IC_TOLERANCE`]).
    pub verdict: Option<&'static str>,
}

/// `docs/ic-reference.json`: counts measured once, with the build they came from.
#[derive(Debug, Clone, Deserialize)]
pub struct IcReference {
    /// How the counts were built (compiler, target CPU, profile).
    pub build: String,
    /// Instructions per bench id.
    pub instructions: std::collections::BTreeMap<String, u64>,
}

/// Reads the reference counts; a missing file is `None`, a malformed one an error naming it.
pub fn read_reference(path: &Path) -> Result<Option<IcReference>, String> {
    match std::fs::read(path) {
        Ok(b) => serde_json::from_slice(&b)
            .map(Some)
            .map_err(|e| format!("{}: {e}", path.display())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(format!("{}: {e}", path.display())),
    }
}

/// The benches of gungraun's report: a line that does not start with a space names a bench
/// (`module::group::function id:(args)`), and its indented `Instructions:` and
/// `Estimated Cycles:` lines (`<new>|<old>  (<change>)`) give the counts.
pub fn parse_report(out: &str) -> Vec<IcRow> {
    let mut rows: Vec<IcRow> = Vec::new();
    let mut current: Option<String> = None;
    let count = |rest: &str| -> Option<u64> { rest.split('|').next()?.trim().parse().ok() };
    for line in out.lines() {
        if !line.starts_with(' ') && line.contains("::") {
            let id = line.split(":(").next().unwrap_or(line).trim();
            current = Some(id.to_string());
        } else if let (Some(id), Some(rest)) = (&current, line.trim().strip_prefix("Instructions:"))
        {
            if let Some(n) = count(rest) {
                rows.push(IcRow {
                    id: id.clone(),
                    instructions: n,
                    estimated_cycles: None,
                    reference: None,
                    ratio: None,
                    verdict: None,
                });
            }
        } else if let Some(rest) = line.trim().strip_prefix("Estimated Cycles:") {
            if let (Some(row), Some(id)) = (rows.last_mut(), &current) {
                if &row.id == id {
                    row.estimated_cycles = count(rest);
                }
            }
        }
    }
    rows
}

/// Fills each row's reference, ratio and verdict.
pub fn compare(rows: &mut [IcRow], reference: &IcReference) {
    for r in rows {
        if let Some(&n) = reference.instructions.get(&r.id) {
            let ratio = r.instructions as f64 / n as f64;
            r.reference = Some(n);
            r.ratio = Some(ratio);
            r.verdict = Some(if ratio > 1.0 + IC_TOLERANCE {
                "more"
            } else if ratio < 1.0 - IC_TOLERANCE {
                "fewer"
            } else {
                "same"
            });
        }
    }
}

/// The summary's section of instruction counts (markdown).
pub fn markdown(rows: &[IcRow], reference_build: Option<&str>) -> String {
    let mut m = String::from(
        "\n## Instruction counts (gungraun, callgrind)\n\n\
         | bench | instructions | estimated cycles | reference | ratio | verdict |\n\
         |---|---|---|---|---|---|\n",
    );
    let dash = || "-".to_string();
    for r in rows {
        m.push_str(&format!(
            "| `{}` | {} | {} | {} | {} | {} |\n",
            r.id,
            r.instructions,
            r.estimated_cycles.map_or_else(dash, |c| c.to_string()),
            r.reference.map_or_else(dash, |c| c.to_string()),
            r.ratio.map_or_else(dash, |x| format!("{x:.4}")),
            r.verdict.map_or_else(dash, str::to_string),
        ));
    }
    match reference_build {
        Some(b) => m.push_str(&format!(
            "\nReference: `docs/ic-reference.json` ({b}); a verdict other than `same` is a change \
             beyond {:.0} %.\n",
            100.0 * IC_TOLERANCE
        )),
        None => m.push_str("\nNo reference counts (`docs/ic-reference.json`) to compare with.\n"),
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    const REPORT: &str = "\
     Running benches/hot_paths_ic.rs (target/ic/bench-quick/deps/hot_paths_ic-8d1a)
hot_paths_ic::hot_paths::train_epoch paper:(epoch_setup())
  Instructions:                                    5883866|N/A                  (*********)
  L1 Hits:                                         7597199|N/A                  (*********)
  Estimated Cycles:                                9929314|N/A                  (*********)
hot_paths_ic::hot_paths::er_step paper:(regressor_setup())
  Instructions:                                   13365247|13365240             (+0.00005%) [+1.00000x]
  Estimated Cycles:                               22837215|22837000             (+0.00094%) [+1.00001x]

Gungraun result: Ok. 2 without regressions; 0 regressed; 0 filtered; 2 benchmarks finished in 3.39596s
";

    #[test]
    fn parses_the_report_and_compares_with_the_reference() {
        let mut rows = parse_report(REPORT);
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].id, "hot_paths_ic::hot_paths::train_epoch paper");
        assert_eq!(rows[0].instructions, 5_883_866);
        assert_eq!(rows[0].estimated_cycles, Some(9_929_314));
        assert_eq!(rows[1].instructions, 13_365_247);
        assert_eq!(rows[1].estimated_cycles, Some(22_837_215));
        let reference = IcReference {
            build: "test".into(),
            instructions: [
                (
                    "hot_paths_ic::hot_paths::train_epoch paper".to_string(),
                    5_000_000,
                ),
                (
                    "hot_paths_ic::hot_paths::er_step paper".to_string(),
                    13_400_000,
                ),
            ]
            .into(),
        };
        compare(&mut rows, &reference);
        assert_eq!(rows[0].verdict, Some("more"));
        assert_eq!(rows[1].verdict, Some("same"));
        let md = markdown(&rows, Some("test"));
        assert!(md.contains("| `hot_paths_ic::hot_paths::train_epoch paper` | 5883866 |"));
    }

    #[test]
    fn a_malformed_reference_names_the_file() {
        let dir = std::env::temp_dir().join(format!("ic-ref-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("ic-reference.json");
        std::fs::write(&p, "{\"build\": 3}").unwrap();
        let e = read_reference(&p).unwrap_err();
        assert!(e.contains("ic-reference.json"), "{e}");
        assert!(read_reference(&dir.join("missing.json")).unwrap().is_none());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
