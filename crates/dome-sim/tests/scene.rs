//! Scenes: TOML round trip, typed errors for invalid values, a parser that
//! never panics.
#![allow(clippy::unwrap_used)]

use dome_sim::bond::DashpotScheme;
use dome_sim::{Scene, SceneError};
use proptest::prelude::*;

fn quick_text() -> String {
    Scene::builtin("quick").unwrap().to_toml().unwrap()
}

#[test]
fn a_scene_round_trips_through_toml_unchanged() {
    let scene = Scene::builtin("quick").unwrap();
    let again = Scene::from_toml(&scene.to_toml().unwrap()).unwrap();
    assert_eq!(scene, again);
}

/// The quick scene with one `key = value` line replaced.
fn with(key: &str, value: &str) -> Result<Scene, SceneError> {
    let text: String = quick_text()
        .lines()
        .map(|l| {
            if l.trim_start().starts_with(&format!("{key} =")) {
                format!("{key} = {value}")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    Scene::from_toml(&text)
}

fn field_of(e: SceneError) -> &'static str {
    match e {
        SceneError::InvalidValue { field, .. } => field,
        other => panic!("expected an invalid value, got {other:?}"),
    }
}

#[test]
fn invalid_values_name_their_field() {
    assert_eq!(
        field_of(with("radius", "-1.5").unwrap_err()),
        "particles.radius"
    );
    assert_eq!(
        field_of(with("density", "nan").unwrap_err()),
        "materials.core.density"
    );
    assert_eq!(
        field_of(with("time_step_fraction", "1.5").unwrap_err()),
        "run.time_step_fraction"
    );
    assert_eq!(
        field_of(with("floor_half_width", "10.0").unwrap_err()),
        "geometry.floor_half_width"
    );
    assert_eq!(
        field_of(with("mass_scaling", "0.5").unwrap_err()),
        "run.mass_scaling"
    );
    assert_eq!(
        field_of(with("spread", "0.9").unwrap_err()),
        "particles.spread"
    );
}

#[test]
fn a_negative_flow_history_and_an_unknown_field_are_refused() {
    assert!(matches!(
        with("rate", "-20.0").unwrap_err(),
        SceneError::Feeding(_)
    ));
    let text = quick_text().replace("[run]", "[run]\nwarp_speed = 9.0");
    let err = Scene::from_toml(&text).unwrap_err();
    assert!(
        matches!(&err, SceneError::Parse(m) if m.contains("warp_speed")),
        "{err}"
    );
    assert!(matches!(
        Scene::builtin("nope"),
        Err(SceneError::UnknownScene(_))
    ));
}

proptest! {
    #[test]
    fn the_parser_never_panics_on_any_text(text in "\\PC{0,400}") {
        let _ = Scene::from_toml(&text);
    }

    #[test]
    fn the_parser_never_panics_on_a_mutated_scene(cut in 0usize..2000, insert in "[ -~]{0,12}") {
        let base = quick_text();
        let at = cut.min(base.len());
        let at = (0..=at).rev().find(|&i| base.is_char_boundary(i)).unwrap_or(0);
        let text = format!("{}{}{}", &base[..at], insert, &base[at..]);
        let _ = Scene::from_toml(&text);
    }
}

#[test]
fn the_solidus_pressure_can_come_from_a_temperature() {
    let text = quick_text().replace("solidus_pressure = 400000.0", "temperature = 1200.0");
    let scene = Scene::from_toml(&text).unwrap();
    let p = scene.solidus_pressure().unwrap();
    let t = dome_sim::phase::MeltingCurve::SOLIDUS
        .temperature(p)
        .unwrap();
    assert!((t - 1200.0).abs() < 1e-6, "{p} Pa gives {t} K");
    // Both, or a temperature the solidus never reaches there, are refused.
    let both = quick_text().replace(
        "solidus_pressure = 400000.0",
        "solidus_pressure = 400000.0\ntemperature = 1200.0",
    );
    assert_eq!(field_of(Scene::from_toml(&both).unwrap_err()), "phase");
    let cold = quick_text().replace("solidus_pressure = 400000.0", "temperature = 500.0");
    assert_eq!(
        field_of(Scene::from_toml(&cold).unwrap_err()),
        "phase.temperature"
    );
}

#[test]
fn a_strength_change_needs_exactly_one_trigger() {
    let add = |change: &str| {
        quick_text().replace(
            "[particles]",
            &format!("[[bonds.schedule]]\n{change}\n\n[particles]"),
        )
    };
    assert!(Scene::from_toml(&add("radius_2d_above = 105.0\nshear_strength = 4e7")).is_ok());
    assert_eq!(
        field_of(
            Scene::from_toml(&add(
                "radius_2d_above = 105.0\ntime_after = 5.0\nshear_strength = 4e7"
            ))
            .unwrap_err()
        ),
        "bonds.schedule"
    );
    assert_eq!(
        field_of(Scene::from_toml(&add("time_after = 5.0\nshear_strength = -1.0")).unwrap_err()),
        "bonds.schedule.shear_strength"
    );
}

#[test]
fn every_built_in_scene_parses_builds_and_steps() {
    for &name in Scene::BUILTIN {
        let scene = Scene::builtin(name).unwrap();
        assert_eq!(scene.name, name);
        let again = Scene::from_toml(&scene.to_toml().unwrap()).unwrap();
        assert_eq!(scene, again, "{name} round trip");
        let mut sim = dome_sim::Simulation::new(scene).unwrap();
        for _ in 0..20 {
            sim.step().unwrap();
        }
        assert!(sim.erupted_volume() > 0.0, "{name}");
    }
}

/// The coarse SHV scenes are their paper-resolution scenes with larger
/// disks and nothing else: a change to `shv_0.6` must reach its copy.
#[test]
fn the_coarse_shv_scenes_differ_from_theirs_in_the_disk_radius_only() {
    for name in ["shv_0.6", "shv_0.9"] {
        let coarse = Scene::builtin(&format!("{name}_coarse")).unwrap();
        assert_eq!(coarse.particles.radius, 4.5);
        let mut fine = Scene::builtin(name).unwrap();
        fine.name = coarse.name.clone();
        fine.particles.radius = coarse.particles.radius;
        assert_eq!(fine, coarse, "{name}");
    }
}

/// The fast SHV scene is the coarse one with the five settings of the
/// fastest safe setting (docs/speed-accuracy.md) and nothing else, so
/// that it is the `--set`s the measurements there name.
#[test]
fn the_fast_shv_scene_is_the_coarse_one_at_the_fastest_safe_setting() {
    let fast = Scene::builtin("shv_0.6_fast").unwrap();
    let mut coarse = Scene::builtin("shv_0.6_coarse").unwrap();
    assert_ne!(coarse, fast);
    coarse.name = fast.name.clone();
    for (path, value) in [
        ("run.mass_scaling", "1000"),
        ("bonds.dashpots", "implicit"),
        ("materials.talus.youngs_modulus", "1.0e9"),
        ("run.time_step_control", "adaptive"),
        ("run.time_step_fraction", "0.96"),
    ] {
        coarse.set(path, value).unwrap();
    }
    assert_eq!(coarse, fast);
}

/// The adaptive SHV scene is the fast one with the three settings that
/// sessions 22-24 measured (docs/speed-accuracy.md) and nothing else.
#[test]
fn the_adaptive_shv_scene_is_the_fast_one_at_3_m_with_the_fill_and_adaptive_scaling() {
    let adaptive = Scene::builtin("shv_0.6_adaptive").unwrap();
    let mut fast = Scene::builtin("shv_0.6_fast").unwrap();
    fast.name = adaptive.name.clone();
    for (path, value) in [
        ("particles.radius", "3.0"),
        ("particles.feed_fill", "0.6446"),
        ("run.adaptive_mass_scaling.inertial_number", "6e-4"),
    ] {
        fast.set(path, value).unwrap();
    }
    assert_eq!(fast, adaptive);
    // It runs: the scaling starts at its floor and the scene validates.
    let sim = dome_sim::Simulation::new(adaptive).unwrap();
    assert_eq!(sim.mass_scaling(), 1e3);
}

/// Built-in scene `name` is `shv_0.6_adaptive` with `settings` and nothing
/// else, and its first step is `gain` times the adaptive scene's.
fn assert_adaptive_variant(name: &str, settings: &[(&str, &str)], gain: f64) {
    let variant = Scene::builtin(name).unwrap();
    let mut adaptive = Scene::builtin("shv_0.6_adaptive").unwrap();
    let stiff = adaptive.clone();
    adaptive.name = variant.name.clone();
    for (path, value) in settings {
        adaptive.set(path, value).unwrap();
    }
    assert_eq!(adaptive, variant);
    let mut variant = dome_sim::Simulation::new(variant).unwrap();
    let mut stiff = dome_sim::Simulation::new(stiff).unwrap();
    variant.step().unwrap();
    stiff.step().unwrap();
    let ratio = variant.engine().time_step().unwrap() / stiff.engine().time_step().unwrap();
    assert!(
        (ratio / gain - 1.0).abs() < 1e-9,
        "{name}: {ratio} against {gain}"
    );
}

/// The soft SHV scene is the adaptive one with its three stiffnesses
/// halved (session 26, docs/speed-accuracy.md) and nothing else, and its
/// first step is √2 times the adaptive scene's.
#[test]
fn the_soft_shv_scene_is_the_adaptive_one_with_every_stiffness_halved() {
    assert_adaptive_variant(
        "shv_0.6_soft",
        &[
            ("materials.core.youngs_modulus", "0.15e9"),
            ("materials.talus.youngs_modulus", "0.5e9"),
            ("bonds.stiffness", "2.0e7"),
        ],
        2f64.sqrt(),
    );
}

/// The spin SHV scene is the adaptive one with its three stiffnesses at
/// 0.7 and disks four times harder to spin (session 28,
/// docs/speed-accuracy.md) and nothing else; its conduit walls keep the
/// floor's friction. Its first step is `√2/√0.7` times the adaptive
/// scene's: the two devices' gains multiply.
#[test]
fn the_spin_shv_scene_is_the_adaptive_one_at_0_7_stiffness_and_four_times_the_spin_inertia() {
    let spin = Scene::builtin("shv_0.6_spin").unwrap();
    assert_eq!(spin.materials.conduit_wall_friction_angle, None);
    assert_adaptive_variant(
        "shv_0.6_spin",
        &[
            ("materials.core.youngs_modulus", "0.21e9"),
            ("materials.talus.youngs_modulus", "0.7e9"),
            ("bonds.stiffness", "2.8e7"),
            ("run.rotational_inertia_scaling", "4"),
        ],
        2f64.sqrt() / 0.7f64.sqrt(),
    );
}

/// The local-mass SHV scene is the spin one with the disks whose own step
/// is shortest made up to twice as heavy (session 30) and nothing else. At
/// its first setting of the factors (the tenth phase check) its step grows
/// past the spin scene's by most of `√2`, no disk more than twice as heavy.
#[test]
fn the_local_mass_shv_scene_is_the_spin_one_with_disks_up_to_twice_as_heavy() {
    let local = Scene::builtin("shv_0.6_local_mass").unwrap();
    let mut spin = Scene::builtin("shv_0.6_spin").unwrap();
    spin.name = local.name.clone();
    spin.set("run.local_mass_scaling", "2.0").unwrap();
    assert_eq!(spin, local);
    assert_first_local_mass_setting(local, Scene::builtin("shv_0.6_spin").unwrap());
}

/// Runs `local` (local mass scaling 2) and `without` (the same scene
/// without it) to the first setting of the factors, the tenth phase check,
/// and asserts that the step grew by most of `√2` and no more, no disk
/// more than twice as heavy and some exactly twice.
fn assert_first_local_mass_setting(local: Scene, without: Scene) {
    let name = local.name.clone();
    let mut local = dome_sim::Simulation::new(local).unwrap();
    let mut without = dome_sim::Simulation::new(without).unwrap();
    let checks = 10 * without.scene().phase.interval;
    for _ in 0..checks {
        local.step().unwrap();
        without.step().unwrap();
    }
    let ratio = local.engine().time_step().unwrap() / without.engine().time_step().unwrap();
    eprintln!("{name}: local mass scaling 2 at the first setting: {ratio:.4} × the step");
    // The states are the same until this check, and no mass more than
    // doubled. With no contact dashpots and the bonds' implicit (these
    // scenes'), every disk's limit grows with the masses, by exactly √2
    // when all of them double: no limit can grow past √2, nor the step.
    assert!(
        (1.2..=2f64.sqrt() * (1.0 + 1e-12)).contains(&ratio),
        "{name}: {ratio}"
    );
    let factors = local.local_mass_factors();
    assert!(factors.iter().all(|&f| f <= 2.0 + 1e-9), "{factors:?}");
    assert!(factors.iter().any(|&f| (f - 2.0).abs() < 1e-9));
}

#[test]
fn four_times_the_spin_inertia_takes_root_two_times_the_soft_shv_scenes_first_step() {
    let solid = Scene::builtin("shv_0.6_soft").unwrap();
    let mut spin = solid.clone();
    spin.set("run.rotational_inertia_scaling", "4").unwrap();
    let mut spin = dome_sim::Simulation::new(spin).unwrap();
    let mut solid = dome_sim::Simulation::new(solid).unwrap();
    spin.step().unwrap();
    solid.step().unwrap();
    let inertia = |sim: &dome_sim::Simulation| {
        let p = sim.engine().particles();
        p.inertia(0) / (0.5 * p.mass()[0] * p.radius(0).powi(2))
    };
    assert!((inertia(&spin) - 4.0).abs() < 1e-12);
    assert!((inertia(&solid) - 1.0).abs() < 1e-12);
    // The conduit full of bonded core: the contacts' and bonds' shear with
    // the spins sets the first step, which grows by √2.
    let ratio = spin.engine().time_step().unwrap() / solid.engine().time_step().unwrap();
    assert!((ratio / 2f64.sqrt() - 1.0).abs() < 1e-9, "{ratio}");
}

#[test]
fn one_setting_changes_by_its_path_and_bad_ones_leave_the_scene_as_it_was() {
    let original = Scene::builtin("shv_0.6").unwrap();
    let mut scene = original.clone();
    // An integer where the scene holds a float, a nested value, and an
    // optional table that the scene does not have yet.
    scene.set("particles.radius", "4").unwrap();
    scene.set("run.mass_scaling", "1e3").unwrap();
    scene.set("run.sleep.checks", "20").unwrap();
    assert_eq!(scene.particles.radius, 4.0);
    assert_eq!(scene.run.mass_scaling, 1e3);
    let sleep = scene.run.sleep.unwrap();
    assert_eq!(sleep.checks, 20);
    // The rest of the optional table takes its defaults.
    assert_eq!(sleep.speed_ratio, dome_sim::Sleep::default().speed_ratio);
    let mut expected = original.clone();
    expected.particles.radius = 4.0;
    expected.run.mass_scaling = 1e3;
    expected.run.sleep = Some(sleep);
    assert_eq!(scene, expected, "only the three settings changed");

    let before = scene.clone();
    // Out of range: the scene's own check names the field.
    match scene.set("particles.radius", "-1") {
        Err(SceneError::InvalidValue { field, value, .. }) => {
            assert_eq!((field, value), ("particles.radius", -1.0))
        }
        other => panic!("{other:?}"),
    }
    // A disk wider than the conduit.
    match scene.set("particles.radius", "20") {
        Err(SceneError::InvalidValue { field, .. }) => assert_eq!(field, "particles.radius"),
        other => panic!("{other:?}"),
    }
    // A typo is an unknown field, not a silent new key.
    match scene.set("particles.radus", "2") {
        Err(SceneError::Parse(message)) => assert!(message.contains("radus"), "{message}"),
        other => panic!("{other:?}"),
    }
    // A path through a value, an empty path, a string for a number.
    for (path, value) in [
        ("particles.radius.x", "1"),
        ("", "1"),
        ("particles.", "1"),
        ("run.duration", "long"),
    ] {
        assert!(scene.set(path, value).is_err(), "{path} = {value}");
    }
    assert_eq!(scene, before, "refused settings changed the scene");
}

/// The bonds' tensile ratio and forming gap reach the bond law, and values
/// out of range are refused with their field.
#[test]
fn the_bonds_tensile_ratio_and_forming_gap_reach_the_bonds() {
    let mut scene = Scene::builtin("quick").unwrap();
    scene.set("bonds.tensile_ratio", "10").unwrap();
    scene.set("bonds.reach_ratio", "1.0").unwrap();
    scene.set("bonds.form_gap_ratio", "0.3").unwrap();
    let sim = dome_sim::Simulation::new(scene.clone()).unwrap();
    let law = sim.bonds().law();
    assert_eq!(law.tensile_strength, 10.0 * scene.bonds.shear_strength);
    assert_eq!(law.reach_ratio, 1.0);
    assert_eq!(sim.bonds().reforming().max_gap_ratio, 0.3);
    let strengths = sim.bonds().bonds().iter().map(|b| b.strength);
    assert!(strengths
        .into_iter()
        .all(|s| s.tensile == 10.0 * s.shear && s.shear == scene.bonds.shear_strength));
    // Bonds formed across gaps up to 0.3 R only, not the full reach.
    let bodies = sim.engine().particles().bodies();
    for b in sim.bonds().bonds() {
        let (p, q) = (&bodies[b.i as usize], &bodies[b.j as usize]);
        let gap = (q.position - p.position).length() - p.radius - q.radius;
        assert!(gap <= 0.3 * p.radius.min(q.radius) + 1e-12, "gap {gap}");
    }
    let field = |key: &str, value: &str| {
        let mut s = Scene::builtin("quick").unwrap();
        field_of(s.set(key, value).unwrap_err())
    };
    assert_eq!(field("bonds.tensile_ratio", "0"), "bonds.tensile_ratio");
    // The dashpot scheme reaches the bond set; an unknown one is refused.
    let mut implicit = Scene::builtin("quick").unwrap();
    assert_eq!(implicit.bonds.dashpots, DashpotScheme::Explicit);
    implicit.set("bonds.dashpots", "implicit").unwrap();
    let sim = dome_sim::Simulation::new(implicit).unwrap();
    assert_eq!(sim.bonds().dashpots(), DashpotScheme::Implicit);
    assert!(Scene::builtin("quick")
        .unwrap()
        .set("bonds.dashpots", "sideways")
        .is_err());
    assert_eq!(field("bonds.form_gap_ratio", "0.5"), "bonds.form_gap_ratio");
    assert_eq!(
        field("bonds.form_gap_ratio", "-0.1"),
        "bonds.form_gap_ratio"
    );
}

#[test]
fn a_materials_restitution_reaches_its_contacts() {
    use dome_sim::contact::Dashpot;
    use dome_sim::{CORE, ROCK, TALUS};
    let law = |sim: &dome_sim::Simulation, a: u16, b: u16| {
        sim.engine()
            .model()
            .law(a as usize, b as usize)
            .normal_dashpot
    };
    // None by default, as the paper's model.
    let plain = dome_sim::Simulation::new(Scene::builtin("quick").unwrap()).unwrap();
    for (a, b) in [(CORE, CORE), (TALUS, TALUS), (TALUS, ROCK), (CORE, TALUS)] {
        assert_eq!(law(&plain, a, b), Dashpot::None);
    }
    let mut scene = Scene::builtin("quick").unwrap();
    scene.set("materials.talus.restitution", "0.5").unwrap();
    assert_eq!(Scene::from_toml(&scene.to_toml().unwrap()).unwrap(), scene);
    let sim = dome_sim::Simulation::new(scene.clone()).unwrap();
    assert_eq!(law(&sim, TALUS, TALUS), Dashpot::Restitution(0.5));
    // The floor is rock with the talus's law, and so are unlike contacts.
    assert_eq!(law(&sim, TALUS, ROCK), Dashpot::Restitution(0.5));
    assert_eq!(law(&sim, CORE, TALUS), Dashpot::Restitution(0.5));
    assert_eq!(law(&sim, CORE, CORE), Dashpot::None);
    // PFC mixing keeps the talus's dashpot for unlike contacts too.
    scene.set("materials.mixing", "pfc").unwrap();
    scene.set("materials.core.restitution", "0.8").unwrap();
    let sim = dome_sim::Simulation::new(scene).unwrap();
    assert_eq!(law(&sim, CORE, CORE), Dashpot::Restitution(0.8));
    assert_eq!(law(&sim, CORE, TALUS), Dashpot::Restitution(0.5));
    // Out of (0, 1]: refused, naming the field.
    for bad in ["0", "1.5", "nan", "-0.2"] {
        let mut s = Scene::builtin("quick").unwrap();
        assert_eq!(
            field_of(s.set("materials.talus.restitution", bad).unwrap_err()),
            "materials.talus.restitution",
            "{bad}"
        );
    }
}

/// The Fig. 10 local-mass scene is `fig10_tau0.6` at a mass scaling of 300
/// with the SHV default's devices (session 35) and nothing else. Its
/// extrusion starts under the quasi-static guard's warning, where the
/// shipped s = 10⁴ starts past it; at its first setting of the local
/// factors (the tenth phase check) its step grows past the same scene's
/// without them by most of √2 and no more, no disk more than twice as
/// heavy.
#[test]
fn the_local_mass_fig10_scene_is_fig10_at_s_300_with_the_shv_defaults_devices() {
    let local = Scene::builtin("fig10_tau0.6_local_mass").unwrap();
    let shipped = Scene::builtin("fig10_tau0.6").unwrap();
    let mut stacked = shipped.clone();
    stacked.name = local.name.clone();
    for (path, value) in [
        ("run.mass_scaling", "300.0"),
        ("bonds.dashpots", "implicit"),
        ("run.time_step_control", "adaptive"),
        ("run.time_step_fraction", "0.96"),
        ("run.rotational_inertia_scaling", "4.0"),
        ("run.local_mass_scaling", "2.0"),
    ] {
        stacked.set(path, value).unwrap();
    }
    assert_eq!(stacked, local);

    let warn = local.run.quasi_static.warn;
    let mut without = local.clone();
    without.set("run.local_mass_scaling", "1.0").unwrap();
    let at_start = |scene: &Scene| {
        dome_sim::Simulation::new(scene.clone())
            .unwrap()
            .inertial_number()
    };
    assert!(at_start(&local) < warn, "{}", at_start(&local));
    assert!(at_start(&shipped) > warn, "{}", at_start(&shipped));
    assert_first_local_mass_setting(local, without);
}
