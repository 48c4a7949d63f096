//! The acceleration devices and the quasi-static guard (issue 6): time
//! compression plays the history faster with the viscosity rescaled; the
//! guard watches the dome's inertial number.
#![allow(clippy::unwrap_used)]

use dome_sim::{Record, Scene, SceneError, SimError, Simulation};

fn quick(compression: f64) -> Scene {
    let mut scene = Scene::builtin("quick").unwrap();
    scene.run.time_compression = compression;
    scene
}

fn run(scene: Scene, until: f64) -> Result<Simulation, SimError> {
    let mut sim = Simulation::new(scene)?;
    sim.run_until(until, |_, _| true)?;
    Ok(sim)
}

#[test]
fn time_compression_plays_the_history_faster_in_eruption_time() {
    let sim = run(quick(4.0), 600.0).unwrap();
    let last = sim.records().last().unwrap();
    // Records are in eruption time; the engine ran a quarter of it.
    assert!((last.time - 600.0).abs() < 1.0, "{last:?}");
    approx::assert_relative_eq!(sim.engine().time() * 4.0, sim.time(), max_relative = 1e-12);
    // The piston still delivers the history's volume at every output.
    for r in sim.records().iter().filter(|r| r.time > 0.0) {
        assert!(
            (r.erupted_volume / r.history_volume - 1.0).abs() < 1e-3,
            "{r:?}"
        );
    }
}

#[test]
fn time_compression_is_refused_with_the_papers_time_step_bound_viscosity() {
    let mut scene = quick(2.0);
    scene.bonds.rheology = dome_sim::bond::Rheology::Paper;
    match scene.validate() {
        Err(SceneError::InvalidValue { field, value, .. }) => {
            assert_eq!(field, "run.time_compression");
            assert_eq!(value, 2.0);
        }
        other => panic!("{other:?}"),
    }
    for bad in [0.5, f64::NAN, f64::INFINITY] {
        let e = quick(bad).validate().unwrap_err();
        assert!(
            matches!(
                e,
                SceneError::InvalidValue {
                    field: "run.time_compression",
                    ..
                }
            ),
            "{e:?}"
        );
    }
}

#[test]
fn the_guard_is_silent_on_the_default_scene_and_stops_an_over_compressed_one() {
    let sim = run(quick(1.0), 1800.0).unwrap();
    let worst = sim
        .records()
        .iter()
        .map(|r| r.inertial_number)
        .fold(0.0, f64::max);
    assert!(worst > 0.0, "the inertial number is measured");
    assert!(
        !sim.events().iter().any(|(_, e)| e.contains("quasi-static")),
        "{:?} (largest I {worst:.3e})",
        sim.events()
    );
    // 32 times faster: I ≈ 2.6e-2, past the stop at 1e-2; the run stops
    // with the typed error, before any blow-up.
    match run(quick(32.0), 1800.0) {
        Err(SimError::NotQuasiStatic {
            inertial_number,
            bound,
            time_compression,
            ..
        }) => {
            assert!(inertial_number > bound);
            assert_eq!(time_compression, 32.0);
        }
        Err(other) => panic!("stopped by {other}, not by the guard"),
        Ok(sim) => panic!("ran to the end: {:?}", sim.records().last()),
    }
}

#[test]
fn the_guard_warns_once_per_excursion_past_its_warning_bound() {
    // 8 times faster: I ≈ 6.6e-3 at the start, falling as the dome grows;
    // one excursion above 1e-3, one warning.
    let sim = run(quick(8.0), 1800.0).unwrap();
    let warnings: Vec<_> = sim
        .events()
        .iter()
        .filter(|(_, e)| e.contains("left the quasi-static regime"))
        .collect();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(sim.records().iter().any(|r| r.inertial_number > 1e-3));
}

#[test]
fn the_inertial_number_grows_as_c_times_the_root_of_s() {
    let i = |c: f64, s: f64| {
        let mut scene = quick(c);
        scene.run.mass_scaling = s;
        Simulation::new(scene).unwrap().inertial_number()
    };
    let base = i(1.0, 25.0);
    // Before any record the pressure is ρ g L: γ̇ d √(ρ s / (ρ g L)) with
    // γ̇ = Q / (L w_c) / L.
    let scene = quick(1.0);
    let (l, w) = (scene.geometry.conduit_width, scene.thickness());
    let shear = 20.0 / (l * w) / l;
    let expected = shear * 2.0 * scene.particles.radius * (25.0 / (9.81 * l)).sqrt();
    approx::assert_relative_eq!(base, expected, max_relative = 1e-3);
    approx::assert_relative_eq!(i(4.0, 25.0), 4.0 * base, max_relative = 1e-12);
    approx::assert_relative_eq!(i(1.0, 100.0), 2.0 * base, max_relative = 1e-12);
}

