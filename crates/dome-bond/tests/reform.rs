//! Bonds between core particles re-form after they break; talus carries
//! none; strengths follow the magma a particle was injected with; results
//! do not depend on the thread count.
#![allow(clippy::unwrap_used)]

use dome_bond::rheometer::{holding_law, rate_law, Confinement, ShearCell};
use dome_bond::{BondLaw, BondSet, BondStrength, Reforming, Rheology};
use dome_contact::glam::DVec2;
use dome_contact::{
    ContactLaw, ContactModel, Engine, EngineConfig, Fixity, ParticleSpec, TimeStep,
};

const CORE: u16 = 0;
const TALUS: u16 = 1;

fn engine() -> Engine {
    let config = EngineConfig {
        gravity: DVec2::ZERO,
        local_damping: 0.0,
        time_step: TimeStep::Unchecked(1e-3),
        ..EngineConfig::default()
    };
    Engine::new(config, ContactModel::new(2, ContactLaw::default()).unwrap()).unwrap()
}

fn core_law() -> BondLaw {
    BondLaw {
        radius_multiplier: 1.0,
        normal_stiffness: 1e9,
        shear_stiffness: 1e9,
        tensile_strength: 4e5,
        shear_strength: 4e5,
        rheology: Rheology::Rate { viscosity: 1e6 },
        viscous_length: 4.0,
        reach_ratio: 0.1,
    }
}

const EVERY_STEP: Reforming = Reforming {
    interval: 1,
    max_gap_ratio: 0.05,
};

/// A row of `n` touching unit disks of `material`, the first at the origin.
fn row(engine: &mut Engine, n: usize, material: u16) {
    for k in 0..n {
        engine
            .add_particle(
                ParticleSpec::new(DVec2::new(2.0 * k as f64, 0.0), 1.0, 2500.0)
                    .with_material(material),
            )
            .unwrap();
    }
}

#[test]
fn a_talus_sample_forms_no_bonds() {
    let mut e = engine();
    row(&mut e, 10, TALUS);
    let mut bonds = BondSet::new(core_law(), 1.0, CORE, EVERY_STEP).unwrap();
    assert_eq!(bonds.bond_neighbours(&mut e, 0.05).unwrap(), 0);
    for _ in 0..50 {
        e.step_with(&mut bonds).unwrap();
    }
    assert!(bonds.is_empty());
    assert_eq!(bonds.stats().formed, 0);
}

#[test]
fn a_particle_that_turns_to_talus_loses_its_bonds() {
    let mut e = engine();
    row(&mut e, 3, CORE);
    let mut bonds = BondSet::new(core_law(), 1.0, CORE, EVERY_STEP).unwrap();
    assert_eq!(bonds.bond_neighbours(&mut e, 0.0).unwrap(), 2);
    e.set_material(1, TALUS).unwrap();
    e.step_with(&mut bonds).unwrap();
    assert!(bonds.is_empty(), "{:?}", bonds.bonds());
    assert_eq!(bonds.stats().dissolved, 2);
    // Core–talus contacts are plain contacts: nothing re-forms.
    for _ in 0..20 {
        e.step_with(&mut bonds).unwrap();
    }
    assert!(bonds.is_empty());
}

