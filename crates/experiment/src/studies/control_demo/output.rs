//! The summary of a condition and the figure (Fig. 7).

use std::path::PathBuf;

use super::config::{ConditionSummary, Interaction, Sample, PUSH_OFF_S, PUSH_ON_S};
use crate::plot::{Figure, Legend, LineChart, LineStyle, RGBColor, Series, PALETTE};

pub(super) fn summarise(
    interaction: Interaction,
    s: &[Sample],
    files: (PathBuf, PathBuf, PathBuf),
) -> ConditionSummary {
    let free: Vec<&Sample> = s.iter().filter(|x| x.grip == 0.0 && x.t >= 1.0).collect();
    let held: Vec<&Sample> = s.iter().filter(|x| x.grip > 0.0).collect();
    let nf = free.len().max(1) as f64;
    let nh = held.len().max(1) as f64;
    ConditionSummary {
        interaction,
        png: files.0,
        svg: files.1,
        csv: files.2,
        rms_free: (free
            .iter()
            .map(|x| (x.theta_hat - x.theta_net).powi(2))
            .sum::<f64>()
            / nf)
            .sqrt(),
        max_tau_ext_free: free.iter().map(|x| x.tau_ext_hat.abs()).fold(0.0, f64::max),
        compliant_share: held.iter().filter(|x| x.compliant).count() as f64 / nh,
        mean_human_torque: held.iter().map(|x| x.tau_human.abs()).sum::<f64>() / nh,
        max_deviation_held: held
            .iter()
            .map(|x| (x.theta_hat - x.theta_net).abs())
            .fold(0.0, f64::max),
        switches_held: held
            .windows(2)
            .filter(|w| w[0].compliant != w[1].compliant)
            .count(),
        estimate_rms_error_held: {
            let full: Vec<&&Sample> = held.iter().filter(|x| x.grip == 1.0).collect();
            let n = full.len().max(1) as f64;
            (full
                .iter()
                .map(|x| (x.tau_ext_hat - x.tau_human).powi(2))
                .sum::<f64>()
                / n)
                .sqrt()
        },
    }
}

pub(super) fn figure(interaction: Interaction, s: &[Sample], tau_th: f64, joint: &str) -> Figure {
    // Legend columns take their width from the longest label: pad so both panels align.
    const LABEL_WIDTH: usize = 22;
    let lab = |l: &str| format!("{l:<LABEL_WIDTH$}");
    let t: Vec<f64> = s.iter().map(|x| x.t).collect();
    let col = |f: fn(&Sample) -> f64| s.iter().map(f).collect::<Vec<f64>>();
    let grey = RGBColor(110, 110, 110);
    let light = RGBColor(150, 150, 150);
    let wanted: Vec<f64> = s
        .iter()
        .map(|x| if x.grip > 0.0 { x.wanted } else { f64::NAN })
        .collect();
    let bar = 2.6 * tau_th;
    let compliant: Vec<f64> = s
        .iter()
        .map(|x| if x.compliant { bar } else { f64::NAN })
        .collect();
    let angles = LineChart {
        title: format!("{joint} angle"),
        y_label: "angle (rad)".into(),
        series: vec![
            Series::line(
                lab("θ_net (network, 4 Hz)"),
                t.clone(),
                col(|x| x.theta_net),
            )
            .with_color(PALETTE[0]),
            Series::line(lab("measured θ"), t.clone(), col(|x| x.theta_hat)).with_color(PALETTE[3]),
            Series::line(lab("angle the person wants"), t.clone(), wanted)
                .with_color(grey)
                .with_style(LineStyle::Dashed),
        ],
        legend: Legend::OutsideRight,
        ..LineChart::default()
    };
    let torques = LineChart {
        title: format!("{joint} torque"),
        y_label: "torque (N m)".into(),
        series: vec![
            Series::line(lab("person's torque"), t.clone(), col(|x| x.tau_human))
                .with_color(light)
                .with_style(LineStyle::Dashed),
            Series::line(lab("estimated τ_ext"), t.clone(), col(|x| x.tau_ext_hat))
                .with_color(PALETTE[2]),
            Series::line(lab("±τ_th"), t.clone(), vec![tau_th; t.len()])
                .with_color(PALETTE[7])
                .with_style(LineStyle::Dashed)
                .with_width(1),
            Series::line("", t.clone(), vec![-tau_th; t.len()])
                .with_color(PALETTE[7])
                .with_style(LineStyle::Dashed)
                .with_width(1),
            Series::line(lab("compliant"), t, compliant)
                .with_color(PALETTE[1])
                .with_width(6),
        ],
        y_range: Some((-bar - 0.2 * tau_th, bar + 0.4 * tau_th)),
        legend: Legend::OutsideRight,
        ..LineChart::default()
    };
    let title = format!(
        "Fig. 7, {} interaction: the person holds the wrist from {PUSH_ON_S} s to {PUSH_OFF_S} s",
        interaction.name()
    );
    Figure::stacked(title, "time (s)", vec![angles, torques])
}