#[test]
fn the_skin_changes_rebuilds_not_results() {
    // The list holds every contact and every pair within the bonds' reach
    // whatever the skin, so a thinner skin only rebuilds more often.
    let state = |skin: f64| {
        let mut scene = quick(1.0);
        scene.run.skin_ratio = skin;
        let sim = run(scene, 600.0).unwrap();
        let b = sim.engine().particles().bodies();
        (
            b.iter()
                .map(|b| (b.position.x.to_bits(), b.position.y.to_bits(), b.material))
                .collect::<Vec<_>>(),
            sim.records().last().copied(),
        )
    };
    // The time step does not depend on the skin either: the bonds' share of
    // the stability estimate counts the dashpots within the reach, not
    // every listed pair (a 1 R skin once gave a 0.6× step).
    let (thin, thin_record) = state(0.1);
    let (default, default_record) = state(0.3);
    let (wide, wide_record) = state(1.0);
    assert_eq!(thin_record, default_record);
    assert_eq!(wide_record, default_record);
    assert!(
        thin == default,
        "positions differ between skins 0.1 R and 0.3 R"
    );
    assert!(
        wide == default,
        "positions differ between skins 1 R and 0.3 R"
    );
}

#[test]
fn a_step_the_growing_dome_makes_unstable_stops_with_the_typed_error() {
    // Δt is a fraction of the first step's critical step; the packed,
    // bonded dome's is about half of it. At the whole of it the run stops
    // when the current estimate falls below the step, not in a blow-up.
    let mut scene = quick(1.0);
    scene.run.time_step_fraction = 1.0;
    match run(scene, 1800.0) {
        Err(SimError::Contact(dome_sim::contact::ContactError::UnstableTimeStep {
            fraction,
            max_fraction,
            ..
        })) => assert!(fraction > max_fraction, "{fraction} {max_fraction}"),
        Err(other) => panic!("stopped by {other}"),
        Ok(sim) => panic!("ran to the end: {:?}", sim.records().last()),
    }
}

/// Softer contacts take longer steps until the dome's weight presses its
/// disks into one another: every stiffness at 1/3,000 of the quick
/// scene's (core and talus contacts, bonds) overlaps past the engine's
/// bound of half a radius, and the run stops with the overlap named, as
/// SHV's conduit did at a quarter of its stiffness (docs/speed-accuracy.md,
/// "Softer contacts at 3 m"). A tenth of it runs.
#[test]
fn contacts_softened_past_their_limit_stop_on_the_overlap_bound() {
    let soften = |factor: f64| {
        let mut scene = quick(1.0);
        scene.materials.core.youngs_modulus *= factor;
        scene.materials.talus.youngs_modulus *= factor;
        scene.bonds.stiffness *= factor;
        scene
    };
    let too_soft = soften(1.0 / 3000.0);
    let geometry = too_soft.geometry.clone();
    match run(too_soft, 1800.0) {
        Err(SimError::Step(dome_sim::contact::StepError::BlowUp(blow_up))) => {
            assert_eq!(
                blow_up.quantity,
                dome_sim::contact::BlowUpQuantity::Overlap,
                "{blow_up}"
            );
            assert!(blow_up.value > 0.5, "{blow_up}");
            // Named with where it sits, inside the scene.
            let at = blow_up.position;
            assert!(
                at.x.abs() <= geometry.floor_half_width && at.y >= -geometry.conduit_depth - 5.0,
                "{blow_up}"
            );
        }
        Err(other) => panic!("stopped by {other}"),
        Ok(sim) => panic!("ran to the end: {:?}", sim.records().last()),
    }
    let sim = run(soften(0.1), 300.0).unwrap();
    assert!(sim.records().last().unwrap().height > 0.0);
}

/// The quick dome between two talus aprons, 60 m wide and 12 m high, from
/// 85 m out, with `sleep` settings.
fn quick_between_aprons(sleep: Option<dome_sim::Sleep>) -> Scene {
    let mut scene = Scene::builtin("quick").unwrap();
    scene.regions = [[-145.0, 0.0, -85.0, 12.0], [85.0, 0.0, 145.0, 12.0]]
        .map(|r| dome_sim::Region {
            material: dome_sim::RegionMaterial::Talus,
            rectangle: Some(r),
            polygon: None,
        })
        .to_vec();
    scene.run.sleep = sleep;
    scene
}

