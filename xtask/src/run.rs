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
    /// simulated seconds, at the record nearest each (records come every
    /// `run.output_interval`; 0: only at the end).
    #[arg(long, default_value_t = 0.0)]
    pub checkpoint_every: f64,
    /// Resume from a checkpoint file instead of starting the scene (the
    /// VTK frames and `dome.pvd` then start again from the resume).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Change a setting of the scene, by its path in the TOML form
    /// (repeatable), e.g. `--set particles.radius=4.5`. The default output
    /// directory then carries the settings in its name.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub settings: Vec<String>,
}

/// A built-in scene by name, or a scene file, with `settings` (`PATH=VALUE`,
/// as `--set` takes them) applied; and the name of its default output
/// directory: the scene's name followed by the settings.
pub fn load_scene(scene: &str, settings: &[String]) -> Result<(Scene, String)> {
    let mut scene = if Scene::BUILTIN.contains(&scene) {
        Scene::builtin(scene)?
    } else {
        let text = std::fs::read_to_string(scene).with_context(|| format!("reading {scene}"))?;
        Scene::from_toml(&text)?
    };
    let mut dir_name = scene.name.clone();
    for setting in settings {
        let (path, value) = setting
            .split_once('=')
            .with_context(|| format!("--set {setting}: expected PATH=VALUE"))?;
        scene.set(path.trim(), value.trim())?;
        dir_name.push_str(&format!("+{}={}", path.trim(), value.trim()));
    }
    Ok((scene, dir_name))
}

/// A resume continues the checkpoint's own scene: refuse one whose command
/// line asks for another scene or other settings, which it would ignore.
/// Only `run.duration` may differ.
fn check_resume(checkpointed: &Scene, asked: &Scene) -> Result<()> {
    let ignored: Vec<String> = checkpointed
        .differences(asked)?
        .into_iter()
        .filter(|p| p != "run.duration")
        .collect();
    if !ignored.is_empty() {
        anyhow::bail!(
            "the checkpoint's scene differs from the one asked for (the scene and its --set settings) in {}; \
             a resume continues the checkpoint's own scene and takes only run.duration from the command line, \
             so give the scene and settings the run was started with",
            ignored.join(", ")
        );
    }
    Ok(())
}

/// Whether the record at `time` (s) is due a checkpoint, the last one at
/// `last` (s), every `every` s of eruption, records every `output_interval`
/// s. Records fall a fraction of a step after their grid times, so a
/// checkpoint due at `last + every` is taken by the record nearest it,
/// within half an output interval, not by the one after: the checkpoints
/// of a resumed run stay `every` apart instead of slipping by a record.
fn checkpoint_due(time: f64, last: f64, every: f64, output_interval: f64) -> bool {
    every > 0.0 && time >= last + every - 0.5 * output_interval.min(every)
}

