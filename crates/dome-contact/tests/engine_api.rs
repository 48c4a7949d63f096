//! The engine's contract beyond the laws: typed errors for invalid input,
//! walls with shared vertices, the stress tensor, adding and removing
//! particles while running.

#![allow(clippy::unwrap_used)]

use dome_contact::glam::DVec2;
use dome_contact::{
    BlowUpQuantity, ContactError, ContactLaw, ContactModel, Engine, EngineConfig, Fixity,
    ParticleSpec, StepError, TimeStep, Wall,
};

fn engine(config: EngineConfig) -> Engine {
    Engine::new(
        config,
        ContactModel::uniform(ContactLaw::default()).unwrap(),
    )
    .unwrap()
}

fn field_of(err: ContactError) -> &'static str {
    match err {
        ContactError::InvalidValue { field, .. } => field,
        ContactError::UnknownMaterial { field, .. } => field,
        other => panic!("unexpected {other}"),
    }
}

#[test]
fn invalid_particles_are_refused_with_the_field_named() {
    let mut e = engine(EngineConfig::default());
    let ok = ParticleSpec::new(DVec2::ZERO, 1.0, 2500.0);
    let cases = [
        (ParticleSpec { radius: -1.0, ..ok }, "particle.radius"),
        (ParticleSpec { radius: 0.0, ..ok }, "particle.radius"),
        (
            ParticleSpec {
                density: f64::NAN,
                ..ok
            },
            "particle.density",
        ),
        (
            ParticleSpec {
                position: DVec2::new(f64::INFINITY, 0.0),
                ..ok
            },
            "particle.position.x",
        ),
        (
            ParticleSpec {
                velocity: DVec2::new(0.0, f64::NAN),
                ..ok
            },
            "particle.velocity.y",
        ),
        (ParticleSpec { material: 3, ..ok }, "particle.material"),
        (
            ok.with_rotational_inertia(-2.0),
            "particle.rotational_inertia",
        ),
        (
            ok.with_rotational_inertia(f64::NAN),
            "particle.rotational_inertia",
        ),
    ];
    for (spec, field) in cases {
        let err = e.add_particle(spec).unwrap_err();
        assert_eq!(field_of(err.clone()), field, "{err}");
        assert!(err.to_string().contains(field));
    }
    assert!(e.particles().is_empty());
}

#[test]
fn invalid_laws_configs_and_walls_are_refused() {
    let bad_law = ContactLaw {
        normal_stiffness: -3.0,
        ..ContactLaw::default()
    };
    assert_eq!(
        field_of(ContactModel::uniform(bad_law).unwrap_err()),
        "law.normal_stiffness"
    );
    let bad_law = ContactLaw {
        friction: f64::NAN,
        ..ContactLaw::default()
    };
    assert_eq!(
        field_of(ContactModel::uniform(bad_law).unwrap_err()),
        "law.friction"
    );
    let model = ContactModel::uniform(ContactLaw::default()).unwrap();
    let bad = EngineConfig {
        local_damping: 1.0,
        ..EngineConfig::default()
    };
    assert_eq!(
        field_of(Engine::new(bad, model.clone()).unwrap_err()),
        "config.local_damping"
    );
    let bad = EngineConfig {
        skin: 0.0,
        ..EngineConfig::default()
    };
    assert_eq!(
        field_of(Engine::new(bad, model.clone()).unwrap_err()),
        "config.skin"
    );
    let bad = EngineConfig {
        time_step: TimeStep::Fixed(f64::NAN),
        ..EngineConfig::default()
    };
    assert_eq!(
        field_of(Engine::new(bad, model).unwrap_err()),
        "config.time_step"
    );

    let mut e = engine(EngineConfig::default());
    assert!(matches!(
        e.add_wall(Wall::polyline(vec![DVec2::ZERO], 0)),
        Err(ContactError::InvalidWall { .. })
    ));
    assert!(matches!(
        e.add_wall(Wall::polyline(vec![DVec2::ZERO, DVec2::ZERO], 0)),
        Err(ContactError::InvalidWall { .. })
    ));
    assert_eq!(
        field_of(
            e.add_wall(Wall::segment(DVec2::ZERO, DVec2::X, 2))
                .unwrap_err()
        ),
        "wall.material"
    );
    assert!(matches!(
        e.particles_mut().set_velocity(7, DVec2::ZERO),
        Err(ContactError::NoSuchParticle { index: 7, .. })
    ));
}

