//! The time loop: velocity Verlet in SLLOD form for a periodic deformable cell.
//!
//! Equations of motion with velocities stored as fluctuations `v'` about `L x`:
//! `dx/dt = v' + L x`, `dv'/dt = F/m − L v'`, `dω/dt = T/I`, `dH/dt = L H`.
//! One step:
//! 1. half kick `v' += dt/2 (F/m − L v')`, `ω += dt/2 T/I`;
//! 2. drift `x += dt v'`, then the affine map `A = exp(L dt)` on positions and cell;
//! 3. neighbour rebuild if the displacements since the last build could exceed the skin;
//! 4. forces (springs from the half-step velocities, dashpots from predicted ones);
//! 5. half kick, with the `−L v'` term taken implicitly: `v' = (I + dt/2 L)⁻¹ (…)`.
//!
//! Forces are evaluated once per contact into a per-pair array, segment by segment of
//! the pair list (in parallel), each segment adding them to the particles it owns, then
//! the few contributions across segments: sums in a fixed order, no atomics, and
//! results bitwise independent of the number of threads.

mod checkpoint;
mod diagnostics;
mod erased;
mod forces;
mod prefetch;
mod rebuild;
mod segments;
mod setup;

pub use erased::{Built, Law, Rve};
pub use setup::{choose_time_step, Options, TimeStepPolicy, MIN_STEPS_PER_CONTACT};

use crate::cell::{affine_map, Cell};
use crate::contact::{ContactLaw, Dissipation, PairForce};
use crate::error::EngineError;
use crate::neighbor::Pair;
use crate::particles::Particles;
use forces::Body;
use nalgebra::{Matrix3, Vector3};
use prefetch::FarEnds;
use rayon::prelude::*;
use rebuild::displacement2;
use segments::Segments;
use setup::{chunk_len, sort_along_curve, validate_particles};

/// Counters of the engine's work.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Counters {
    pub steps: u64,
    pub rebuilds: u64,
    pub basis_reductions: u64,
}

/// A periodic packing of spheres with a contact law `L`, monomorphised. A clone is an
/// independent copy with the contact history (probes branch from one state).
#[derive(Clone)]
pub struct System<L: ContactLaw> {
    pub particles: Particles,
    cell: Cell,
    law: L,
    /// Imposed velocity gradient.
    pub velocity_gradient: Matrix3<f64>,
    /// Deformation gradient since the start, `Π exp(L dt)`; basis reductions of the
    /// cell do not change it.
    deformation: Matrix3<f64>,
    dt: f64,
    contact_time: f64,
    pub time: f64,
    pub counters: Counters,
    skin: f64,
    /// The neighbour list's reach for the largest pair: 2 r_max + law reach + skin.
    list_cutoff: f64,
    /// Whether the law's force jumps at touching (a dashpot that does not vanish at
    /// δ = 0): then the impulses at touching and parting are corrected for the instant
    /// inside the step, which keeps the collision second-order in dt.
    impulse_correction: bool,
    /// [`Options::parallel_min_pairs`].
    parallel_min_pairs: usize,
    pairs: Vec<Pair<L::History>>,
    pair_force: Vec<PairForce>,
    /// Per pair, `m Δx` of i (j gets the opposite): the position error of the leapfrog
    /// when a jumping force starts or stops inside a step (zero otherwise).
    pair_nudge: Vec<Vector3<f64>>,
    /// How the pair list is cut for the per-particle sums (a function of the list).
    segments: Segments,
    /// The pairs whose far ends each block fetches ahead.
    far_ends: FarEnds,
    /// The particles as the contacts read them, written by each step's first pass
    /// (positions again by a rebuild's wrap).
    bodies: Vec<Body>,
    /// What the contacts dissipated during the last step, per block of pairs.
    block_dissipation: Vec<Dissipation>,
    /// The pairs of the block that set a position correction in the last step.
    block_nudged: Vec<forces::NudgeRange>,
    /// [`Options::virial`].
    virial: bool,
    /// The contact virial `−Σ_c l ⊗ f` of the last force evaluation, per block of
    /// pairs (zeros, and not read, unless `virial`).
    block_virial: Vec<Matrix3<f64>>,
    /// What the contacts dissipated since the start.
    dissipated: Dissipation,
    /// Reduced positions and cell at the last build, for the rebuild criterion.
    s_at_build: Vec<Vector3<f64>>,
    h_at_build_inv: Matrix3<f64>,
}

