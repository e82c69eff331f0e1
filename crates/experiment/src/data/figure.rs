//! The figure of a data set: its joint angles against step.

use crate::data::dataset::Dataset;
use crate::plot::{Figure, Legend, LineChart, Panel, Series};

/// A figure of a data set's joint angles (degrees) against step: one row per sequence, left arm
/// on the left, right arm on the right, one line per joint.
pub fn dataset_figure(ds: &Dataset, title: &str) -> Figure {
    let names = ds.joint_names();
    let half = ds.n_joints() / 2;
    let rate = ds.rate_hz();
    let mut panels = Vec::with_capacity(ds.sequences.len() * 2);
    for seq in &ds.sequences {
        for (arm, range) in [("left arm", 0..half), ("right arm", half..ds.n_joints())] {
            let series = range
                .map(|j| {
                    let y: Vec<f64> = seq.joint(j).iter().map(|v| v.to_degrees()).collect();
                    let x: Vec<f64> = (0..y.len()).map(|t| t as f64).collect();
                    let short = names[j].rsplit('/').next().unwrap_or(names[j]);
                    Series::line(short.replace("joint_", "joint "), x, y)
                })
                .collect();
            panels.push(Panel::Line(LineChart {
                title: format!("{} - {arm}", seq.label),
                x_label: format!("step ({rate} Hz)"),
                y_label: "angle (deg)".into(),
                series,
                legend: Legend::OutsideRight,
                ..LineChart::default()
            }));
        }
    }
    Figure::grid(title, ds.sequences.len(), 2, panels)
        .with_size(1500, 380 * ds.sequences.len() as u32 + 60)
}