#[test]
fn sleeping_talus_at_rest_leaves_the_dome_within_its_noise() {
    // The aprons settle and sleep; the dome's own talus sleeps when calm
    // and wakes when loaded. A dome's growth is chaotic: any change of the
    // rounding moves one run's R_2D by about 10 % (over seeds 7 to 12
    // awake: R_2D 35.0-43.8 m, standard deviation 7 %; H 25.0-28.3 m,
    // 4 %), so a single pair of runs cannot tell sleeping from noise (one
    // did not, after a change of the bonds' summation order). Three seeds
    // each: the standard error of the difference of the means is 4.3 % in
    // R_2D (sleeping runs scatter 2.4 %), and the bound is three of those.
    // Measured: H +2.3 %, R_2D -5.3 % (over six seeds: +1.5 %, -2.5 %).
    let seeds = [0, 1, 2];
    let runs = |sleep: Option<dome_sim::Sleep>| -> Vec<Simulation> {
        seeds
            .iter()
            .map(|&k| {
                let mut scene = quick_between_aprons(sleep);
                scene.particles.seed += k;
                run(scene, 1800.0).unwrap()
            })
            .collect()
    };
    let awake = runs(None);
    let sleeping = runs(Some(dome_sim::Sleep::default()));
    let last = |sim: &Simulation| *sim.records().last().unwrap();
    for sim in &awake {
        assert_eq!(last(sim).sleeping, 0);
    }
    for sim in &sleeping {
        // Most of the 144 apron disks sleep, and sleepers are woken: the
        // count falls at some record.
        let peak = sim.records().iter().map(|r| r.sleeping).max().unwrap();
        assert!(peak > 100, "at most {peak} asleep");
        assert!(
            sim.records()
                .windows(2)
                .any(|w| w[1].sleeping < w[0].sleeping),
            "no sleeper was ever woken"
        );
        let s = last(sim);
        approx::assert_relative_eq!(s.erupted_volume, s.history_volume, max_relative = 0.02);
    }
    let mean = |runs: &[Simulation], f: fn(&Record) -> f64| {
        runs.iter().map(|sim| f(&last(sim))).sum::<f64>() / runs.len() as f64
    };
    for (what, f) in [
        ("H", (|r: &Record| r.height) as fn(&Record) -> f64),
        ("R_2D", |r: &Record| r.radius_2d),
    ] {
        let (x, reference) = (mean(&sleeping, f), mean(&awake, f));
        assert!(
            (x / reference - 1.0).abs() < 0.13,
            "{what}: {x:.2} m asleep, {reference:.2} m awake (means of {} seeds)",
            seeds.len()
        );
    }
}

#[test]
fn bad_sleep_settings_are_refused_with_their_field() {
    let field = |sleep: dome_sim::Sleep| match quick_between_aprons(Some(sleep)).validate() {
        Err(SceneError::InvalidValue { field, .. }) => field,
        other => panic!("{other:?}"),
    };
    let good = dome_sim::Sleep::default();
    assert_eq!(
        field(dome_sim::Sleep {
            speed_ratio: f64::NAN,
            ..good
        }),
        "run.sleep.speed_ratio"
    );
    assert_eq!(
        field(dome_sim::Sleep {
            wake_imbalance: -0.1,
            ..good
        }),
        "run.sleep.wake_imbalance"
    );
    assert_eq!(
        field(dome_sim::Sleep { checks: 0, ..good }),
        "run.sleep.checks"
    );
    // And a scene with sleep settings round-trips through TOML.
    let scene = quick_between_aprons(Some(good));
    assert_eq!(Scene::from_toml(&scene.to_toml().unwrap()).unwrap(), scene);
}

#[test]
fn coarser_disks_take_fewer_steps_and_keep_the_erupted_volume() {
    // The particle-size device: a disk's mass goes as R², a contact's
    // stiffness does not depend on R, so the step grows about as R (and
    // the disk count falls as R⁻²). Measured: 165,955 steps at 1.5 m and
    // 83,736 at 3 m over 900 s of the quick scene.
    let at = |radius: f64| {
        let mut scene = quick(1.0);
        scene.set("particles.radius", &radius.to_string()).unwrap();
        run(scene, 900.0).unwrap()
    };
    let (fine, coarse) = (at(1.5), at(3.0));
    let steps = |sim: &Simulation| sim.engine().steps() as f64;
    let ratio = steps(&fine) / steps(&coarse);
    assert!(
        (1.7..2.4).contains(&ratio),
        "steps at R over steps at 2R: {ratio}"
    );
    let disks = |sim: &Simulation| sim.engine().particles().len() as f64;
    let fewer = disks(&fine) / disks(&coarse);
    assert!(
        (3.0..5.5).contains(&fewer),
        "disks at R over disks at 2R: {fewer}"
    );
    for sim in [&fine, &coarse] {
        let r = sim.records().last().unwrap();
        approx::assert_relative_eq!(r.erupted_volume, r.history_volume, max_relative = 0.02);
    }
}

