//! Where the explicit scheme stops being stable: a prestressed chain
//! wall–disk–disk–wall, whose critical step 2/√(3k/m) the estimate gives
//! exactly. At 0.9 × it stays bounded; at 1.5 × and 3 × the run ends with
//! the blow-up error; a fixed step above the limit is refused up front.
//! PFC local damping `α` lowers the limit by `√(1+α)`, and the estimate
//! counts it; on random clusters the estimate never exceeds the true limit.
//! Each disk's own limit is the chain's, or a lone disk's, and the
//! smallest of them is the estimate. A disk on a floor whose shear spring
//! and spin set its limit, `2/√(k_s (1 + 2/f)/m)`, takes √2 × the step at
//! four times a solid disk's moment of inertia (f = 4), stably, where a
//! solid disk blows up; on random clusters with `k_s = k_n` that scaling
//! lengthens the true limit by 1.2–√3 × and the estimate stays below it.

#![allow(clippy::unwrap_used)]

use dome_contact::glam::DVec2;
use dome_contact::{
    BlowUpQuantity, ContactError, ContactLaw, ContactModel, Engine, EngineConfig, ParticleSpec,
    StepError, TimeStep, Wall,
};

const KN: f64 = 3.5e10;
const R: f64 = 1.5;

fn chain(time_step: TimeStep) -> Engine {
    chain_damped(time_step, 0.0)
}

/// The chain with PFC local damping `alpha`, set moving at 1 mm/s (with
/// damping; at 1 µm/s without, as the undamped tests always were).
fn chain_damped(time_step: TimeStep, alpha: f64) -> Engine {
    let law = ContactLaw {
        normal_stiffness: KN,
        shear_stiffness: 0.0,
        friction: 0.0,
        ..ContactLaw::default()
    };
    let config = EngineConfig {
        gravity: DVec2::ZERO,
        local_damping: alpha,
        time_step,
        ..EngineConfig::default()
    };
    let mut e = Engine::new(config, ContactModel::uniform(law).unwrap()).unwrap();
    let squeeze = 0.01;
    let half = 2.0 * R - 1.5 * squeeze;
    e.add_wall(Wall::segment(
        DVec2::new(-half, -5.0),
        DVec2::new(-half, 5.0),
        0,
    ))
    .unwrap();
    e.add_wall(Wall::segment(
        DVec2::new(half, -5.0),
        DVec2::new(half, 5.0),
        0,
    ))
    .unwrap();
    e.add_particle(
        ParticleSpec::new(DVec2::new(-R + 0.5 * squeeze, 0.0), R, 2500.0)
            .with_velocity(DVec2::new(if alpha > 0.0 { 1e-3 } else { 1e-6 }, 0.0)),
    )
    .unwrap();
    e.add_particle(ParticleSpec::new(
        DVec2::new(R - 0.5 * squeeze, 0.0),
        R,
        2500.0,
    ))
    .unwrap();
    e
}

fn exact_critical_step() -> f64 {
    let m = 2500.0 * std::f64::consts::PI * R * R;
    2.0 / (3.0 * KN / m).sqrt()
}

#[test]
fn estimate_is_exact_for_the_chain() {
    let mut e = chain(TimeStep::Fraction(0.5));
    let estimate = e.critical_time_step();
    assert!(
        (estimate / exact_critical_step() - 1.0).abs() < 1e-12,
        "{estimate}"
    );
}

#[test]
fn each_disks_limit_is_the_chain_limit_and_their_smallest_is_the_estimate() {
    let mut e = chain(TimeStep::Fraction(0.5));
    // A lone disk, heavier and far off: it touches nothing, so its limit is
    // that of a contact with a twin of itself, above the chain's.
    e.add_particle(ParticleSpec::new(DVec2::new(0.0, 40.0), 2.0 * R, 2500.0))
        .unwrap();
    let limits = e.critical_time_steps_with(&());
    assert_eq!(limits.len(), 3);
    for &chained in &limits[..2] {
        assert!(
            (chained / exact_critical_step() - 1.0).abs() < 1e-12,
            "{chained}"
        );
    }
    // A twin contact: 2 kn / m at 4 × the mass, so 2/√(2k/4m) = √6 × the
    // chain's 2/√(3k/m).
    let lone = limits[2] / exact_critical_step();
    assert!((lone - 6f64.sqrt()).abs() < 1e-12, "{lone}");
    let smallest = limits.iter().copied().fold(f64::INFINITY, f64::min);
    assert_eq!(smallest, e.critical_time_step());
}

