use pvrnn_core::loss::recon_batch;
use pvrnn_core::SoftmaxCode;
fn main() {
    let code = SoftmaxCode::torobo();
    let n = code.n_units();
    let cols = 270;
    let logits: Vec<f32> = (0..n * cols)
        .map(|i| ((i as f32) * 0.37).sin() * 3.0)
        .collect();
    let y: Vec<f32> = vec![1.0 / 24.0; n * cols];
    let yl = vec![0.0f32; cols];
    let mut x = vec![0.0f32; n * cols];
    let mut g = vec![0.0f32; n * cols];
    let mut sc = pvrnn_core::loss::ReconScratch::new(cols);
    let t = std::time::Instant::now();
    let mut s = 0.0;
    for _ in 0..20000 {
        s += recon_batch(
            code.offsets(),
            cols,
            &logits,
            &y,
            &yl,
            &mut x,
            &mut g,
            0.1,
            &mut sc,
        );
    }
    println!("{:.2} us {s}", t.elapsed().as_secs_f64() / 20000.0 * 1e6);
}
