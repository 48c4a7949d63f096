//! Property tests: Newton's third law and momentum conservation for random
//! clusters; the neighbour list against brute-force pair search, with and
//! without an interaction range, and in a cell periodic in x.

#![allow(clippy::unwrap_used)]

use std::collections::BTreeSet;

use dome_contact::glam::DVec2;
use dome_contact::{
    separation, ContactLaw, ContactModel, Dashpot, Engine, EngineConfig, ParticleSpec, Particles,
    TimeStep, Wall,
};
use proptest::prelude::*;

/// A disk as drawn: x, y, radius, vx, vy, ω.
type Draw = (f64, f64, f64, f64, f64, f64);

fn draws(n: std::ops::Range<usize>, speed: f64) -> impl Strategy<Value = Vec<Draw>> {
    prop::collection::vec(
        (
            0.0..40.0f64,
            0.0..40.0f64,
            0.5..1.5f64,
            -speed..speed,
            -speed..speed,
            -2.0..2.0f64,
        ),
        n,
    )
}

/// An engine with the drawn disks that do not overlap an earlier one by
/// more than 10 % of the smaller radius.
fn cluster(draws: &[Draw], config: EngineConfig) -> Engine {
    let law = ContactLaw {
        normal_stiffness: 1.0e9,
        shear_stiffness: 4.0e8,
        friction: 0.5,
        cohesion: 1.0e3,
        normal_dashpot: Dashpot::Restitution(0.6),
        shear_dashpot: Dashpot::Rate(50.0),
        bond: None,
    };
    let mut e = Engine::new(config, ContactModel::uniform(law).unwrap()).unwrap();
    let mut placed: Vec<(DVec2, f64)> = Vec::new();
    for &(x, y, r, vx, vy, w) in draws {
        let c = DVec2::new(x, y);
        if placed
            .iter()
            .any(|&(q, s)| separation(config.period_x, q, c).length() < r + s - 0.1 * r.min(s))
        {
            continue;
        }
        placed.push((c, r));
        let spec = ParticleSpec {
            angular_velocity: w,
            ..ParticleSpec::new(c, r, 2500.0)
        }
        .with_velocity(DVec2::new(vx, vy));
        e.add_particle(spec).unwrap();
    }
    e
}

fn free_config() -> EngineConfig {
    EngineConfig {
        gravity: DVec2::ZERO,
        local_damping: 0.0,
        time_step: TimeStep::Fraction(0.2),
        ..EngineConfig::default()
    }
}

/// Run `steps` steps, each checked for a zero net force (Newton's third
/// law: every pair force has its opposite).
fn steps_with_zero_net_force(e: &mut Engine, steps: usize) -> Result<(), TestCaseError> {
    for _ in 0..steps {
        e.step().unwrap();
        let (force, _) = e.forces().unwrap();
        let total: DVec2 = force.iter().copied().sum();
        let magnitude: f64 = force.iter().map(|f| f.length()).sum();
        prop_assert!(
            total.length() <= 1e-12 * magnitude.max(1.0),
            "net force {total} of {magnitude}"
        );
    }
    Ok(())
}

/// `Σ m |v|` (kg m/s): the scale momentum errors are measured against.
fn momentum_scale(p: &Particles) -> f64 {
    (0..p.len())
        .map(|i| p.mass()[i] * p.velocity(i).length())
        .sum()
}

/// Pairs of particle indices, `i < j`.
type PairSet = BTreeSet<(usize, usize)>;

/// Pairs by brute force, at centre distance `distance`: those within the
/// interaction range `range` (0: in contact), and those the list must hold
/// after a build with `skin`.
fn brute_force_pairs(
    p: &Particles,
    skin: f64,
    range: f64,
    distance: impl Fn(DVec2, DVec2) -> f64,
) -> (PairSet, PairSet) {
    let (mut touching, mut brute) = (BTreeSet::new(), BTreeSet::new());
    for i in 0..p.len() {
        for j in i + 1..p.len() {
            let d = distance(p.position(i), p.position(j));
            let reach = p.radius(i) + p.radius(j);
            if d <= reach + range {
                touching.insert((i, j));
            }
            if d < reach + skin + range {
                brute.insert((i, j));
            }
        }
    }
    (touching, brute)
}

