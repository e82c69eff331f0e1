//! `trial_step`: one network step of a protocol trial with the human, against the 4 Hz
//! budget of 250 ms: error regression (W = 20, 28 iterations), 25 controller periods, 250
//! servo and physics ticks with the human's wrenches, two observer calls. Paper-sized
//! (untrained) network. `trial_step_recorded`: the same with the trial recorded as MCAP
//! (docs/recordings.md), every channel at its default rate. `trial_step_live`: recorded and
//! streamed live (`--live`) to one viewer, a WebSocket client on another thread subscribed to
//! every channel (Foxglove's protocol) that reads and drops what arrives.
//!
//! A step's cost depends on the trial's phase (the human pushes, the joints turn compliant),
//! so both benches time the same steps: each batch of iterations runs fresh trials in chunks
//! of [`CHUNK`] steps after an untimed window fill. The recorded bench's timed region ends when
//! the writer thread has taken in every step (`drain_recording`), so its compression is in
//! `process_cpu/`; closing the file (summary, fsync) is a per-trial cost and is not timed.
//!
//! Each is measured by wall time under its plain name, by the bench thread's CPU time
//! (`thread_cpu/...`: what the trial's own thread pays; the recorder's writer thread is not
//! counted) and by the process's CPU time (`process_cpu/...`: every thread, the total cost).
use criterion::measurement::Measurement;
use criterion::measurement::WallTime;
use criterion::{criterion_group, criterion_main, Criterion};
use experiment::data::dataset::Dataset;
use experiment::observer::{Observer, ObserverConfig};
use experiment::sim::record::{RecordPlan, TrialSelection};
use experiment::studies::protocol::{ProtocolConfig, Trial, TrialKind, TrialSpec};
use mtrnn_cells::model_file::Model;
use mtrnn_cells::{AVars, Network, NetworkConfig};
use pvrnn_core::{rng_from_seed, SoftmaxCode};
use test_support::cpu::{ProcessCpu, ThreadCpu};

/// Steps timed per fresh trial.
const CHUNK: u64 = 80;

/// A viewer of the live server on `port`: subscribes to every channel it is told of and reads
/// until `stop` is set.
fn viewer(port: u16, stop: std::sync::Arc<std::sync::atomic::AtomicBool>) {
    use test_support::viewer::{Event, Viewer};
    let mut ws = Viewer::connect(port, std::time::Duration::from_millis(50));
    let mut next = 1u32;
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        if let Event::Advertise(channels) = ws.read() {
            for c in channels {
                ws.subscribe(&[(next, c.id)]);
                next += 1;
            }
        }
    }
}

fn bench<M: Measurement + 'static>(c: &mut Criterion<M>, prefix: &str, m: fn() -> M) {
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
    let net = Network::<f32>::new(
        NetworkConfig::paper(0.001),
        SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap(),
        &mut rng,
    )
    .expect("network");
    let mut a = AVars::zeros(net.config(), 3, 90);
    a.init(net.config(), &mut rng);
    let model = Model {
        net,
        a,
        labels: vec!["A".into(), "B".into(), "C".into()],
    };
    let cfg = ProtocolConfig::default();
    let n_learned = torobo_model::RobotDescription::torobo().n_learned();
    let spec = TrialSpec {
        intention: 1,
        target: 2,
        kind: TrialKind::Human,
        trial: 1,
        seed: 1,
    };
    let dir = tempfile::tempdir().expect("temp dir");
    let plan = RecordPlan::new(dir.path(), TrialSelection::all());
    let server = hri_record::LiveServer::start("127.0.0.1:0").expect("live server");
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let watching = {
        let (port, stop) = (server.port(), stop.clone());
        std::thread::spawn(move || viewer(port, stop))
    };
    assert!(server.wait_for_client(std::time::Duration::from_secs(30)));
    let mut live_plan = plan.clone();
    live_plan.config.live = Some(hri_record::live::Live(server.clone()));
    // A fresh trial with its window full (untimed): plain, recorded, or recorded and live.
    let fresh = |mode: u8| {
        let observer = std::sync::Arc::new(observer.clone());
        let mut t = Trial::new(&model, observer, &prims, spec, &cfg).expect("trial");
        if mode > 0 {
            let p = if mode == 2 { &live_plan } else { &plan };
            let probe = p
                .start("bench", n_learned, Default::default())
                .expect("recording starts");
            t.record(probe);
        }
        for _ in 0..=cfg.regressor.window {
            t.step().expect("step");
        }
        t.drain_recording().expect("recording drains");
        t
    };
    let timed = |iters: u64, mode: u8| {
        let m = m();
        let mut total = m.zero();
        let mut left = iters;
        while left > 0 {
            let k = left.min(CHUNK);
            let mut t = fresh(mode);
            let start = m.start();
            for _ in 0..k {
                t.step().expect("step");
            }
            t.drain_recording().expect("recording drains");
            total = m.add(&total, &m.end(start));
            t.finish_recording().expect("recording closes");
            left -= k;
        }
        total
    };
    let mut g = c.benchmark_group(format!("{prefix}protocol"));
    g.sample_size(10);
    g.bench_function("trial_step", |b| b.iter_custom(|n| timed(n, 0)));
    g.bench_function("trial_step_recorded", |b| b.iter_custom(|n| timed(n, 1)));
    g.bench_function("trial_step_live", |b| b.iter_custom(|n| timed(n, 2)));
    g.finish();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    watching.join().expect("viewer");
}

fn wall(c: &mut Criterion) {
    bench(c, "", || WallTime);
}

fn thread_cpu(c: &mut Criterion<ThreadCpu>) {
    bench(c, "thread_cpu/", || ThreadCpu);
}

fn process_cpu(c: &mut Criterion<ProcessCpu>) {
    bench(c, "process_cpu/", || ProcessCpu);
}

criterion_group!(benches, wall);
criterion_group! {
    name = thread_benches;
    config = Criterion::default().with_measurement(ThreadCpu);
    targets = thread_cpu
}
criterion_group! {
    name = process_benches;
    config = Criterion::default().with_measurement(ProcessCpu);
    targets = process_cpu
}
criterion_main!(benches, thread_benches, process_benches);
