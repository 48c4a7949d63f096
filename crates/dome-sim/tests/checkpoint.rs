//! Checkpoints: resuming gives bit-identical results to an uninterrupted
//! run; a damaged checkpoint is refused, never half-loaded.
#![allow(clippy::unwrap_used)]

use dome_sim::{Region, RegionMaterial, Scene, SimError, Simulation, Sleep};

fn quick() -> Simulation {
    Simulation::new(Scene::builtin("quick").unwrap()).unwrap()
}

/// The quick dome between two talus aprons that fall asleep (`run.sleep`).
fn quick_with_sleepers() -> Simulation {
    let mut scene = Scene::builtin("quick").unwrap();
    scene.regions = [[-145.0, 0.0, -85.0, 12.0], [85.0, 0.0, 145.0, 12.0]]
        .map(|r| Region {
            material: RegionMaterial::Talus,
            rectangle: Some(r),
            polygon: None,
        })
        .to_vec();
    scene.run.sleep = Some(Sleep::default());
    Simulation::new(scene).unwrap()
}

/// Every bit of the state that the physics carries.
fn state(sim: &Simulation) -> Vec<u64> {
    let mut bits = vec![sim.engine().steps(), sim.time().to_bits()];
    for b in sim.engine().particles().bodies() {
        bits.extend([
            b.position.x.to_bits(),
            b.position.y.to_bits(),
            b.velocity.x.to_bits(),
            b.velocity.y.to_bits(),
            b.angular_velocity.to_bits(),
            b.material as u64,
            b.asleep as u64,
        ]);
    }
    for b in sim.bonds().bonds() {
        bits.extend([
            ((b.i as u64) << 32) | b.j as u64,
            b.normal_force.to_bits(),
            b.shear_force.to_bits(),
            b.moment.to_bits(),
        ]);
    }
    bits
}

