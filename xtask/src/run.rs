//! `cargo xtask run <scene>`: run a built-in scene or a scene file, with a
//! progress bar, and write its time series and picture.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use dome_sim::{output, Scene, Simulation};
use indicatif::{ProgressBar, ProgressStyle};

/// Arguments of `cargo xtask run`.
#[derive(clap::Args)]
pub struct Args {
    /// A built-in scene's name (`quick`) or a scene file (TOML).
    pub scene: String,
    /// Output directory (default `out/<scene name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write `checkpoint.bin` in the output directory every this many
    /// simulated seconds (0: only at the end).
    #[arg(long, default_value_t = 0.0)]
    pub checkpoint_every: f64,
    /// Resume from a checkpoint file instead of starting the scene (the
    /// VTK frames and `dome.pvd` then start again from the resume).
    #[arg(long)]
    pub resume: Option<PathBuf>,
}

/// Run the scene to its duration.
pub fn run(args: &Args) -> Result<()> {
    let scene = if Scene::BUILTIN.contains(&args.scene.as_str()) {
        Scene::builtin(&args.scene)?
    } else {
        let text = std::fs::read_to_string(&args.scene)
            .with_context(|| format!("reading {}", args.scene))?;
        Scene::from_toml(&text)?
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&scene.name));
    std::fs::create_dir_all(&out)?;
    std::fs::write(out.join("scene.toml"), scene.to_toml()?)?;
    let duration = scene.run.duration;
    let mut sim = match &args.resume {
        Some(path) => {
            let sim = Simulation::load_checkpoint(path)?;
            println!("resumed {} at t = {:.1} s", path.display(), sim.time());
            sim
        }
        None => Simulation::new(scene)?,
    };
    let checkpoint = out.join("checkpoint.bin");
    let mut next_checkpoint = sim.time() + args.checkpoint_every;
    let mut saved: Result<(), dome_sim::SimError> = Ok(());
    let vtk = out.join("vtk");
    std::fs::create_dir_all(&vtk)?;
    let mut frames: Vec<(f64, String)> = Vec::new();
    let mut written: Result<(), String> = Ok(());
    let bar = ProgressBar::new(duration.ceil() as u64);
    bar.set_style(ProgressStyle::with_template(
        "{bar:40} {pos}/{len} s simulated  {msg}  ETA {eta}",
    )?);
    let started = Instant::now();
    let first_step = sim.engine().steps();
    sim.run_until(duration, |sim, r| {
        let wall = started.elapsed().as_secs_f64().max(1e-9);
        bar.set_position(r.time as u64);
        bar.set_message(format!(
            "{} disks, {:.0} steps/s, H {:.1} m, R_2D {:.1} m",
            sim.engine().particles().len(),
            (r.step - first_step) as f64 / wall,
            r.height,
            r.radius_2d
        ));
        let name = format!("dome_{:06}.vtu", frames.len());
        if let Err(e) = output::write_vtu(&vtk.join(&name), sim) {
            written = Err(e.to_string());
            return false;
        }
        frames.push((r.time, format!("vtk/{name}")));
        if args.checkpoint_every > 0.0 && r.time >= next_checkpoint {
            next_checkpoint += args.checkpoint_every;
            // The series so far beside the checkpoint: a crash loses
            // neither.
            saved = sim.save_checkpoint(&checkpoint).and_then(|()| {
                output::write_time_series(&out.join("time_series.csv"), sim.records())
                    .map_err(|e| dome_sim::SimError::Checkpoint(e.to_string()))
            });
            return saved.is_ok();
        }
        true
    })?;
    saved?;
    written.map_err(|e| anyhow::anyhow!("writing VTK: {e}"))?;
    output::write_pvd(&out.join("dome.pvd"), &frames).map_err(|e| anyhow::anyhow!("{e}"))?;
    sim.save_checkpoint(&checkpoint)?;
    bar.finish();
    let wall = started.elapsed().as_secs_f64();
    output::write_time_series(&out.join("time_series.csv"), sim.records())
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    for picture in ["dome.svg", "dome.png"] {
        output::write_snapshot(&out.join(picture), &sim).map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    for picture in ["dome_strain_rate.svg", "dome_strain_rate.png"] {
        output::write_snapshot_coloured(&out.join(picture), &sim, output::Colouring::StrainRate)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    if let Some(r) = sim.records().last() {
        println!(
            "scene {}: t = {:.0} s in {wall:.1} s wall, {} steps",
            sim.scene().name,
            r.time,
            r.step
        );
        println!(
            "H = {:.1} m, R_2D = {:.1} m (left {:.1}, right {:.1}), R_3D = {:.1} m (Eq. 23), {:.1} m (Eq. 24), {:.1} m (A.18)",
            r.height, r.radius_2d, r.radius_left, r.radius_right, r.radius_3d_eq23, r.radius_3d_eq24, r.radius_3d_a18
        );
        println!(
            "tau0a = {:.3e} Pa, erupted {:.3e} m3 (history {:.3e}), dome {:.3e} m3, core {}, talus {}, bonds {}",
            r.tau0a, r.erupted_volume, r.history_volume, r.dome_volume, r.core, r.talus, r.bonds
        );
    }
    println!("wrote {}", out.display());
    Ok(())
}