#[test]
fn a_bond_that_parted_re_forms_stress_free_when_the_disks_meet_again() {
    let mut e = engine();
    let fixed = Fixity {
        translation: true,
        rotation: true,
    };
    e.add_particle(ParticleSpec::new(DVec2::ZERO, 1.0, 2500.0).with_fixity(fixed))
        .unwrap();
    e.add_particle(ParticleSpec::new(DVec2::new(2.0, 0.0), 1.0, 2500.0).with_fixity(fixed))
        .unwrap();
    let mut bonds = BondSet::new(core_law(), 1.0, CORE, EVERY_STEP).unwrap();
    bonds.bond_neighbours(&mut e, 0.0).unwrap();
    // Pull apart at 1 m/s: the bond yields in tension, then lets go past the
    // reach (gap 0.1 m), at step 101.
    e.particles_mut()
        .set_velocity(1, DVec2::new(1.0, 0.0))
        .unwrap();
    let mut parted = None;
    for k in 1..=200 {
        e.step_with(&mut bonds).unwrap();
        if bonds.is_empty() {
            parted = Some(k);
            break;
        }
        // Yielded in tension: never more than σ̄c A.
        assert!(-bonds.bonds()[0].normal_force <= 4e5 * 2.0 * (1.0 + 1e-12));
    }
    let parted = parted.unwrap();
    assert!((100..=102).contains(&parted), "parted at step {parted}");
    assert_eq!(bonds.stats().broken_tension, 1);
    // Back: it re-forms once the gap is within 5 % of the radius.
    e.particles_mut()
        .set_velocity(1, DVec2::new(-1.0, 0.0))
        .unwrap();
    let mut gap_at_reform = None;
    for _ in 0..200 {
        e.step_with(&mut bonds).unwrap();
        if !bonds.is_empty() {
            let p = e.particles();
            gap_at_reform = Some((p.position(1) - p.position(0)).length() - 2.0);
            break;
        }
    }
    let gap = gap_at_reform.unwrap();
    // Formed in the step's hook, at the gap before that step's drift.
    assert!(gap <= 0.05 && gap > 0.05 - 2.0 * 1e-3, "gap {gap}");
    let b = bonds.bonds()[0];
    assert_eq!(bonds.stats().formed, 2);
    assert_eq!((b.shear_force, b.moment), (0.0, 0.0));
    // One step of approach since it formed, nothing more.
    assert!(
        (b.normal_force - 1e9 * 2.0 * 1.0 * 1e-3).abs() < 1e-3,
        "{}",
        b.normal_force
    );
}

#[test]
fn magma_injected_after_a_trigger_bonds_with_the_new_strength() {
    let mut e = engine();
    row(&mut e, 2, CORE);
    let mut bonds = BondSet::new(core_law(), 1.0, CORE, EVERY_STEP).unwrap();
    bonds.bond_neighbours(&mut e, 0.0).unwrap();
    e.step_with(&mut bonds).unwrap();
    // The Pelean trigger: τ_max from 0.4 to 40 MPa for new magma.
    let strong = BondStrength {
        tensile: 4e7,
        shear: 4e7,
    };
    bonds.set_injection_strength(strong).unwrap();
    for k in 2..4 {
        e.add_particle(ParticleSpec::new(
            DVec2::new(2.0 * k as f64, 0.0),
            1.0,
            2500.0,
        ))
        .unwrap();
    }
    e.step_with(&mut bonds).unwrap();
    let strength = |i: u32, j: u32| {
        bonds
            .bonds()
            .iter()
            .find(|b| (b.i, b.j) == (i, j))
            .unwrap()
            .strength
    };
    assert_eq!(strength(0, 1).shear, 4e5, "old bonds keep theirs");
    assert_eq!(strength(1, 2).shear, 4e5, "old–new: the weaker magma");
    assert_eq!(strength(2, 3), strong, "new–new: the new magma");
    assert!(bonds
        .set_injection_strength(BondStrength {
            tensile: -1.0,
            shear: 1.0
        })
        .is_err());
    assert!(bonds.set_particle_strength(99, strong).is_err());
}

#[test]
fn removing_particles_keeps_the_other_bonds() {
    let mut e = engine();
    row(&mut e, 5, CORE);
    let mut bonds = BondSet::new(core_law(), 1.0, CORE, Reforming::NEVER).unwrap();
    assert_eq!(bonds.bond_neighbours(&mut e, 0.0).unwrap(), 4);
    let keep: Vec<bool> = (0..5).map(|i| i != 2).collect();
    e.remove_particles(|i, _| !keep[i]);
    bonds.retain_particles(&keep);
    let pairs: Vec<(u32, u32)> = bonds.bonds().iter().map(|b| (b.i, b.j)).collect();
    assert_eq!(pairs, vec![(0, 1), (2, 3)]);
    e.step_with(&mut bonds).unwrap();
    assert_eq!(bonds.len(), 2);
}

/// A short, small shear cell in the rate mode.
fn small_cell() -> ShearCell {
    let mut cell = ShearCell::paper_core(rate_law(4e5, 1e9, 1.5));
    cell.rows = 7;
    cell.columns = 24;
    cell.inertial_number = 0.02;
    cell.settle_strain = 0.5;
    cell.measure_strain = 1.0;
    cell
}

