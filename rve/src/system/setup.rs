//! Setting a system up: the time step from the contact law, the particles' checks, the
//! space-filling-curve order, and the engine's options.

use crate::cell::Cell;
use crate::contact::ContactLaw;
use crate::error::EngineError;
use crate::particles::Particles;
use nalgebra::Vector3;

/// How the time step is chosen.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeStepPolicy {
    /// Requested step; `None` picks `t_c / steps_per_contact`.
    pub dt: Option<f64>,
    /// Steps per shortest contact duration (default 50, MercuryDPM's and Luding's rule).
    pub steps_per_contact: f64,
    /// Accept a requested step larger than `t_c / steps_per_contact` (down to t_c/10).
    pub allow_large_dt: bool,
    /// Impact speed used for speed-dependent contact durations (Hertz).
    pub reference_speed: f64,
}

impl Default for TimeStepPolicy {
    fn default() -> Self {
        Self {
            dt: None,
            steps_per_contact: 50.0,
            allow_large_dt: false,
            reference_speed: 1.0,
        }
    }
}

/// Below this many steps per contact the explicit integration of a dense packing is
/// no longer stable (several contacts per particle stiffen the system).
pub const MIN_STEPS_PER_CONTACT: f64 = 10.0;

/// Engine options.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    pub time_step: TimeStepPolicy,
    /// Verlet skin as a fraction of the largest diameter.
    pub skin_fraction: f64,
    /// Sort particles along a space-filling curve at start-up, for cache locality.
    pub sort_particles: bool,
    /// The fewest pairs for which the step is shared out over the threads (the pair
    /// pass by segments of the pair list, and the per-particle passes); below it the
    /// list is one segment and one thread does all of it. A small RVE in a sweep runs
    /// beside others that keep the other threads busy. The segments fix the order of
    /// each particle's force sum: this threshold, never the number of threads, decides
    /// a shared system's last bits. (Without `sort_particles` most pairs cross
    /// segments, and the pass over those entries grows with them.)
    pub parallel_min_pairs: usize,
    /// Sum the contact virial in the force pass, for [`System::stress_parts`] after
    /// every step (a servo reads it each step). Off, the pass skips the nine products
    /// per contact and `stress_parts` sums the virial in a pass of its own, as LAMMPS
    /// sums its virial only on the steps that output it.
    pub virial: bool,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            time_step: TimeStepPolicy::default(),
            skin_fraction: 0.1,
            sort_particles: true,
            parallel_min_pairs: 8192,
            virial: true,
        }
    }
}

/// Work items per rayon task: large enough that scheduling costs little, and a single
/// chunk when there is one thread.
pub(super) fn chunk_len(n: usize) -> usize {
    let threads = rayon::current_num_threads().max(1);
    if threads == 1 {
        return n.max(1);
    }
    (n / (4 * threads)).max(512)
}

pub(super) fn validate_particles(p: &Particles) -> Result<(), EngineError> {
    if p.is_empty() {
        return Err(EngineError::invalid(
            "particles",
            0.0,
            "at least 1 particle",
        ));
    }
    for i in 0..p.len() {
        let r = p.radius[i];
        if !(r > 0.0 && r.is_finite()) {
            return Err(EngineError::invalid(
                &format!("radius of particle {i}"),
                r,
                "> 0 and finite",
            ));
        }
        let m = 1.0 / p.inv_mass[i];
        if !(m > 0.0 && m.is_finite()) {
            return Err(EngineError::invalid(
                &format!("mass of particle {i}"),
                m,
                "> 0 and finite",
            ));
        }
        if !p.x[i]
            .iter()
            .chain(p.v[i].iter())
            .chain(p.w[i].iter())
            .all(|c| c.is_finite())
        {
            return Err(EngineError::invalid(
                &format!("position/velocity of particle {i}"),
                f64::NAN,
                "finite numbers",
            ));
        }
    }
    Ok(())
}

/// The time step from the shortest contact duration (the lightest, smallest pair).
pub fn choose_time_step<L: ContactLaw>(
    law: &L,
    p: &Particles,
    policy: &TimeStepPolicy,
) -> Result<(f64, f64), EngineError> {
    if policy.steps_per_contact.is_nan() || policy.steps_per_contact < MIN_STEPS_PER_CONTACT {
        return Err(EngineError::invalid(
            "steps_per_contact",
            policy.steps_per_contact,
            &format!(">= {MIN_STEPS_PER_CONTACT} (50 recommended)"),
        ));
    }
    let m_min = p
        .inv_mass
        .iter()
        .map(|im| 1.0 / im)
        .fold(f64::INFINITY, f64::min);
    let r_min = p.min_radius();
    let t_c = law.contact_time(0.5 * m_min, 0.5 * r_min, policy.reference_speed);
    if !(t_c > 0.0 && t_c.is_finite()) {
        return Err(EngineError::invalid(
            "contact law",
            t_c,
            "parameters giving a finite, positive contact duration (check stiffness and damping)",
        ));
    }
    let default = t_c / policy.steps_per_contact;
    match policy.dt {
        None => Ok((default, t_c)),
        Some(dt) => {
            let hard = t_c / MIN_STEPS_PER_CONTACT;
            if !(dt > 0.0 && dt.is_finite()) {
                return Err(EngineError::invalid("dt", dt, "> 0"));
            }
            if dt > hard || (dt > default * (1.0 + 1e-12) && !policy.allow_large_dt) {
                let limit = if policy.allow_large_dt { hard } else { default };
                return Err(EngineError::TimeStepTooLarge {
                    dt,
                    limit,
                    contact_time: t_c,
                    overridable: !policy.allow_large_dt && dt <= hard,
                });
            }
            Ok((dt, t_c))
        }
    }
}

/// Sort particles along a Morton (Z-order) curve of their reduced coordinates.
pub(super) fn sort_along_curve(p: &mut Particles, cell: &Cell) {
    fn spread(mut v: u64) -> u64 {
        v &= 0x1f_ffff;
        v = (v | (v << 32)) & 0x1f00000000ffff;
        v = (v | (v << 16)) & 0x1f0000ff0000ff;
        v = (v | (v << 8)) & 0x100f00f00f00f00f;
        v = (v | (v << 4)) & 0x10c30c30c30c30c3;
        v = (v | (v << 2)) & 0x1249249249249249;
        v
    }
    let key = |x: &Vector3<f64>| {
        let s = cell.to_reduced(&cell.wrap(x).0);
        let q = |c: f64| ((c * 1024.0) as u64).min(1023);
        spread(q(s[0])) | (spread(q(s[1])) << 1) | (spread(q(s[2])) << 2)
    };
    let mut order: Vec<usize> = (0..p.len()).collect();
    let keys: Vec<u64> = p.x.iter().map(key).collect();
    order.sort_by_key(|&k| (keys[k], k));
    p.permute(&order);
}
