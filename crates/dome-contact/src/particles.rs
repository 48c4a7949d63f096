//! The particle store: disks in structure-of-arrays form, so that the pair
//! loop streams only the fields it reads.

use glam::DVec2;
use serde::{Deserialize, Serialize};

use crate::error::{finite, positive, ContactError};

/// What the integrator may change on a particle. A fixed degree of freedom
/// keeps the velocity that was set on it (zero, or a prescribed motion).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Fixity {
    /// Translation is prescribed: forces do not change the velocity.
    pub translation: bool,
    /// Rotation is prescribed: torques do not change the angular velocity.
    pub rotation: bool,
}

impl Fixity {
    /// Both degrees of freedom free.
    pub const FREE: Self = Self {
        translation: false,
        rotation: false,
    };
    /// Rotation locked, translation free: a disk that slides like a block.
    pub const NO_ROTATION: Self = Self {
        translation: false,
        rotation: true,
    };
    /// Moves only as prescribed (a boundary particle).
    pub const FIXED: Self = Self {
        translation: true,
        rotation: true,
    };
}

/// Everything needed to add one disk.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleSpec {
    /// Centre (m).
    pub position: DVec2,
    /// Velocity (m/s).
    pub velocity: DVec2,
    /// Angular velocity about the out-of-plane axis (rad/s, counter-clockwise positive).
    pub angular_velocity: f64,
    /// Radius (m).
    pub radius: f64,
    /// Density (kg/m³); mass is `ρ π R² t` with the engine's thickness `t` (MODEL.md §2).
    pub density: f64,
    /// Index into the contact model's materials.
    pub material: u16,
    /// Degrees of freedom the integrator may change.
    pub fixity: Fixity,
    /// Moment of inertia over a solid disk's `m R² / 2`, `f` (rotational
    /// inertia scaling; dimensionless, default 1). A contact point pushed
    /// across its contact moves `1 + 2/f` times as far as the centre alone
    /// would (3 for a solid disk), so a disk whose fastest mode is its
    /// contacts' shear with its spin, as in a packing with `k_s = k_n`,
    /// takes a step up to `√(3 / (1 + 2/f))` times longer (1.22 × at 2,
    /// 1.41 × at 4, `√3` at most). A rolling disk accelerates as
    /// `g sin θ / (1 + f/2)`.
    #[serde(default = "solid_disk")]
    pub rotational_inertia: f64,
}

fn solid_disk() -> f64 {
    1.0
}

impl ParticleSpec {
    /// A disk at rest of material 0, free to move.
    pub fn new(position: DVec2, radius: f64, density: f64) -> Self {
        Self {
            position,
            velocity: DVec2::ZERO,
            angular_velocity: 0.0,
            radius,
            density,
            material: 0,
            fixity: Fixity::FREE,
            rotational_inertia: 1.0,
        }
    }

    /// Same spec with its moment of inertia `factor` times a solid disk's
    /// ([`ParticleSpec::rotational_inertia`]).
    pub fn with_rotational_inertia(mut self, factor: f64) -> Self {
        self.rotational_inertia = factor;
        self
    }

    /// Same spec with another material.
    pub fn with_material(mut self, material: u16) -> Self {
        self.material = material;
        self
    }

    /// Same spec with another velocity.
    pub fn with_velocity(mut self, velocity: DVec2) -> Self {
        self.velocity = velocity;
        self
    }

    /// Same spec with other fixity.
    pub fn with_fixity(mut self, fixity: Fixity) -> Self {
        self.fixity = fixity;
        self
    }

    pub(crate) fn validate(&self) -> Result<(), ContactError> {
        finite("particle.position.x", self.position.x)?;
        finite("particle.position.y", self.position.y)?;
        finite("particle.velocity.x", self.velocity.x)?;
        finite("particle.velocity.y", self.velocity.y)?;
        finite("particle.angular_velocity", self.angular_velocity)?;
        positive("particle.radius", self.radius)?;
        positive("particle.density", self.density)?;
        positive("particle.rotational_inertia", self.rotational_inertia)?;
        Ok(())
    }
}

/// The fields of one disk that the pair loop reads, packed in one cache
/// line: a neighbour costs one line fetch instead of one per array.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[repr(C, align(64))]
pub struct Body {
    /// Centre (m) at the engine's time `t`.
    pub position: DVec2,
    /// Velocity (m/s) at `t − Δt/2` (leapfrog): the one the last drift used.
    pub velocity: DVec2,
    /// Angular velocity (rad/s, counter-clockwise positive), at `t − Δt/2`.
    pub angular_velocity: f64,
    /// Radius (m).
    pub radius: f64,
    /// Inverse mass (1/kg).
    pub inv_mass: f64,
    /// Material index.
    pub material: u16,
    /// Degrees of freedom the integrator may change.
    pub fixity: Fixity,
    /// Asleep ([`Particles::sleep`]): at rest where it is, not integrated,
    /// and its contacts with other sleepers are not re-evaluated (they keep
    /// their last force).
    pub asleep: bool,
}