#[test]
fn a_sheared_core_keeps_its_bonds_near_a_steady_count() {
    let point = small_cell().shear(1e-3).unwrap();
    let h = &point.bond_history;
    assert!(h.len() >= 100);
    let quarter = h.len() / 4;
    let mean = |s: &[usize]| s.iter().sum::<usize>() as f64 / s.len() as f64;
    let (first, last) = (mean(&h[..quarter]), mean(&h[h.len() - quarter..]));
    assert!(
        last > 0.6 * point.initial_bonds as f64,
        "{last} of {}",
        point.initial_bonds
    );
    assert!(
        (last / first - 1.0).abs() < 0.1,
        "first quarter {first}, last {last}"
    );
}

#[test]
fn bonded_shear_is_bit_identical_on_1_and_2_threads() {
    let mut cell = small_cell();
    cell.settle_strain = 0.1;
    cell.measure_strain = 0.1;
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| cell.shear(4e-3).unwrap())
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one, two);
}

/// At a fixed gap the sheared block dilates against the walls, and a
/// longer block (whose free ends let less of it escape) holds back more:
/// the cell measures a confinement of its own making, not a Bingham
/// fluid's stress (docs/bonds.md).
#[test]
fn a_longer_fixed_gap_cell_builds_a_larger_normal_stress() {
    let normal = |columns| {
        let mut cell = small_cell();
        cell.columns = columns;
        cell.shear(1e-3).unwrap().normal_stress
    };
    let (short, long) = (normal(24), normal(72));
    assert!(
        long > 2.0 * short,
        "24 columns {short} Pa, 72 columns {long} Pa"
    );
}

/// The small cell, periodic in x, its top wall held at `normal_stress` (Pa).
fn periodic_cell(normal_stress: f64) -> ShearCell {
    ShearCell {
        confinement: Confinement::Periodic { normal_stress },
        ..small_cell()
    }
}

/// The plate across the gap settles on its load: the block's normal stress
/// on the walls is the set one, whatever the block's dilation.
#[test]
fn a_periodic_cell_holds_its_top_wall_at_the_set_normal_stress() {
    for normal_stress in [1e5, 1.2e6] {
        let point = periodic_cell(normal_stress).shear(1e-4).unwrap();
        let error = point.normal_stress / normal_stress - 1.0;
        assert!(
            error.abs() < 0.05,
            "{normal_stress} Pa: measured {}",
            point.normal_stress
        );
    }
}

/// At a set normal stress, with no ends to escape by, the sheared core's
/// strength grows with the normal stress: a cohesive granular material,
/// not a Bingham fluid, whose yield stress would not move (bond
/// τ̄c = 0.4 MPa; docs/bonds.md). The rate is the slowest of the sweep
/// (bond Bingham number 10).
#[test]
fn at_a_set_normal_stress_the_sheared_core_is_stronger_the_higher_the_stress() {
    let shear = |normal_stress| {
        periodic_cell(normal_stress)
            .shear(4e-5)
            .unwrap()
            .shear_stress
    };
    let (low, high) = (shear(1e5), shear(1.2e6));
    assert!(high > 2.0 * low, "0.1 MPa: {low} Pa, 1.2 MPa: {high} Pa");
}

/// The rate mode in the rheometer cell, bond values τ̄c = 0.4 MPa and
/// η̄ = 10⁹ Pa s, over bond Bingham numbers 10 to 0.1: the bulk yields at a
/// stress of the order of the bond strength and its stress grows with the
/// rate. (What the cell gives: τ₀ = 0.54–0.67 τ̄c, η = 0.08–0.14 η̄ over
/// three seeds; docs/bonds.md.)
#[test]
fn the_rate_mode_cell_is_a_yield_stress_fluid_whose_stress_grows_with_rate() {
    let (tau, eta) = (4e5, 1e9);
    let cell = ShearCell::paper_core(rate_law(tau, eta, 1.5));
    let (pairs, fit) = sweep_and_fit(&cell, tau, eta, 3);
    assert!(
        fit.yield_stress > 0.3 * tau && fit.yield_stress < tau,
        "{fit:?}"
    );
    assert!(fit.viscosity > 0.03 * eta && fit.viscosity < eta, "{fit:?}");
    assert!(pairs[2].1 > 2.0 * pairs[0].1, "{pairs:?}");
}

