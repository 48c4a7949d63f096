//! The acceleration devices and the quasi-static guard (issue 6): time
//! compression plays the history faster with the viscosity rescaled; the
//! guard watches the dome's inertial number.
#![allow(clippy::unwrap_used)]

use dome_sim::{Scene, SceneError, SimError, Simulation};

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
            (r.erupted_volume / r.history_volume - 1.0).abs() < 0.02,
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
    // 32 times faster: the dome's bulk flows at I > 0.1 and the run stops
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
    let mut scene = quick(8.0);
    scene.run.quasi_static.stop = 1.0;
    let sim = run(scene, 1800.0).unwrap();
    let warnings: Vec<_> = sim
        .events()
        .iter()
        .filter(|(_, e)| e.contains("left the quasi-static regime"))
        .collect();
    let above = sim
        .records()
        .iter()
        .filter(|r| r.inertial_number > 0.02)
        .count();
    assert!(
        !warnings.is_empty() && warnings.len() <= above,
        "{warnings:?}"
    );
}
