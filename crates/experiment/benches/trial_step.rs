//! `trial_step`: one network step of a protocol trial with the human, against the 4 Hz
//! budget of 250 ms: error regression (W = 20, 28 iterations), 25 controller periods, 250
//! servo and physics ticks with the human's wrenches, two observer calls. Paper-sized
//! (untrained) network; the window is full before measuring. `trial_step_recorded`: the same
//! with the trial recorded as MCAP (docs/recordings.md).
use criterion::{criterion_group, criterion_main, Criterion};
use experiment::data::dataset::Dataset;
use experiment::observer::{Observer, ObserverConfig};
use experiment::sim::record::{RecordPlan, TrialSelection};
use experiment::studies::protocol::{ProtocolConfig, Trial, TrialKind, TrialSpec};
use mtrnn_cells::model_file::Model;
use mtrnn_cells::{AVars, Network, NetworkConfig};
use pvrnn_core::{rng_from_seed, SoftmaxCode};

fn bench(c: &mut Criterion) {
    // criterion's report draws text with plotters, whose `ab_glyph` text (enabled by this
    // crate) needs a registered font: a fresh machine has none.
    experiment::plot::ensure_font().expect("embedded font registers");
    let ds = Dataset::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../datasets/primitives"
    ))
    .expect("committed data set loads");
    let (observer, _) = Observer::train(&ds, &ObserverConfig::default()).expect("observer");
    let prims: Vec<Vec<f64>> = observer
        .labels()
        .iter()
        .map(|l| ds.sequence(l).expect("primitive").values().to_vec())
        .collect();
    let mut rng = rng_from_seed(3);
    let net = Network::<f32>::new(NetworkConfig::paper(0.001), SoftmaxCode::torobo(), &mut rng)
        .expect("network");
    let mut a = AVars::zeros(&net.config, 3, 90);
    a.init(&net.config, &mut rng);
    let model = Model {
        net,
        a,
        labels: vec!["A".into(), "B".into(), "C".into()],
    };
    let cfg = ProtocolConfig::default();
    let spec = TrialSpec {
        intention: 1,
        target: 2,
        kind: TrialKind::Human,
        trial: 1,
        seed: 1,
    };
    let mut trial = Trial::new(&model, &observer, &prims, spec, &cfg).expect("trial");
    for _ in 0..=cfg.regressor.window {
        trial.step().expect("step");
    }
    // The same trial recorded (docs/recordings.md): every channel at its default rate.
    let dir = tempfile::tempdir().expect("temp dir");
    let plan = RecordPlan::new(dir.path(), TrialSelection::all());
    let mut recorded = Trial::new(&model, &observer, &prims, spec, &cfg).expect("trial");
    recorded.record(
        plan.start("bench", 12, Default::default())
            .expect("recording starts"),
    );
    for _ in 0..=cfg.regressor.window {
        recorded.step().expect("step");
    }
    let mut g = c.benchmark_group("protocol");
    g.sample_size(20);
    g.bench_function("trial_step", |b| b.iter(|| trial.step().expect("step")));
    g.bench_function("trial_step_recorded", |b| {
        b.iter(|| recorded.step().expect("step"))
    });
    g.finish();
    recorded.finish_recording().expect("recording closes");
}

criterion_group!(benches, bench);
criterion_main!(benches);
