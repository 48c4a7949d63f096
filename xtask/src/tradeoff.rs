//! `cargo xtask tradeoff <scene>`: a ladder of accelerations from a
//! conservative reference, each device alone, the scene's own defaults and
//! whole scenes; wall time against error in H, R_2D and τ₀ₐ, with the rungs
//! where a device stops being stable or quasi-static marked. The reference
//! is run, or read from kept runs too long to run beside the ladder (the
//! SHV scene's paper-resolution runs: hours each).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use dome_sim::bond::DashpotScheme;
use dome_sim::metrics::DAY;
use dome_sim::{AdaptiveMassScaling, Record, Scene, Simulation, StepControl};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};

use crate::figures;

/// Arguments of `cargo xtask tradeoff`.
#[derive(clap::Args)]
pub struct Args {
    /// A built-in scene's name or a scene file (TOML).
    scene: String,
    /// Eruption time to run each rung to (s); default the scene's duration.
    #[arg(long)]
    duration: Option<f64>,
    /// The reference's mass scaling; default a tenth of the scene's (at
    /// least 1).
    #[arg(long)]
    reference_mass_scaling: Option<f64>,
    /// The reference's time-step fraction.
    #[arg(long, default_value_t = 0.25)]
    reference_step_fraction: f64,
    /// Seeds (particle-size draws) per setting: errors are those of the
    /// seed means, and the reference's seed-to-seed scatter is the noise
    /// floor a single run cannot beat (a dome's avalanches are chaotic).
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// Runs at once, each on one thread (wall times are then single-thread
    /// times measured side by side).
    #[arg(long, default_value_t = 2)]
    jobs: usize,
    /// Output directory (default `out/tradeoff/<scene name>`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Devices to move (comma-separated); the reference always runs.
    /// Default: all of them.
    #[arg(long, value_enum, value_delimiter = ',', default_values_t = Device::ALL)]
    devices: Vec<Device>,
    /// Draw the chart again from the output directory's `tradeoff.json`
    /// (no runs), with this noise floor (%, from its `tradeoff.md`).
    #[arg(long)]
    replot_noise: Option<f64>,
    /// Kept runs to hold the ladder against instead of running a
    /// reference (comma-separated directories, each with `scene.toml` and
    /// `time_series.csv`, e.g. `docs/reference/shv_0.6_s1e3`): their mean
    /// over those that reached each time, their scatter the noise floor.
    /// The devices then move from the scene itself.
    #[arg(long, value_delimiter = ',', requires = "reference_wall")]
    reference_runs: Vec<PathBuf>,
    /// The kept reference's wall time (s, one thread), as its records give
    /// it: the speed-up column and the reference's marker. Not measured
    /// beside the ladder.
    #[arg(long)]
    reference_wall: Option<f64>,
    /// Whole scenes as more rungs (comma-separated built-in names or
    /// files), each run as it is to the ladder's duration: the presets a
    /// default is chosen among.
    #[arg(long, value_delimiter = ',')]
    scenes: Vec<String>,
    /// The comparison times (s, comma-separated); default 0.25, 0.5 and 1
    /// of the duration. Given, the rungs keep the scene's output interval
    /// and are read between records, linearly.
    #[arg(long, value_delimiter = ',')]
    at: Vec<f64>,
    /// Read back the runs an earlier invocation into the same output
    /// directory finished (each kept in `runs/` with its scene, series and
    /// wall time; reused only when its scene, seed included, is the one
    /// asked for) and run only the rest: a long ladder stopped by a crash
    /// goes on where it was. Their wall times are those measured then. The
    /// build is not compared: delete a run's directory in `runs/` to run
    /// it again after a change to the code.
    #[arg(long)]
    reuse: bool,
}

/// The devices of the ladder, each moved alone from the reference.
#[derive(Clone, Copy, PartialEq, Eq, Debug, clap::ValueEnum)]
enum Device {
    /// Mass scaling s × 10, 100, 1000.
    MassScaling,
    /// Time compression c = 2 … 32.
    TimeCompression,
    /// Time-step fraction 0.5, 0.9, 1, 1.1.
    TimeStep,
    /// Young's moduli × 0.3, 0.1, 0.03.
    SofterContacts,
    /// Neighbour skin 0.1 R and 1 R.
    Skin,
    /// Coarser disks: the radius × 1.5, 2, 3 (a disk count ∝ R⁻², a step
    /// ∝ R: the cost falls as R⁻³), fed the reference's disk area
    /// (`particles.feed_fill`: the reference's row fill).
    ParticleSize,
    /// The step following the critical step as the dome grows
    /// (`run.time_step_control = "adaptive"`) at 0.5, 0.8 and 0.95.
    AdaptiveStep,
    /// Implicit dashpots (`bonds.dashpots = "implicit"`): with the
    /// reference's fixed step, and with the adaptive step at 0.5 and 0.8.
    ImplicitDashpots,
    /// PFC local damping α lowered from the scene's (0.5, 0.3, 0.1), and
    /// none with a talus restitution of 0.5 instead: the stable step grows
    /// by up to √(1+α), the avalanches are braked less.
    LocalDamping,
    /// The mass scaling raised at each record to hold the inertial number
    /// at 2.5 × 10⁻⁴, 5 × 10⁻⁴ and 10⁻³ (`run.adaptive_mass_scaling`),
    /// from the reference's scaling up.
    AdaptiveMassScaling,
    /// Every disk's moment of inertia 2, 4 and 8 times a solid disk's
    /// (`run.rotational_inertia_scaling`): the contacts' shear with the
    /// spins sets the step, which grows by up to 1.22, 1.41 and 1.49 ×.
    RotationalInertia,
    /// The disks whose own step is shortest made up to 1.5, 2 and 4 times
    /// heavier, their weights kept (`run.local_mass_scaling`, with the
    /// adaptive step at the scene's fraction): the step grows by up to
    /// √f.
    LocalMassScaling,
    /// The conduit's walls at 20° and frictionless
    /// (`materials.conduit_wall_friction_angle`): what the piston pushes
    /// against, not the flux.
    ConduitWalls,
    /// The scene's own settings.
    SceneDefaults,
}

