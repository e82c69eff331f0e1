//! Running the demo: every condition, the summaries, the figure and the run directory.

use std::path::Path;

use hybrid_ctrl::ControllerConfig;

use super::config::{ConditionSummary, ControlDemoError, Interaction};
use super::output::{figure, summarise};
use super::setup::DemoSetup;
use super::simulate::simulate;
use crate::io::run::{write_csv_table, RunError};
use crate::sim::record::RecordPlan;

/// Run both conditions on the Torobo's right elbow with its description's controller values
/// (Fig. 7), write `fig7_<condition>.png|svg|csv` into `out_dir`, return the numbers.
pub fn run_control_demo(
    out_dir: &Path,
    seed: u64,
) -> Result<Vec<ConditionSummary>, ControlDemoError> {
    run_control_demo_recorded(out_dir, seed, &DemoSetup::torobo(), None)
}

/// [`run_control_demo`] with a given controller configuration (e.g. loaded from TOML).
pub fn run_control_demo_with(
    out_dir: &Path,
    seed: u64,
    cfg: &ControllerConfig,
) -> Result<Vec<ConditionSummary>, ControlDemoError> {
    let setup = DemoSetup::new(
        torobo_model::RobotDescription::torobo(),
        cfg.clone(),
        super::setup::TOROBO_JOINT,
    )?;
    run_control_demo_recorded(out_dir, seed, &setup, None)
}

/// Both conditions on `setup` (a robot and one of its joints), recording each condition as
/// `<dir>/control_demo_<condition>.mcap` when a plan is given (`docs/recordings.md`; no network
/// channels: the reference is fixed; both conditions are recorded whatever the plan selects).
pub fn run_control_demo_recorded(
    out_dir: &Path,
    seed: u64,
    setup: &DemoSetup,
    plan: Option<&RecordPlan>,
) -> Result<Vec<ConditionSummary>, ControlDemoError> {
    let cfg = &setup.ctrl;
    if let Some(p) = plan {
        p.create_dir()?;
    }
    std::fs::create_dir_all(out_dir).map_err(|source| RunError::Io {
        path: out_dir.to_path_buf(),
        source,
    })?;
    let tau_th = setup.tau_th();
    let mut summaries = Vec::with_capacity(2);
    for (i, interaction) in [Interaction::Congruent, Interaction::Incongruent]
        .into_iter()
        .enumerate()
    {
        let mut probe = match plan {
            Some(p) => {
                let mut meta = std::collections::BTreeMap::new();
                meta.insert("study".to_string(), "control-demo".to_string());
                meta.insert("condition".to_string(), interaction.name().to_string());
                meta.insert("seed".to_string(), seed.wrapping_add(i as u64).to_string());
                meta.insert(
                    "manifest".to_string(),
                    serde_json::to_string(cfg).expect("a config serialises"),
                );
                Some(p.start_on(
                    &setup.robot,
                    &format!("control_demo_{}", interaction.name()),
                    setup.robot.n_learned(),
                    meta,
                )?)
            }
            None => None,
        };
        let samples = simulate(
            setup,
            interaction,
            seed.wrapping_add(i as u64),
            probe.as_mut(),
        )?;
        if let Some(p) = probe {
            p.finish()?;
        }
        let stem = out_dir.join(format!("fig7_{}", interaction.name()));
        let saved = figure(interaction, &samples, tau_th, setup.label()).save(&stem)?;
        let csv = stem.with_extension("csv");
        let headers = [
            "t_s",
            "theta_net_rad",
            "theta_hat_rad",
            "theta_star_rad",
            "tau_ext_hat_nm",
            "tau_human_nm",
            "wanted_rad",
            "grip",
            "compliant",
        ];
        write_csv_table(
            &csv,
            &headers,
            samples.iter().map(|x| {
                [
                    x.t,
                    x.theta_net,
                    x.theta_hat,
                    x.theta_star,
                    x.tau_ext_hat,
                    x.tau_human,
                    x.wanted,
                    x.grip,
                    f64::from(u8::from(x.compliant)),
                ]
            }),
        )?;
        summaries.push(summarise(
            interaction,
            &samples,
            (saved.png, saved.svg, csv),
        ));
    }
    Ok(summaries)
}