#[test]
fn a_disk_on_a_convex_vertex_feels_one_contact_not_two() {
    let config = EngineConfig {
        gravity: DVec2::new(0.0, -9.81),
        local_damping: 0.7,
        ..EngineConfig::default()
    };
    let mut e = engine(config);
    // A symmetric ridge: the apex is shared by two segments.
    e.add_wall(Wall::polyline(
        vec![DVec2::new(-10.0, -1.0), DVec2::ZERO, DVec2::new(10.0, -1.0)],
        0,
    ))
    .unwrap();
    let i = e
        .add_particle(
            ParticleSpec::new(DVec2::new(0.0, 1.5), 1.5, 2500.0).with_fixity(Fixity::NO_ROTATION),
        )
        .unwrap();
    // Hold it in x so that it balances on the apex.
    e.particles_mut()
        .set_fixity(i, Fixity::NO_ROTATION)
        .unwrap();
    for _ in 0..20_000 {
        e.step().unwrap();
        let v = e.particles().velocity(0);
        e.particles_mut()
            .set_velocity(0, DVec2::new(0.0, v.y))
            .unwrap();
    }
    // At rest on one vertex contact: overlap m g / k_n, not half of it.
    let m = e.particles().mass()[0];
    let overlap = 1.5 - e.particles().position(0).y;
    let expected = m * 9.81 / ContactLaw::default().normal_stiffness;
    assert!(
        (overlap / expected - 1.0).abs() < 0.01,
        "overlap {overlap}, expected {expected}"
    );
    assert_eq!(e.touching_contacts(), 1);
}

#[test]
fn stress_of_a_disk_squeezed_between_two_walls() {
    let config = EngineConfig {
        gravity: DVec2::ZERO,
        local_damping: 0.0,
        ..EngineConfig::default()
    };
    let mut e = engine(config);
    let (r, squeeze) = (1.0, 1e-4);
    e.add_wall(Wall::segment(
        DVec2::new(-5.0, -r + squeeze),
        DVec2::new(5.0, -r + squeeze),
        0,
    ))
    .unwrap();
    e.add_wall(Wall::segment(
        DVec2::new(-5.0, r - squeeze),
        DVec2::new(5.0, r - squeeze),
        0,
    ))
    .unwrap();
    e.add_particle(ParticleSpec::new(DVec2::ZERO, r, 2500.0))
        .unwrap();
    assert!(
        e.particle_stress().is_none(),
        "no forces before the first step"
    );
    e.step().unwrap();
    let s = e.particle_stress().expect("forces of the last step")[0];
    let f = ContactLaw::default().normal_stiffness * squeeze;
    let volume = std::f64::consts::PI * r * r;
    // Two contacts at ±R along y, each pushing inwards with F: σ_yy = −2RF/V.
    let expected = -2.0 * r * f / volume;
    assert!(
        (s[1][1] / expected - 1.0).abs() < 1e-9,
        "σyy {} vs {expected}",
        s[1][1]
    );
    assert!(s[0][0].abs() < 1e-9 * expected.abs() && s[0][1].abs() < 1e-9 * expected.abs());
}