/// The particle store. Hot fields are packed per particle in [`Body`]; the
/// rest are separate arrays. Index `i` addresses the same particle
/// everywhere; indices shift when particles are removed, the stable id does not.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Particles {
    pub(crate) body: Vec<Body>,
    pub(crate) id: Vec<u64>,
    pub(crate) rotation: Vec<f64>,
    pub(crate) mass: Vec<f64>,
    pub(crate) inv_inertia: Vec<f64>,
    pub(crate) external_force: Vec<DVec2>,
    pub(crate) external_torque: Vec<f64>,
    pub(crate) next_id: u64,
    /// Some external force or torque was set (else the loop skips them).
    pub(crate) has_loads: bool,
    /// The smallest radius (m), kept up to date on push and retain.
    pub(crate) smallest_radius: f64,
    /// How many bodies are asleep.
    pub(crate) sleeping: usize,
}

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.body.len()
    }
    /// True when the store is empty.
    pub fn is_empty(&self) -> bool {
        self.body.is_empty()
    }
    /// Kinematic state, radius, inverse mass, material and fixity, per particle.
    pub fn bodies(&self) -> &[Body] {
        &self.body
    }
    /// Stable ids (never reused within a store).
    pub fn id(&self) -> &[u64] {
        &self.id
    }
    /// Centre of particle `i` (m).
    pub fn position(&self, i: usize) -> DVec2 {
        self.body[i].position
    }
    /// Velocity of particle `i` (m/s).
    pub fn velocity(&self, i: usize) -> DVec2 {
        self.body[i].velocity
    }
    /// Radius of particle `i` (m).
    pub fn radius(&self, i: usize) -> f64 {
        self.body[i].radius
    }
    /// Rotation angles (rad, counter-clockwise), integrated from the angular velocity.
    pub fn rotation(&self) -> &[f64] {
        &self.rotation
    }
    /// Masses `ρ π R² t` (kg).
    pub fn mass(&self) -> &[f64] {
        &self.mass
    }
    /// The smallest radius in the store (m); infinite when it is empty.
    pub fn smallest_radius(&self) -> f64 {
        if self.body.is_empty() {
            f64::INFINITY
        } else {
            self.smallest_radius
        }
    }
    /// Moment of inertia of particle `i` about its axis, `½ m R²` (kg m²).
    pub fn inertia(&self, i: usize) -> f64 {
        1.0 / self.inv_inertia[i]
    }

    /// Set the velocity of particle `i` (m/s); for a particle with fixed
    /// translation this is its prescribed velocity. Wakes it.
    pub fn set_velocity(&mut self, i: usize, v: DVec2) -> Result<(), ContactError> {
        self.check_index(i)?;
        finite("velocity.x", v.x)?;
        finite("velocity.y", v.y)?;
        self.body[i].velocity = v;
        self.wake(i)
    }

    /// Set the angular velocity of particle `i` (rad/s). Wakes it.
    pub fn set_angular_velocity(&mut self, i: usize, w: f64) -> Result<(), ContactError> {
        self.check_index(i)?;
        self.body[i].angular_velocity = finite("angular_velocity", w)?;
        self.wake(i)
    }

    /// Put particle `i` to sleep: its velocity and spin are set to zero and
    /// it stays where it is, whatever the forces on it, until [`Self::wake`]
    /// (or a change of its velocity, spin or fixity). A pair of sleepers is
    /// not re-evaluated: it keeps the contact force last computed for it,
    /// that of the step before the second disk fell asleep (positions one
    /// step's motion earlier, dashpots included). It is as near to the
    /// force at rest as the disks were to rest.
    /// Deciding when a particle may sleep, and when the
    /// forces on it say it must wake, is the caller's model (dome-sim's
    /// `run.sleep`).
    pub fn sleep(&mut self, i: usize) -> Result<(), ContactError> {
        self.check_index(i)?;
        let b = &mut self.body[i];
        if !b.asleep {
            b.velocity = DVec2::ZERO;
            b.angular_velocity = 0.0;
            b.asleep = true;
            self.sleeping += 1;
        }
        Ok(())
    }

    /// Wake particle `i` (at rest; the integrator moves it from the next
    /// step on). Nothing happens to a particle that is awake.
    pub fn wake(&mut self, i: usize) -> Result<(), ContactError> {
        self.check_index(i)?;
        let b = &mut self.body[i];
        if b.asleep {
            b.asleep = false;
            self.sleeping = self.sleeping.saturating_sub(1);
        }
        Ok(())
    }

    /// How many particles are asleep.
    pub fn sleeping(&self) -> usize {
        self.sleeping
    }

    /// Set a constant external force on particle `i` (N), added every step
    /// until changed.
    pub fn set_external_force(&mut self, i: usize, f: DVec2) -> Result<(), ContactError> {
        self.check_index(i)?;
        finite("external_force.x", f.x)?;
        finite("external_force.y", f.y)?;
        self.external_force[i] = f;
        self.has_loads |= f != DVec2::ZERO;
        Ok(())
    }

    /// The constant external force on particle `i` (N); zero for an index
    /// out of range.
    pub fn external_force(&self, i: usize) -> DVec2 {
        self.external_force.get(i).copied().unwrap_or_default()
    }

    /// Set a constant external torque on particle `i` (N m).
    pub fn set_external_torque(&mut self, i: usize, t: f64) -> Result<(), ContactError> {
        self.check_index(i)?;
        self.external_torque[i] = finite("external_torque", t)?;
        self.has_loads |= t != 0.0;
        Ok(())
    }

    /// Set the fixity of particle `i`. Wakes it.
    pub fn set_fixity(&mut self, i: usize, fixity: Fixity) -> Result<(), ContactError> {
        self.check_index(i)?;
        self.body[i].fixity = fixity;
        self.wake(i)
    }

    /// Kinetic energy, translational plus rotational (J).
    pub fn kinetic_energy(&self) -> f64 {
        (0..self.len()).map(|i| self.kinetic_energy_of(i)).sum()
    }

    pub(crate) fn kinetic_energy_of(&self, i: usize) -> f64 {
        let b = &self.body[i];
        0.5 * self.mass[i] * b.velocity.length_squared()
            + 0.5 * b.angular_velocity * b.angular_velocity / self.inv_inertia[i]
    }

    /// Total linear momentum (kg m/s).
    pub fn momentum(&self) -> DVec2 {
        (0..self.len())
            .map(|i| self.mass[i] * self.body[i].velocity)
            .sum()
    }

    /// Total angular momentum about the origin, orbital plus spin (kg m²/s).
    pub fn angular_momentum(&self) -> f64 {
        (0..self.len())
            .map(|i| {
                let b = &self.body[i];
                self.mass[i] * b.position.perp_dot(b.velocity)
                    + b.angular_velocity / self.inv_inertia[i]
            })
            .sum()
    }

    pub(crate) fn check_index(&self, i: usize) -> Result<(), ContactError> {
        if i < self.len() {
            Ok(())
        } else {
            Err(ContactError::NoSuchParticle {
                index: i,
                count: self.len(),
            })
        }
    }

    /// Append a validated particle; returns its index.
    pub(crate) fn push(&mut self, spec: &ParticleSpec, thickness: f64) -> usize {
        let r = spec.radius;
        let mass = spec.density * std::f64::consts::PI * r * r * thickness;
        let inertia = spec.rotational_inertia * 0.5 * mass * r * r;
        self.body.push(Body {
            position: spec.position,
            velocity: spec.velocity,
            angular_velocity: spec.angular_velocity,
            radius: r,
            inv_mass: 1.0 / mass,
            material: spec.material,
            fixity: spec.fixity,
            asleep: false,
        });
        self.smallest_radius = if self.body.len() == 1 {
            r
        } else {
            self.smallest_radius.min(r)
        };
        self.id.push(self.next_id);
        self.next_id += 1;
        self.rotation.push(0.0);
        self.mass.push(mass);
        self.inv_inertia.push(1.0 / inertia);
        self.external_force.push(DVec2::ZERO);
        self.external_torque.push(0.0);
        self.len() - 1
    }

    /// Particle `i`'s mass and moment of inertia times `factor`, the
    /// weight of the difference carried by an opposing external force,
    /// `m (1 − factor) g`, so that its weight stays its own.
    pub(crate) fn scale_inertia_keeping_weight(&mut self, i: usize, factor: f64, gravity: DVec2) {
        self.external_force[i] += self.mass[i] * (1.0 - factor) * gravity;
        self.has_loads |= self.external_force[i] != DVec2::ZERO;
        self.mass[i] *= factor;
        self.body[i].inv_mass /= factor;
        self.inv_inertia[i] /= factor;
    }

    /// Keep the particles for which `keep[i]` is true, preserving order.
    pub(crate) fn retain(&mut self, keep: &[bool]) {
        fn filter<T: Copy>(v: &mut Vec<T>, keep: &[bool]) {
            let mut k = 0;
            for i in 0..v.len() {
                if keep[i] {
                    v[k] = v[i];
                    k += 1;
                }
            }
            v.truncate(k);
        }
        filter(&mut self.body, keep);
        filter(&mut self.id, keep);
        filter(&mut self.rotation, keep);
        filter(&mut self.mass, keep);
        filter(&mut self.inv_inertia, keep);
        filter(&mut self.external_force, keep);
        filter(&mut self.external_torque, keep);
        self.smallest_radius = self
            .body
            .iter()
            .map(|b| b.radius)
            .fold(f64::INFINITY, f64::min);
        self.sleeping = self.body.iter().filter(|b| b.asleep).count();
    }
}