/// Run `make()` to 600 s straight, and to 250 s, checkpoint, resume, then
/// to 600 s: the states must agree in every bit.
fn resume_matches(make: fn() -> Simulation, tag: &str) {
    let mut straight = make();
    straight.run_until(600.0, |_, _| true).unwrap();

    let mut first = make();
    first.run_until(250.0, |_, _| true).unwrap();
    let dir =
        std::env::temp_dir().join(format!("dome-sim-checkpoint-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("quick.ckpt");
    first.save_checkpoint(&path).unwrap();
    let sleeping = first.engine().particles().sleeping();
    drop(first);
    let mut resumed = Simulation::load_checkpoint(&path).unwrap();
    assert_eq!(resumed.engine().particles().sleeping(), sleeping);
    // Steps land on the same times: run the same number as the straight run.
    while resumed.engine().steps() < straight.engine().steps() {
        resumed.step().unwrap();
    }
    assert_eq!(state(&resumed), state(&straight));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The quick dome with implicit dashpots and the adaptive step: the step
/// in use and the dashpot scheme are state.
fn quick_implicit_adaptive() -> Simulation {
    let mut scene = Scene::builtin("quick").unwrap();
    scene.set("bonds.dashpots", "implicit").unwrap();
    scene.set("run.time_step_control", "adaptive").unwrap();
    Simulation::new(scene).unwrap()
}

#[test]
fn a_resumed_run_with_implicit_dashpots_and_an_adaptive_step_is_bit_identical() {
    resume_matches(quick_implicit_adaptive, "implicit");
}

/// The quick dome with local mass scaling: the disks' mass factors live in
/// their masses and the external forces that carry the added weight.
fn quick_local_mass() -> Simulation {
    let mut scene = Scene::builtin("quick").unwrap();
    scene.set("run.time_step_control", "adaptive").unwrap();
    scene.set("run.local_mass_scaling", "2.0").unwrap();
    Simulation::new(scene).unwrap()
}

#[test]
fn a_resumed_run_with_local_mass_scaling_is_bit_identical() {
    let mut probe = quick_local_mass();
    probe.run_until(250.0, |_, _| true).unwrap();
    let heavier = probe
        .local_mass_factors()
        .iter()
        .filter(|&&f| f > 1.0 + 1e-9)
        .count();
    assert!(heavier > 10, "{heavier} disks heavier");
    resume_matches(quick_local_mass, "local-mass");
}

#[test]
fn a_resumed_run_is_bit_identical_to_an_uninterrupted_one() {
    resume_matches(quick, "plain");
}

#[test]
fn a_resumed_run_with_sleepers_is_bit_identical_to_an_uninterrupted_one() {
    // Sleepers keep the contact forces last computed for them: those are
    // state, and must come through the checkpoint.
    let mut probe = quick_with_sleepers();
    probe.run_until(250.0, |_, _| true).unwrap();
    assert!(probe.engine().particles().sleeping() > 10);
    resume_matches(quick_with_sleepers, "sleep");
}

#[test]
fn a_damaged_checkpoint_is_refused() {
    let mut sim = quick();
    sim.run_until(60.0, |_, _| true).unwrap();
    let bytes = sim.checkpoint().unwrap();
    for cut in [0, 7, 20, bytes.len() / 2, bytes.len() - 1] {
        assert!(
            matches!(
                Simulation::resume(&bytes[..cut]),
                Err(SimError::Checkpoint(_))
            ),
            "cut at {cut}"
        );
    }
    let mut padded = bytes.clone();
    padded.push(0);
    assert!(matches!(
        Simulation::resume(&padded),
        Err(SimError::Checkpoint(_))
    ));
    let mut wrong = bytes.clone();
    wrong[0] ^= 0xff;
    assert!(matches!(
        Simulation::resume(&wrong),
        Err(SimError::Checkpoint(_))
    ));
    // The header's length is right but the payload is garbage.
    let mut garbage = bytes.clone();
    for b in garbage[20..].iter_mut() {
        *b = 0xff;
    }
    assert!(Simulation::resume(&garbage).is_err());
    assert!(Simulation::resume(&bytes).is_ok());
}

/// The adaptive mass scaling is kept in the engine's gravity: a run resumed
/// after some changes of it, and going through more, matches the
/// uninterrupted one in every bit (record times, masses of the disks that
/// enter after the resume, steps).
#[test]
fn a_resumed_run_with_an_adaptive_mass_scaling_is_bit_identical() {
    let make = || {
        let mut scene = Scene::builtin("quick").unwrap();
        scene
            .set(
                "feeding",
                "{ kind = \"linear\", initial = 20.0, slope = -6.667e-3 }",
            )
            .unwrap();
        scene
            .set("run.adaptive_mass_scaling.inertial_number", "1e-3")
            .unwrap();
        Simulation::new(scene).unwrap()
    };
    let mut straight = make();
    straight.run_until(600.0, |_, _| true).unwrap();
    // Checkpointed at a record, as `cargo xtask run` does.
    let mut first = make();
    let mut bytes = Vec::new();
    first
        .run_until(600.0, |sim, r| {
            if r.time < 240.0 {
                return true;
            }
            bytes = sim.checkpoint().unwrap();
            false
        })
        .unwrap();
    let changes = |sim: &Simulation| sim.events().len();
    assert!(changes(&first) >= 2, "{:?}", first.events());
    drop(first);
    let mut resumed = Simulation::resume(&bytes).unwrap();
    resumed.run_until(600.0, |_, _| true).unwrap();
    assert!(changes(&resumed) > 3, "{:?}", resumed.events());
    assert_eq!(resumed.events(), straight.events());
    assert_eq!(
        resumed.mass_scaling().to_bits(),
        straight.mass_scaling().to_bits()
    );
    assert_eq!(state(&resumed), state(&straight));
    let masses = |sim: &Simulation| -> Vec<u64> {
        sim.engine()
            .particles()
            .mass()
            .iter()
            .map(|m| m.to_bits())
            .collect()
    };
    assert_eq!(masses(&resumed), masses(&straight));
}

/// A run stopped at its duration and then run on takes the same steps as
/// one run in one go: only the record times differ (the stopped run
/// records at its duration, and records fall an output interval after the
/// last one). With the adaptive mass scaling or a schedule, which act at
/// records, the two part (docs/speed-accuracy.md, "A run stopped at its
/// duration and run on is not the run that went on").
#[test]
fn a_run_stopped_at_its_duration_and_run_on_steps_as_one_run_in_one_go() {
    let mut straight = quick();
    straight.run_until(600.0, |_, _| true).unwrap();
    let mut extended = quick();
    extended.run_until(250.0, |_, _| true).unwrap();
    let stop = extended.records().last().unwrap().time;
    assert!(straight.records().iter().all(|r| r.time != stop));
    extended.run_until(600.0, |_, _| true).unwrap();
    while extended.engine().steps() < straight.engine().steps() {
        extended.step().unwrap();
    }
    assert_eq!(state(&extended), state(&straight));
}
