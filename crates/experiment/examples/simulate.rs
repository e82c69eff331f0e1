//! The simulation study (Fig. 6 and the transition table) from the committed models:
//! `cargo run --release -p experiment --example simulate`. With an argument `training` or a
//! number, the regression meta-prior is each profile's training `w` or that number, and the
//! outputs go to the second argument (default `target/simulate-w`).

use experiment::studies::simulate::{run_simulation, run_simulation_with, RegressW};
use std::path::Path;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let t = std::time::Instant::now();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (runs, ds) = (Path::new("runs"), Path::new("datasets/primitives"));
    let report = match args.first().map(String::as_str) {
        None => run_simulation(runs, ds, Path::new("docs/figures"), 10, 300)?,
        Some(w) => {
            let regress_w = match w {
                "training" => RegressW::Training,
                v => RegressW::Fixed(v.parse()?),
            };
            let out = args.get(1).map_or("target/simulate-w", String::as_str);
            run_simulation_with(runs, ds, Path::new(out), 10, 300, regress_w)?
        }
    };
    println!("{report}");
    println!("wall time {:.1} s", t.elapsed().as_secs_f64());
    Ok(())
}
