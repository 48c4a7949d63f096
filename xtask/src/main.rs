//! `cargo xtask …`: what a person runs in dome-sim.

use anyhow::Result;
use clap::{Parser, Subcommand};

mod bench_step;

/// dome-sim tasks: benchmarks, scenes, figures and reports.
#[derive(Parser)]
#[command(name = "xtask", about = "dome-sim tasks")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the column-collapse benchmark scene (../shared/bench) and print its throughput.
    BenchStep(bench_step::Args),
}

fn main() -> Result<()> {
    match Cli::parse().command {
        Command::BenchStep(args) => bench_step::run(&args),
    }
}
