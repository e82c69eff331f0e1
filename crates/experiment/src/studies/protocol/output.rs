//! The protocol's tables: `trials.csv`, Tables II and III (CSV and markdown).

use std::fmt::Write as _;

use crate::error::Error;
use crate::io::run::RunDir;
use crate::paper::Profile;

use super::run::cell;
use crate::paper::{PAIRINGS, PAPER_EFFORT, PAPER_TABLE2};
use hri_sim::trial::ProtocolConfig;
use hri_sim::trial::{TrialSummary, TrialTrace};

fn kind_name(trial: usize) -> String {
    if trial == 0 {
        "simulation".into()
    } else {
        format!("trial {trial}")
    }
}

pub(super) fn write_trials_csv(
    run: &RunDir,
    traces: &[(TrialTrace, TrialSummary)],
    labels: &[String],
) -> Result<(), Error> {
    let mut headers: Vec<String> = [
        "profile",
        "intention",
        "target",
        "trial",
        "seed",
        "step",
        "class_net",
        "class_hat",
        "effort",
        "compliant",
        "human_force",
        "regressed",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let joints = traces
        .iter()
        .find_map(|(t, _)| t.steps.first())
        .map_or(0, |s| s.theta_net.len());
    headers.extend((0..joints).map(|i| format!("theta_net_{i}")));
    headers.extend((0..joints).map(|i| format!("theta_hat_{i}")));
    let h: Vec<&str> = headers.iter().map(String::as_str).collect();
    run.write_csv(
        "trials.csv",
        &h,
        traces.iter().flat_map(|(t, _)| {
            t.steps.iter().enumerate().map(move |(n, s)| {
                let mut row = vec![
                    Profile::ALL[t.profile].name().to_string(),
                    PAIRINGS[t.pairing].0.to_string(),
                    PAIRINGS[t.pairing].1.to_string(),
                    t.trial.to_string(),
                    t.seed.to_string(),
                    (n + 1).to_string(),
                    labels[s.class_net].clone(),
                    labels[s.class_hat].clone(),
                    format!("{:.6}", s.effort),
                    s.compliant.to_string(),
                    format!("{:.6}", s.human_force),
                    s.regressed.to_string(),
                ];
                row.extend(s.theta_net.iter().map(|v| format!("{v:.6}")));
                row.extend(s.theta_hat.iter().map(|v| format!("{v:.6}")));
                row
            })
        }),
    )?;
    run.write_csv(
        "summary.csv",
        &[
            "profile",
            "intention",
            "target",
            "trial",
            "seed",
            "p_i",
            "p_b",
            "effort_mean",
            "effort_sd",
            "compliant_share",
            "p_i_after",
            "p_b_after",
        ],
        traces.iter().map(|(t, s)| {
            vec![
                Profile::ALL[t.profile].name().to_string(),
                PAIRINGS[t.pairing].0.to_string(),
                PAIRINGS[t.pairing].1.to_string(),
                t.trial.to_string(),
                t.seed.to_string(),
                s.p_i.to_string(),
                s.p_b.to_string(),
                s.effort_mean.to_string(),
                s.effort_sd.to_string(),
                s.compliant_share.to_string(),
                s.p_i_after.to_string(),
                s.p_b_after.to_string(),
            ]
        }),
    )?;
    Ok(())
}

/// Tables II and III (CSV and markdown, with the paper's numbers).
pub(super) fn tables(
    run: &RunDir,
    traces: &[(TrialTrace, TrialSummary)],
    cfg: &ProtocolConfig,
    observer_accuracy: f64,
) -> Result<String, Error> {
    let np = Profile::ALL.len();
    let mut md = String::new();
    let _ = writeln!(
        md,
        "Protocol: {} pairings x {np} profiles x {} trials x {} steps (seed {}), plus one \
         playback simulation per pairing and profile. Observer test accuracy {:.1} %.\n",
        PAIRINGS.len(),
        cfg.trials,
        cfg.steps,
        cfg.seed,
        100.0 * observer_accuracy
    );
    let _ = writeln!(
        md,
        "Table II: p(I) / p(B), mean over the {} pairings (paper in brackets).\n",
        PAIRINGS.len()
    );
    let _ = writeln!(md, "| data | rigid | moderate | flexible |");
    let _ = writeln!(md, "|---|---|---|---|");
    let mut rows2 = Vec::new();
    for (t, paper) in PAPER_TABLE2.iter().enumerate().take(cfg.trials + 1) {
        let name = if t == 0 {
            "Simulation".into()
        } else {
            format!("Trial {t}")
        };
        let mut line = format!("| {name} |");
        for (p, &(pi, pb)) in paper.iter().enumerate() {
            let c = cell(traces, p, t);
            let _ = write!(line, " {:.3} / {:.3} ({pi:.3} / {pb:.3}) |", c[0], c[1]);
            rows2.push(vec![
                kind_name(t),
                Profile::ALL[p].name().to_string(),
                c[0].to_string(),
                c[1].to_string(),
                pi.to_string(),
                pb.to_string(),
            ]);
        }
        let _ = writeln!(md, "{line}");
    }
    let after: Vec<String> = (0..np)
        .map(|p| {
            let sel: Vec<&TrialSummary> = traces
                .iter()
                .filter(|(t, _)| t.profile == p && t.trial == 0)
                .map(|(_, s)| s)
                .collect();
            let n = sel.len().max(1) as f64;
            format!(
                "{} {:.3} / {:.3}",
                Profile::ALL[p].long_name(),
                sel.iter().map(|s| s.p_i_after).sum::<f64>() / n,
                sel.iter().map(|s| s.p_b_after).sum::<f64>() / n
            )
        })
        .collect();
    let _ = writeln!(
        md,
        "\nSimulation row: the evidence is the intention's own recording for the first {} \
         calls (playback_preroll), then the target's. p(I) / p(B) over the steps after the \
         preroll: {}.",
        cfg.playback_preroll,
        after.join(", ")
    );
    run.write_csv(
        "table2.csv",
        &["data", "profile", "p_i", "p_b", "paper_p_i", "paper_p_b"],
        rows2,
    )?;

    let _ = writeln!(
        md,
        "\nTable III: effort E_t (sum of |tau_ext_hat| over the {} arm joints, N m), mean +- sd \
         over the {} steps of each trial.\n",
        cfg.robot()?.n_learned(),
        cfg.steps
    );
    let _ = writeln!(md, "| pairing | trial | rigid | moderate | flexible |");
    let _ = writeln!(md, "|---|---|---|---|---|");
    let mut rows3 = Vec::new();
    let mut grand = [0.0; 3];
    let mut n_cells = 0usize;
    for (k, (i, h)) in PAIRINGS.iter().enumerate() {
        for t in 1..=cfg.trials {
            let mut line = format!("| {i}{h} | {t} |");
            for (p, g) in grand.iter_mut().enumerate() {
                let (_, s) = traces
                    .iter()
                    .find(|(x, _)| x.profile == p && x.pairing == k && x.trial == t)
                    .ok_or_else(|| Error::missing("the protocol", "trial".into()))?;
                let _ = write!(line, " {:.2} +- {:.2} |", s.effort_mean, s.effort_sd);
                *g += s.effort_mean;
                rows3.push(vec![
                    format!("{i}{h}"),
                    t.to_string(),
                    Profile::ALL[p].name().to_string(),
                    s.effort_mean.to_string(),
                    s.effort_sd.to_string(),
                ]);
            }
            n_cells += 1;
            let _ = writeln!(md, "{line}");
        }
    }
    let n = n_cells.max(1) as f64;
    let _ = writeln!(
        md,
        "| grand mean | | {:.2} (paper {:.2}) | {:.2} (paper {:.2}) | {:.2} (paper {:.2}) |",
        grand[0] / n,
        PAPER_EFFORT[0],
        grand[1] / n,
        PAPER_EFFORT[1],
        grand[2] / n,
        PAPER_EFFORT[2]
    );
    let sim: Vec<f64> = (0..np).map(|p| cell(traces, p, 0)[2]).collect();
    let _ = writeln!(
        md,
        "\nEffort floor without a human (playback simulation, mean E_t): rigid {:.3}, moderate \
         {:.3}, flexible {:.3} N m.",
        sim[0], sim[1], sim[2]
    );
    run.write_csv(
        "table3.csv",
        &["pairing", "trial", "profile", "effort_mean", "effort_sd"],
        rows3,
    )?;
    Ok(md)
}
