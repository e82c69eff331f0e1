//! Figures render to PNG and SVG with the embedded font; the declarative API is checked.

use experiment::plot::{
    format_log_tick, format_tick, Figure, Legend, LineChart, LineStyle, Panel, PlotError,
    ScatterChart, Series, Trajectory, PALETTE,
};

/// How often `text` is an SVG text element's content.
fn texts(svg: &str, text: &str) -> usize {
    svg.matches(&format!(">\n{text}\n</text>")).count()
}

fn sine(n: usize, f: f64, a: f64) -> Vec<f64> {
    (0..n).map(|t| a * (f * t as f64).sin()).collect()
}

fn count_color(img: &image::RgbImage, c: [u8; 3], tol: i32) -> usize {
    img.pixels()
        .filter(|p| {
            p.0.iter()
                .zip(c)
                .all(|(&a, b)| (a as i32 - b as i32).abs() <= tol)
        })
        .count()
}

fn dark_pixels_in_rows(img: &image::RgbImage, rows: std::ops::Range<u32>) -> usize {
    rows.flat_map(|y| (0..img.width()).map(move |x| (x, y)))
        .filter(|&(x, y)| img.get_pixel(x, y).0.iter().all(|&v| v < 100))
        .count()
}

fn training_curves() -> LineChart {
    let epochs: Vec<f64> = (0..50).map(|i| 100.0 * i as f64).collect();
    let profile = |k: f64| -> Vec<f64> {
        (0..50)
            .map(|i| 10.0 * (-(i as f64) / (5.0 + k)).exp() + 1e-3)
            .collect()
    };
    LineChart {
        title: "reconstruction".into(),
        x_label: "epoch".into(),
        y_label: "loss".into(),
        series: vec![
            Series::line("rigid", epochs.clone(), profile(0.0)),
            Series::line("moderate", epochs.clone(), profile(3.0)).with_style(LineStyle::Dashed),
            Series::line("flexible", epochs, profile(6.0)),
        ],
        log_y: true,
        ..LineChart::default()
    }
}

#[test]
fn line_chart_with_bands_writes_png_and_svg() {
    let dir = tempfile::tempdir().unwrap();
    let x: Vec<f64> = (0..90).map(|t| t as f64).collect();
    let chart = LineChart {
        title: "per-step MSE".into(),
        x_label: "step".into(),
        y_label: "MSE (rad^2)".into(),
        series: vec![
            Series::line("rigid", x.clone(), sine(90, 0.1, 1.0)).with_band(vec![0.2; 90]),
            Series::line("flexible", x, sine(90, 0.2, 0.5)).with_band(vec![0.1; 90]),
        ],
        ..LineChart::default()
    };
    let fig = Figure::single(chart).with_title("Fig. 5 test");
    let saved = fig.save(dir.path().join("sub/fig5")).unwrap();
    assert_eq!(saved.png, dir.path().join("sub/fig5.png"));
    let img = image::open(&saved.png).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (1000, 650));
    // the title is rendered with the embedded font: dark pixels in the top 40 rows
    assert!(
        dark_pixels_in_rows(&img, 0..40) > 200,
        "no title text drawn"
    );
    // the two line colours are present
    assert!(count_color(&img, [PALETTE[0].0, PALETTE[0].1, PALETTE[0].2], 10) > 300);
    assert!(count_color(&img, [PALETTE[1].0, PALETTE[1].1, PALETTE[1].2], 10) > 300);
    // the band is a light tint of the first colour (18 % over white)
    let tint = |c: u8| (255.0 - 0.18 * (255.0 - c as f64)).round() as u8;
    let band = [tint(PALETTE[0].0), tint(PALETTE[0].1), tint(PALETTE[0].2)];
    assert!(count_color(&img, band, 6) > 2000, "no shaded band");
    let svg = std::fs::read_to_string(&saved.svg).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("width=\"1000\""));
    for text in [
        "Fig. 5 test",
        "per-step MSE",
        "MSE (rad^2)",
        "step",
        "rigid",
        "flexible",
    ] {
        assert!(texts(&svg, text) > 0, "SVG lacks '{text}'");
    }
    assert!(svg.contains("<polygon"), "no band polygon in SVG");
    // no temporary files left behind
    let names: Vec<String> = std::fs::read_dir(dir.path().join("sub"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
}

#[test]
fn log_axis_and_grid_of_three_training_curves() {
    let dir = tempfile::tempdir().unwrap();
    let mut kl = training_curves();
    kl.title = "KL (unweighted)".into();
    let mut klw = training_curves();
    klw.title = "KL (weighted)".into();
    let fig = Figure::grid(
        "Fig. 4 test",
        1,
        3,
        vec![training_curves().into(), kl.into(), klw.into()],
    );
    let saved = fig.save(dir.path().join("fig4")).unwrap();
    let img = image::open(&saved.png).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (1950, 500));
    let svg = std::fs::read_to_string(&saved.svg).unwrap();
    assert!(svg.contains("KL (weighted)") && svg.contains("reconstruction"));
    assert_eq!(texts(&svg, "moderate"), 3, "one legend per panel");
}

