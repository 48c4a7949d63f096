//! The column-collapse benchmark: the scene of `../shared/bench/README.md`,
//! exactly as the LAMMPS input beside it runs it.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use dome_sim::contact::bench::{column_collapse_engine, ColumnDisk};

/// Arguments of `cargo xtask bench-step`.
#[derive(clap::Args)]
pub struct Args {
    /// The settled column, CSV `id,x,y,r`.
    #[arg(long, default_value = "../shared/bench/column_settled_10000.csv")]
    column: PathBuf,
    /// Steps to time.
    #[arg(long, default_value_t = 40_000)]
    steps: u64,
    /// Worker threads.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Neighbour-list skin (m); LAMMPS's input uses 0.5.
    #[arg(long, default_value_t = 0.5)]
    skin: f64,
    /// Write the final state as CSV `id,x,y,radius,vx,vy,omegaz`.
    #[arg(long)]
    out: Option<PathBuf>,
}

/// Run the benchmark and print `particle-steps/s: X` first.
pub fn run(args: &Args) -> Result<()> {
    let disks = read_column(&args.column)?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads)
        .build()?;
    pool.install(|| -> Result<()> {
        let mut engine = column_collapse_engine(&disks, args.skin)?;
        // Set-up (first neighbour list and forces) is excluded from the timing.
        engine.resolve_time_step()?;
        let n = engine.particles().len();
        let started = Instant::now();
        engine.run(args.steps)?;
        let wall = started.elapsed().as_secs_f64();
        let contacts = engine.touching_contacts();
        if wall <= 0.0 {
            bail!("timed window too short");
        }
        let stats = engine.stats();
        println!(
            "particle-steps/s: {:.4e}",
            (n as f64) * (args.steps as f64) / wall
        );
        println!(
            "particles: {n}  steps: {}  threads: {}  wall: {wall:.3} s",
            args.steps, args.threads
        );
        println!(
            "contacts per particle (final): {:.3}  candidate pairs per particle: {:.3}",
            contacts as f64 / n as f64,
            engine.neighbour_pairs().count() as f64 / n as f64
        );
        println!(
            "neighbour builds per 1000 steps: {:.2}  broad-phase share of step time: {:.2}%",
            stats.neighbour_builds as f64 * 1000.0 / args.steps as f64,
            100.0 * stats.broad_phase_seconds / wall
        );
        let share = |x: f64| 100.0 * x / wall;
        println!(
            "time shares: pairs {:.1}%  walls+sum+integrate {:.1}%  neighbours {:.1}%",
            share(stats.pair_seconds),
            share(stats.integrate_seconds),
            share(stats.broad_phase_seconds)
        );
        let p = engine.particles();
        let xmax = (0..n)
            .map(|i| p.position(i).x + p.radius(i))
            .fold(f64::NEG_INFINITY, f64::max);
        let ymax = (0..n)
            .map(|i| p.position(i).y + p.radius(i))
            .fold(f64::NEG_INFINITY, f64::max);
        println!(
            "t = {:.4} s  KE = {:.6e} J  front x_max = {xmax:.3} m  top y_max = {ymax:.3} m",
            engine.time(),
            p.kinetic_energy()
        );
        if let Some(path) = &args.out {
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)?;
            }
            let mut w = std::io::BufWriter::new(std::fs::File::create(path)?);
            writeln!(w, "id,x,y,radius,vx,vy,omegaz")?;
            let ids = p.id();
            // Velocities at t (the engine keeps those of t − Δt/2), as LAMMPS dumps them.
            let synced = engine.synchronized_velocities()?;
            for (i, b) in p.bodies().iter().enumerate() {
                let (v, spin) = synced[i];
                writeln!(
                    w,
                    "{},{:.17e},{:.17e},{:.17e},{:.17e},{:.17e},{:.17e}",
                    disks[ids[i] as usize].id, b.position.x, b.position.y, b.radius, v.x, v.y, spin
                )?;
            }
        }
        Ok(())
    })
}

/// Read the column CSV (`id,x,y,r`).
pub fn read_column(path: &std::path::Path) -> Result<Vec<ColumnDisk>> {
    let mut reader =
        csv::Reader::from_path(path).with_context(|| format!("opening {}", path.display()))?;
    let disks = reader
        .deserialize()
        .collect::<Result<Vec<ColumnDisk>, _>>()
        .with_context(|| format!("reading {}", path.display()))?;
    if disks.is_empty() {
        bail!("{} holds no disks", path.display());
    }
    Ok(disks)
}
