//! The paper's other readings, selectable in the scene: PFC2D's mixing rule
//! for unlike contacts, and PFC2D's unit-thickness ball stress in the phase
//! rule.
#![allow(clippy::unwrap_used)]

use dome_sim::{Mixing, Scene, Simulation, StressReading, CORE, ROCK, TALUS};

#[test]
fn pfc_mixing_puts_the_ball_stiffnesses_in_series_and_takes_the_smaller_friction() {
    let mut scene = Scene::builtin("quick").unwrap();
    let w = scene.thickness();
    let (core_e, talus_e) = (
        scene.materials.core.youngs_modulus,
        scene.materials.talus.youngs_modulus,
    );
    scene.materials.core.friction_angle = 10.0;
    scene.materials.mixing = Mixing::Pfc;
    let sim = Simulation::new(scene.clone()).unwrap();
    let model = sim.engine().model();
    // Each ball k = E w_c; like contacts k = E w_c / 2 (Eq. 9).
    let series = (core_e * w) * (talus_e * w) / (core_e * w + talus_e * w);
    for other in [TALUS, ROCK] {
        let law = model.law(CORE as usize, other as usize);
        approx::assert_relative_eq!(law.normal_stiffness, series, max_relative = 1e-12);
        approx::assert_relative_eq!(law.shear_stiffness, series, max_relative = 1e-12);
        approx::assert_relative_eq!(law.friction, 10f64.to_radians().tan(), max_relative = 1e-12);
    }
    let like = model.law(CORE as usize, CORE as usize);
    approx::assert_relative_eq!(
        like.normal_stiffness,
        0.5 * core_e * w,
        max_relative = 1e-12
    );
    // The default: unlike contacts take the talus's law.
    scene.materials.mixing = Mixing::default();
    let sim = Simulation::new(scene).unwrap();
    let law = sim.engine().model().law(CORE as usize, TALUS as usize);
    approx::assert_relative_eq!(
        law.normal_stiffness,
        0.5 * talus_e * w,
        max_relative = 1e-12
    );
    approx::assert_relative_eq!(law.friction, 42f64.to_radians().tan(), max_relative = 1e-12);
}

fn talus_after(reading: StressReading, solidus: f64, seconds: f64) -> usize {
    let mut scene = Scene::builtin("quick").unwrap();
    scene.phase.stress_reading = reading;
    scene.phase.solidus_pressure = Some(solidus);
    let mut sim = Simulation::new(scene).unwrap();
    sim.run_until(seconds, |_, _| true).unwrap();
    sim.records().last().unwrap().talus
}

#[test]
fn the_unit_thickness_reading_scales_the_rules_stress_by_w_c() {
    let scene = Scene::builtin("quick").unwrap();
    let w = scene.thickness();
    let slab = talus_after(StressReading::Slab, 0.4e6, 600.0);
    let unit = talus_after(StressReading::UnitThickness, 0.4e6, 600.0);
    // Read w_c times higher, the stress reaches 0.4 MPa only near the
    // surface: far fewer disks turn.
    assert!(unit * 3 < slab, "unit {unit}, slab {slab}");
    // It is the slab rule at a solidus w_c times lower (same decisions up
    // to the rounding of a product, which may flip a marginal disk).
    let equivalent = talus_after(StressReading::Slab, 0.4e6 / w, 600.0);
    assert!(
        unit.abs_diff(equivalent) <= 2 + unit / 20,
        "unit {unit}, slab at 0.4 MPa / w_c {equivalent}"
    );
}

/// Run the quick scene with `reading`, and return the overburden (Pa) each
/// disk had at the first output time after it turned to talus.
fn overburden_at_turning(reading: StressReading, seconds: f64) -> Vec<f64> {
    let mut scene = Scene::builtin("quick").unwrap();
    scene.phase.stress_reading = reading;
    scene.run.output_interval = 30.0;
    let mut sim = Simulation::new(scene).unwrap();
    let mut was_talus: Vec<bool> = Vec::new();
    let mut turned = Vec::new();
    sim.run_until(seconds, |sim, _| {
        let p = sim.overburden_pressure().unwrap();
        let bodies = sim.engine().particles().bodies();
        was_talus.resize(bodies.len(), false);
        for (i, b) in bodies.iter().enumerate() {
            if b.material == TALUS && !was_talus[i] {
                was_talus[i] = true;
                turned.push(p[i]);
            }
        }
        true
    })
    .unwrap();
    turned
}

#[test]
fn the_overburden_reading_turns_only_disks_near_the_surface() {
    let solidus = Scene::builtin("quick").unwrap().solidus_pressure().unwrap();
    let turned = overburden_at_turning(StressReading::Overburden, 900.0);
    assert!(turned.len() > 10, "{} turned", turned.len());
    // Within 30 s of turning a disk may have been buried by a few others
    // (an avalanche), not by tens of metres.
    let deepest = turned.iter().copied().fold(0.0, f64::max);
    assert!(
        deepest < 1.5 * solidus,
        "deepest turned at {deepest:.3e} Pa"
    );
}