#[test]
fn an_adaptive_step_follows_the_growing_domes_critical_step() {
    // At 0.9 of the first step's critical step the growing dome's own falls
    // below the step and the run stops (the test above, at 1.0); following
    // the estimate at every phase check, it runs.
    let mut scene = quick(1.0);
    scene.run.time_step_fraction = 0.9;
    scene.set("run.time_step_control", "adaptive").unwrap();
    let mut sim = Simulation::new(scene).unwrap();
    sim.run_until(1.0, |_, _| true).unwrap();
    let first = sim.engine().time_step().unwrap();
    sim.run_until(1800.0, |_, _| true).unwrap();
    let last = sim.engine().time_step().unwrap();
    // Measured: the step fell to 0.60 of the first, and stood at 0.92 of
    // the current estimate at the end (the estimate of the last check, 50
    // steps before).
    assert!(last < 0.8 * first, "{last} against {first}");
    let mut engine = sim.engine().clone();
    let critical = engine.critical_time_step_with(sim.bonds());
    assert!(
        (last / critical - 0.9).abs() < 0.05,
        "step {last}, critical {critical}"
    );
    let r = sim.records().last().unwrap();
    approx::assert_relative_eq!(r.erupted_volume, r.history_volume, max_relative = 0.02);
}

#[test]
fn the_adaptive_step_is_refused_with_the_papers_rheology() {
    let mut scene = Scene::builtin("fig10_tau0.6").unwrap();
    scene.set("bonds.rheology", "\"paper\"").unwrap();
    let err = scene.set("run.time_step_control", "adaptive").unwrap_err();
    assert!(
        matches!(
            err,
            SceneError::Conflict {
                field: "run.time_step_control",
                ..
            }
        ),
        "{err:?}"
    );
}

/// The quick scene's seeds 7, 8 and 9 run to 1,800 s with `change` applied.
fn quick_seeds(change: &dyn Fn(&mut Scene)) -> Vec<Simulation> {
    (0..3)
        .map(|k| {
            let mut scene = quick(1.0);
            scene.particles.seed += k;
            change(&mut scene);
            run(scene, 1800.0).unwrap()
        })
        .collect()
}

#[test]
fn implicit_dashpots_take_the_springs_step_and_keep_the_dome() {
    // The quick scene at η = 10⁷ Pa s, where the explicit dashpot halves
    // the step: implicit dashpots with the adaptive step at 0.8 against the
    // explicit scheme at the scene's fixed 0.5. Three seeds each, bounded
    // as the sleeping test is (three standard errors of the difference of
    // the means, 13 %). Measured: 2.00 times fewer steps, 1.74 times less
    // wall time (release build, one thread); H -5.1 %, R_2D +1.1 %.
    let viscous = |s: &mut Scene| s.set("bonds.rheology.rate.viscosity", "1e7").unwrap();
    let explicit = quick_seeds(&viscous);
    let implicit = quick_seeds(&|s| {
        viscous(s);
        s.set("bonds.dashpots", "implicit").unwrap();
        s.set("run.time_step_control", "adaptive").unwrap();
        s.run.time_step_fraction = 0.8;
    });
    let steps = |runs: &[Simulation]| runs.iter().map(|s| s.engine().steps()).sum::<u64>() as f64;
    let fewer = steps(&explicit) / steps(&implicit);
    assert!(fewer > 1.7, "{fewer} times fewer steps");
    let last = |sim: &Simulation| *sim.records().last().unwrap();
    let mean = |runs: &[Simulation], f: fn(&Record) -> f64| {
        runs.iter().map(|sim| f(&last(sim))).sum::<f64>() / runs.len() as f64
    };
    for (what, f) in [
        ("H", (|r: &Record| r.height) as fn(&Record) -> f64),
        ("R_2D", |r: &Record| r.radius_2d),
    ] {
        let (x, reference) = (mean(&implicit, f), mean(&explicit, f));
        assert!(
            (x / reference - 1.0).abs() < 0.13,
            "{what}: {x:.2} m implicit, {reference:.2} m explicit"
        );
    }
    for sim in &implicit {
        let r = last(sim);
        approx::assert_relative_eq!(r.erupted_volume, r.history_volume, max_relative = 0.02);
    }
}

/// The mean H and R_2D (m) of a few seeds' last records.
type Means = (f64, f64);

/// Three seeds of the quick scene to 1,800 s with `change` applied.
fn seed_means(change: &dyn Fn(&mut Scene)) -> Means {
    last_means(&quick_seeds(change))
}

/// The runs' mean H and R_2D at their last records.
fn last_means(runs: &[Simulation]) -> Means {
    let lasts: Vec<Record> = runs
        .iter()
        .map(|sim| {
            let r = *sim.records().last().unwrap();
            // Whatever the device, the history is what was erupted.
            approx::assert_relative_eq!(r.erupted_volume, r.history_volume, max_relative = 0.02);
            r
        })
        .collect();
    let n = lasts.len() as f64;
    (
        lasts.iter().map(|r| r.height).sum::<f64>() / n,
        lasts.iter().map(|r| r.radius_2d).sum::<f64>() / n,
    )
}

