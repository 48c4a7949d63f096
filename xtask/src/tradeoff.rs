//! `cargo xtask tradeoff <scene>`: a ladder of accelerations from a
//! conservative reference, each device alone, and the scene's own defaults;
//! wall time against error in H, R_2D and τ₀ₐ, with the rungs where a
//! device stops being stable or quasi-static marked.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use dome_sim::bond::DashpotScheme;
use dome_sim::{AdaptiveMassScaling, Record, Scene, Simulation, StepControl};
use plotters::coord::Shift;
use plotters::prelude::*;
use serde::{Deserialize, Serialize};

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
struct Attempt {
    wall_seconds: f64,
    steps: u64,
    failure: Option<String>,
    largest_inertial_number: f64,
    records: Vec<Record>,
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
    }
}

/// The seeds of a rung, gathered: mean wall time, the first failure, seed
/// means of H, R_2D at `times` and of τ₀ₐ at the end.
fn gather(rung: &Rung, attempts: Vec<Attempt>, times: &[f64]) -> Outcome {
    let n = attempts.len().max(1) as f64;
    let failure = attempts.iter().find_map(|a| a.failure.clone());
    let mean = |f: &dyn Fn(&Record) -> f64, t: f64| {
        attempts
            .iter()
            .filter_map(|a| nearest(&a.records, t).map(f))
            .sum::<f64>()
            / n
    };
    let (mean_height, mean_radius, mean_tau0a) = if failure.is_none() {
        (
            times.iter().map(|&t| mean(&|r| r.height, t)).collect(),
            times.iter().map(|&t| mean(&|r| r.radius_2d, t)).collect(),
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

/// The standard error of the reference's seed mean, relative, the largest
/// over H and R_2D at `times`: differences below it are noise.
fn noise_floor(reference: &Outcome, times: &[f64]) -> f64 {
    let n = reference.records.len();
    if n < 2 {
        return 0.0;
    }
    let mut worst = 0.0f64;
    for (k, &t) in times.iter().enumerate() {
        for (f, mean) in [
            (
                &(|r: &Record| r.height) as &dyn Fn(&Record) -> f64,
                reference.mean_height[k],
            ),
            (&|r: &Record| r.radius_2d, reference.mean_radius[k]),
        ] {
            let var = reference
                .records
                .iter()
                .filter_map(|rs| nearest(rs, t).map(f))
                .map(|x| (x - mean).powi(2))
                .sum::<f64>()
                / (n - 1) as f64;
            worst = worst.max((var / n as f64).sqrt() / mean);
        }
    }
    worst
}

fn nearest(records: &[Record], time: f64) -> Option<&Record> {
    records
        .iter()
        .min_by(|a, b| (a.time - time).abs().total_cmp(&(b.time - time).abs()))
}

/// Run the ladder and write the chart, the table and the JSON.
pub fn run(args: &Args) -> Result<()> {
    let (mut base, _) = crate::run::load_scene(&args.scene, &[])?;
    if let Some(d) = args.duration {
        base.run.duration = d;
    }
    // Eight records per run, at the same eruption times in every rung.
    base.run.output_interval = base.run.duration / 8.0;
    let mut reference = base.clone();
    reference.run.mass_scaling = args
        .reference_mass_scaling
        .unwrap_or((base.run.mass_scaling / 10.0).max(1.0));
    reference.run.time_compression = 1.0;
    reference.run.time_step_fraction = args.reference_step_fraction;
    let rungs = ladder(&base, &reference, &args.devices);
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
    say!(
        "{}: {} rungs to {:.0} s, {} at once",
        base.name,
        rungs.len(),
        base.run.duration,
        args.jobs
    );
    let duration = base.run.duration;
    let times = [0.25 * duration, 0.5 * duration, duration];
    // A shared queue of (rung, seed), the reference first (the longest).
    let jobs: Vec<(usize, u64)> = (0..rungs.len())
        .flat_map(|k| (0..args.seeds.max(1)).map(move |j| (k, j)))
        .collect();
    let attempts = crate::jobs::on_single_threads(args.jobs, jobs.len(), |n| {
        let (k, seed) = jobs[n];
        let rung = &rungs[k];
        let mut scene = rung.scene.clone();
        scene.particles.seed = scene.particles.seed.wrapping_add(seed);
        let a = attempt(&scene);
        say!(
            "  {:<17} {:<34} seed +{seed} {:>8.1} s wall {}",
            rung.device,
            rung.setting,
            a.wall_seconds,
            a.failure.as_deref().unwrap_or("")
        );
        a
    })?;
    let mut results: Vec<Vec<Attempt>> = (0..rungs.len()).map(|_| Vec::new()).collect();
    for (&(k, _), a) in jobs.iter().zip(attempts) {
        results[k].push(a);
    }
    let mut outcomes: Vec<Outcome> = results
        .into_iter()
        .zip(&rungs)
        .map(|(attempts, rung)| gather(rung, attempts, &times))
        .collect();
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
    std::fs::write(
        out.join("tradeoff.json"),
        serde_json::to_string_pretty(&outcomes)?,
    )?;
    std::fs::write(
        out.join("tradeoff.md"),
        table(&base, &outcomes, reference_wall, &times, noise),
    )?;
    charts(&out, &base, &outcomes, noise)?;
    say!("wrote {}", out.display());
    say_part!("{}", table(&base, &outcomes, reference_wall, &times, noise));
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
        "\nScene `{}`, to {:.0} s of eruption; each device moved alone from the reference; errors are those of the {}-seed means against the reference's, at the same eruption times; wall times are per run, one thread, runs side by side. Noise floor (standard error of the reference's seed mean, largest over H and R_2D): {:.1} %.\n",
        base.name,
        base.run.duration,
        outcomes.first().map_or(0, |o| o.seeds),
        100.0 * noise
    ));
    s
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
            let why = o.failure.as_deref().unwrap_or("");
            let short = if why.contains("quasi-static") {
                "not quasi-static"
            } else if why.contains("refused") || why.contains("invalid") {
                "refused"
            } else if why.contains("above the stable limit") {
                // The in-run check of the step (UnstableTimeStep).
                "stopped: step above the limit"
            } else {
                "blew up"
            };
            chart.draw_series(std::iter::once(Text::new(
                format!("{} {short}", o.setting),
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
}
