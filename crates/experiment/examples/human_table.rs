//! Prints the closed-loop table of `docs/human.md` (the simulated human without the network):
//! `cargo run --release -p experiment --example human_table`.
use experiment::data::dataset::Dataset;
use experiment::io::DEFAULT_DATASET;
use experiment::sim::human::HumanConfig;
use experiment::studies::human_probe::probe_table;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let ds = Dataset::load(DEFAULT_DATASET)?;
    let prims: Vec<(&str, &[f64])> = ["A", "B", "C"]
        .iter()
        .map(|l| {
            ds.sequence(l)
                .map(|s| (*l, s.values()))
                .ok_or_else(|| format!("{DEFAULT_DATASET}: no sequence '{l}'"))
        })
        .collect::<Result<_, _>>()?;
    print!("{}", probe_table(&HumanConfig::default(), &prims)?);
    Ok(())
}