impl Device {
    /// The rung label in tables, charts and `tradeoff.json`.
    fn label(self) -> &'static str {
        match self {
            Device::MassScaling => "mass scaling",
            Device::TimeCompression => "time compression",
            Device::TimeStep => "time step",
            Device::SofterContacts => "softer contacts",
            Device::Skin => "skin",
            Device::ParticleSize => "particle size",
            Device::AdaptiveStep => "adaptive step",
            Device::ImplicitDashpots => "implicit dashpots",
            Device::LocalDamping => "local damping",
            Device::AdaptiveMassScaling => "adaptive mass scaling",
            Device::RotationalInertia => "rotational inertia",
            Device::LocalMassScaling => "local mass scaling",
            Device::ConduitWalls => "conduit walls",
            Device::SceneDefaults => "scene defaults",
        }
    }

    /// The rung's colour in the chart; `None` for the scene's defaults,
    /// drawn as a marker of their own.
    fn colour(self) -> Option<RGBColor> {
        Some(match self {
            Device::MassScaling => RED,
            Device::TimeCompression => BLUE,
            Device::TimeStep => RGBColor(0, 150, 0),
            Device::SofterContacts => MAGENTA,
            Device::Skin => RGBColor(200, 130, 0),
            Device::ParticleSize => CYAN,
            Device::AdaptiveStep => RGBColor(120, 60, 20),
            Device::ImplicitDashpots => RGBColor(100, 100, 100),
            Device::LocalDamping => RGBColor(150, 0, 200),
            Device::AdaptiveMassScaling => RGBColor(0, 90, 160),
            Device::RotationalInertia => RGBColor(230, 90, 130),
            Device::LocalMassScaling => RGBColor(0, 170, 150),
            Device::ConduitWalls => RGBColor(160, 160, 0),
            Device::SceneDefaults => return None,
        })
    }

    const ALL: [Device; 14] = [
        Device::MassScaling,
        Device::TimeCompression,
        Device::TimeStep,
        Device::SofterContacts,
        Device::Skin,
        Device::ParticleSize,
        Device::AdaptiveStep,
        Device::ImplicitDashpots,
        Device::LocalDamping,
        Device::AdaptiveMassScaling,
        Device::RotationalInertia,
        Device::LocalMassScaling,
        Device::ConduitWalls,
        Device::SceneDefaults,
    ];
}

impl std::fmt::Display for Device {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use clap::ValueEnum;
        let value = self.to_possible_value().ok_or(std::fmt::Error)?;
        f.write_str(value.get_name())
    }
}

/// One setting of the ladder.
struct Rung {
    device: &'static str,
    setting: String,
    scene: Scene,
}

/// What a rung gave.
#[derive(Serialize, Deserialize, Clone)]
struct Outcome {
    device: String,
    setting: String,
    wall_seconds: f64,
    steps: u64,
    /// Seeds run.
    seeds: usize,
    /// Why it did not finish (refused, blew up, not quasi-static), for the
    /// first seed that failed.
    failure: Option<String>,
    largest_inertial_number: f64,
    /// Relative errors against the reference at the comparison times.
    height_errors: Vec<f64>,
    radius_errors: Vec<f64>,
    #[serde(deserialize_with = "nan_if_null")]
    tau0a_error: f64,
    /// The largest of the height and radius errors (the chart's y).
    #[serde(deserialize_with = "nan_if_null")]
    error: f64,
    /// Mean H (m) and R_2D (m) over the seeds at the comparison times.
    mean_height: Vec<f64>,
    mean_radius: Vec<f64>,
    #[serde(deserialize_with = "nan_if_null")]
    mean_tau0a: f64,
    #[serde(skip, default)]
    records: Vec<Vec<Record>>,
}

fn ladder(base: &Scene, reference: &Scene, devices: &[Device]) -> Vec<Rung> {
    let mut rungs = vec![Rung {
        device: "reference",
        setting: format!(
            "s = {}, c = 1, Δt = {} Δt_crit",
            number(reference.run.mass_scaling),
            reference.run.time_step_fraction
        ),
        scene: reference.clone(),
    }];
    let mut add = |device: Device, setting: String, f: &dyn Fn(&mut Scene)| {
        if !devices.contains(&device) {
            return;
        }
        let mut scene = reference.clone();
        f(&mut scene);
        rungs.push(Rung {
            device: device.label(),
            setting,
            scene,
        });
    };
    let s0 = reference.run.mass_scaling;
    for k in [10.0, 100.0, 1000.0] {
        add(
            Device::MassScaling,
            format!("s = {}", number(s0 * k)),
            &|s| s.run.mass_scaling = s0 * k,
        );
    }
    for c in [2.0, 4.0, 8.0, 16.0, 32.0] {
        add(Device::TimeCompression, format!("c = {c}"), &|s| {
            s.run.time_compression = c
        });
    }
    for f in [0.5, 0.9, 1.0, 1.1] {
        add(Device::TimeStep, format!("Δt = {f} Δt_crit"), &|s| {
            s.run.time_step_fraction = f
        });
    }
    for e in [0.3, 0.1, 0.03] {
        add(Device::SofterContacts, format!("E × {e}"), &|s| {
            s.materials.core.youngs_modulus *= e;
            s.materials.talus.youngs_modulus *= e;
        });
    }
    for k in [0.1, 1.0] {
        add(Device::Skin, format!("skin = {k} R"), &|s| {
            s.run.skin_ratio = k
        });
    }
    // Coarser disks fed the reference's disk area: a conduit row holds
    // whole disks, so its fill changes with the radius (3 m in a 30 m
    // conduit: 11 % less), which is not the device's to change.
    let fill = reference
        .particles
        .feed_fill
        .unwrap_or_else(|| reference.conduit_rows().fill);
    for k in [1.5, 2.0, 3.0] {
        add(Device::ParticleSize, format!("R × {k}"), &|s| {
            s.particles.radius *= k;
            s.particles.feed_fill = Some(fill);
        });
    }
    for f in [0.5, 0.8, 0.95] {
        add(
            Device::AdaptiveStep,
            format!("adaptive, {f} Δt_crit"),
            &|s| {
                s.run.time_step_control = StepControl::Adaptive;
                s.run.time_step_fraction = f;
            },
        );
    }
    let f0 = reference.run.time_step_fraction;
    for (control, f) in [
        (StepControl::Fixed, f0),
        (StepControl::Adaptive, 0.5),
        (StepControl::Adaptive, 0.8),
    ] {
        let name = match control {
            StepControl::Fixed => "fixed",
            StepControl::Adaptive => "adaptive",
        };
        add(
            Device::ImplicitDashpots,
            format!("implicit, {name} {f} Δt_crit"),
            &|s| {
                s.bonds.dashpots = DashpotScheme::Implicit;
                s.run.time_step_control = control;
                s.run.time_step_fraction = f;
            },
        );
    }
    let a0 = reference.run.local_damping;
    for a in [0.5, 0.3, 0.1].into_iter().filter(|&a| a < a0) {
        add(Device::LocalDamping, format!("α = {a}"), &|s| {
            s.run.local_damping = a
        });
    }
    add(
        Device::LocalDamping,
        "α = 0, talus restitution 0.5".to_string(),
        &|s| {
            s.run.local_damping = 0.0;
            s.materials.talus.restitution = Some(0.5);
        },
    );
    for target in [2.5e-4, 5e-4, 1e-3] {
        add(
            Device::AdaptiveMassScaling,
            format!("adaptive s, I = {target:e}"),
            &|s| {
                s.run.adaptive_mass_scaling = Some(AdaptiveMassScaling {
                    inertial_number: target,
                    ..AdaptiveMassScaling::default()
                })
            },
        );
    }
    for f in [2.0, 4.0, 8.0] {
        add(Device::RotationalInertia, format!("I × {f}"), &|s| {
            s.run.rotational_inertia_scaling = f
        });
    }
    for f in [1.5, 2.0, 4.0] {
        add(
            Device::LocalMassScaling,
            format!("local mass × {f}"),
            &|s| {
                s.run.time_step_control = StepControl::Adaptive;
                s.run.local_mass_scaling = Some(f);
            },
        );
    }
    for phi in [20.0, 0.0] {
        add(
            Device::ConduitWalls,
            format!("conduit walls {phi}°"),
            &|s| s.materials.conduit_wall_friction_angle = Some(phi),
        );
    }
    add(
        Device::SceneDefaults,
        format!(
            "s = {}, c = {}, Δt = {} Δt_crit",
            number(base.run.mass_scaling),
            base.run.time_compression,
            base.run.time_step_fraction
        ),
        &|s| *s = base.clone(),
    );
    rungs
}

