//! Renders one example of each figure kind with synthetic data (the shapes of the paper's
//! Figs. 4-7): `cargo run -p experiment --example plot_gallery -- OUT_DIR`.

use experiment::analysis::pca::Pca;
use experiment::paper::Profile;
use experiment::plot::{
    named_color, profile_color, steps, Figure, Legend, LineChart, Panel, ScatterChart, Series,
    Trajectory,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = std::path::PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "gallery".into()));

    // Fig. 4: three training curves per profile, log y
    let epochs: Vec<f64> = (0..=500).map(|i| 100.0 * i as f64).collect();
    let curve = |f: &dyn Fn(f64) -> f64| epochs.iter().map(|&e| f(e)).collect::<Vec<f64>>();
    let mut panels = Vec::new();
    for (title, k) in [
        ("reconstruction", 0),
        ("KL (unweighted)", 1),
        ("KL (weighted, w KL)", 2),
    ] {
        let series = Profile::ALL
            .into_iter()
            .enumerate()
            .map(|(p, profile)| {
                let w = profile.w();
                let y = match k {
                    0 => curve(&|e| 300.0 * (-e / 4000.0).exp() + 0.5 + p as f64),
                    1 => curve(&|e| (10.0 + 200.0 * p as f64) * (1.0 - (-e / 8000.0).exp()) + 1.0),
                    _ => curve(&|e| {
                        w * ((10.0 + 200.0 * p as f64) * (1.0 - (-e / 8000.0).exp()) + 1.0)
                    }),
                };
                Series::line(profile.long_name(), epochs.clone(), y)
                    .with_color(profile_color(profile))
            })
            .collect();
        panels.push(Panel::Line(LineChart {
            title: title.into(),
            x_label: "epoch".into(),
            y_label: "value".into(),
            series,
            log_y: true,
            legend: if k == 0 {
                Legend::UpperRight
            } else {
                Legend::LowerRight
            },
            ..LineChart::default()
        }));
    }
    Figure::grid("Fig. 4 (synthetic): training curves", 1, 3, panels).save(out.join("fig4"))?;

    // Fig. 5: per-step MSE with a band
    let series = Profile::ALL
        .into_iter()
        .enumerate()
        .map(|(p, profile)| {
            let mean: Vec<f64> = (0..90)
                .map(|t| 0.002 * (1.0 + p as f64 * 3.0) * (1.0 + (t as f64 / 9.0).sin().abs()))
                .collect();
            let sd: Vec<f64> = mean.iter().map(|m| 0.4 * m).collect();
            Series::line(profile.long_name(), steps(90), mean)
                .with_band(sd)
                .with_color(profile_color(profile))
        })
        .collect();
    Figure::single(LineChart {
        title: String::new(),
        x_label: "step".into(),
        y_label: "MSE (rad^2)".into(),
        series,
        legend: Legend::UpperLeft,
        ..LineChart::default()
    })
    .with_title("Fig. 5 (synthetic): generation error per step, mean +- sd over seeds")
    .save(out.join("fig5"))?;

    // Fig. 6: PCA grid, 3 profiles x 2 columns
    let mut panels = Vec::new();
    for profile in Profile::ALL {
        for col in ["generation", "error regression (intention B)"] {
            let n = 90;
            let cols = 10;
            let mut data = Vec::with_capacity(3 * n * cols);
            for prim in 0..3 {
                for t in 0..n {
                    let ph = t as f64 * 0.2 + prim as f64;
                    for j in 0..cols {
                        data.push(
                            (ph + j as f64 * 0.3).sin() * (1.0 + prim as f64)
                                + 0.3 * prim as f64 * j as f64,
                        );
                    }
                }
            }
            let pca = Pca::fit(&data, 3 * n, cols, 2)?;
            let proj = pca.transform(&data)?;
            let series = ["A", "B", "C"]
                .iter()
                .enumerate()
                .map(|(p, label)| {
                    let pts = (0..n)
                        .map(|t| (proj[(p * n + t) * 2], proj[(p * n + t) * 2 + 1]))
                        .collect();
                    let t = Trajectory::new(*label, pts);
                    match named_color(label) {
                        Some(c) => t.with_color(c),
                        None => t,
                    }
                })
                .collect();
            panels.push(Panel::Scatter(ScatterChart {
                title: format!("{}: {col}", profile.long_name()),
                x_label: format!("PC1 ({:.0} %)", 100.0 * pca.explained_variance_ratio[0]),
                y_label: format!("PC2 ({:.0} %)", 100.0 * pca.explained_variance_ratio[1]),
                series,
                legend: Legend::OutsideRight,
                ..ScatterChart::default()
            }));
        }
    }
    Figure::grid(
        "Fig. 6 (synthetic): PCA of the High layer's d",
        3,
        2,
        panels,
    )
    .save(out.join("fig6"))?;

    // Fig. 7: stacked time series sharing the time axis
    let t: Vec<f64> = (0..1000).map(|i| i as f64 * 0.01).collect();
    let f = |g: &dyn Fn(f64) -> f64| t.iter().map(|&x| g(x)).collect::<Vec<f64>>();
    let angle = LineChart {
        y_label: "elbow angle (rad)".into(),
        series: vec![
            Series::line("theta_net", t.clone(), f(&|x| 0.8 + 0.3 * (x).sin())),
            Series::line(
                "theta_hat",
                t.clone(),
                f(&|x| {
                    0.8 + 0.3 * (x - 0.2).sin() + if (4.0..6.0).contains(&x) { 0.2 } else { 0.0 }
                }),
            ),
        ],
        x_spans: vec![(4.0, 6.0)],
        ..LineChart::default()
    };
    let torque = LineChart {
        y_label: "tau_ext_hat (N m)".into(),
        series: vec![Series::line(
            "tau_ext_hat",
            t.clone(),
            f(&|x| {
                if (4.0..6.0).contains(&x) {
                    2.0
                } else {
                    0.05 * (7.0 * x).sin()
                }
            }),
        )],
        x_spans: vec![(4.0, 6.0)],
        ..LineChart::default()
    };
    Figure::stacked(
        "Fig. 7 (synthetic): right elbow, congruent push",
        "time (s)",
        vec![angle, torque],
    )
    .save(out.join("fig7"))?;
    println!("wrote fig4..fig7 (.png, .svg) to {}", out.display());
    Ok(())
}