/// Run the scene to its duration.
pub fn run(args: &Args) -> Result<()> {
    let (scene, dir_name) = load_scene(&args.scene, &args.settings)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&dir_name));
    let duration = scene.run.duration;
    let scene_toml = scene.to_toml()?;
    let mut sim = match &args.resume {
        Some(path) => {
            let sim = Simulation::load_checkpoint(path)?;
            check_resume(sim.scene(), &scene)
                .with_context(|| format!("--resume {} with {}", path.display(), args.scene))?;
            say!("resumed {} at t = {:.1} s", path.display(), sim.time());
            sim
        }
        None => Simulation::new(scene)?,
    };
    // Written once the resume is known to continue this very scene.
    std::fs::create_dir_all(&out)?;
    std::fs::write(out.join("scene.toml"), scene_toml)?;
    let checkpoint = out.join("checkpoint.bin");
    let mut last_checkpoint = sim.time();
    let output_interval = sim.scene().run.output_interval;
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
    let (first_stats, first_record) = (sim.engine().stats(), sim.records().len());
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
        if checkpoint_due(
            r.time,
            last_checkpoint,
            args.checkpoint_every,
            output_interval,
        ) {
            last_checkpoint = r.time;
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
    output::write_events(&out.join("events.csv"), sim.events())
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    for (time, event) in sim.events() {
        say!("event at t = {time:.0} s: {event}");
    }
    for picture in ["dome.svg", "dome.png"] {
        output::write_snapshot(&out.join(picture), &sim).map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    for picture in ["dome_strain_rate.svg", "dome_strain_rate.png"] {
        output::write_snapshot_coloured(&out.join(picture), &sim, output::Colouring::StrainRate)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
    }
    if let Some(r) = sim.records().last() {
        say!(
            "scene {}: t = {:.0} s in {wall:.1} s wall, {} steps",
            sim.scene().name,
            r.time,
            r.step
        );
        say!(
            "H = {:.1} m, R_2D = {:.1} m (left {:.1}, right {:.1}), R_3D = {:.1} m (Eq. 23), {:.1} m (Eq. 24), {:.1} m (A.18)",
            r.height, r.radius_2d, r.radius_left, r.radius_right, r.radius_3d_eq23, r.radius_3d_eq24, r.radius_3d_a18
        );
        say!(
            "tau0a = {:.3e} Pa, erupted {:.3e} m3 (history {:.3e}), dome {:.3e} m3, core {}, talus {}, bonds {}",
            r.tau0a, r.erupted_volume, r.history_volume, r.dome_volume, r.core, r.talus, r.bonds
        );
        if sim.scene().run.adaptive_mass_scaling.is_some() {
            say!(
                "mass scaling {:.4e} at the end (run.mass_scaling {:.4e})",
                sim.mass_scaling(),
                sim.scene().run.mass_scaling
            );
        }
        if let Some(largest) = sim.scene().run.local_mass_scaling {
            let factors = sim.local_mass_factors();
            let heavier = factors.iter().filter(|&&f| f > 1.0 + 1e-9).count();
            let mean = factors.iter().sum::<f64>() / factors.len().max(1) as f64;
            say!(
                "local mass scaling at the end: {heavier} of {} disks heavier, mean factor {mean:.4}, largest {:.4} (run.local_mass_scaling {largest})",
                factors.len(),
                factors.iter().copied().fold(1.0, f64::max)
            );
        }
    }
    print_time_shares(&sim, first_stats, first_record, wall);
    say!("wrote {}", out.display());
    Ok(())
}

/// Where the wall time of this run (from `first`, the stats and the record
/// count it started with) went, and its throughput in particle-steps/s
/// (particles at each record times the steps since the one before).
fn print_time_shares(
    sim: &Simulation,
    first: dome_sim::contact::EngineStats,
    first_record: usize,
    wall: f64,
) {
    let now = sim.engine().stats();
    let stats = dome_sim::contact::EngineStats {
        neighbour_builds: now.neighbour_builds - first.neighbour_builds,
        broad_phase_seconds: now.broad_phase_seconds - first.broad_phase_seconds,
        pair_seconds: now.pair_seconds - first.pair_seconds,
        hook_seconds: now.hook_seconds - first.hook_seconds,
        integrate_seconds: now.integrate_seconds - first.integrate_seconds,
    };
    let share = |t: f64| 100.0 * t / wall.max(1e-9);
    let engine = stats.pair_seconds
        + stats.integrate_seconds
        + stats.hook_seconds
        + stats.broad_phase_seconds;
    say!(
        "time: pairs (and bonds, beside them on 2 or more threads) {:.1} %, per-particle pass {:.1} %, bonds and conduit {:.1} %, neighbour lists {:.1} % ({} builds), the rest (phase rule, metrics, outputs) {:.1} %",
        share(stats.pair_seconds),
        share(stats.integrate_seconds),
        share(stats.hook_seconds),
        share(stats.broad_phase_seconds),
        stats.neighbour_builds,
        share(wall - engine)
    );
    let records = &sim.records()[first_record.saturating_sub(1)..];
    let mut last_step = records.first().map_or(0, |r| r.step);
    let particle_steps: f64 = records
        .iter()
        .map(|r| {
            let steps = r.step.saturating_sub(last_step);
            last_step = r.step;
            steps as f64 * (r.core + r.talus) as f64
        })
        .sum();
    let threads = rayon::current_num_threads();
    say!(
        "particle-steps/s: {:.3e} on {threads} thread{}",
        particle_steps / wall.max(1e-9),
        if threads == 1 { "" } else { "s" }
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checkpoints_stay_their_interval_apart_when_records_fall_just_short() {
        // Resumed at 18.5 days from a record 0.9 s past its grid time; the
        // records every quarter day fall 0.16 s past theirs.
        let (every, output) = (43_200.0, 21_600.0);
        let start = 1_598_400.9;
        assert!(!checkpoint_due(1_620_000.16, start, every, output));
        assert!(checkpoint_due(1_641_600.16, start, every, output));
        assert!(!checkpoint_due(1_663_200.16, 1_641_600.16, every, output));
        assert!(checkpoint_due(1_684_800.16, 1_641_600.16, every, output));
        // A checkpoint every record, and none at all.
        assert!(checkpoint_due(21_600.1, 0.0, 1.0, output));
        assert!(!checkpoint_due(1e9, 0.0, 0.0, output));
    }

    #[test]
    fn a_resume_takes_a_new_duration_but_refuses_other_settings() {
        let (started, _) = load_scene("quick", &["run.mass_scaling=100".into()]).unwrap();
        let (longer, _) = load_scene(
            "quick",
            &["run.mass_scaling=100".into(), "run.duration=1e6".into()],
        )
        .unwrap();
        assert!(check_resume(&started, &longer).is_ok());
        let (forgot, _) = load_scene("quick", &[]).unwrap();
        let message = check_resume(&started, &forgot).unwrap_err().to_string();
        assert!(message.contains("in run.mass_scaling;"), "{message}");
        let (other, _) = load_scene("shv_0.6", &["run.mass_scaling=100".into()]).unwrap();
        let message = check_resume(&started, &other).unwrap_err().to_string();
        assert!(message.contains(", name, "), "{message}");
    }
}
