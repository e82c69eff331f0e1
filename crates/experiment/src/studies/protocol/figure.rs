//! Fig. 8: the PCA trajectories of the trials.

use std::path::Path;

use crate::analysis::pca::Pca;
use crate::error::Error;
use crate::plot::{Figure, Legend, Panel, ScatterChart, Trajectory, PRIMITIVE_COLORS};

use crate::paper::{Profile, PAIRINGS};
use hri_sim::trial::ProtocolConfig;
use hri_sim::trial::{TrialSummary, TrialTrace};

/// Fig. 8: PCA of theta_hat and theta_net over pairing B -> C, the last trial, per profile, the
/// trajectories coloured by the observer's class.
pub(super) fn fig8(
    traces: &[(TrialTrace, TrialSummary)],
    labels: &[String],
    cfg: &ProtocolConfig,
    figures: &Path,
) -> Result<(), Error> {
    let k = PAIRINGS
        .iter()
        .position(|&(i, h)| i == "B" && h == "C")
        .unwrap_or(0);
    let mut panels = Vec::new();
    for (p, name) in Profile::ALL.iter().map(|p| p.long_name()).enumerate() {
        let (t, _) = traces
            .iter()
            .find(|(x, _)| x.profile == p && x.pairing == k && x.trial == cfg.trials)
            .ok_or_else(|| Error::missing("fig8", "trial".into()))?;
        let joints = t.steps.first().map_or(0, |s| s.theta_hat.len());
        let mut data = Vec::with_capacity(2 * t.steps.len() * joints);
        for s in &t.steps {
            data.extend_from_slice(&s.theta_hat);
        }
        for s in &t.steps {
            data.extend_from_slice(&s.theta_net);
        }
        let rows = 2 * t.steps.len();
        let pca = Pca::fit(&data, rows, joints, 2)?;
        let proj = pca.transform(&data)?;
        for (half, what) in [(0usize, "theta_hat"), (1, "theta_net")] {
            let n = t.steps.len();
            let classes: Vec<usize> = t
                .steps
                .iter()
                .map(|s| if half == 0 { s.class_hat } else { s.class_net })
                .collect();
            let pts: Vec<(f64, f64)> = (0..n)
                .map(|i| (proj[2 * (half * n + i)], proj[2 * (half * n + i) + 1]))
                .collect();
            let mut series = Vec::new();
            let mut shown = [false; 3];
            let mut start = 0;
            while start < n {
                let c = classes[start];
                let mut end = start + 1;
                while end < n && classes[end] == c {
                    end += 1;
                }
                // Segments overlap by one point so the trajectory stays connected.
                let seg = pts[start..(end + 1).min(n)].to_vec();
                let label = if c < 3 && !shown[c] {
                    shown[c] = true;
                    format!("class {}", labels[c])
                } else {
                    String::new()
                };
                let mut tr = Trajectory::new(label, seg).with_color(PRIMITIVE_COLORS[c % 3].1);
                tr.point_size = 2;
                tr.start_marker = start == 0;
                tr.end_marker = end == n;
                series.push(tr);
                start = end;
            }
            panels.push(Panel::Scatter(ScatterChart {
                title: format!("{name}: {what}"),
                x_label: format!("PC1 ({:.0} %)", 100.0 * pca.explained_variance_ratio[0]),
                y_label: format!("PC2 ({:.0} %)", 100.0 * pca.explained_variance_ratio[1]),
                series,
                legend: Legend::OutsideRight,
                ..ScatterChart::default()
            }));
        }
    }
    std::fs::create_dir_all(figures).map_err(Error::io(figures))?;
    Figure::grid(
        format!(
            "Fig. 8: PCA of theta_hat and theta_net, intention B, human target C, trial {}",
            cfg.trials
        ),
        Profile::ALL.len(),
        2,
        panels,
    )
    .save(figures.join("fig8_pca"))?;
    Ok(())
}