#[test]
fn particles_added_and_removed_while_running_keep_the_others_history() {
    let mut e = engine(EngineConfig {
        time_step: TimeStep::Fraction(0.2),
        ..EngineConfig::default()
    });
    // A gentle slope: rotation-locked disks rest on it with loaded shear springs.
    let slope = DVec2::new(1.0, -0.08).normalize();
    e.add_wall(Wall::segment(-60.0 * slope, 60.0 * slope, 0))
        .unwrap();
    let normal = slope.perp();
    for k in 0..10 {
        let at = (-15.0 + 3.5 * k as f64) * slope + 1.5 * normal;
        e.add_particle(ParticleSpec::new(at, 1.5, 2500.0).with_fixity(Fixity::NO_ROTATION))
            .unwrap();
    }
    e.run(5000).unwrap();
    let shear_by_id = |e: &Engine| -> Vec<(u64, f64)> {
        let ids = e.particles().id();
        e.wall_candidates()
            .zip(e.wall_contact_history())
            .map(|((i, _), h)| (ids[i], h.shear))
            .collect()
    };
    let before = shear_by_id(&e);
    assert!(
        before.iter().all(|(_, s)| *s != 0.0),
        "shear springs not loaded: {before:?}"
    );
    let ids_before: Vec<u64> = e.particles().id().to_vec();
    let removed = e.remove_particles(|i, _| i % 2 == 1);
    assert_eq!(removed, 5);
    let kept: Vec<u64> = e.particles().id().to_vec();
    assert_eq!(
        kept,
        ids_before.iter().copied().step_by(2).collect::<Vec<_>>()
    );
    // The survivors' contacts carry exactly the history they had.
    let after = shear_by_id(&e);
    let expected: Vec<(u64, f64)> = before
        .into_iter()
        .filter(|(id, _)| kept.contains(id))
        .collect();
    assert_eq!(after, expected);
    // A new disk gets a fresh id and lands on the slope, clear of the others.
    let new = e
        .add_particle(
            ParticleSpec::new(30.0 * slope + 10.0 * normal, 1.5, 2500.0)
                .with_fixity(Fixity::NO_ROTATION),
        )
        .unwrap();
    assert_eq!(e.particles().id()[new], 10, "ids are not reused");
    let before_landing = shear_by_id(&e);
    e.run(40_000).unwrap();
    let height = (e.particles().position(new) - 30.0 * slope).dot(normal);
    assert!((height - 1.5).abs() < 1e-3, "new disk at height {height}");
    // The resting survivors did not notice.
    let still = shear_by_id(&e);
    for (id, s) in before_landing {
        let now = still.iter().find(|(i, _)| *i == id).map(|x| x.1);
        assert!(
            now.is_some_and(|n| (n - s).abs() <= 1e-6 * s.abs()),
            "id {id}: {s} then {now:?}"
        );
    }
}

#[test]
fn a_particle_too_light_for_the_step_in_use_is_refused() {
    let mut e = engine(EngineConfig {
        time_step: TimeStep::Fraction(0.9),
        ..EngineConfig::default()
    });
    e.add_particle(ParticleSpec::new(DVec2::ZERO, 1.5, 2500.0))
        .unwrap();
    e.step().unwrap();
    let tiny = ParticleSpec::new(DVec2::new(10.0, 0.0), 0.1, 2500.0);
    assert!(matches!(
        e.add_particle(tiny),
        Err(ContactError::UnstableTimeStep { .. })
    ));
    assert_eq!(e.particles().len(), 1);
}

#[test]
fn non_finite_state_is_reported_not_written() {
    let mut e = engine(EngineConfig {
        gravity: DVec2::ZERO,
        ..EngineConfig::default()
    });
    e.add_particle(ParticleSpec::new(DVec2::ZERO, 1.0, 2500.0))
        .unwrap();
    e.step().unwrap();
    // An external force so large that the velocity overflows to infinity.
    e.particles_mut()
        .set_external_force(0, DVec2::new(f64::MAX, 0.0))
        .unwrap();
    let err = (0..10).find_map(|_| e.step().err()).expect("blow-up");
    match err {
        StepError::BlowUp(b) => {
            assert!(
                matches!(
                    b.quantity,
                    BlowUpQuantity::Position | BlowUpQuantity::Velocity
                ),
                "{b}"
            );
            assert_eq!(b.particle, 0);
        }
        other => panic!("{other}"),
    }
}