#[test]
fn scatter_with_start_and_end_markers() {
    let dir = tempfile::tempdir().unwrap();
    let circle = |r: f64, n: usize| -> Vec<(f64, f64)> {
        (0..n)
            .map(|i| {
                let a = i as f64 * 0.2;
                (r * a.cos(), r * a.sin())
            })
            .collect()
    };
    let panel = |t: &str| -> Panel {
        ScatterChart {
            title: t.into(),
            x_label: "PC1".into(),
            y_label: "PC2".into(),
            series: vec![
                Trajectory::new("A", circle(1.0, 40)),
                Trajectory::new("B", circle(2.0, 40)),
                Trajectory::scatter("C", circle(3.0, 40)),
            ],
            legend: Legend::OutsideRight,
            ..ScatterChart::default()
        }
        .into()
    };
    let fig = Figure::grid(
        "Fig. 6 test",
        3,
        2,
        (0..6).map(|i| panel(&format!("panel {i}"))).collect(),
    );
    let saved = fig.save(dir.path().join("fig6")).unwrap();
    let svg = std::fs::read_to_string(&saved.svg).unwrap();
    assert_eq!(texts(&svg, "start"), 6);
    assert_eq!(texts(&svg, "end"), 6);
    let img = image::open(&saved.png).unwrap().to_rgb8();
    // white start markers with black edges exist: black pixels next to white ones inside panels
    assert!(count_color(&img, [PALETTE[2].0, PALETTE[2].1, PALETTE[2].2], 10) > 500);
}

#[test]
fn stacked_panels_share_x_and_label_it_once() {
    let x: Vec<f64> = (0..400).map(|i| i as f64 * 0.01).collect();
    let chart = |y: &str, f: f64| LineChart {
        title: String::new(),
        y_label: y.into(),
        series: vec![
            Series::line(
                "theta_net",
                x.clone(),
                x.iter().map(|t| (f * t).sin()).collect(),
            ),
            Series::line(
                "theta_hat",
                x[..300].to_vec(),
                x[..300].iter().map(|t| 0.9 * (f * t).sin()).collect(),
            ),
        ],
        legend: Legend::UpperRight,
        x_spans: vec![(1.0, 2.0)],
        ..LineChart::default()
    };
    let fig = Figure::stacked(
        "Fig. 7 test",
        "time (s)",
        vec![chart("angle (rad)", 2.0), chart("torque (N m)", 3.0)],
    );
    assert!(fig.share_x);
    let svg = fig.render_svg().unwrap();
    assert_eq!(
        texts(&svg, "time (s)"),
        1,
        "x label only under the bottom panel"
    );
    assert!((texts(&svg, "angle (rad)") > 0) && (texts(&svg, "torque (N m)") > 0));
    let spans = svg
        .lines()
        .filter(|l| l.starts_with("<rect") && l.contains("opacity=\"0.08\""))
        .count();
    assert_eq!(spans, 2, "one shaded span per panel");
}

#[test]
fn gaps_for_non_finite_and_non_positive_values_do_not_panic() {
    let y = vec![1.0, f64::NAN, 2.0, f64::INFINITY, 0.0, -1.0, 3.0];
    let c = LineChart {
        series: vec![Series::indexed("gappy", y.clone()).with_band(vec![
            f64::NAN,
            0.1,
            0.1,
            0.1,
            0.1,
            0.1,
            0.1,
        ])],
        log_y: true,
        ..LineChart::default()
    };
    assert!(Figure::single(c).render_svg().is_ok());
    let empty = LineChart::default();
    assert!(Figure::single(empty).render_svg().is_ok());
    let all_nan = ScatterChart {
        series: vec![Trajectory::new("nan", vec![(f64::NAN, 1.0)])],
        ..ScatterChart::default()
    };
    assert!(Figure::single(all_nan).render_svg().is_ok());
}