/// Fails with the pairs (device, its H and R_2D means, the reference's)
/// that differ by 13 % or more: three standard errors of the difference of
/// two three-seed means at the quick dome's scatter, as the sleeping and
/// implicit tests bound theirs.
fn assert_within_the_noise(pairs: &[(&str, Means, Means)]) {
    let mut failures = Vec::new();
    for &(device, (h, r), (h_ref, r_ref)) in pairs {
        for (what, x, x_ref) in [("H", h, h_ref), ("R_2D", r, r_ref)] {
            let error = x / x_ref - 1.0;
            eprintln!(
                "{device}: {what} {x:.2} m against {x_ref:.2} m ({:+.1} %)",
                100.0 * error
            );
            if error.abs() >= 0.13 {
                failures.push(format!("{device}: {what} {:+.1} %", 100.0 * error));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:?}");
}

fn conservative_mass(s: &mut Scene) {
    s.run.mass_scaling = 6.25;
}

#[test]
fn the_step_fraction_keeps_the_dome_of_its_reference() {
    // One notch from a more conservative reference: the step fraction from
    // 0.25 to the scene's 0.5. Measured (session 14, the step estimate
    // counting the local damping): H -0.4 %, R_2D +5.2 %.
    let shipped = seed_means(&|_| {});
    let quarter_step = seed_means(&|s| s.run.time_step_fraction = 0.25);
    assert_within_the_noise(&[(
        "time-step fraction, 0.25 to the scene's 0.5",
        shipped,
        quarter_step,
    )]);
}

#[test]
fn spin_inertia_scaling_takes_fewer_steps_and_keeps_the_dome_of_its_reference() {
    // Every disk's moment of inertia four times a solid disk's: the
    // contacts' shear with the spins sets the quick scene's step (k_s =
    // k_n), and their mobility falls from 3 to 1.5, so the step grows by
    // up to √2. Three seeds each, bounded as the other devices are.
    let shipped = quick_seeds(&|_| {});
    let scaled = quick_seeds(&|s| s.set("run.rotational_inertia_scaling", "4").unwrap());
    let steps = |runs: &[Simulation]| runs.iter().map(|s| s.engine().steps()).sum::<u64>() as f64;
    let fewer = steps(&shipped) / steps(&scaled);
    assert!(
        (1.3..=2f64.sqrt() + 1e-3).contains(&fewer),
        "{fewer} times fewer steps"
    );
    assert_within_the_noise(&[(
        "rotational inertia scaling 4",
        last_means(&scaled),
        last_means(&shipped),
    )]);
    // Below a solid disk's inertia it is refused, by name.
    for bad in [0.5, 0.0, f64::NAN, f64::INFINITY] {
        let mut scene = quick(1.0);
        scene.run.rotational_inertia_scaling = bad;
        assert_refused(&scene, "run.rotational_inertia_scaling");
    }
}

#[test]
fn local_mass_scaling_takes_fewer_steps_and_keeps_the_dome_of_its_reference() {
    // The disks whose own step is shortest made up to twice as heavy, at
    // each tenth phase check, their weights kept: against the same adaptive
    // step without. Three seeds each, bounded as the other devices are.
    let adaptive = |s: &mut Scene| s.set("run.time_step_control", "adaptive").unwrap();
    let reference = quick_seeds(&adaptive);
    let scaled = quick_seeds(&|s| {
        adaptive(s);
        s.set("run.local_mass_scaling", "2.0").unwrap();
    });
    let steps = |runs: &[Simulation]| runs.iter().map(|s| s.engine().steps()).sum::<u64>() as f64;
    let fewer = steps(&reference) / steps(&scaled);
    eprintln!("local mass scaling 2: {fewer:.3} times fewer steps");
    // At most √2 × the headroom's 1.1 (the shortest limit's disk twice as
    // heavy); measured 1.29.
    assert!(
        (1.1..=1.1 * 2f64.sqrt()).contains(&fewer),
        "{fewer} times fewer steps"
    );
    for sim in &scaled {
        // No disk past the bound, some lifted, and every weight the disk's
        // own: the masses' weights and the forces that carry the added
        // ones sum to the disks' true weights, ρ π R² t g.
        let factors = sim.local_mass_factors();
        assert!(factors
            .iter()
            .all(|&f| (1.0 - 1e-9..=2.0 + 1e-9).contains(&f)));
        assert!(factors.iter().filter(|&&f| f > 1.01).count() > 10);
        assert_true_weights(sim);
    }
    assert_within_the_noise(&[(
        "local mass scaling 2",
        last_means(&scaled),
        last_means(&reference),
    )]);
    // Below 1, or with the fixed step, it is refused by name.
    for bad in ["0.5", "nan", "inf"] {
        let mut scene = quick(1.0);
        adaptive(&mut scene);
        assert!(scene.set("run.local_mass_scaling", bad).is_err(), "{bad}");
        scene.run.local_mass_scaling = bad.parse().ok();
        assert_refused(&scene, "run.local_mass_scaling");
    }
    let mut fixed = quick(1.0);
    fixed.run.local_mass_scaling = Some(2.0);
    assert!(matches!(
        fixed.validate(),
        Err(SceneError::Conflict {
            field: "run.local_mass_scaling",
            ..
        })
    ));
}

#[test]
fn a_disk_fed_or_turned_past_its_limit_under_local_factors_is_made_heavier() {
    // At f = 4 the SHV dome's step stands above the limit a disk fed in or
    // turned to talus (a stiffer law) has at its own mass: before such
    // disks were made heavier on the spot, both seeds of the 23-day ladder
    // stopped with `UnstableTimeStep` at 5,673 steps (seed 7: 0.441 s
    // against 0.364 s). Now the run goes on, no disk past f and every
    // weight its own.
    let mut scene = Scene::builtin("shv_0.6_local_mass").unwrap();
    scene.set("run.local_mass_scaling", "4").unwrap();
    let mut sim = Simulation::new(scene).unwrap();
    for _ in 0..12_000 {
        sim.step().unwrap();
    }
    let factors = sim.local_mass_factors();
    assert!(factors
        .iter()
        .all(|&f| (1.0 - 1e-9..=4.0 + 1e-9).contains(&f)));
    assert!(factors.iter().any(|&f| f > 2.0));
    assert_true_weights(&sim);
}

/// The masses' weights and the forces that carry the local factors' added
/// ones sum to the disks' true weights, ρ π R² t g (one density for core
/// and talus).
fn assert_true_weights(sim: &Simulation) {
    let engine = sim.engine();
    let p = engine.particles();
    let g = engine.config().gravity.y;
    let weight: f64 = (0..p.len())
        .map(|i| p.mass()[i] * g + p.external_force(i).y)
        .sum();
    let materials = &sim.scene().materials;
    assert_eq!(materials.core.density, materials.talus.density);
    let true_g = g * sim.mass_scaling();
    let true_weight: f64 = p
        .bodies()
        .iter()
        .map(|b| {
            let area = std::f64::consts::PI * b.radius * b.radius;
            materials.core.density * area * sim.scene().thickness() * true_g
        })
        .sum();
    assert!(
        (weight / true_weight - 1.0).abs() < 1e-12,
        "{weight} N against {true_weight} N"
    );
}

#[test]
fn smooth_conduit_walls_keep_the_dome_of_its_reference() {
    // The conduit's walls frictionless (the floor as it was): the piston
    // still delivers the history, and the dome stays within the noise of
    // the scene's frictional walls. Three seeds each.
    let smooth = |s: &mut Scene| s.set("materials.conduit_wall_friction_angle", "0").unwrap();
    let mut scene = quick(1.0);
    smooth(&mut scene);
    let sim = Simulation::new(scene).unwrap();
    let engine = sim.engine();
    let left = engine.walls()[0].vertices.len() - 2;
    assert_eq!(
        engine.segment_material(0, left),
        Some(dome_sim::CONDUIT_WALL)
    );
    assert_eq!(engine.segment_material(1, 0), Some(dome_sim::CONDUIT_WALL));
    assert_eq!(engine.segment_material(0, 0), Some(dome_sim::ROCK));
    assert_eq!(engine.segment_material(1, 1), Some(dome_sim::ROCK));
    let conduit_wall = engine
        .model()
        .law(dome_sim::CORE as usize, dome_sim::CONDUIT_WALL as usize);
    let floor = engine
        .model()
        .law(dome_sim::CORE as usize, dome_sim::ROCK as usize);
    assert_eq!(conduit_wall.friction, 0.0);
    assert!(floor.friction > 0.8);
    assert_eq!(conduit_wall.normal_stiffness, floor.normal_stiffness);
    assert_within_the_noise(&[(
        "conduit walls frictionless",
        seed_means(&smooth),
        seed_means(&|_| {}),
    )]);
    for bad in [-1.0, 90.0, f64::NAN] {
        let mut scene = quick(1.0);
        scene.materials.conduit_wall_friction_angle = Some(bad);
        assert_refused(&scene, "materials.conduit_wall_friction_angle");
    }
}

/// `scene` is refused with an invalid value of `field`.
fn assert_refused(scene: &Scene, field: &str) {
    match scene.validate() {
        Err(SceneError::InvalidValue { field: named, .. }) => assert_eq!(named, field),
        other => panic!("{field}: {other:?}"),
    }
}

/// The known gap: these devices move the quick dome by more than its
/// noise (measured: s = 25 against 6.25, H +15.5 % and R_2D -14.5 %, the
/// steeper dome of docs/speed-accuracy.md; the talus at 1 GPa instead of
/// 3, R_2D +14.0 %, where on SHV's coarse disks it held within 5 %; time
/// compression 2 at s = 6.25, the inertial number of s = 25, H +9.0 % and
/// R_2D -12.3 % over six seeds, 2.9 standard errors, since the step
/// estimate counts the local damping: +7.8 % and -7.3 % before).
#[test]
#[ignore = "known gap: mass scaling, softer talus and time compression move the quick dome past its noise (docs/speed-accuracy.md)"]
fn mass_scaling_softer_talus_and_time_compression_keep_the_dome_of_their_reference() {
    let shipped = seed_means(&|_| {});
    let s_6_25 = seed_means(&conservative_mass);
    let soft_talus = seed_means(&|s| s.set("materials.talus.youngs_modulus", "1e9").unwrap());
    let compressed = seed_means(&|s| {
        conservative_mass(s);
        s.run.time_compression = 2.0;
    });
    assert_within_the_noise(&[
        ("mass scaling, 6.25 to the scene's 25", shipped, s_6_25),
        ("softer talus contacts, E 3 to 1 GPa", soft_talus, shipped),
        ("time compression 2 at s = 6.25", compressed, s_6_25),
    ]);
}

#[test]
fn the_conduit_delivers_the_feed_fill_whatever_the_disk_size() {
    // Rows of whole disks at spacing 2R(1 + spread) across a 30 m conduit:
    // 9 fit at 1.5 m, 4 at 3 m (4 × 6.6 m, where 5 would need 33 m), so a
    // row fills 0.645 of the area the piston sweeps at 1.5 m and 0.573 at
    // 3 m. `particles.feed_fill` speeds the piston up to deliver the asked
    // area instead, with the erupted volume still the history's.
    let spread: f64 = 0.1;
    let fill_of = |n: f64, r: f64| {
        let h = 2.0 * r * (1.0 + spread);
        n * std::f64::consts::PI * r * r * (1.0 + spread * spread / 3.0) / (30.0 * h)
    };
    let at = |radius: f64, feed_fill: Option<f64>| {
        let mut scene = quick(1.0);
        scene.set("particles.radius", &radius.to_string()).unwrap();
        scene.particles.feed_fill = feed_fill;
        Simulation::new(scene).unwrap()
    };
    approx::assert_relative_eq!(
        at(1.5, None).scene().conduit_rows().fill,
        fill_of(9.0, 1.5),
        max_relative = 1e-12
    );
    approx::assert_relative_eq!(
        at(3.0, None).scene().conduit_rows().fill,
        fill_of(4.0, 3.0),
        max_relative = 1e-12
    );
    assert!((at(3.0, None).scene().conduit_rows().fill - 0.573).abs() < 1e-3);
    assert_eq!(at(3.0, None).feed_speedup(), 1.0);

    let area = |sim: &Simulation| -> f64 {
        let p = sim.engine().particles();
        p.bodies()
            .iter()
            .map(|b| std::f64::consts::PI * b.radius * b.radius)
            .sum()
    };
    // The largest row: four disks at R(1 + spread).
    let row = 4.0 * std::f64::consts::PI * (3.0 * (1.0 + spread)).powi(2);
    let mut added = Vec::new();
    for feed_fill in [None, Some(0.8)] {
        let mut sim = at(3.0, feed_fill);
        let fill = feed_fill.unwrap_or_else(|| sim.scene().conduit_rows().fill);
        let before = area(&sim);
        sim.run_until(1800.0, |_, _| true).unwrap();
        let r = sim.records().last().unwrap();
        assert_eq!(r.removed, 0);
        approx::assert_relative_eq!(r.erupted_volume, r.history_volume, max_relative = 1e-3);
        // Whole rows enter, and each row's radii are drawn: within one and
        // a half rows of the asked area.
        let expected = fill * r.history_volume / sim.scene().thickness();
        let got = area(&sim) - before;
        assert!(
            (got - expected).abs() < 1.5 * row,
            "{feed_fill:?}: {got:.0} m² of disks entered, {expected:.0} asked"
        );
        added.push(got);
    }
    // 0.8 against 0.573: about three rows more.
    assert!(added[1] > added[0] + 2.0 * row, "{added:?}");

    let mut scene = quick(1.0);
    for bad in [0.0, -0.1, 0.95, f64::NAN] {
        scene.particles.feed_fill = Some(bad);
        match scene.validate() {
            Err(SceneError::InvalidValue { field, .. }) => assert_eq!(field, "particles.feed_fill"),
            other => panic!("{bad}: {other:?}"),
        }
    }
}

/// The quick scene with its feed waning from 20 to 8 m³/s over the 1,800 s,
/// so that the extrusion's inertial number falls as the run goes on.
fn quick_waning(adaptive: Option<(f64, f64)>) -> Scene {
    let mut scene = quick(1.0);
    scene
        .set(
            "feeding",
            "{ kind = \"linear\", initial = 20.0, slope = -6.667e-3 }",
        )
        .unwrap();
    if let Some((target, max)) = adaptive {
        scene
            .set(
                "run.adaptive_mass_scaling",
                &format!("{{ inertial_number = {target}, max = {max} }}"),
            )
            .unwrap();
    }
    scene
}

#[test]
fn adaptive_mass_scaling_holds_the_inertial_number_and_keeps_the_weights() {
    let fixed = run(quick_waning(None), 1800.0).unwrap();
    // At s = 25 the waning feed takes the inertial number from its first
    // value down to about 0.4 of it; hold the first value throughout.
    let first = fixed.records()[1].inertial_number;
    let last = fixed.records().last().unwrap().inertial_number;
    assert!(last < 0.5 * first, "{first:e} to {last:e}");
    let adaptive = run(quick_waning(Some((first, 1e4))), 1800.0).unwrap();
    // Held within the 5 % band (the peak of the records' phase checks,
    // 2.5 % in the inertial number), by a scaling that grew as the feed
    // waned, each change an event.
    for r in &adaptive.records()[1..] {
        approx::assert_relative_eq!(r.inertial_number, first, max_relative = 0.026);
    }
    let s = adaptive.mass_scaling();
    assert!(s > 4.0 * 25.0, "mass scaling {s} at the end");
    let changes = adaptive
        .events()
        .iter()
        .filter(|(_, e)| e.starts_with("mass scaling"))
        .count();
    assert!(changes >= 5, "{:?}", adaptive.events());
    // The engine's gravity is G / s: the weights are those of the true masses.
    let engine = adaptive.engine();
    let weight: f64 = engine.particles().mass().iter().sum::<f64>() * -engine.config().gravity.y;
    let true_mass: f64 = engine
        .particles()
        .bodies()
        .iter()
        .map(|b| 2500.0 * std::f64::consts::PI * b.radius * b.radius * adaptive.scene().thickness())
        .sum();
    approx::assert_relative_eq!(weight, true_mass * 9.81, max_relative = 1e-9);
    // Fewer steps for the same eruption (the step grows as √s ∝ 1/Q: 0.7
    // of the steps, had the scaling followed the feed continuously rather
    // than at each record and past the 5 % band), the same erupted volume.
    let (a, f) = (
        adaptive.records().last().unwrap(),
        fixed.records().last().unwrap(),
    );
    assert!(
        (a.step as f64) < 0.8 * f.step as f64,
        "{} steps against {}",
        a.step,
        f.step
    );
    approx::assert_relative_eq!(a.erupted_volume, a.history_volume, max_relative = 0.02);
    eprintln!(
        "adaptive: s 25 -> {s:.0}, {} steps against {}; H {:.1} against {:.1} m, R_2D {:.1} against {:.1} m",
        a.step, f.step, a.height, f.height, a.radius_2d, f.radius_2d
    );
}

#[test]
fn adaptive_mass_scaling_stays_within_its_bounds() {
    // A target below the scene's own inertial number: the floor,
    // `run.mass_scaling`, throughout, and nothing changes.
    let below = run(quick_waning(Some((1e-6, 1e4))), 240.0).unwrap();
    approx::assert_relative_eq!(below.mass_scaling(), 25.0, max_relative = 1e-15);
    assert!(below.events().is_empty(), "{:?}", below.events());
    // A target far above it: the ceiling.
    let capped = run(quick_waning(Some((5e-3, 40.0))), 240.0).unwrap();
    approx::assert_relative_eq!(capped.mass_scaling(), 40.0, max_relative = 1e-12);
}

#[test]
fn bad_adaptive_mass_scaling_settings_are_refused_with_their_field() {
    let field = |setting: &str, value: &str| {
        let mut scene = quick(1.0);
        match scene.set(setting, value) {
            Err(SceneError::InvalidValue { field, .. }) => field,
            Err(SceneError::Conflict { field, .. }) => field,
            other => panic!("{setting} = {value}: {other:?}"),
        }
    };
    for bad in ["0", "-1e-4", "nan", "0.5"] {
        assert_eq!(
            field("run.adaptive_mass_scaling.inertial_number", bad),
            "run.adaptive_mass_scaling.inertial_number",
            "{bad}"
        );
    }
    // Below the scene's floor of 25.
    assert_eq!(
        field("run.adaptive_mass_scaling.max", "10"),
        "run.adaptive_mass_scaling.max"
    );
    let mut paper = quick(1.0);
    paper.set("bonds.rheology", "\"paper\"").unwrap();
    match paper.set("run.adaptive_mass_scaling.inertial_number", "1e-3") {
        Err(SceneError::Conflict { field, .. }) => assert_eq!(field, "run.adaptive_mass_scaling"),
        other => panic!("{other:?}"),
    }
}