#[test]
fn step_at_0_9_critical_stays_bounded() {
    let mut e = chain(TimeStep::Fraction(0.9));
    let mut max_ratio = 0.0f64;
    for _ in 0..100_000 {
        let info = e.step().expect("stable");
        max_ratio = max_ratio.max(info.max_overlap_ratio);
    }
    // The prestress overlaps stay what they were.
    assert!(max_ratio < 0.011 / R, "overlap grew to {max_ratio}");
}

#[test]
fn steps_above_critical_end_with_the_blow_up_error() {
    for factor in [1.5, 3.0] {
        let mut e = chain(TimeStep::Unchecked(factor * exact_critical_step()));
        let err = (0..10_000).find_map(|_| e.step().err());
        match err {
            Some(StepError::BlowUp(b)) => {
                assert!(
                    matches!(
                        b.quantity,
                        BlowUpQuantity::Overlap
                            | BlowUpQuantity::KineticEnergy
                            | BlowUpQuantity::Velocity
                    ),
                    "{b}"
                );
                assert!(b.time > 0.0 && b.step > 0);
                assert!(b.step < 1000, "detected late: step {}", b.step);
                // The error says where: the named disk's position, as the
                // state stands at detection.
                assert!(
                    e.particles()
                        .bodies()
                        .iter()
                        .any(|p| p.position == b.position),
                    "{b}"
                );
            }
            other => panic!("factor {factor}: expected a blow-up, got {other:?}"),
        }
        // Nothing non-finite was left in the state.
        assert!(e
            .particles()
            .bodies()
            .iter()
            .all(|b| b.position.is_finite()));
    }
}

