//! Writes the reference primitives and their figure (until `cargo xtask make-primitives` exists):
//! `cargo run -p experiment --example make_primitives -- [SEED] [OUT_DIR] [FIGURE_STEM]`
//! (defaults: 1, datasets/primitives, docs/figures/primitives).

use experiment::data::dataset::{write_dataset, Dataset};
use experiment::data::primitives::{dataset_figure, generate_primitives, DEFAULT_SEED};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let seed: u64 = match args.next() {
        Some(s) => s.parse().map_err(|e| format!("seed '{s}': {e}"))?,
        None => DEFAULT_SEED,
    };
    let out = args.next().unwrap_or_else(|| "datasets/primitives".into());
    let stem = args
        .next()
        .unwrap_or_else(|| "docs/figures/primitives".into());
    let ds = generate_primitives(seed);
    write_dataset(&out, &ds)?;
    let back = Dataset::load(&out)?;
    assert_eq!(back.sequences, ds.sequences, "round trip");
    let fig = dataset_figure(
        &back,
        &format!("Reference primitives (seed {seed}), joint angles at 4 Hz"),
    );
    let saved = fig.save(&stem)?;
    println!(
        "wrote {out} and {} / {}",
        saved.png.display(),
        saved.svg.display()
    );
    Ok(())
}
