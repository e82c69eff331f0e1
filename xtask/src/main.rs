//! `cargo xtask`: the command line of pvrnn-hri.
use clap::Parser;

#[derive(Parser)]
#[command(name = "xtask", about = "pvrnn-hri command line")]
enum Cmd {}

fn main() {
    let _ = Cmd::parse();
}
