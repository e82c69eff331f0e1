//! Data-layer costs: loading the committed primitives, a Fig. 6-sized PCA, rendering a figure,
//! training the regression observer and classifying one posture with it.

use std::hint::black_box;
use std::path::PathBuf;

use criterion::{criterion_group, criterion_main, Criterion};
use experiment::analysis::pca::pca2;
use experiment::data::dataset::Dataset;
use experiment::data::primitives::{dataset_figure, generate_primitives};
use experiment::observer::{Observer, ObserverConfig};

fn benches(c: &mut Criterion) {
    // criterion's report draws text with plotters, whose `ab_glyph` text (enabled by this
    // crate) needs a registered font: a fresh machine has none.
    experiment::plot::ensure_font().expect("embedded font registers");
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../datasets/primitives");
    c.bench_function("dataset_load_primitives", |b| {
        b.iter(|| Dataset::load(black_box(&dir)).expect("committed data set loads"))
    });
    c.bench_function("generate_primitives", |b| {
        b.iter(|| generate_primitives(black_box(1)))
    });
    // Fig. 6: the High layer's d (10 units) over 3 x 90 steps
    let data: Vec<f64> = (0..270 * 10)
        .map(|i| ((i / 10) as f64 * 0.2 + (i % 10) as f64).sin())
        .collect();
    c.bench_function("pca2_270x10", |b| {
        b.iter(|| pca2(black_box(&data), 270, 10).expect("valid shape"))
    });
    let ds = Dataset::load(&dir).expect("committed data set loads");
    let cfg = ObserverConfig::default();
    let mut g = c.benchmark_group("observer");
    g.sample_size(10);
    g.bench_function("train", |b| {
        b.iter(|| Observer::train(black_box(&ds), &cfg).expect("trains"))
    });
    g.finish();
    let (obs, _) = Observer::train(&ds, &cfg).expect("trains");
    let theta = ds.sequences[1].row(17).to_vec();
    c.bench_function("observer_classify", |b| {
        b.iter(|| obs.classify(black_box(&theta)).expect("valid posture"))
    });
    let fig = dataset_figure(&generate_primitives(1), "primitives");
    c.bench_function("render_primitives_svg", |b| {
        b.iter(|| fig.render_svg().expect("renders"))
    });
}

criterion_group!(data, benches);
criterion_main!(data);
