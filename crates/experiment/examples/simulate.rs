//! The simulation study (Fig. 6 and the transition table) from the committed models:
//! `cargo run --release -p experiment --example simulate`.

use experiment::simulate::run_simulation;
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let t = std::time::Instant::now();
    let report = run_simulation(
        Path::new("runs"),
        Path::new("datasets/primitives"),
        Path::new("docs/figures"),
        10,
        300,
    )?;
    println!("{report}");
    println!("wall time {:.1} s", t.elapsed().as_secs_f64());
    Ok(())
}