fn segment_distance(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let e = b - a;
    let s = ((p - a).dot(e) / e.length_squared()).clamp(0.0, 1.0);
    (a + s * e - p).length()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn forces_obey_newtons_third_law_and_momentum_is_conserved(d in draws(2..40, 5.0)) {
        let mut e = cluster(&d, free_config());
        let p0 = e.particles().momentum();
        let l0 = e.particles().angular_momentum();
        let scale_p = momentum_scale(e.particles());
        let scale_l: f64 = {
            let p = e.particles();
            (0..p.len())
                .map(|i| {
                    p.mass()[i] * p.position(i).length() * p.velocity(i).length()
                        + p.inertia(i) * p.bodies()[i].angular_velocity.abs()
                })
                .sum::<f64>()
        };
        steps_with_zero_net_force(&mut e, 300)?;
        let p = e.particles();
        let dp = (p.momentum() - p0).length();
        let dl = (p.angular_momentum() - l0).abs();
        prop_assert!(dp <= 1e-10 * scale_p.max(1.0), "momentum changed by {dp} (scale {scale_p})");
        prop_assert!(dl <= 1e-10 * scale_l.max(1.0), "angular momentum changed by {dl} (scale {scale_l})");
    }

    #[test]
    fn neighbour_list_equals_brute_force_after_every_rebuild(
        d in draws(2..60, 30.0),
        skin in 0.05..1.0f64,
        range in prop_oneof![Just(0.0), 0.0..0.8f64],
    ) {
        let config = EngineConfig { skin, interaction_range: range, gravity: DVec2::new(0.0, -9.81), ..free_config() };
        let mut e = cluster(&d, config);
        let box_wall = vec![DVec2::new(-2.0, 45.0), DVec2::new(-2.0, -2.0), DVec2::new(20.0, -6.0), DVec2::new(42.0, -2.0), DVec2::new(42.0, 45.0)];
        e.add_wall(Wall::polyline(box_wall.clone(), 0)).unwrap();
        let mut rebuilds = 0;
        for step in 0..400 {
            if step > 0 {
                e.step().unwrap();
            }
            // The list the next step's forces will use.
            let rebuilt = e.update_neighbours();
            let p = e.particles();
            let n = p.len();
            let list: BTreeSet<(usize, usize)> = e.neighbour_pairs().collect();
            let walls: BTreeSet<(usize, usize)> = e.wall_candidates().collect();
            let (touching, brute) = brute_force_pairs(p, skin, range, |a, b| (b - a).length());
            let mut wall_touching = BTreeSet::new();
            let mut wall_brute = BTreeSet::new();
            for i in 0..n {
                for s in 0..box_wall.len() - 1 {
                    let d = segment_distance(p.position(i), box_wall[s], box_wall[s + 1]);
                    if d < p.radius(i) { wall_touching.insert((i, s)); }
                    if d < p.radius(i) + skin { wall_brute.insert((i, s)); }
                }
            }
            // Never a missed contact, nor a pair within the range.
            prop_assert!(touching.is_subset(&list), "step {step}: missed {:?}", touching.difference(&list).collect::<Vec<_>>());
            prop_assert!(wall_touching.is_subset(&walls), "step {step}: missed wall contacts {:?}", wall_touching.difference(&walls).collect::<Vec<_>>());
            if rebuilt {
                rebuilds += 1;
                prop_assert_eq!(&list, &brute, "step {}: list differs from brute force", step);
                prop_assert_eq!(&walls, &wall_brute, "step {}: wall list differs from brute force", step);
            }
        }
        prop_assert!(rebuilds > 1 || d.len() < 3, "{} rebuilds", rebuilds);
    }
}

/// The width of the drawn clusters, and the period of the periodic ones.
const PERIOD: f64 = 40.0;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    #[test]
    fn periodic_neighbour_list_equals_brute_force_by_nearest_image(
        d in draws(2..60, 30.0),
        skin in 0.05..1.0f64,
        range in prop_oneof![Just(0.0), 0.0..0.8f64],
    ) {
        let config = EngineConfig { skin, interaction_range: range, period_x: Some(PERIOD), ..free_config() };
        let mut e = cluster(&d, config);
        let mut rebuilds = 0;
        for step in 0..400 {
            if step > 0 {
                e.step().unwrap();
            }
            let rebuilt = e.update_neighbours();
            let list: BTreeSet<(usize, usize)> = e.neighbour_pairs().collect();
            // Every image, not the nearest only: the list must hold a
            // pair whichever image is in reach.
            let nearest = |a: DVec2, b: DVec2| {
                (-3..=3)
                    .map(|k| (b + DVec2::new(k as f64 * PERIOD, 0.0) - a).length())
                    .fold(f64::INFINITY, f64::min)
            };
            let (touching, brute) = brute_force_pairs(e.particles(), skin, range, nearest);
            prop_assert!(touching.is_subset(&list), "step {step}: missed {:?}", touching.difference(&list).collect::<Vec<_>>());
            if rebuilt {
                rebuilds += 1;
                prop_assert_eq!(&list, &brute, "step {}: list differs from brute force", step);
            }
        }
        prop_assert!(rebuilds > 1 || d.len() < 3, "{} rebuilds", rebuilds);
    }

    #[test]
    fn periodic_forces_obey_newtons_third_law_and_conserve_momentum(d in draws(2..40, 5.0)) {
        // Angular momentum is not conserved in a periodic cell; linear is.
        let mut e = cluster(&d, EngineConfig { period_x: Some(PERIOD), ..free_config() });
        let p0 = e.particles().momentum();
        let scale_p = momentum_scale(e.particles());
        steps_with_zero_net_force(&mut e, 300)?;
        let dp = (e.particles().momentum() - p0).length();
        prop_assert!(dp <= 1e-10 * scale_p.max(1.0), "momentum changed by {dp} (scale {scale_p})");
    }
}
