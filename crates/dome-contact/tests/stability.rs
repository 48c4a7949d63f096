//! Where the explicit scheme stops being stable: a prestressed chain
//! wall–disk–disk–wall, whose critical step 2/√(3k/m) the estimate gives
//! exactly. At 0.9 × it stays bounded; at 1.5 × and 3 × the run ends with
//! the blow-up error; a fixed step above the limit is refused up front.

#![allow(clippy::unwrap_used)]

use dome_contact::glam::DVec2;
use dome_contact::{
    BlowUpQuantity, ContactError, ContactLaw, ContactModel, Engine, EngineConfig, ParticleSpec,
    StepError, TimeStep, Wall,
};

const KN: f64 = 3.5e10;
const R: f64 = 1.5;

fn chain(time_step: TimeStep) -> Engine {
    let law = ContactLaw {
        normal_stiffness: KN,
        shear_stiffness: 0.0,
        friction: 0.0,
        ..ContactLaw::default()
    };
    let config = EngineConfig {
        gravity: DVec2::ZERO,
        local_damping: 0.0,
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
            .with_velocity(DVec2::new(1e-6, 0.0)),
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