#[test]
fn a_fixed_step_above_the_limit_is_refused_before_running() {
    let dt = 1.5 * exact_critical_step();
    let mut e = chain(TimeStep::Fixed(dt));
    match e.step() {
        Err(StepError::Invalid(ContactError::UnstableTimeStep {
            requested,
            critical,
            ..
        })) => {
            assert_eq!(requested, dt);
            assert!((critical / exact_critical_step() - 1.0).abs() < 1e-12);
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
    assert_eq!(e.steps(), 0);
    let mut e = chain(TimeStep::Fraction(1.2));
    assert!(matches!(
        e.resolve_time_step(),
        Err(ContactError::UnstableTimeStep { .. })
    ));
}

/// The chain's exact limit under local damping `alpha`: in the mode that
/// limits central differences both disks' velocities flip sign each step
/// against their forces, so `F − α|F| sign(v)` is `(1+α) F` there.
fn exact_damped_critical_step(alpha: f64) -> f64 {
    exact_critical_step() / (1.0 + alpha).sqrt()
}

#[test]
fn the_estimate_counts_the_local_damping() {
    for alpha in [0.3, 0.7] {
        let mut e = chain_damped(TimeStep::Fraction(0.5), alpha);
        let estimate = e.critical_time_step();
        let exact = exact_damped_critical_step(alpha);
        assert!(
            (estimate / exact - 1.0).abs() < 1e-12,
            "{alpha}: {estimate} against {exact}"
        );
    }
}

/// The chain's largest speed over its last 1,000 of `steps` steps at `dt`.
fn late_speed(alpha: f64, dt: f64, steps: usize) -> f64 {
    let mut e = chain_damped(TimeStep::Unchecked(dt), alpha);
    let mut fastest = 0.0f64;
    for k in 0..steps {
        e.step().unwrap();
        if k + 1000 >= steps {
            let v = e.particles().bodies()[0].velocity.x.abs();
            fastest = fastest.max(v);
        }
    }
    fastest
}

#[test]
fn local_damping_lowers_the_limit_by_the_root_of_one_plus_alpha() {
    // From 1 mm/s: just below the damped limit the damping takes the motion
    // out; just above it, the fastest mode grows until the contacts open
    // and close each step and the disks ring at tens of m/s. The ringing
    // saturates (the overlaps stay below the bound, the energy stops
    // doubling), so the blow-up checks need not see it: the estimate must.
    // Without the damping the same steps are stable (the undamped limit is
    // 1.30 × higher at α = 0.7).
    for alpha in [0.3, 0.7] {
        let limit = exact_damped_critical_step(alpha);
        let below = late_speed(alpha, 0.97 * limit, 20_000);
        let above = late_speed(alpha, 1.03 * limit, 20_000);
        assert!(below < 1e-6, "{alpha}: {below} m/s at 0.97 of the limit");
        assert!(above > 1.0, "{alpha}: {above} m/s at 1.03 of the limit");
        let undamped = late_speed(0.0, 1.03 * limit, 20_000);
        assert!(undamped < 1e-3, "{undamped} m/s without the damping");
    }
    // And a fixed step past it is refused, though under the undamped limit.
    let dt = 0.9 * exact_critical_step();
    let mut e = chain_damped(TimeStep::Fixed(dt), 0.7);
    assert!(matches!(
        e.step(),
        Err(StepError::Invalid(ContactError::UnstableTimeStep { .. }))
    ));
}

/// A spring: its stiffness (N/m) and its stretch per unit displacement of
/// each degree of freedom it moves, as `(disk, 0 x | 1 y | 2 rotation,
/// coefficient)`.
type Spring = (f64, Vec<(usize, usize, f64)>);

/// The largest eigenvalue (1/s²) of the mass-normalised stiffness of the
/// engine's touching contacts and walls (x, y and the rotation scaled by
/// √I per disk), by power iteration on the assembled matrix.
fn largest_eigenvalue(e: &Engine, kn: f64, ks: f64, walls: &[(DVec2, DVec2)]) -> f64 {
    let b = e.particles().bodies();
    let n = b.len();
    let m = e.particles().mass();
    let scale = |i: usize, k: usize| {
        if k == 2 {
            1.0 / e.particles().inertia(i).sqrt()
        } else {
            1.0 / m[i].sqrt()
        }
    };
    let mut springs: Vec<Spring> = Vec::new();
    for i in 0..n {
        for j in i + 1..n {
            let d = b[j].position - b[i].position;
            if d.length() >= b[i].radius + b[j].radius {
                continue;
            }
            let (nn, t) = (d.normalize(), d.normalize().perp());
            springs.push((
                kn,
                vec![(i, 0, -nn.x), (i, 1, -nn.y), (j, 0, nn.x), (j, 1, nn.y)],
            ));
            springs.push((
                ks,
                vec![
                    (i, 0, t.x),
                    (i, 1, t.y),
                    (i, 2, b[i].radius),
                    (j, 0, -t.x),
                    (j, 1, -t.y),
                    (j, 2, b[j].radius),
                ],
            ));
        }
        for &(p, q) in walls {
            let along = (q - p).normalize();
            let c = p + along * (b[i].position - p).dot(along);
            let d = c - b[i].position;
            if d.length() >= b[i].radius {
                continue;
            }
            let (nn, t) = (d.normalize(), d.normalize().perp());
            springs.push((kn, vec![(i, 0, nn.x), (i, 1, nn.y)]));
            springs.push((ks, vec![(i, 0, t.x), (i, 1, t.y), (i, 2, b[i].radius)]));
        }
    }
    let mut u: Vec<f64> = (0..3 * n)
        .map(|k| (k as f64 * 0.618_034).fract() - 0.5)
        .collect();
    let mut lambda = 0.0;
    for _ in 0..3000 {
        let norm = u.iter().map(|x| x * x).sum::<f64>().sqrt();
        u.iter_mut().for_each(|x| *x /= norm);
        let mut y = vec![0.0; 3 * n];
        for (k, terms) in &springs {
            let stretch: f64 = terms
                .iter()
                .map(|&(i, d, c)| c * scale(i, d) * u[3 * i + d])
                .sum();
            for &(i, d, c) in terms {
                y[3 * i + d] += k * stretch * c * scale(i, d);
            }
        }
        lambda = y.iter().zip(&u).map(|(a, b)| a * b).sum();
        u = y;
    }
    lambda
}

#[test]
fn the_estimate_never_exceeds_the_limit_on_random_clusters() {
    // Random polydisperse clusters settled into a box under local damping
    // and no dashpots, so that the limit is 2/√((1+α) λ_max): the estimate
    // stays below it, and not far below.
    let (kn, ks) = (1.0e9, 4.0e8);
    let walls = box_walls();
    let mut uniform = xorshift(0x2545_F491_4F6C_DD1D);
    let mut ratios = Vec::new();
    for _ in 0..6 {
        let mut e = settled_cluster(kn, ks, &walls, &mut uniform);
        let estimate = e.critical_time_step();
        let limit = 2.0 / (1.7 * largest_eigenvalue(&e, kn, ks, &walls)).sqrt();
        assert!(
            e.touching_contacts() > 20,
            "{} contacts",
            e.touching_contacts()
        );
        assert!(
            estimate <= limit * (1.0 + 1e-9),
            "estimate {estimate} above the limit {limit}"
        );
        ratios.push(limit / estimate);
    }
    eprintln!("limit over estimate: {ratios:?}");
    assert!(ratios.iter().all(|&r| r < 2.0), "{ratios:?}");
}

/// A disk resting on a frictional floor, its moment of inertia `rotational`
/// times a solid disk's, set sliding at 1 mm/s: the floor contact's shear
/// spring (as stiff as its normal one) and the spin make its fastest mode.
fn disk_on_floor(time_step: TimeStep, rotational: f64) -> Engine {
    let law = ContactLaw {
        normal_stiffness: KN,
        shear_stiffness: KN,
        // It never slips: slip would cap the shear mode's growth.
        friction: 1e6,
        ..ContactLaw::default()
    };
    let config = EngineConfig {
        gravity: DVec2::new(0.0, -9.81),
        local_damping: 0.0,
        time_step,
        ..EngineConfig::default()
    };
    let mut e = Engine::new(config, ContactModel::uniform(law).unwrap()).unwrap();
    e.add_wall(Wall::segment(
        DVec2::new(-50.0, 0.0),
        DVec2::new(50.0, 0.0),
        0,
    ))
    .unwrap();
    let m = 2500.0 * std::f64::consts::PI * R * R;
    e.add_particle(
        ParticleSpec::new(DVec2::new(0.0, R - m * 9.81 / KN), R, 2500.0)
            .with_velocity(DVec2::new(1e-3, 0.0))
            .with_rotational_inertia(rotational),
    )
    .unwrap();
    e
}

/// `2/√(k_s (1 + m R²/I)/m)`: the shear-and-spin mode of [`disk_on_floor`].
fn shear_spin_limit(rotational: f64) -> f64 {
    let m = 2500.0 * std::f64::consts::PI * R * R;
    2.0 / (KN * (1.0 + 2.0 / rotational) / m).sqrt()
}

/// The largest speed over `steps` steps, or the error that stopped them.
fn fastest_over(e: &mut Engine, steps: usize) -> Result<f64, StepError> {
    let mut fastest = 0.0f64;
    for _ in 0..steps {
        e.step()?;
        fastest = fastest.max(e.particles().velocity(0).length());
    }
    Ok(fastest)
}

#[test]
fn four_times_the_spin_inertia_takes_root_two_times_the_step_stably() {
    for f in [1.0, 2.0, 4.0] {
        let estimate = disk_on_floor(TimeStep::Fraction(0.5), f).critical_time_step();
        assert!(
            (estimate / shear_spin_limit(f) - 1.0).abs() < 1e-9,
            "f = {f}: {estimate} against {}",
            shear_spin_limit(f)
        );
    }
    let ratio = shear_spin_limit(4.0) / shear_spin_limit(1.0);
    assert!((ratio - 2f64.sqrt()).abs() < 1e-12, "{ratio}");
    // 0.95 of the scaled disk's limit (1.34 × the solid one's): bounded at
    // four times the inertia, a blow-up for the solid disk.
    let dt = 0.95 * shear_spin_limit(4.0);
    let mut scaled = disk_on_floor(TimeStep::Unchecked(dt), 4.0);
    let fastest = fastest_over(&mut scaled, 50_000).expect("stable at f = 4");
    // Bounded: leapfrog near its limit swings up to 1/√(1 − 0.95²) = 3.2 ×
    // the set-off speed of 1 mm/s, and no further.
    assert!(fastest < 4e-3, "the scaled disk reached {fastest} m/s");
    let mut solid = disk_on_floor(TimeStep::Unchecked(dt), 1.0);
    match fastest_over(&mut solid, 50_000) {
        Err(StepError::BlowUp(_)) => {}
        other => panic!("the solid disk at 1.34 x its limit: {other:?}"),
    }
    // And a fixed step the solid disk cannot take is refused up front.
    let mut refused = disk_on_floor(TimeStep::Fixed(dt), 1.0);
    assert!(matches!(
        refused.step(),
        Err(StepError::Invalid(ContactError::UnstableTimeStep { .. }))
    ));
}

#[test]
fn scaled_spin_inertia_lengthens_the_limit_of_random_clusters_and_the_estimate_stays_below() {
    // The clusters of the test above with k_s = k_n, settled as solid
    // disks, then each disk's moment of inertia times 4.
    let kn = 1.0e9;
    let walls = box_walls();
    let mut uniform = xorshift(0x9E37_79B9_7F4A_7C15);
    let mut gains = Vec::new();
    for _ in 0..4 {
        let mut e = settled_cluster(kn, kn, &walls, &mut uniform);
        let limit = |e: &Engine| 2.0 / (1.7 * largest_eigenvalue(e, kn, kn, &walls)).sqrt();
        let solid = limit(&e);
        e.scale_rotational_inertia(4.0).unwrap();
        let scaled = limit(&e);
        let estimate = e.critical_time_step();
        assert!(
            estimate <= scaled * (1.0 + 1e-9),
            "estimate {estimate} above the limit {scaled}"
        );
        assert!(scaled / estimate < 2.0, "{scaled} against {estimate}");
        gains.push(scaled / solid);
    }
    eprintln!("limit at f = 4 over the solid disks': {gains:?}");
    assert!(
        gains
            .iter()
            .all(|&g| (1.2..=3f64.sqrt() + 1e-9).contains(&g)),
        "{gains:?}"
    );
}

/// A box 12 m wide and 30 m high, open at the top.
fn box_walls() -> [(DVec2, DVec2); 3] {
    [
        (DVec2::new(0.0, 0.0), DVec2::new(12.0, 0.0)),
        (DVec2::new(0.0, 0.0), DVec2::new(0.0, 30.0)),
        (DVec2::new(12.0, 0.0), DVec2::new(12.0, 30.0)),
    ]
}

/// Uniform draws in [0, 1) from a xorshift generator.
fn xorshift(mut state: u64) -> impl FnMut() -> f64 {
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// 24 polydisperse disks (radii 0.8–1.2 m) dropped into the box of
/// `walls` and settled for 20,000 steps under local damping 0.7.
fn settled_cluster(
    kn: f64,
    ks: f64,
    walls: &[(DVec2, DVec2)],
    uniform: &mut impl FnMut() -> f64,
) -> Engine {
    let law = ContactLaw {
        normal_stiffness: kn,
        shear_stiffness: ks,
        friction: 0.5,
        ..ContactLaw::default()
    };
    let config = EngineConfig {
        local_damping: 0.7,
        time_step: TimeStep::Fraction(0.5),
        ..EngineConfig::default()
    };
    let mut e = Engine::new(config, ContactModel::uniform(law).unwrap()).unwrap();
    for &(p, q) in walls {
        e.add_wall(Wall::segment(p, q, 0)).unwrap();
    }
    for k in 0..24 {
        let r = 0.8 + 0.4 * uniform();
        let x = 1.5 + 3.0 * (k % 4) as f64 + 0.3 * uniform();
        let y = 1.2 + 2.2 * (k / 4) as f64;
        e.add_particle(
            ParticleSpec::new(DVec2::new(x, y), r, 2500.0)
                .with_velocity(DVec2::new(uniform() - 0.5, -1.0)),
        )
        .unwrap();
    }
    e.run(20_000).unwrap();
    e
}
