//! Teaching every primitive: the data set, the report and the run directory.

use std::path::Path;

use super::config::{TeachConfig, TeachError, GENERATOR, REPORT_FILE};
use super::record::{record_one, report_one};
use super::report::TeachReport;
use crate::data::dataset::SequenceEntry;
use crate::data::dataset::{write_dataset, Dataset, Manifest, Provenance, Sequence};
use crate::data::primitives;
use crate::io::atomic::write_atomic;
use crate::sim::record::RecordPlan;

/// Records the primitives by kinesthetic teaching: for each designed primitive of `designed`
/// (for the Torobo the output of [`primitives::generate_primitives`]), a demonstrator guides the
/// robot of `cfg.robot` in `M_teach` along it; the sensed angles of its learned joints at the
/// data set's rate (4 Hz), `cfg.steps` steps, are the recorded sequence. Deterministic from
/// `cfg.seed`.
pub fn teach_primitives(
    designed: &Dataset,
    cfg: &TeachConfig,
) -> Result<(Dataset, TeachReport), TeachError> {
    teach_primitives_recorded(designed, cfg, None)
}

/// [`teach_primitives`], recording each demonstration as `<dir>/teach_<label>.mcap` when a
/// plan is given (`docs/recordings.md`; no network channels: there is no network; the plan's
/// trial selection does not apply, every demonstration is recorded).
pub fn teach_primitives_recorded(
    designed: &Dataset,
    cfg: &TeachConfig,
    plan: Option<&RecordPlan>,
) -> Result<(Dataset, TeachReport), TeachError> {
    let robot = cfg.robot()?;
    cfg.validate_on(&robot)?;
    if let Some(p) = plan {
        p.create_dir()?;
    }
    let name = designed.manifest.name.clone();
    let bad_designed = |reason: String| TeachError::Designed {
        name: name.clone(),
        reason,
    };
    let n = robot.n_learned();
    if designed.n_joints() != n {
        return Err(bad_designed(format!(
            "{} joints, expected the {n} learned joints of {}",
            designed.n_joints(),
            robot.name()
        )));
    }
    let want = robot.learned_joints();
    if let Some((i, (got, want))) = designed
        .manifest
        .joints
        .iter()
        .zip(&want)
        .enumerate()
        .find(|(_, (got, want))| got.name != want.name)
    {
        return Err(bad_designed(format!(
            "joint {i} is `{}`, the robot's learned joint {i} is `{}`",
            got.name, want.name
        )));
    }
    if designed.sequences.is_empty() || designed.steps() < 2 {
        return Err(bad_designed(
            "needs at least one sequence of at least 2 steps".into(),
        ));
    }
    let rate = designed.rate_hz();
    let (periods_per_step, lead_steps) = cfg.check_rate(rate)?;
    let limits = designed.joint_limits();
    let mut sequences = Vec::with_capacity(designed.sequences.len());
    let mut entries = Vec::with_capacity(designed.sequences.len());
    let mut reports = Vec::with_capacity(designed.sequences.len());
    for (i, seq) in designed.sequences.iter().enumerate() {
        let mut probe = match plan {
            Some(p) => {
                let mut meta = std::collections::BTreeMap::new();
                meta.insert("study".to_string(), "teach".to_string());
                meta.insert("primitive".to_string(), seq.label.clone());
                meta.insert("seed".to_string(), cfg.seed.to_string());
                meta.insert(
                    "manifest".to_string(),
                    serde_json::to_string(cfg).expect("a config serialises"),
                );
                Some(p.start_on(&robot, &format!("teach_{}", seq.label), n, meta)?)
            }
            None => None,
        };
        let (values, stats) = record_one(
            &robot,
            &seq.label,
            seq.values(),
            i,
            periods_per_step,
            lead_steps,
            cfg,
            probe.as_mut(),
        )?;
        if let Some(p) = probe {
            p.finish()?;
        }
        reports.push(report_one(
            n,
            &seq.label,
            &values,
            seq.values(),
            &limits,
            &stats,
        ));
        sequences.push(Sequence::new(&seq.label, &seq.file, n, values)?);
        entries.push(SequenceEntry {
            file: seq.file.clone(),
            label: seq.label.clone(),
        });
    }
    let manifest = Manifest {
        name: "taught".into(),
        description: Some(cfg.summary(designed)),
        rate_hz: rate,
        provenance: Provenance {
            generator: GENERATOR.into(),
            seed: cfg.seed,
            version: env!("CARGO_PKG_VERSION").into(),
        },
        joints: designed.manifest.joints.clone(),
        sequences: entries,
    };
    let ds = Dataset::new(manifest, sequences)?;
    let report = TeachReport {
        seed: cfg.seed,
        steps: cfg.steps,
        lead_in_s: cfg.lead_in_s,
        primitives: reports,
    };
    Ok((ds, report))
}

/// The recording command (`cargo xtask teach --out datasets/taught`): teaches
/// `generate_primitives(cfg.designed_seed)`, writes the data set to `out` and the report to
/// `out/teach_report.json`, and returns the report.
pub fn run_teach(out: &Path, cfg: &TeachConfig) -> Result<TeachReport, TeachError> {
    run_teach_recorded(out, cfg, None)
}

/// [`run_teach`], recording each demonstration as `plan` says ([`teach_primitives_recorded`]).
pub fn run_teach_recorded(
    out: &Path,
    cfg: &TeachConfig,
    plan: Option<&RecordPlan>,
) -> Result<TeachReport, TeachError> {
    run_teach_designed(
        out,
        cfg,
        &primitives::generate_primitives(cfg.designed_seed),
        plan,
    )
}

/// [`run_teach_recorded`] on the designed primitives `designed` (`cargo xtask teach --designed
/// DIR`; another robot than the Torobo brings its own, e.g. `datasets/panda-primitives`).
pub fn run_teach_designed(
    out: &Path,
    cfg: &TeachConfig,
    designed: &Dataset,
    plan: Option<&RecordPlan>,
) -> Result<TeachReport, TeachError> {
    let (ds, report) = teach_primitives_recorded(designed, cfg, plan)?;
    write_dataset(out, &ds)?;
    let path = out.join(REPORT_FILE);
    let json = serde_json::to_string_pretty(&report).expect("the report serialises");
    write_atomic(&path, json.as_bytes()).map_err(|source| TeachError::Io { path, source })?;
    Ok(report)
}