/// The default cell (9 × 48), periodic at σ_n = 0.1 MPa, with a core that
/// holds together calibrated for a bulk τ₀ (Pa) and η (Pa s), on `seed`.
fn holding_cell(tau0: f64, eta: f64, seed: u64) -> ShearCell {
    ShearCell {
        confinement: Confinement::Periodic { normal_stress: 1e5 },
        seed,
        ..ShearCell::paper_core(holding_law(tau0, eta, 1.5))
    }
}

/// The acceptance test for the rate mode: a prescribed
/// τ₀ = 0.4 MPa and η = 10⁹ Pa s over B = 10 … 0.1 come back within 15 %.
/// From a core that holds together (bonds reaching a full radius, tensile
/// strength 10 τ̄c; with the paper's short reach the core is granular, as
/// the test above shows), in the periodic cell at σ_n = 0.1 MPa, on seed
/// 11: the calibration was made on seed 7. Measured: τ₀ +3.3 %, η +0.5 %,
/// largest residual 4.6 % (docs/bonds.md).
#[test]
fn a_core_that_holds_together_reproduces_a_prescribed_bingham_law_within_15_percent() {
    let (tau, eta) = (4e5, 1e9);
    let (_, fit) = sweep_and_fit(&holding_cell(tau, eta, 11), tau, eta, 5);
    assert!((fit.yield_stress / tau - 1.0).abs() < 0.15, "{fit:?}");
    assert!((fit.viscosity / eta - 1.0).abs() < 0.15, "{fit:?}");
}

/// The same core under a held shear stress: at 0.75 τ₀ it creeps more
/// than 100× slower than at 1.25 τ₀ (measured: 1.2 × 10⁻¹⁰ against
/// 1.1 × 10⁻⁷ s⁻¹), and at 2 τ₀ it flows at the Bingham rate
/// `(τ − τ₀)/η` within 25 % (measured −10 %).
#[test]
fn the_held_together_core_creeps_below_its_yield_stress_and_flows_as_bingham_above() {
    let (tau, eta) = (4e5, 1e9);
    let cell = holding_cell(tau, eta, 7);
    let creep = |stress| cell.creep(stress, 1e-4, 1.0).unwrap();
    let (below, above) = (creep(0.75 * tau), creep(1.25 * tau));
    assert!(above > 100.0 * below.abs(), "below {below}, above {above}");
    let bingham = tau / eta;
    let flow = creep(2.0 * tau);
    assert!(
        (flow / bingham - 1.0).abs() < 0.25,
        "{flow} against {bingham}"
    );
}

/// Stress held on the wall of the freshly bonded cell (bond τ̄c = 0.4 MPa):
/// at 1.0 MPa it does not flow (creep below 10⁻⁶ s⁻¹, i.e. noise), at
/// 1.5 MPa it flows at more than 100× that. The static yield of the intact
/// network lies between, 2.5–3.7 τ̄c, well above the 0.54–0.67 τ̄c the rate
/// sweep finds once the flow has broken and re-formed its bonds
/// (docs/bonds.md).
#[test]
fn below_the_static_yield_the_cell_creeps_100_times_slower_than_above_it() {
    let cell = ShearCell::paper_core(rate_law(4e5, 1e9, 1.5));
    let below = cell.creep(1.0e6, 1e-4, 1.0).unwrap();
    let above = cell.creep(1.5e6, 1e-4, 1.0).unwrap();
    assert!(below.abs() < 1e-6, "creep below: {below}");
    assert!(above > 100.0 * 1e-6, "flow above: {above}");
}

/// Sweep the cell over Bingham numbers 10 … 0.1 of `(tau, eta)` in
/// `points` rates; the `(imposed rate, wall stress)` pairs and their fit.
fn sweep_and_fit(
    cell: &ShearCell,
    tau: f64,
    eta: f64,
    points: usize,
) -> (Vec<(f64, f64)>, dome_bond::rheometer::BinghamFit) {
    let rates = dome_bond::rheometer::rates_for_bingham_numbers(tau, eta, 10.0, 0.1, points);
    let pairs: Vec<(f64, f64)> = dome_bond::rheometer::sweep(cell, &rates)
        .unwrap()
        .iter()
        .map(|p| (p.imposed_rate, p.shear_stress))
        .collect();
    let fit = dome_bond::rheometer::fit_bingham(&pairs).unwrap();
    (pairs, fit)
}