impl<L: ContactLaw> System<L> {
    /// Set up a system; positions are wrapped into the cell and forces evaluated.
    pub fn new(
        mut particles: Particles,
        cell: Cell,
        law: L,
        options: Options,
    ) -> Result<Self, EngineError> {
        validate_particles(&particles)?;
        let (dt, contact_time) = choose_time_step(&law, &particles, &options.time_step)?;
        if !(options.skin_fraction > 0.0 && options.skin_fraction.is_finite()) {
            return Err(EngineError::invalid(
                "skin_fraction",
                options.skin_fraction,
                "> 0 (a fraction of the largest diameter, typically 0.05–0.3)",
            ));
        }
        if options.sort_particles {
            sort_along_curve(&mut particles, &cell);
        }
        let skin = options.skin_fraction * 2.0 * particles.max_radius();
        let list_cutoff =
            2.0 * particles.max_radius() + law.max_reach(particles.max_radius()) + skin;
        let impulse_correction = law.jumps_at_touch();
        let mut sys = Self {
            particles,
            cell,
            law,
            velocity_gradient: Matrix3::zeros(),
            deformation: Matrix3::identity(),
            dt,
            contact_time,
            time: 0.0,
            counters: Counters::default(),
            skin,
            list_cutoff,
            impulse_correction,
            parallel_min_pairs: options.parallel_min_pairs,
            pairs: Vec::new(),
            pair_force: Vec::new(),
            pair_nudge: Vec::new(),
            segments: Segments::default(),
            far_ends: FarEnds::default(),
            bodies: Vec::new(),
            block_dissipation: Vec::new(),
            block_nudged: Vec::new(),
            virial: options.virial,
            block_virial: Vec::new(),
            dissipated: Dissipation::default(),
            s_at_build: Vec::new(),
            h_at_build_inv: Matrix3::identity(),
        };
        sys.bodies = Body::of(&sys.particles);
        sys.rebuild()?;
        // The initial evaluation must not stretch the tangential springs: dt = 0.
        sys.compute_forces(0.0);
        Ok(sys)
    }

    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The shortest binary contact duration in the scene (the lightest pair).
    pub fn contact_time(&self) -> f64 {
        self.contact_time
    }

    pub fn cell(&self) -> &Cell {
        &self.cell
    }

    pub fn law(&self) -> &L {
        &self.law
    }

    /// The law, to change a parameter between stages (e.g. friction after a
    /// frictionless preparation). The time step is not re-chosen: a change that
    /// shortens the contact duration needs a new system.
    pub fn law_mut(&mut self) -> &mut L {
        &mut self.law
    }

    /// Deformation gradient `F` of the cell since the start (`H = F H_0` up to a change
    /// of basis).
    pub fn deformation(&self) -> &Matrix3<f64> {
        &self.deformation
    }

    pub fn pairs(&self) -> &[Pair<L::History>] {
        &self.pairs
    }

    /// Run `n` steps.
    pub fn run(&mut self, n: u64) -> Result<(), EngineError> {
        for _ in 0..n {
            self.step()?;
        }
        Ok(())
    }

    /// Items per rayon task of the passes over `n` particles (kicks, drift, affine map,
    /// rebuild): all in one task, run where the caller is, when the pair pass is not
    /// shared out either. A step of a small system takes a few hundred microseconds,
    /// and waking the other threads for its few microseconds of kicks made 2 threads
    /// take 22 % longer than 1 at N = 1000 (BENCHMARKS.md).
    fn task_len(&self, n: usize) -> usize {
        if self.shared() {
            chunk_len(n)
        } else {
            n.max(1)
        }
    }

