//! The two-sphere collision, the standard check of a contact law, run through the full
//! engine (a large periodic cell with two spheres in it).
//!
//! Measurements: the contact starts and ends where the overlap δ crosses zero, found
//! by linear interpolation between steps (δ is C¹ there, so the error is O(dt²)); the
//! maximum overlap from the parabola through the three samples around the largest one;
//! restitution `e = v_n'/v_n` and tangential restitution `β = −v_t'·t̂/|v_t|` of the
//! contact points, from the velocities once the spheres have separated.

use crate::cell::Cell;
use crate::error::EngineError;
use crate::particles::Particles;
use crate::system::{Law, Options, Rve, TimeStepPolicy};
use nalgebra::Vector3;

/// The set-up of a collision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CollisionSpec {
    pub radius: f64,
    pub density: f64,
    /// Relative normal approach speed.
    pub normal_speed: f64,
    /// Initial relative tangential speed of the contact points (no initial spin).
    pub tangential_speed: f64,
    /// Steps per contact duration: `dt = t_c / dt_fraction`.
    pub dt_fraction: f64,
    /// Where inside a step the spheres touch, in [0, 1): the set-up's gap is
    /// `(2 + phase) dt v_n`. Sweeping it shows that no accuracy figure depends on a
    /// lucky alignment of the impact with the step.
    pub onset_phase: f64,
}

/// What was measured.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CollisionMeasurement {
    pub contact_duration: f64,
    pub restitution: f64,
    pub max_overlap: f64,
    /// The overlap where the normal force first vanishes on unloading: the plastic
    /// overlap δ0 of a plastic law; 0 when the force vanishes only at parting.
    pub zero_force_overlap: f64,
    /// `None` for a head-on impact.
    pub tangential_restitution: Option<f64>,
    pub dt: f64,
    pub steps_in_contact: u64,
    /// (overlap, normal force on the first sphere) at every step in contact: the
    /// force–overlap loop.
    #[serde(skip)]
    pub loop_samples: Vec<(f64, f64)>,
}