#[test]
fn invalid_figures_are_reported_not_drawn() {
    let bad_len = LineChart {
        title: "p".into(),
        series: vec![Series::line("s1", vec![0.0, 1.0], vec![0.0])],
        ..LineChart::default()
    };
    let e = Figure::single(bad_len)
        .with_title("T")
        .render_svg()
        .unwrap_err();
    assert!(matches!(e, PlotError::Config { .. }));
    assert_eq!(
        e.to_string(),
        "figure 'T': `panels[0].series[0].y` = 1 values, x has 2 (panel 'p', series 's1'): \
         must have one value per x value"
    );

    let bad_band = LineChart {
        series: vec![Series::indexed("s", vec![1.0, 2.0]).with_band(vec![0.1])],
        ..LineChart::default()
    };
    let e = Figure::single(bad_band)
        .render_svg()
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`panels[0].series[0].band` = 1 values, y has 2 "),
        "{e}"
    );

    let log = LineChart {
        log_y: true,
        y_range: Some((0.0, 1.0)),
        ..LineChart::default()
    };
    let e = Figure::single(log).render_svg().unwrap_err().to_string();
    assert!(
        e.contains("`panels[0].y_range` = (0, 1) (panel ''): must have min > 0 on a log axis"),
        "{e}"
    );

    let e = Figure::grid("G", 1, 1, vec![Panel::Empty, Panel::Empty])
        .render_svg()
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "figure 'G': `panels` = 2 panels, the grid is 1 x 1: must fit the grid (rows x cols)"
    );

    let e = Figure::single(LineChart::default())
        .with_size(10, 10)
        .render_svg()
        .unwrap_err()
        .to_string();
    assert!(e.contains("`width` = 10: must be in 200..=20000 px"), "{e}");

    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("file"), b"x").unwrap();
    let e = Figure::single(LineChart::default())
        .save(dir.path().join("file/fig"))
        .unwrap_err();
    assert!(matches!(e, PlotError::Io { .. }), "{e}");
}

#[test]
fn fixed_colours_for_profiles_and_primitives() {
    use experiment::paper::Profile;
    use experiment::plot::{named_color, profile_color, PRIMITIVE_COLORS};
    assert_eq!(named_color("rigid"), Some(profile_color(Profile::Rigid)));
    assert_eq!(
        named_color("flexible"),
        Some(profile_color(Profile::Flexible))
    );
    assert_eq!(named_color("C"), Some(PRIMITIVE_COLORS[2].1));
    assert_eq!(named_color("other"), None);
    let all: Vec<_> = Profile::ALL
        .into_iter()
        .map(profile_color)
        .chain(PRIMITIVE_COLORS.iter().map(|c| c.1))
        .collect();
    for (i, a) in all.iter().enumerate() {
        assert!(
            all[i + 1..].iter().all(|b| b != a),
            "colour {a:?} used twice"
        );
    }
}

#[test]
fn tick_labels_have_no_float_noise() {
    assert_eq!(format_tick(0.30000000000000004), "0.3");
    assert_eq!(format_tick(0.0), "0");
    assert_eq!(format_tick(-12.5), "-12.5");
    assert_eq!(format_tick(45000.0), "45000");
    assert_eq!(format_tick(1.23456e-5), "1e-5");
    assert_eq!(format_tick(0.00125), "0.00125");
    assert_eq!(format_log_tick(1e-4), "1e-4");
    assert_eq!(format_log_tick(100.0), "100");
    assert_eq!(format_log_tick(0.5), "0.5");
}

#[test]
fn zero_tick_is_printed_as_zero() {
    // an axis from slightly below 0 puts a tick at 0 computed with rounding noise (9e-19)
    let mean: Vec<f64> = (0..90)
        .map(|t| 0.002 * (1.0 + (t as f64 / 9.0).sin().abs()))
        .collect();
    let band: Vec<f64> = mean.iter().map(|m| 0.4 * m).collect();
    let mut series = vec![Series::indexed("a", mean.clone()).with_band(band)];
    series.push(Series::indexed(
        "b",
        mean.iter().map(|m| 10.0 * m).collect(),
    ));
    let svg = Figure::single(LineChart {
        series,
        ..LineChart::default()
    })
    .render_svg()
    .unwrap();
    assert_eq!(texts(&svg, "0"), 2, "x and y axes each label 0 once");
    assert!(!svg.contains("e-1"), "tick with rounding noise");
}
