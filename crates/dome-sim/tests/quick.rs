//! The quick scene end to end: a dome forms over the vent, talus on its
//! surface, the erupted volume follows the history, H and R_2D grow, and
//! the numbers do not depend on the thread count.
#![allow(clippy::unwrap_used)]

use dome_sim::{Record, Scene, Simulation, TALUS};

fn run(seconds: f64) -> Simulation {
    let mut scene = Scene::builtin("quick").unwrap();
    scene.run.duration = seconds;
    let mut sim = Simulation::new(scene).unwrap();
    sim.run_until(seconds, |_, _| true).unwrap();
    sim
}

#[test]
fn the_quick_scene_grows_a_dome_over_the_vent() {
    let sim = run(1800.0);
    let records = sim.records();
    let last = records.last().unwrap();
    assert!(last.height > 10.0, "{last:?}");
    // Over the vent: the two half-widths within a third of each other.
    assert!(
        (last.radius_left - last.radius_right).abs() < 0.34 * last.radius_2d,
        "{last:?}"
    );
    // The piston's volume is the history's, at every output time.
    for r in records.iter().filter(|r| r.time > 0.0) {
        assert!(
            (r.erupted_volume / r.history_volume - 1.0).abs() < 0.02,
            "{r:?}"
        );
    }
    // After the first minutes, H and R_2D grow (a talus avalanche may
    // take back up to 5 %).
    let grown: Vec<&Record> = records.iter().filter(|r| r.time >= 240.0).collect();
    for w in grown.windows(2) {
        assert!(
            w[1].height >= 0.95 * w[0].height,
            "{:?} then {:?}",
            w[0],
            w[1]
        );
        assert!(
            w[1].radius_2d >= 0.95 * w[0].radius_2d,
            "{:?} then {:?}",
            w[0],
            w[1]
        );
    }
    assert!(grown.last().unwrap().height > 2.0 * grown[0].height);
}

#[test]
fn talus_forms_on_the_surface_and_nowhere_deep_inside() {
    let sim = run(1800.0);
    let last = sim.records().last().unwrap();
    assert!(last.talus > 10, "{last:?}");
    assert!(last.core > 10, "{last:?}");
    // Depth of each talus disk below the dome's top surface at its x.
    let bodies = sim.engine().particles().bodies();
    let surface = |x: f64| {
        bodies
            .iter()
            .filter(|b| (b.position.x - x).abs() < b.radius)
            .map(|b| b.position.y + (b.radius * b.radius - (b.position.x - x).powi(2)).sqrt())
            .fold(0.0f64, f64::max)
    };
    // The carapace the rule allows: the solidus pressure is ρ g h at
    // h = 0.4 MPa / (2500 kg/m³ × 9.81 m/s²) = 16.3 m; two disk diameters
    // on top for the granularity of the surface and of the stress.
    let scene = sim.scene();
    let carapace = scene.solidus_pressure().unwrap() / (scene.materials.core.density * 9.81)
        + 4.0 * scene.particles.radius;
    // Measured on this run: within the top 12 m every disk is talus; core
    // starts at 12–15 m and dominates below 21 m. So: no core within half
    // the solidus depth of the surface, and below the carapace bound only
    // talus made early at the vent rim and overridden by the spreading core,
    // lying on the floor under it.
    let mut core_near_surface = Vec::new();
    let mut deep_talus_off_the_floor = Vec::new();
    for b in bodies.iter().filter(|b| b.position.y > 0.0) {
        let depth = surface(b.position.x) - b.position.y;
        if b.material != TALUS && depth < 0.5 * (carapace - 4.0 * scene.particles.radius) {
            core_near_surface.push((b.position.x, b.position.y, depth));
        }
        if b.material == TALUS && depth > carapace && b.position.y > 4.0 * scene.particles.radius {
            deep_talus_off_the_floor.push((b.position.x, b.position.y, depth));
        }
    }
    assert!(
        core_near_surface.is_empty(),
        "core at the surface (x, y, depth): {core_near_surface:?}"
    );
    assert!(
        deep_talus_off_the_floor.is_empty(),
        "talus deep inside (x, y, depth): {deep_talus_off_the_floor:?}"
    );
    // And the conduit keeps its core.
    assert!(bodies
        .iter()
        .filter(|b| b.position.y < 0.0)
        .all(|b| b.material != TALUS));
}

#[test]
fn results_are_identical_on_1_and_2_threads() {
    let go = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let sim = run(300.0);
                (sim.records().to_vec(), sim.checkpoint().unwrap())
            })
    };
    let ((one, one_bytes), (two, two_bytes)) = (go(1), go(2));
    // Checkpoints hold no wall-clock time nor the threads' partition.
    assert!(one_bytes == two_bytes, "the checkpoints differ");
    assert_eq!(one.len(), two.len());
    for (a, b) in one.iter().zip(&two) {
        // NaN τ₀ₐ (no dome yet) compares unequal: compare its bits.
        assert_eq!(a.tau0a.to_bits(), b.tau0a.to_bits());
        assert_eq!(
            (a.height, a.radius_2d, a.step, a.bonds, a.talus),
            (b.height, b.radius_2d, b.step, b.bonds, b.talus)
        );
        assert_eq!(a.kinetic_energy.to_bits(), b.kinetic_energy.to_bits());
    }
}

#[test]
fn magma_injected_after_a_trigger_bonds_with_the_new_strength() {
    let mut scene = Scene::builtin("quick").unwrap();
    scene.bonds.schedule.push(dome_sim::StrengthChange {
        radius_2d_above: None,
        time_after: Some(240.0),
        shear_strength: 4e7,
    });
    let mut sim = Simulation::new(scene).unwrap();
    sim.run_until(600.0, |_, _| true).unwrap();
    assert_eq!(sim.events().len(), 1, "{:?}", sim.events());
    let fired = sim.events()[0].0;
    assert!((240.0..360.0).contains(&fired));
    let strengths: Vec<f64> = sim
        .bonds()
        .bonds()
        .iter()
        .map(|b| b.strength.shear)
        .collect();
    assert!(strengths.contains(&4e5), "the old magma keeps its bonds");
    assert!(
        strengths.contains(&4e7),
        "new magma bonds at 40 MPa: {strengths:?}"
    );
}