/// Run a collision of two identical spheres with contact law `law`.
pub fn collide(law: &dyn Law, spec: &CollisionSpec) -> Result<CollisionMeasurement, EngineError> {
    for (field, v) in [
        ("radius", spec.radius),
        ("density", spec.density),
        ("speed", spec.normal_speed),
    ] {
        if !(v > 0.0 && v.is_finite()) {
            return Err(EngineError::invalid(field, v, "> 0"));
        }
    }
    if !(spec.tangential_speed.is_finite() && spec.tangential_speed >= 0.0) {
        return Err(EngineError::invalid(
            "tangential-speed",
            spec.tangential_speed,
            ">= 0",
        ));
    }
    if spec.dt_fraction.is_nan() || spec.dt_fraction < crate::system::MIN_STEPS_PER_CONTACT {
        return Err(EngineError::invalid(
            "dt-fraction",
            spec.dt_fraction,
            &format!(
                ">= {} (50 recommended)",
                crate::system::MIN_STEPS_PER_CONTACT
            ),
        ));
    }
    if !(0.0..1.0).contains(&spec.onset_phase) {
        return Err(EngineError::invalid(
            "onset-phase",
            spec.onset_phase,
            "[0, 1)",
        ));
    }
    let r = spec.radius;
    let mut particles = Particles::default();
    let box_len = 20.0 * r;
    let n = Vector3::new(1.0, 0.0, 0.0);
    let t = Vector3::new(0.0, 1.0, 0.0);
    let m = grainlaw_cg::sphere_mass(spec.density, r);
    let t_c = law.contact_time(0.5 * m, 0.5 * r, spec.normal_speed);
    let dt = t_c / spec.dt_fraction;
    let gap = (2.0 + spec.onset_phase) * dt * spec.normal_speed;
    let centre = Vector3::repeat(0.5 * box_len);
    particles.push(centre + n * (r + 0.5 * gap), r, spec.density);
    particles.push(centre - n * (r + 0.5 * gap), r, spec.density);
    // Relative velocity of i (the first) to j: −v_n n + v_t t, split between the two.
    let v_rel = -n * spec.normal_speed + t * spec.tangential_speed;
    particles.v[0] = v_rel * 0.5;
    particles.v[1] = -v_rel * 0.5;
    let options = Options {
        time_step: TimeStepPolicy {
            dt: Some(dt),
            steps_per_contact: spec.dt_fraction,
            allow_large_dt: true,
            reference_speed: spec.normal_speed,
        },
        sort_particles: false,
        ..Options::default()
    };
    let cell = Cell::orthogonal(box_len, box_len, box_len).expect("a cube is a valid cell");
    let mut sys = law.system(particles, cell, options)?;

    let overlap = |s: &dyn Rve| {
        let p = s.particles();
        2.0 * r - (p.x[0] - p.x[1]).norm()
    };
    // The normal force on the first sphere (repulsive positive).
    let normal_force = |s: &dyn Rve| {
        let p = s.particles();
        p.force[0].dot(&(p.x[0] - p.x[1]).normalize())
    };
    let mut prev = overlap(&*sys);
    let mut start = None;
    let mut end = None;
    let mut samples: Vec<(f64, f64)> = Vec::new(); // (time, overlap) while in contact
    let mut forces: Vec<f64> = Vec::new(); // the normal force at each sample
    let max_steps = (200.0 * spec.dt_fraction) as u64 + 100;
    for _ in 0..max_steps {
        let t0 = sys.time();
        sys.step()?;
        let d = overlap(&*sys);
        if start.is_none() && d > 0.0 {
            start = Some(t0 + dt * (-prev) / (d - prev));
        }
        if start.is_some() {
            if d > 0.0 {
                samples.push((sys.time(), d));
                forces.push(normal_force(&*sys));
            } else {
                end = Some(t0 + dt * prev / (prev - d));
                break;
            }
        }
        prev = d;
    }
    let (Some(t_start), Some(t_end)) = (start, end) else {
        return Err(EngineError::NotSeparated { contact_times: 200 });
    };
    // The last contact impulse is split over two half kicks: read the velocities once
    // the spheres have flown freely for a full step.
    sys.step()?;
    sys.step()?;
    let p = sys.particles();
    let v_rel_after = p.v[0] - p.v[1];
    // Against the line of centres at parting: a tangential impact turns it slightly.
    let n_end = (p.x[0] - p.x[1]).normalize();
    let t_dir = (t - n_end * t.dot(&n_end)).normalize();
    let restitution = v_rel_after.dot(&n_end) / spec.normal_speed;
    let tangential_restitution = (spec.tangential_speed > 0.0).then(|| {
        // Contact-point velocity: v_t + n × (a_i ω_i + a_j ω_j) with a = r once apart.
        let vt =
            v_rel_after - n_end * v_rel_after.dot(&n_end) + n_end.cross(&(p.w[0] * r + p.w[1] * r));
        -vt.dot(&t_dir) / spec.tangential_speed
    });
    Ok(CollisionMeasurement {
        contact_duration: t_end - t_start,
        restitution,
        max_overlap: parabolic_max(&samples),
        zero_force_overlap: zero_force_overlap(&samples, &forces),
        loop_samples: samples
            .iter()
            .map(|s| s.1)
            .zip(forces.iter().copied())
            .collect(),
        tangential_restitution,
        dt,
        steps_in_contact: samples.len() as u64,
    })
}

/// The overlap where the normal force first vanishes after the largest overlap, by
/// linear interpolation between the samples around the sign change (0 when the force
/// stays positive until the spheres part).
fn zero_force_overlap(samples: &[(f64, f64)], forces: &[f64]) -> f64 {
    let peak = samples
        .iter()
        .enumerate()
        .max_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
        .map_or(0, |(k, _)| k);
    (peak + 1..forces.len())
        .find(|&k| forces[k] <= 0.0)
        .map_or(0.0, |k| {
            let (d0, d1) = (samples[k - 1].1, samples[k].1);
            let (f0, f1) = (forces[k - 1], forces[k]);
            d0 + (d1 - d0) * f0 / (f0 - f1)
        })
}

/// The vertex of the parabola through the largest sample and its neighbours.
fn parabolic_max(samples: &[(f64, f64)]) -> f64 {
    let k = samples
        .iter()
        .enumerate()
        .max_by(|a, b| a.1 .1.total_cmp(&b.1 .1))
        .map(|(k, _)| k)
        .unwrap_or(0);
    if k == 0 || k + 1 >= samples.len() {
        return samples.get(k).map_or(0.0, |s| s.1);
    }
    let (y0, y1, y2) = (samples[k - 1].1, samples[k].1, samples[k + 1].1);
    let denom = y0 - 2.0 * y1 + y2;
    if denom >= 0.0 {
        return y1;
    }
    y1 - 0.125 * (y2 - y0).powi(2) / denom
}