/// JSON writes NaN as null; read it back as NaN.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// A setting's value as written: plain below 10⁴, else in e-notation.
fn number(x: f64) -> String {
    if x < 1e4 {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// One seed of one rung, on the calling thread.
#[derive(Serialize, Deserialize)]
struct Attempt {
    wall_seconds: f64,
    steps: u64,
    failure: Option<String>,
    #[serde(deserialize_with = "nan_if_null")]
    largest_inertial_number: f64,
    /// Kept beside, as `time_series.csv`.
    #[serde(skip, default)]
    records: Vec<Record>,
    /// Read back from an earlier invocation (`--reuse`), not run now.
    #[serde(skip, default)]
    reused: bool,
}

/// Where seed `seed` of rung `k` is kept: the rung's number and its
/// setting, readable, in a file name.
fn kept_attempt_dir(out: &std::path::Path, k: usize, rung: &Rung, seed: u64) -> PathBuf {
    let slug: String = format!("{} {}", rung.device, rung.setting)
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
                c
            } else {
                '_'
            }
        })
        .take(60)
        .collect();
    out.join("runs").join(format!("{k:02}_{slug}_seed{seed}"))
}

/// Keep an attempt in `dir`: its scene, series and the rest, so that a
/// later `--reuse` need not run it again.
fn keep_attempt(dir: &std::path::Path, scene: &Scene, a: &Attempt) -> Result<()> {
    std::fs::create_dir_all(dir)?;
    std::fs::write(dir.join("scene.toml"), scene.to_toml()?)?;
    dome_sim::output::write_time_series(&dir.join("time_series.csv"), &a.records)
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    // Written last: its presence says the other two are whole.
    std::fs::write(dir.join("attempt.json"), serde_json::to_string_pretty(a)?)?;
    Ok(())
}

/// The attempt kept in `dir`, if there is one and its scene is `scene`.
fn kept_attempt(dir: &std::path::Path, scene: &Scene) -> Result<Option<Attempt>> {
    let summary = dir.join("attempt.json");
    if !summary.exists() {
        return Ok(None);
    }
    let (_, run) = figures::load_dir(dir, "--reuse")?;
    if !run.scene.differences(scene)?.is_empty() {
        return Ok(None);
    }
    let mut a: Attempt = serde_json::from_str(&std::fs::read_to_string(&summary)?)
        .with_context(|| format!("{}", summary.display()))?;
    a.records = run.records;
    a.reused = true;
    Ok(Some(a))
}

fn attempt(scene: &Scene) -> Attempt {
    let started = Instant::now();
    let mut records = Vec::new();
    let mut steps = 0;
    let mut largest = 0.0f64;
    let failure = match Simulation::new(scene.clone()) {
        Err(e) => Some(format!("refused: {e}")),
        Ok(mut sim) => {
            let r = sim.run_until(scene.run.duration, |_, _| true);
            records = sim.records().to_vec();
            steps = sim.engine().steps();
            largest = records
                .iter()
                .map(|r| r.inertial_number)
                .fold(0.0, f64::max);
            r.err().map(|e| e.to_string())
        }
    };
    Attempt {
        wall_seconds: started.elapsed().as_secs_f64(),
        steps,
        failure,
        largest_inertial_number: largest,
        records,
        reused: false,
    }
}

