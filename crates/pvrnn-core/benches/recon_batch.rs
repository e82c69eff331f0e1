//! `recon_batch`: the per-joint softmax, KL and logit gradient of one training epoch's output
//! (286 units x 270 columns, the paper's 3 sequences of 90 steps).
use criterion::{criterion_group, criterion_main, Criterion};
use pvrnn_core::loss::{neg_entropy, recon_batch, ReconScratch};
use pvrnn_core::SoftmaxCode;

fn bench(c: &mut Criterion) {
    let code = SoftmaxCode::with_defaults(torobo_model::learned_joints()).unwrap();
    let (n, cols) = (code.n_units(), 270);
    let logits: Vec<f32> = (0..n * cols)
        .map(|i| (i as f32 * 0.37).sin() * 3.0)
        .collect();
    let mut y = vec![0.0f32; n];
    let mid: Vec<f64> = code
        .joints()
        .iter()
        .map(|j| 0.5 * (j.min + j.max))
        .collect();
    code.encode(&mid, &mut y, &mut Default::default()).unwrap();
    let y_t: Vec<f32> = (0..n * cols).map(|i| y[i / cols]).collect();
    let y_log_y = vec![neg_entropy(&y); cols];
    let (mut x, mut g) = (vec![0.0f32; n * cols], vec![0.0f32; n * cols]);
    let mut sc = ReconScratch::new(cols);
    c.bench_function("recon_batch", |b| {
        b.iter(|| {
            recon_batch(
                code.offsets(),
                cols,
                &logits,
                &y_t,
                &y_log_y,
                &mut x,
                &mut g,
                1.0 / 12.0,
                &mut sc,
            )
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
