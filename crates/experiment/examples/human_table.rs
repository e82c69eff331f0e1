//! Prints the closed-loop table of `docs/human.md` (the simulated human without the network):
//! `cargo run --release -p experiment --example human_table` on the Torobo, or
//! `... --example human_table -- ROBOT.toml DATASET` on a robot's description and data set (the
//! description's `[human]` gains, its controller, the data set's A, B, C).
use std::path::Path;

use experiment::data::dataset::Dataset;
use experiment::io::DEFAULT_DATASET;
use experiment::sim::control_loop::controller_config;
use experiment::studies::human_probe::probe_table_on;
use experiment::studies::protocol::ProtocolConfig;
use torobo_model::RobotDescription;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (robot, human, dataset) = match args.as_slice() {
        [] => (
            RobotDescription::torobo(),
            ProtocolConfig::default().human,
            DEFAULT_DATASET.to_string(),
        ),
        [toml, data] => (
            RobotDescription::from_file(toml)?,
            ProtocolConfig::for_robot(Path::new(toml))?.human,
            data.clone(),
        ),
        _ => return Err("usage: human_table [ROBOT.toml DATASET]".into()),
    };
    let ds = Dataset::load(&dataset)?;
    let prims: Vec<(&str, &[f64])> = ["A", "B", "C"]
        .iter()
        .map(|l| {
            ds.sequence(l)
                .map(|s| (*l, s.values()))
                .ok_or_else(|| format!("{dataset}: no sequence '{l}'"))
        })
        .collect::<Result<_, _>>()?;
    let ctrl = controller_config(&robot)?;
    print!("{}", probe_table_on(&robot, &ctrl, &human, &prims)?);
    Ok(())
}