/// The seeds of a rung, gathered: mean wall time, the first failure, seed
/// means of H, R_2D at `times` and of τ₀ₐ at the end.
fn gather(rung: &Rung, attempts: Vec<Attempt>, times: &[f64]) -> Outcome {
    let n = attempts.len().max(1) as f64;
    let failure = attempts.iter().find_map(|a| a.failure.clone());
    let runs: Vec<Vec<Record>> = attempts.iter().map(|a| a.records.clone()).collect();
    let mean = |f: fn(&Record) -> f64, t: f64| across(&runs, t, f).map_or(f64::NAN, |s| s.mean);
    let (mean_height, mean_radius, mean_tau0a) = if failure.is_none() {
        (
            times.iter().map(|&t| mean(|r| r.height, t)).collect(),
            times.iter().map(|&t| mean(|r| r.radius_2d, t)).collect(),
            attempts
                .iter()
                .filter_map(|a| a.records.last().map(|r| r.tau0a))
                .sum::<f64>()
                / n,
        )
    } else {
        (Vec::new(), Vec::new(), f64::NAN)
    };
    Outcome {
        device: rung.device.to_string(),
        setting: rung.setting.clone(),
        wall_seconds: attempts.iter().map(|a| a.wall_seconds).sum::<f64>() / n,
        steps: attempts.iter().map(|a| a.steps).max().unwrap_or(0),
        seeds: attempts.len(),
        failure,
        largest_inertial_number: attempts
            .iter()
            .map(|a| a.largest_inertial_number)
            .fold(0.0, f64::max),
        height_errors: Vec::new(),
        radius_errors: Vec::new(),
        tau0a_error: f64::NAN,
        error: f64::NAN,
        mean_height,
        mean_radius,
        mean_tau0a,
        records: attempts.into_iter().map(|a| a.records).collect(),
    }
}

/// A quantity over runs at one time: the mean, the sample standard
/// deviation and the count of the runs that reached it.
struct Across {
    mean: f64,
    sd: f64,
    runs: usize,
}

/// `f` at `time` over the runs that reached it, each read linearly between
/// its records; `None` if none did.
fn across(runs: &[Vec<Record>], time: f64, f: fn(&Record) -> f64) -> Option<Across> {
    let values: Vec<f64> = runs
        .iter()
        .filter_map(|r| crate::ensemble::value_at(r, time, f))
        .collect();
    let (mean, sd) = crate::ensemble::mean_sd(&values);
    (!values.is_empty()).then_some(Across {
        mean,
        sd,
        runs: values.len(),
    })
}

/// The standard error of the reference's seed mean, relative, the largest
/// over H and R_2D at `times` where two or more of its runs reached them:
/// differences below it are noise.
fn noise_floor(reference: &Outcome, times: &[f64]) -> f64 {
    let quantities: [fn(&Record) -> f64; 2] = [|r| r.height, |r| r.radius_2d];
    times
        .iter()
        .flat_map(|&t| quantities.map(|f| across(&reference.records, t, f)))
        .flatten()
        .filter(|a| a.runs >= 2)
        .map(|a| a.sd / (a.runs as f64).sqrt() / a.mean)
        .fold(0.0, f64::max)
}

/// The reference a ladder runs: the scene at conservative settings (the
/// mass scaling, the time compression and the step fraction given, every
/// other acceleration device off), so that a scene which stacks devices
/// is held against none of them. Its disks, stiffnesses and damping are
/// the scene's.
fn conservative(base: &Scene, args: &Args) -> Scene {
    let mut reference = base.clone();
    reference.run.mass_scaling = args
        .reference_mass_scaling
        .unwrap_or((base.run.mass_scaling / 10.0).max(1.0));
    reference.run.time_compression = 1.0;
    reference.run.time_step_fraction = args.reference_step_fraction;
    reference.run.time_step_control = StepControl::Fixed;
    reference.run.adaptive_mass_scaling = None;
    reference.run.local_mass_scaling = None;
    reference.run.rotational_inertia_scaling = 1.0;
    reference.run.sleep = None;
    reference.bonds.dashpots = DashpotScheme::Explicit;
    reference
}

/// The rungs held against kept reference runs: each device moved alone
/// from the scene itself, a setting equal to the scene's own left to the
/// scene-defaults rung (run once).
fn rungs_from_the_scene(base: &Scene, devices: &[Device]) -> Vec<Rung> {
    let mut rungs = ladder(base, base, devices);
    rungs.remove(0);
    rungs.retain(|r| r.device == Device::SceneDefaults.label() || r.scene != *base);
    rungs
}

/// The kept runs of `--reference-runs` as the ladder's reference outcome:
/// their mean at `times` over those that reached each (an error if none
/// did), τ₀ₐ at the ladder's end, and the wall time given.
fn kept_reference(
    runs: &[(String, figures::Run)],
    wall_seconds: f64,
    times: &[f64],
    duration: f64,
) -> Result<Outcome> {
    let records: Vec<Vec<Record>> = runs.iter().map(|(_, r)| r.records.clone()).collect();
    let mean_at = |f: fn(&Record) -> f64| -> Result<Vec<f64>> {
        times
            .iter()
            .map(|&t| {
                across(&records, t, f)
                    .map(|a| a.mean)
                    .with_context(|| format!("no kept reference run reaches t = {t} s"))
            })
            .collect()
    };
    let first = &runs.first().context("no kept reference runs")?.1.scene;
    let reaches: Vec<String> = runs
        .iter()
        .map(|(name, run)| {
            let end = run.records.last().map_or(0.0, |r| r.time);
            if end < DAY {
                format!("{name} to {end:.0} s")
            } else {
                format!("{name} to {:.2} d", end / DAY)
            }
        })
        .collect();
    // The ladder's span, with the thousandth of slack `value_at` allows.
    let in_the_ladder = |r: &&Record| r.time <= duration * (1.0 + 1e-3);
    Ok(Outcome {
        device: "reference".to_string(),
        setting: format!(
            "kept: {}; R = {} m, s = {}, Δt = {} Δt_crit",
            reaches.join(", "),
            first.particles.radius,
            number(first.run.mass_scaling),
            first.run.time_step_fraction
        ),
        wall_seconds,
        steps: records
            .iter()
            .filter_map(|r| r.iter().take_while(in_the_ladder).last())
            .map(|r| r.step)
            .max()
            .unwrap_or(0),
        seeds: runs.len(),
        failure: None,
        largest_inertial_number: records
            .iter()
            .flatten()
            .filter(in_the_ladder)
            .map(|r| r.inertial_number)
            .fold(0.0, f64::max),
        height_errors: Vec::new(),
        radius_errors: Vec::new(),
        tau0a_error: f64::NAN,
        error: f64::NAN,
        mean_height: mean_at(|r| r.height)?,
        mean_radius: mean_at(|r| r.radius_2d)?,
        mean_tau0a: across(&records, duration, |r| r.tau0a).map_or(f64::NAN, |a| a.mean),
        records,
    })
}

/// The rung label of `--scenes`.
const WHOLE_SCENE: &str = "scene";