#[test]
fn free_fall_is_integrated_exactly_from_the_initial_state() {
    // Constant force: central differences with a half first kick are exact,
    // x(t) = x0 + v0 t − g t²/2, and the synchronised velocity is v0 − g t.
    let g = 9.81;
    let mut e = engine(EngineConfig {
        gravity: DVec2::new(0.0, -g),
        local_damping: 0.0,
        time_step: TimeStep::Fixed(1e-4),
        ..EngineConfig::default()
    });
    let v0 = DVec2::new(3.0, 12.0);
    e.add_particle(ParticleSpec::new(DVec2::new(0.0, 100.0), 1.0, 2500.0).with_velocity(v0))
        .unwrap();
    // Before any step the synchronised velocity is the initial one.
    assert_eq!(e.synchronized_velocities().unwrap()[0].0, v0);
    e.run(2000).unwrap();
    let t = e.time();
    let expected = DVec2::new(0.0, 100.0) + v0 * t + DVec2::new(0.0, -0.5 * g * t * t);
    assert!(
        (e.particles().position(0) - expected).length() < 1e-9,
        "{} vs {expected}",
        e.particles().position(0)
    );
    let (v, _) = e.synchronized_velocities().unwrap()[0];
    assert!((v - (v0 + DVec2::new(0.0, -g * t))).length() < 1e-9, "{v}");
    // The stored velocity is half a step behind.
    let half = v0 + DVec2::new(0.0, -g * (t - 0.5e-4));
    assert!((e.particles().velocity(0) - half).length() < 1e-9);
}

#[test]
fn a_phase_change_that_would_make_the_step_unstable_is_refused() {
    use dome_contact::glam::DVec2;
    use dome_contact::{
        ContactError, ContactLaw, ContactModel, Engine, EngineConfig, ParticleSpec, TimeStep,
    };
    let soft = ContactLaw {
        normal_stiffness: 1e6,
        shear_stiffness: 1e6,
        ..ContactLaw::default()
    };
    let stiff = ContactLaw {
        normal_stiffness: 1e10,
        shear_stiffness: 1e10,
        ..ContactLaw::default()
    };
    let mut model = ContactModel::new(2, soft).unwrap();
    model.set(1, 1, stiff).unwrap();
    let config = EngineConfig {
        gravity: DVec2::ZERO,
        time_step: TimeStep::Fraction(0.5),
        ..EngineConfig::default()
    };
    let mut e = Engine::new(config, model).unwrap();
    e.add_particle(ParticleSpec::new(DVec2::ZERO, 1.0, 2500.0))
        .unwrap();
    e.add_particle(ParticleSpec::new(DVec2::new(5.0, 0.0), 1.0, 2500.0))
        .unwrap();
    e.step().unwrap();
    assert!(matches!(
        e.set_material(1, 1),
        Err(ContactError::UnstableTimeStep { .. })
    ));
    assert_eq!(
        e.particles().bodies()[1].material,
        0,
        "unchanged on refusal"
    );
    assert!(matches!(
        e.set_material(1, 7),
        Err(ContactError::UnknownMaterial { .. })
    ));
    assert!(matches!(
        e.set_material(9, 0),
        Err(ContactError::NoSuchParticle { .. })
    ));
    // After re-resolving the step, the change is allowed.
    e.set_time_step(TimeStep::Fraction(0.5)).unwrap();
    e.set_material(1, 1).unwrap();
    e.step().unwrap();
}