    /// Whether the step is shared out over the threads ([`Options::parallel_min_pairs`]).
    fn shared(&self) -> bool {
        self.pairs.len() >= self.parallel_min_pairs
    }

    pub fn step(&mut self) -> Result<(), EngineError> {
        let dt = self.dt;
        let half = 0.5 * dt;
        let l = self.velocity_gradient;
        let chunk = self.task_len(self.particles.len());
        let p = &mut self.particles;

        // 1–3: half kick, predicted velocities, drift, affine map, and the largest
        // displacement since the last build, in one pass over the particles. The cell
        // is mapped first: the displacement is measured in the new one.
        let affine = (l != Matrix3::zeros()).then(|| affine_map(&l, dt));
        if let Some(m) = affine {
            self.cell.deform(&m);
            self.deformation = m * self.deformation;
        }
        let h = *self.cell.matrix();
        let max_d2 = (
            p.x.par_chunks_mut(chunk),
            p.v.par_chunks_mut(chunk),
            p.w.par_chunks_mut(chunk),
            self.bodies.par_chunks_mut(chunk),
            p.force.par_chunks(chunk),
            p.torque.par_chunks(chunk),
            p.radius.par_chunks(chunk),
            p.inv_mass.par_chunks(chunk),
            p.inv_inertia.par_chunks(chunk),
            self.s_at_build.par_chunks(chunk),
        )
            .into_par_iter()
            .map(|(x, v, w, b, f, t, r, im, ii, s0)| {
                // All of one length (re-sliced, so that the indexing needs no checks).
                let n = x.len();
                let (v, w, b) = (&mut v[..n], &mut w[..n], &mut b[..n]);
                let (f, t, r, im, ii, s0) =
                    (&f[..n], &t[..n], &r[..n], &im[..n], &ii[..n], &s0[..n]);
                let mut max_d2 = 0.0f64;
                for k in 0..n {
                    let a = f[k] * im[k] - l * v[k];
                    let alpha = t[k] * ii[k];
                    v[k] += a * half;
                    w[k] += alpha * half;
                    x[k] += v[k] * dt;
                    if let Some(m) = affine {
                        x[k] = m * x[k];
                    }
                    max_d2 = max_d2.max(displacement2(&x[k], &h, &s0[k]));
                    b[k] = Body {
                        x: x[k],
                        v: v[k],
                        w: w[k],
                        // v_{n+1} ≈ v_{n+1/2} + dt/2 a_n: second order, for the dashpots.
                        v_pred: v[k] + a * half,
                        w_pred: w[k] + alpha * half,
                        radius: r[k],
                        inv_mass: im[k],
                    };
                }
                max_d2
            })
            .reduce(|| 0.0, f64::max);
        if self.rebuild_due(max_d2) {
            self.rebuild()?;
        }

        // 4.
        self.compute_forces(dt);

        // 5.
        let implicit =
            (Matrix3::identity() + l * half)
                .try_inverse()
                .ok_or(EngineError::Unstable {
                    step: self.counters.steps,
                    what: "velocity gradient too large for the time step".into(),
                })?;
        let p = &mut self.particles;
        (
            p.v.par_chunks_mut(chunk),
            p.w.par_chunks_mut(chunk),
            p.force.par_chunks(chunk),
            p.torque.par_chunks(chunk),
            p.inv_mass.par_chunks(chunk),
            p.inv_inertia.par_chunks(chunk),
        )
            .into_par_iter()
            .for_each(|(v, w, f, t, im, ii)| {
                for k in 0..v.len() {
                    v[k] = implicit * (v[k] + f[k] * (im[k] * half));
                    w[k] += t[k] * (ii[k] * half);
                }
            });
        self.time += dt;
        self.counters.steps += 1;
        Ok(())
    }
}