/// Run the ladder and write the chart, the table and the JSON.
pub fn run(args: &Args) -> Result<()> {
    let (mut base, _) = crate::run::load_scene(&args.scene, &[])?;
    if let Some(d) = args.duration {
        base.run.duration = d;
    }
    let duration = base.run.duration;
    let times: Vec<f64> = if args.at.is_empty() {
        // Eight records per run, at the same eruption times in every rung.
        base.run.output_interval = duration / 8.0;
        vec![0.25 * duration, 0.5 * duration, duration]
    } else {
        args.at.clone()
    };
    if let Some(t) = times.iter().find(|&&t| !(t > 0.0 && t <= duration)) {
        anyhow::bail!("--at {t}: a comparison time must lie in (0, {duration}] s");
    }
    let kept = args
        .reference_runs
        .iter()
        .map(|dir| figures::load_dir(dir, "--reference-runs"))
        .collect::<Result<Vec<_>>>()?;
    let mut rungs = if kept.is_empty() {
        ladder(&base, &conservative(&base, args), &args.devices)
    } else {
        rungs_from_the_scene(&base, &args.devices)
    };
    for name in &args.scenes {
        let (mut scene, _) = crate::run::load_scene(name, &[])?;
        scene.run.duration = duration;
        if args.at.is_empty() {
            scene.run.output_interval = base.run.output_interval;
        }
        rungs.push(Rung {
            device: WHOLE_SCENE,
            setting: scene.name.clone(),
            scene,
        });
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out/tradeoff").join(&base.name));
    std::fs::create_dir_all(&out)?;
    if let Some(noise) = args.replot_noise {
        let outcomes: Vec<Outcome> =
            serde_json::from_str(&std::fs::read_to_string(out.join("tradeoff.json"))?)?;
        return charts(&out, &base, &outcomes, noise / 100.0);
    }
    // Checked before the runs: a kept reference that misses a time fails
    // now, not after the ladder.
    let kept_outcome = match (kept.is_empty(), args.reference_wall) {
        (true, _) => None,
        (false, Some(wall)) if wall > 0.0 && wall.is_finite() => {
            Some(kept_reference(&kept, wall, &times, duration)?)
        }
        (false, Some(wall)) => {
            anyhow::bail!("--reference-wall {wall}: a wall time in seconds, > 0")
        }
        (false, None) => anyhow::bail!("--reference-runs needs --reference-wall"),
    };
    say!(
        "{}: {} rungs to {:.0} s, {} at once",
        base.name,
        rungs.len(),
        duration,
        args.jobs
    );
    // A shared queue of (rung, seed), in the ladder's order: the run
    // reference first (the longest).
    let jobs: Vec<(usize, u64)> = (0..rungs.len())
        .flat_map(|k| (0..args.seeds.max(1)).map(move |j| (k, j)))
        .collect();
    let attempts = crate::jobs::on_single_threads(args.jobs, jobs.len(), |n| {
        let (k, seed) = jobs[n];
        let rung = &rungs[k];
        let mut scene = rung.scene.clone();
        scene.particles.seed = scene.particles.seed.wrapping_add(seed);
        let dir = kept_attempt_dir(&out, k, rung, seed);
        let reused = if args.reuse {
            kept_attempt(&dir, &scene).unwrap_or_else(|e| {
                say!("  not reused, {}: {e:#}", dir.display());
                None
            })
        } else {
            None
        };
        let a = reused.unwrap_or_else(|| {
            let a = attempt(&scene);
            if let Err(e) = keep_attempt(&dir, &scene, &a) {
                say!("  not kept, {}: {e:#}", dir.display());
            }
            a
        });
        say!(
            "  {:<17} {:<34} seed +{seed} {:>8.1} s wall{} {}",
            rung.device,
            rung.setting,
            a.wall_seconds,
            if a.reused { " (read back)" } else { "" },
            a.failure.as_deref().unwrap_or("")
        );
        a
    })?;
    let read_back = attempts.iter().filter(|a| a.reused).count();
    let runs_in_all = attempts.len();
    let mut results: Vec<Vec<Attempt>> = (0..rungs.len()).map(|_| Vec::new()).collect();
    for (&(k, _), a) in jobs.iter().zip(attempts) {
        results[k].push(a);
    }
    let mut outcomes: Vec<Outcome> = results
        .into_iter()
        .zip(&rungs)
        .map(|(attempts, rung)| gather(rung, attempts, &times))
        .collect();
    if let Some(reference) = kept_outcome {
        outcomes.insert(0, reference);
    }
    anyhow::ensure!(
        outcomes[0].failure.is_none(),
        "the reference did not finish: {:?}",
        outcomes[0].failure
    );
    let (h_ref, r_ref, tau_ref) = (
        outcomes[0].mean_height.clone(),
        outcomes[0].mean_radius.clone(),
        outcomes[0].mean_tau0a,
    );
    let noise = noise_floor(&outcomes[0], &times);
    for o in &mut outcomes {
        if o.failure.is_some() {
            continue;
        }
        o.height_errors = o
            .mean_height
            .iter()
            .zip(&h_ref)
            .map(|(a, r)| a / r - 1.0)
            .collect();
        o.radius_errors = o
            .mean_radius
            .iter()
            .zip(&r_ref)
            .map(|(a, r)| a / r - 1.0)
            .collect();
        o.tau0a_error = o.mean_tau0a / tau_ref - 1.0;
        o.error = o
            .height_errors
            .iter()
            .chain(&o.radius_errors)
            .map(|e| e.abs())
            .fold(0.0, f64::max);
    }
    let reference_wall = outcomes[0].wall_seconds;
    let mut how = if kept.is_empty() {
        "each device moved alone from the reference; wall times are per run, one thread, runs side by side".to_string()
    } else {
        "the reference is the kept runs' mean over those that reached each time, and its wall time the one recorded, not measured beside the ladder; each device moved alone from the scene; wall times of the rungs are per run, one thread, runs side by side".to_string()
    };
    if read_back > 0 {
        how += &format!(
            "; {read_back} of the {runs_in_all} runs read back from an earlier invocation (--reuse), their wall times as measured then"
        );
    }
    let table = table(&base, &outcomes, reference_wall, &times, noise, &how);
    std::fs::write(
        out.join("tradeoff.json"),
        serde_json::to_string_pretty(&outcomes)?,
    )?;
    std::fs::write(out.join("tradeoff.md"), &table)?;
    charts(&out, &base, &outcomes, noise)?;
    say!("wrote {}", out.display());
    say_part!("{}", table);
    Ok(())
}

/// The chart, as SVG and PNG.
fn charts(out: &std::path::Path, base: &Scene, outcomes: &[Outcome], noise: f64) -> Result<()> {
    for ext in ["svg", "png"] {
        let path = out.join(format!("tradeoff.{ext}"));
        if ext == "svg" {
            chart(
                SVGBackend::new(&path, (1000, 650)).into_drawing_area(),
                base,
                outcomes,
                noise,
            )?;
        } else {
            chart(
                BitMapBackend::new(&path, (1000, 650)).into_drawing_area(),
                base,
                outcomes,
                noise,
            )?;
        }
    }
    Ok(())
}

fn table(
    base: &Scene,
    outcomes: &[Outcome],
    reference_wall: f64,
    times: &[f64],
    noise: f64,
    how: &str,
) -> String {
    let mut s = format!(
        "| device | setting | wall (s) | speed-up | H error at {} s | R_2D error | τ₀ₐ error | largest I | outcome |\n|---|---|---|---|---|---|---|---|---|\n",
        times
            .iter()
            .map(|t| format!("{t:.0}"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let pct = |v: &[f64]| {
        v.iter()
            .map(|e| format!("{:+.1} %", 100.0 * e))
            .collect::<Vec<_>>()
            .join(", ")
    };
    for o in outcomes {
        s.push_str(&format!(
            "| {} | {} | {:.1} | {} | {} | {} | {} | {:.2e} | {} |\n",
            o.device,
            o.setting,
            o.wall_seconds,
            if o.failure.is_none() {
                format!("{:.1}×", reference_wall / o.wall_seconds.max(1e-9))
            } else {
                String::new()
            },
            pct(&o.height_errors),
            pct(&o.radius_errors),
            if o.tau0a_error.is_finite() {
                format!("{:+.1} %", 100.0 * o.tau0a_error)
            } else {
                String::new()
            },
            o.largest_inertial_number,
            o.failure
                .as_deref()
                .map_or("ran".to_string(), |f| f.replace('|', "/"))
        ));
    }
    s.push_str(&format!(
        "\nScene `{}`, to {:.0} s of eruption; {how}; `scene` rungs are whole scenes as they are; errors are those of the {}-seed means against the reference's, at the same eruption times. Noise floor (standard error of the reference's seed mean, largest over H and R_2D where two or more of its runs reached them): {:.1} %.\n",
        base.name,
        base.run.duration,
        outcomes.get(1).map_or(0, |o| o.seeds),
        100.0 * noise
    ));
    s
}

/// Why a rung stopped, in a few words for the chart.
fn why_it_stopped(o: &Outcome) -> &'static str {
    let why = o.failure.as_deref().unwrap_or("");
    if why.contains("quasi-static") {
        "not quasi-static"
    } else if why.contains("refused") || why.contains("invalid") {
        "refused"
    } else if why.contains("above the stable limit") {
        // The in-run check of the step (UnstableTimeStep).
        "stopped: step above the limit"
    } else {
        "blew up"
    }
}

/// The 1, 2, 5 × 10ᵏ in `[low, high]`: ticks for a log axis that spans
/// less than a decade (plotters' own key points are the decades).
fn one_two_five(low: f64, high: f64) -> Vec<f64> {
    if !(low > 0.0 && high > low && high.is_finite()) {
        return Vec::new();
    }
    let first = low.log10().floor() as i32;
    let last = high.log10().ceil() as i32;
    (first..=last)
        .flat_map(|k| [1.0, 2.0, 5.0].map(|m| m * 10f64.powi(k)))
        .filter(|&x| (low..=high).contains(&x))
        .collect()
}

fn chart<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    base: &Scene,
    outcomes: &[Outcome],
    noise: f64,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    // The axis spans the runs that ran; a rung refused or stopped at once
    // is drawn at its left edge.
    let walls = outcomes
        .iter()
        .filter(|o| o.failure.is_none())
        .map(|o| o.wall_seconds.max(1e-3));
    let (w0, w1) = walls.fold((f64::MAX, 0.0f64), |(a, b), w| (a.min(w), b.max(w)));
    let left = w0 / 1.4;
    let top = 100.0;
    let floor = 0.1;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{}: wall time against error (H, R_2D vs the reference)",
                base.name
            ),
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(
            (left..w1 * 1.5)
                .log_scale()
                .with_key_points(one_two_five(left, w1 * 1.5)),
            (floor..top * 2.0).log_scale(),
        )?;
    chart
        .configure_mesh()
        .x_desc("wall time (s, one thread)")
        .y_desc("largest |error| in H and R_2D (%); failed rungs at the top, the reference at the bottom")
        .draw()?;
    // Every device of the ladder but the scene's defaults (a marker of
    // their own, below), in the order of `Device::ALL`.
    let devices = Device::ALL
        .iter()
        .filter_map(|d| d.colour().map(|c| (d.label(), c)));
    let point = |o: &Outcome| {
        (
            o.wall_seconds.max(left),
            if o.failure.is_some() {
                top * 1.5
            } else {
                (100.0 * o.error).clamp(floor * 1.01, top)
            },
        )
    };
    let reference = &outcomes[0];
    // Failed rungs share the top edge; their labels stack downwards.
    let mut failed = 0i32;
    for (device, colour) in devices {
        let line: Vec<&Outcome> = outcomes.iter().filter(|o| o.device == device).collect();
        if line.is_empty() {
            // Left out of this ladder (--devices): not in the legend either.
            continue;
        }
        let ran: Vec<(f64, f64)> = line
            .iter()
            .filter(|o| o.failure.is_none())
            .map(|o| point(o))
            .collect();
        chart
            .draw_series(LineSeries::new(ran.clone(), colour.stroke_width(2)))?
            .label(device)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
        chart.draw_series(ran.iter().map(|&p| Circle::new(p, 4, colour.filled())))?;
        for o in line.iter().filter(|o| o.failure.is_some()) {
            let p = point(o);
            chart.draw_series(std::iter::once(Cross::new(p, 7, colour.stroke_width(3))))?;
            chart.draw_series(std::iter::once(Text::new(
                format!("{} {}", o.setting, why_it_stopped(o)),
                (p.0 * 1.1, p.1 * 1.15 / 1.22f64.powi(failed)),
                ("sans-serif", 12).into_font().color(&colour),
            )))?;
            failed += 1;
        }
    }
    if noise > 0.0 {
        let y = (100.0 * noise).max(floor * 1.01);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(left, y), (w1 * 1.5, y)],
                6,
                4,
                BLACK.stroke_width(1),
            ))?
            .label("noise floor: standard error of the reference's seed mean")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    }
    // Whole scenes (`--scenes`): squares named beside them.
    let presets: Vec<&Outcome> = outcomes
        .iter()
        .filter(|o| o.device == WHOLE_SCENE)
        .collect();
    if !presets.is_empty() {
        let grey = RGBColor(60, 60, 60);
        let font = ("sans-serif", 12).into_font().color(&grey);
        chart
            .draw_series(presets.iter().map(|o| {
                let name = match o.failure {
                    None => o.setting.clone(),
                    Some(_) => format!("{} {}", o.setting, why_it_stopped(o)),
                };
                EmptyElement::at(point(o))
                    + Rectangle::new([(-5, -5), (5, 5)], grey.filled())
                    + Text::new(name, (8, -14), font.clone())
            }))?
            .label("whole scenes (--scenes)")
            .legend(move |(x, y)| Rectangle::new([(x + 5, y - 5), (x + 15, y + 5)], grey.filled()));
    }
    if let Some(d) = outcomes
        .iter()
        .find(|o| o.device == Device::SceneDefaults.label())
    {
        let p = point(d);
        chart
            .draw_series(std::iter::once(TriangleMarker::new(p, 9, BLACK.filled())))?
            .label(format!("scene defaults ({})", d.setting))
            .legend(|(x, y)| TriangleMarker::new((x + 10, y), 7, BLACK.filled()));
    }
    chart
        .draw_series(std::iter::once(Circle::new(point(reference), 7, BLACK)))?
        .label(format!("reference ({})", reference.setting))
        .legend(|(x, y)| Circle::new((x + 10, y), 6, BLACK));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn every_device_of_the_ladder_has_a_colour_of_its_own() {
        let colours: Vec<RGBColor> = Device::ALL.iter().filter_map(|d| d.colour()).collect();
        assert_eq!(colours.len(), Device::ALL.len() - 1);
        for (k, a) in colours.iter().enumerate() {
            assert!(colours[k + 1..].iter().all(|b| b != a), "{a:?} twice");
        }
    }

    #[test]
    fn a_narrow_wall_time_axis_gets_ticks() {
        assert_eq!(one_two_five(18.0, 70.0), vec![20.0, 50.0]);
        assert_eq!(
            one_two_five(0.4, 30.0),
            vec![0.5, 1.0, 2.0, 5.0, 10.0, 20.0]
        );
        assert!(one_two_five(f64::NAN, 1.0).is_empty());
        assert!(one_two_five(3.0, 3.5).is_empty());
    }

    /// The local-damping rungs set what their labels say, only below the
    /// reference's α, and last the undamped run with a talus restitution.
    #[test]
    fn the_local_damping_rungs_lower_alpha_from_the_reference() {
        let base = Scene::builtin("quick").unwrap();
        for (a0, expected) in [(0.7, vec![0.5, 0.3, 0.1, 0.0]), (0.3, vec![0.1, 0.0])] {
            let mut reference = base.clone();
            reference.run.local_damping = a0;
            let rungs = ladder(&base, &reference, &[Device::LocalDamping]);
            assert_eq!(rungs[0].device, "reference");
            let alphas: Vec<f64> = rungs[1..]
                .iter()
                .map(|r| r.scene.run.local_damping)
                .collect();
            assert_eq!(alphas, expected);
            for r in &rungs[1..] {
                assert_eq!(r.device, "local damping");
                let restitution = r.scene.materials.talus.restitution;
                assert_eq!(restitution.is_some(), r.scene.run.local_damping == 0.0);
                r.scene.validate().unwrap();
            }
        }
    }

    #[test]
    fn the_adaptive_mass_scaling_rungs_start_from_the_references_scaling() {
        let base = Scene::builtin("quick").unwrap();
        let mut reference = base.clone();
        reference.run.mass_scaling = 2.5;
        let rungs = ladder(&base, &reference, &[Device::AdaptiveMassScaling]);
        let targets: Vec<f64> = rungs[1..]
            .iter()
            .map(|r| r.scene.run.adaptive_mass_scaling.unwrap().inertial_number)
            .collect();
        assert_eq!(targets, [2.5e-4, 5e-4, 1e-3]);
        for r in &rungs[1..] {
            r.scene.validate().unwrap();
            assert_eq!(r.scene.run.mass_scaling, 2.5);
            assert_eq!(r.device, "adaptive mass scaling");
        }
    }

    /// `cargo xtask tradeoff`'s own parser, for its arguments.
    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        args: Args,
    }

    fn parse(words: &[&str]) -> Result<Args, clap::Error> {
        use clap::Parser;
        Cli::try_parse_from(std::iter::once("tradeoff").chain(words.iter().copied()))
            .map(|c| c.args)
    }

    #[test]
    fn a_scene_that_stacks_devices_is_held_against_a_reference_without_them() {
        let base = Scene::builtin("shv_0.6_local_mass").unwrap();
        assert!(base.run.local_mass_scaling.is_some());
        let reference = conservative(&base, &parse(&["shv_0.6_local_mass"]).unwrap());
        reference.validate().unwrap();
        assert_eq!(reference.run.mass_scaling, base.run.mass_scaling / 10.0);
        assert_eq!(reference.run.time_step_fraction, 0.25);
        assert_eq!(reference.run.time_step_control, StepControl::Fixed);
        assert_eq!(reference.run.local_mass_scaling, None);
        assert_eq!(reference.run.adaptive_mass_scaling, None);
        assert_eq!(reference.run.rotational_inertia_scaling, 1.0);
        assert_eq!(reference.bonds.dashpots, DashpotScheme::Explicit);
        // What is not a device stays the scene's.
        assert_eq!(reference.particles, base.particles);
        assert_eq!(reference.materials, base.materials);
        // A scene with no devices keeps its reference as before.
        let quick = Scene::builtin("quick").unwrap();
        let mut expected = quick.clone();
        expected.run.mass_scaling = 2.5;
        expected.run.time_step_fraction = 0.25;
        assert_eq!(conservative(&quick, &parse(&["quick"]).unwrap()), expected);
    }

    #[test]
    fn a_kept_reference_needs_its_wall_time() {
        assert!(parse(&["quick", "--reference-runs", "a,b"]).is_err());
        let args = parse(&["quick", "--reference-runs", "a,b", "--reference-wall", "60"]).unwrap();
        assert_eq!(
            args.reference_runs,
            [PathBuf::from("a"), PathBuf::from("b")]
        );
        let args = parse(&["quick", "--at", "450,900", "--scenes", "quick,x.toml"]).unwrap();
        assert_eq!(args.at, [450.0, 900.0]);
        assert_eq!(args.scenes, ["quick", "x.toml"]);
    }

    /// Against kept runs the devices move from the scene, and a setting
    /// equal to the scene's own runs once, as its defaults.
    #[test]
    fn rungs_from_the_scene_run_its_own_setting_once() {
        let base = Scene::builtin("shv_0.6_local_mass").unwrap();
        assert_eq!(base.run.local_mass_scaling, Some(2.0));
        let rungs = rungs_from_the_scene(&base, &[Device::LocalMassScaling, Device::SceneDefaults]);
        let factors: Vec<Option<f64>> = rungs
            .iter()
            .map(|r| r.scene.run.local_mass_scaling)
            .collect();
        assert_eq!(factors, [Some(1.5), Some(4.0), Some(2.0)]);
        assert_eq!(rungs[2].device, Device::SceneDefaults.label());
        assert_eq!(rungs[2].scene, base);
        assert!(rungs.iter().all(|r| r.device != "reference"));
    }

    fn run_of(heights: &[(f64, f64)]) -> figures::Run {
        figures::Run {
            scene: Scene::builtin("quick").unwrap(),
            records: heights
                .iter()
                .map(|&(time, height)| Record {
                    time,
                    height,
                    radius_2d: 2.0 * height,
                    ..Default::default()
                })
                .collect(),
        }
    }

    /// The kept runs' mean is over those that reached each time, and the
    /// noise floor counts only the times two or more reached.
    #[test]
    fn kept_runs_are_the_reference_where_they_reached() {
        let kept = [
            (
                "long".to_string(),
                run_of(&[(0.0, 0.0), (10.0, 10.0), (20.0, 20.0)]),
            ),
            ("short".to_string(), run_of(&[(0.0, 0.0), (10.0, 12.0)])),
        ];
        let reference = kept_reference(&kept, 600.0, &[5.0, 10.0, 20.0], 20.0).unwrap();
        assert_eq!(reference.mean_height, [5.5, 11.0, 20.0]);
        assert_eq!(reference.mean_radius, [11.0, 22.0, 40.0]);
        assert_eq!(reference.wall_seconds, 600.0);
        assert_eq!(reference.seeds, 2);
        assert!(reference.setting.contains("long to 20 s, short to 10 s"));
        // At 5 s, 5 and 6: a standard error of 0.5 on 5.5; at 10 s, 10 and
        // 12: 1 on 11 (both 1/11); at 20 s one run, no estimate.
        let floor = noise_floor(&reference, &[5.0, 10.0, 20.0]);
        assert!((floor - 1.0 / 11.0).abs() < 1e-12, "{floor}");
        assert!(kept_reference(&kept, 600.0, &[25.0], 25.0).is_err());
    }

    #[test]
    fn the_particle_size_rungs_feed_the_references_disk_area() {
        let base = Scene::builtin("shv_0.6").unwrap();
        let rungs = ladder(&base, &base, &[Device::ParticleSize]);
        let radii: Vec<f64> = rungs[1..]
            .iter()
            .map(|r| r.scene.particles.radius)
            .collect();
        assert_eq!(radii, [2.25, 3.0, 4.5]);
        for r in &rungs[1..] {
            r.scene.validate().unwrap();
            assert_eq!(r.scene.particles.feed_fill, Some(base.conduit_rows().fill));
        }
        // At 3 m a row fills less than the reference's, so the fill is not
        // idle there.
        assert!(rungs[2].scene.conduit_rows().fill < 0.9 * base.conduit_rows().fill);
    }

    #[test]
    fn a_kept_attempt_is_read_back_only_for_its_own_scene() {
        let out = std::env::temp_dir().join(format!("dome-tradeoff-kept-{}", std::process::id()));
        let scene = Scene::builtin("quick").unwrap();
        let rung = Rung {
            device: "time step",
            setting: "0.5 × critical".to_string(),
            scene: scene.clone(),
        };
        let dir = kept_attempt_dir(&out, 3, &rung, 1);
        assert!(
            dir.ends_with("runs/03_time_step_0.5___critical_seed1"),
            "{dir:?}"
        );
        assert!(kept_attempt(&dir, &scene).unwrap().is_none());
        let record = |time, height| Record {
            time,
            height,
            radius_2d: 2.0 * height,
            tau0a: f64::NAN,
            ..Record::default()
        };
        let ran = Attempt {
            wall_seconds: 12.5,
            steps: 4000,
            failure: Some("blew up".to_string()),
            largest_inertial_number: 1e-4,
            records: vec![record(0.0, 0.0), record(10.0, 1.25)],
            reused: false,
        };
        keep_attempt(&dir, &scene, &ran).unwrap();
        let back = kept_attempt(&dir, &scene).unwrap().unwrap();
        assert!(back.reused);
        assert_eq!(
            (back.wall_seconds, back.steps, back.failure.as_deref()),
            (12.5, 4000, Some("blew up"))
        );
        assert_eq!(back.largest_inertial_number, 1e-4);
        assert_eq!(back.records.len(), 2);
        assert_eq!(
            (
                back.records[1].time,
                back.records[1].height,
                back.records[1].radius_2d
            ),
            (10.0, 1.25, 2.5)
        );
        assert!(back.records[1].tau0a.is_nan());
        // Another seed's (or any other setting's) scene is run again.
        let mut other = scene.clone();
        other.particles.seed += 1;
        assert!(kept_attempt(&dir, &other).unwrap().is_none());
        std::fs::remove_dir_all(&out).unwrap();
    }
}