#[test]
fn touching_average_weights_a_disk_and_the_disks_it_touches() {
    use dome_contact::glam::DVec2;
    use dome_contact::{ContactLaw, ContactModel, Engine, EngineConfig, ParticleSpec};
    let mut e = Engine::new(
        EngineConfig::default(),
        ContactModel::uniform(ContactLaw::default()).unwrap(),
    )
    .unwrap();
    // Radii 1 and 2 touching; radius 1 far away.
    e.add_particle(ParticleSpec::new(DVec2::ZERO, 1.0, 2500.0))
        .unwrap();
    e.add_particle(ParticleSpec::new(DVec2::new(3.0, 0.0), 2.0, 2500.0))
        .unwrap();
    e.add_particle(ParticleSpec::new(DVec2::new(20.0, 0.0), 1.0, 2500.0))
        .unwrap();
    e.update_neighbours();
    let avg = e.touching_average(&[10.0, 20.0, 30.0]).unwrap();
    // (1·10 + 4·20)/5 for both touching disks; the lone one keeps its own.
    assert!(
        (avg[0] - 18.0).abs() < 1e-12 && (avg[1] - 18.0).abs() < 1e-12,
        "{avg:?}"
    );
    assert_eq!(avg[2], 30.0);
    assert!(e.touching_average(&[1.0]).is_none());
}

/// A mass-scaling change keeps weights and forces and changes only inertia:
/// a disk at rest on the floor keeps its overlap `m g / k_n`, the critical
/// step grows as `√factor`, and a free disk (undamped) falls `factor` times
/// slower, exactly (constant force, central differences).
#[test]
fn scaling_the_inertia_keeps_the_weights_and_slows_the_motion() {
    let g = 9.81;
    let mut e = engine(EngineConfig {
        gravity: DVec2::new(0.0, -g),
        local_damping: 0.7,
        ..EngineConfig::default()
    });
    e.add_wall(Wall::polyline(
        vec![DVec2::new(-10.0, 0.0), DVec2::new(10.0, 0.0)],
        0,
    ))
    .unwrap();
    let resting = e
        .add_particle(
            ParticleSpec::new(DVec2::new(0.0, 1.5), 1.5, 2500.0).with_fixity(Fixity::NO_ROTATION),
        )
        .unwrap();
    let overlap = |e: &Engine| 1.5 - e.particles().position(resting).y;
    e.run(20_000).unwrap();
    let expected = e.particles().mass()[resting] * g / ContactLaw::default().normal_stiffness;
    assert!((overlap(&e) / expected - 1.0).abs() < 0.01);
    let critical = e.critical_time_step();
    let mass = e.particles().mass()[resting];

    e.scale_inertia(100.0).unwrap();
    assert_eq!(e.particles().mass()[resting], 100.0 * mass);
    approx::assert_relative_eq!(e.config().gravity.y, -g / 100.0, max_relative = 1e-15);
    approx::assert_relative_eq!(
        e.critical_time_step(),
        10.0 * critical,
        max_relative = 1e-12
    );
    let dt = e.resolve_time_step().unwrap();
    // Heavier, not pressed harder: still at rest on the same overlap.
    e.run(20_000).unwrap();
    assert!((overlap(&e) / expected - 1.0).abs() < 0.01);
    assert!(e.particles().velocity(resting).length() < 1e-6);

    // A free disk, undamped, scaled before its first step: it falls at
    // g / 100, x(t) = x0 − (g/100) t²/2 exactly.
    let mut free = engine(EngineConfig {
        gravity: DVec2::new(0.0, -g),
        local_damping: 0.0,
        time_step: TimeStep::Fixed(dt),
        ..EngineConfig::default()
    });
    free.add_particle(ParticleSpec::new(DVec2::new(5.0, 100.0), 1.0, 2500.0))
        .unwrap();
    free.scale_inertia(100.0).unwrap();
    free.run(1000).unwrap();
    let t = free.time();
    let drop = 100.0 - free.particles().position(0).y;
    approx::assert_relative_eq!(drop, 0.5 * (g / 100.0) * t * t, max_relative = 1e-9);

    // Not a factor.
    for bad in [0.0, -2.0, f64::NAN, f64::INFINITY] {
        assert_eq!(
            field_of(e.scale_inertia(bad).unwrap_err()),
            "scale_inertia.factor"
        );
    }
    assert_eq!(
        e.particles().mass()[resting],
        100.0 * mass,
        "a refusal changes nothing"
    );
}
