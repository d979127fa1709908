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
//! Forces are evaluated once per contact into a per-pair array (in parallel), then each
//! particle sums its own contacts in a fixed order: no atomics, and results are bitwise
//! independent of the number of threads.

use crate::cell::{affine_map, Cell};
use crate::contact::{ContactLaw, ContactState, PairForce};
use crate::error::EngineError;
use crate::neighbor::{build_pairs, carry_over, image_vectors, particle_incidence, Pair};
use crate::particles::Particles;
use grainlaw_cg::{Contact, Snapshot};
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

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
}

impl Default for Options {
    fn default() -> Self {
        Self {
            time_step: TimeStepPolicy::default(),
            skin_fraction: 0.1,
            sort_particles: true,
        }
    }
}

/// Counters of the engine's work.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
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
    pairs: Vec<Pair<L::History>>,
    pair_force: Vec<PairForce>,
    /// Per pair, `m Δx` of i (j gets the opposite): the position error of the leapfrog
    /// when a jumping force starts or stops inside a step (zero otherwise).
    pair_nudge: Vec<Vector3<f64>>,
    incidence_start: Vec<u32>,
    incidence: Vec<u32>,
    v_pred: Vec<Vector3<f64>>,
    w_pred: Vec<Vector3<f64>>,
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
        let list_cutoff = 2.0 * particles.max_radius() + law.reach() + skin;
        let n = particles.len();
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
            pairs: Vec::new(),
            pair_force: Vec::new(),
            pair_nudge: Vec::new(),
            incidence_start: vec![0; n + 1],
            incidence: Vec::new(),
            v_pred: vec![Vector3::zeros(); n],
            w_pred: vec![Vector3::zeros(); n],
            s_at_build: Vec::new(),
            h_at_build_inv: Matrix3::identity(),
        };
        sys.rebuild()?;
        sys.v_pred.copy_from_slice(&sys.particles.v);
        sys.w_pred.copy_from_slice(&sys.particles.w);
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

    /// Contact and kinetic parts of the stress, `−(1/V) Σ_c l ⊗ f` (whole, not
    /// symmetrised) and `−(1/V) Σ_p m v' ⊗ v'`, over the pairs in contact now — the
    /// same pairs, forces and sums as `grainlaw_cg::Tensors` of [`System::snapshot`],
    /// without building one. (A pair that parted during the step carries an event
    /// correction of its impulse but is no longer a contact; neither counts it.)
    pub fn stress_parts(&self) -> (Matrix3<f64>, Matrix3<f64>) {
        let images = image_vectors(&self.cell);
        let p = &self.particles;
        let reach = self.law.reach();
        let chunk = 4096;
        let contact = self
            .pairs
            .par_chunks(chunk)
            .zip(self.pair_force.par_chunks(chunk))
            .map(|(pairs, forces)| {
                let mut acc = Matrix3::zeros();
                for (pair, f) in pairs.iter().zip(forces) {
                    let (i, j) = (pair.i as usize, pair.j as usize);
                    let r = p.x[i] - p.x[j] - images[pair.shift as usize];
                    let limit = p.radius[i] + p.radius[j] + reach;
                    if r.norm_squared() < limit * limit {
                        acc -= r * f.force.transpose();
                    }
                }
                acc
            })
            .collect::<Vec<_>>()
            .into_iter()
            .fold(Matrix3::zeros(), |a, b| a + b);
        let mut kinetic = Matrix3::zeros();
        for (v, im) in p.v.iter().zip(&p.inv_mass) {
            kinetic -= v * v.transpose() / *im;
        }
        let v = self.cell.volume();
        (contact / v, kinetic / v)
    }

    /// Power of the contact forces and torques on the fluctuation motion,
    /// `Σ_p F_p·v'_p + T_p·ω_p`, at the current (full-step) velocities.
    pub fn fluctuation_power(&self) -> f64 {
        let p = &self.particles;
        (0..p.len())
            .map(|k| p.force[k].dot(&p.v[k]) + p.torque[k].dot(&p.w[k]))
            .sum()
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

    pub fn step(&mut self) -> Result<(), EngineError> {
        let dt = self.dt;
        let half = 0.5 * dt;
        let l = self.velocity_gradient;
        let p = &mut self.particles;
        let chunk = chunk_len(p.len());

        // 1–2: half kick, predicted velocities, drift.
        (
            p.x.par_chunks_mut(chunk),
            p.v.par_chunks_mut(chunk),
            p.w.par_chunks_mut(chunk),
            self.v_pred.par_chunks_mut(chunk),
            self.w_pred.par_chunks_mut(chunk),
            p.force.par_chunks(chunk),
            p.torque.par_chunks(chunk),
            p.inv_mass.par_chunks(chunk),
            p.inv_inertia.par_chunks(chunk),
        )
            .into_par_iter()
            .for_each(|(x, v, w, vp, wp, f, t, im, ii)| {
                for k in 0..x.len() {
                    let a = f[k] * im[k] - l * v[k];
                    let alpha = t[k] * ii[k];
                    v[k] += a * half;
                    w[k] += alpha * half;
                    // v_{n+1} ≈ v_{n+1/2} + dt/2 a_n: second order, for the dashpots.
                    vp[k] = v[k] + a * half;
                    wp[k] = w[k] + alpha * half;
                    x[k] += v[k] * dt;
                }
            });
        if l != Matrix3::zeros() {
            let a = affine_map(&l, dt);
            p.x.par_chunks_mut(chunk).for_each(|xs| {
                for x in xs {
                    *x = a * *x;
                }
            });
            self.cell.deform(&a);
            self.deformation = a * self.deformation;
        }

        // 3.
        if self.needs_rebuild() {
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

    /// Whether any pair could have closed by more than the skin since the last build:
    /// twice the largest non-affine displacement plus the affine stretch of the cut-off.
    fn needs_rebuild(&self) -> bool {
        let h = self.cell.matrix();
        let x = &self.particles.x;
        let max_d2 = x
            .par_iter()
            .zip(self.s_at_build.par_iter())
            .with_min_len(4096)
            .map(|(x, s0)| (x - h * s0).norm_squared())
            .reduce(|| 0.0, f64::max);
        let stretch = (h * self.h_at_build_inv - Matrix3::identity()).norm();
        2.0 * max_d2.sqrt() + stretch * self.list_cutoff >= self.skin
    }

    /// Reduce the cell basis, wrap the positions, rebuild the pair list and carry the
    /// contact history over.
    fn rebuild(&mut self) -> Result<(), EngineError> {
        if self.cell.reduce_basis().is_some() {
            self.counters.basis_reductions += 1;
        }
        let widths = self.cell.perpendicular_widths();
        if widths.min() <= 2.0 * self.list_cutoff {
            return Err(EngineError::CellTooSmall {
                width: widths.min(),
                required: 2.0 * self.list_cutoff,
            });
        }
        let cell = &self.cell;
        let steps = self.counters.steps;
        let bad = self
            .particles
            .x
            .par_iter_mut()
            .map(|x| {
                if !x.iter().all(|c| c.is_finite()) {
                    return 1usize;
                }
                *x = cell.wrap(x).0;
                0
            })
            .sum::<usize>();
        if bad > 0 {
            return Err(EngineError::Unstable {
                step: steps,
                what: format!("{bad} particle position(s) became non-finite"),
            });
        }
        let mut pairs = build_pairs(
            &self.cell,
            &self.particles.x,
            &self.particles.radius,
            self.law.reach() + self.skin,
        );
        self.pair_force = carry_over(&self.pairs, &self.pair_force, &mut pairs);
        self.pairs = pairs;
        self.pair_nudge = vec![Vector3::zeros(); self.pairs.len()];
        let (start, entries) = particle_incidence(self.particles.len(), &self.pairs);
        self.incidence_start = start;
        self.incidence = entries;
        self.s_at_build = self
            .particles
            .x
            .iter()
            .map(|x| self.cell.to_reduced(x))
            .collect();
        self.h_at_build_inv = *self.cell.inverse();
        self.counters.rebuilds += 1;
        Ok(())
    }

    /// Evaluate every pair, then sum per particle. `dt` is the spring increment time
    /// (zero for the evaluation at set-up).
    ///
    /// With several threads the pairs are evaluated in parallel into `pair_force` and
    /// each particle then sums its own pairs in pair order. With one thread the same
    /// sums are made by scattering in pair order while evaluating, which adds to every
    /// particle in exactly the same order: bit-identical, one pass fewer.
    fn compute_forces(&mut self, dt: f64) {
        let images = image_vectors(&self.cell);
        let ctx = PairContext {
            law: &self.law,
            images: &images,
            l: self.velocity_gradient,
            corrected: self.impulse_correction && dt > 0.0,
            dt,
        };
        let p = &mut self.particles;
        let kin = Kinematics {
            x: &p.x,
            v: &p.v,
            w: &p.w,
            v_pred: &self.v_pred,
            w_pred: &self.w_pred,
            radius: &p.radius,
            inv_mass: &p.inv_mass,
        };
        let nudged = if rayon::current_num_threads() == 1 {
            let (force, torque) = (&mut p.force, &mut p.torque);
            force.fill(Vector3::zeros());
            torque.fill(Vector3::zeros());
            let mut nudged = false;
            for ((pair, o), nu) in self
                .pairs
                .iter_mut()
                .zip(&mut self.pair_force)
                .zip(&mut self.pair_nudge)
            {
                nudged |= ctx.evaluate(&kin, pair, o, nu);
                let (i, j) = (pair.i as usize, pair.j as usize);
                force[i] += o.force;
                torque[i] += o.torque_i;
                force[j] -= o.force;
                torque[j] += o.torque_j;
            }
            nudged
        } else {
            let chunk = chunk_len(self.pairs.len());
            let nudged = self
                .pairs
                .par_chunks_mut(chunk)
                .zip(self.pair_force.par_chunks_mut(chunk))
                .zip(self.pair_nudge.par_chunks_mut(chunk))
                .map(|((pairs, out), nudge)| {
                    let mut nudged = false;
                    for ((pair, o), nu) in
                        pairs.iter_mut().zip(out.iter_mut()).zip(nudge.iter_mut())
                    {
                        nudged |= ctx.evaluate(&kin, pair, o, nu);
                    }
                    nudged
                })
                .reduce(|| false, |a, b| a || b);
            let pf = &self.pair_force;
            let start = &self.incidence_start;
            let entries = &self.incidence;
            let chunk = chunk_len(p.len());
            p.force
                .par_chunks_mut(chunk)
                .zip(p.torque.par_chunks_mut(chunk))
                .enumerate()
                .for_each(|(c, (f, t))| {
                    for k in 0..f.len() {
                        let i = c * chunk + k;
                        let mut fi = Vector3::zeros();
                        let mut ti = Vector3::zeros();
                        for &e in &entries[start[i] as usize..start[i + 1] as usize] {
                            let q = &pf[(e >> 1) as usize];
                            if e & 1 == 0 {
                                fi += q.force;
                                ti += q.torque_i;
                            } else {
                                fi -= q.force;
                                ti += q.torque_j;
                            }
                        }
                        f[k] = fi;
                        t[k] = ti;
                    }
                });
            nudged
        };
        if nudged {
            self.apply_nudges();
        }
    }

    /// Move the particles by the position corrections of touching/parting pairs, and
    /// clear them.
    fn apply_nudges(&mut self) {
        let nudge = &mut self.pair_nudge;
        let p = &mut self.particles;
        for (pair, nu) in self.pairs.iter().zip(nudge.iter_mut()) {
            if *nu != Vector3::zeros() {
                let (i, j) = (pair.i as usize, pair.j as usize);
                p.x[i] += *nu * p.inv_mass[i];
                p.x[j] -= *nu * p.inv_mass[j];
                *nu = Vector3::zeros();
            }
        }
    }

    /// Geometry and kinematics of every interacting pair, with its force on i.
    fn for_each_contact(
        &self,
        mut visit: impl FnMut(&Pair<L::History>, &ContactState, Vector3<f64>, &PairForce),
    ) {
        let images = image_vectors(&self.cell);
        let p = &self.particles;
        // Full-step velocities for both sets: this is a diagnostic, not a force.
        let kin = Kinematics {
            x: &p.x,
            v: &p.v,
            w: &p.w,
            v_pred: &p.v,
            w_pred: &p.w,
            radius: &p.radius,
            inv_mass: &p.inv_mass,
        };
        for (pair, f) in self.pairs.iter().zip(&self.pair_force) {
            let (i, j) = (pair.i as usize, pair.j as usize);
            let r = p.x[i] - p.x[j] - images[pair.shift as usize];
            let touch = p.radius[i] + p.radius[j];
            let reach = touch + self.law.reach();
            let d2 = r.norm_squared();
            if d2 >= reach * reach {
                continue;
            }
            let s = contact_state(&kin, &self.velocity_gradient, i, j, r, d2.sqrt(), touch);
            visit(pair, &s, r, f);
        }
    }

    /// Kinetic energy of the velocity fluctuations, translational plus rotational.
    pub fn kinetic_energy(&self) -> f64 {
        let p = &self.particles;
        (0..p.len())
            .map(|i| {
                0.5 * p.v[i].norm_squared() / p.inv_mass[i]
                    + 0.5 * p.w[i].norm_squared() / p.inv_inertia[i]
            })
            .sum()
    }

    /// Elastic energy stored in the contacts.
    pub fn elastic_energy(&self) -> f64 {
        let mut e = 0.0;
        self.for_each_contact(|pair, s, _, _| e += self.law.energy(s, &pair.history));
        e
    }

    /// Total momentum of the fluctuations.
    pub fn momentum(&self) -> Vector3<f64> {
        let p = &self.particles;
        (0..p.len()).map(|i| p.v[i] / p.inv_mass[i]).sum()
    }

    /// Number of pairs in contact (overlapping or within the law's reach).
    pub fn contact_count(&self) -> usize {
        let mut c = 0;
        self.for_each_contact(|_, _, _, _| c += 1);
        c
    }

    /// Volume fraction of the spheres in the cell.
    pub fn volume_fraction(&self) -> f64 {
        self.particles.solid_volume() / self.cell.volume()
    }

    /// The state as coarse graining sees it.
    pub fn snapshot(&self) -> Snapshot {
        let p = &self.particles;
        let mut contacts = Vec::with_capacity(self.pairs.len());
        self.for_each_contact(|pair, _, r, f| {
            contacts.push(Contact {
                i: pair.i as usize,
                j: pair.j as usize,
                branch: r,
                force: f.force,
            })
        });
        Snapshot {
            time: Some(self.time),
            timestep: self.counters.steps,
            cell: *self.cell.matrix(),
            positions: p.x.clone(),
            velocities: p.v.clone(),
            angular_velocities: p.w.clone(),
            radii: p.radius.clone(),
            masses: p.inv_mass.iter().map(|m| 1.0 / m).collect(),
            ids: p.id.clone(),
            contacts,
        }
    }
}

/// The particle arrays a contact reads.
struct Kinematics<'a> {
    x: &'a [Vector3<f64>],
    /// Half-step velocities (spring increments).
    v: &'a [Vector3<f64>],
    w: &'a [Vector3<f64>],
    /// Predicted end-of-step velocities (dashpots).
    v_pred: &'a [Vector3<f64>],
    w_pred: &'a [Vector3<f64>],
    radius: &'a [f64],
    inv_mass: &'a [f64],
}

/// What every pair evaluation of one step shares.
struct PairContext<'a, L> {
    law: &'a L,
    images: &'a [Vector3<f64>; 27],
    l: Matrix3<f64>,
    corrected: bool,
    dt: f64,
}

impl<L: ContactLaw> PairContext<'_, L> {
    /// Evaluate one pair into `o` (and `nu`, the position correction at touching or
    /// parting). Returns whether `nu` was set.
    #[inline(always)]
    fn evaluate(
        &self,
        k: &Kinematics,
        pair: &mut Pair<L::History>,
        o: &mut PairForce,
        nu: &mut Vector3<f64>,
    ) -> bool {
        let (law, dt) = (self.law, self.dt);
        let dt2 = dt * dt;
        let (i, j) = (pair.i as usize, pair.j as usize);
        let r = k.x[i] - k.x[j] - self.images[pair.shift as usize];
        let d2 = r.norm_squared();
        let touch = k.radius[i] + k.radius[j];
        let reach = touch + law.reach();
        let prev_d2 = std::mem::replace(&mut pair.prev_d2, d2);
        if d2 >= reach * reach {
            // Parted a fraction θ of the step after t_n: the force's jump J (its value
            // at δ = 0) acted until t_n + θ dt, not t_n + dt/2. Correct the impulse by
            // J (θ − ½) dt and the position by −J/m (1−θ)² dt²/2; the continuous rest
            // of the force is second-order already.
            let mut nudged = false;
            *o = if self.corrected && prev_d2 < touch * touch {
                let theta = crossing(prev_d2, d2, touch);
                let mut at_touch = contact_state(k, &self.l, i, j, r, d2.sqrt(), touch);
                at_touch.overlap = 0.0;
                let jump = law.interact(&at_touch, &mut pair.history.clone(), 0.0);
                *nu = jump.force * (-0.5 * (1.0 - theta).powi(2) * dt2);
                nudged = true;
                scaled(&jump, theta - 0.5)
            } else {
                PairForce::default()
            };
            pair.history = Default::default();
            return nudged;
        }
        let state = contact_state(k, &self.l, i, j, r, d2.sqrt(), touch);
        if prev_d2 < touch * touch || prev_d2.is_nan() {
            *o = law.interact(&state, &mut pair.history, dt);
            return false;
        }
        // Touched a fraction θ of the step before t_{n+1}: springs have stretched over
        // θ dt only. With a jumping law the jump J acts from t_{n+1} − θ dt, not from
        // t_{n+1} − dt/2, and the position missed J/m (θ dt)²/2.
        let theta = crossing(d2, prev_d2, touch);
        let f = law.interact(&state, &mut pair.history, theta * dt);
        if !self.corrected {
            *o = f;
            return false;
        }
        let mut at_touch = state;
        at_touch.overlap = 0.0;
        let jump = law.interact(&at_touch, &mut pair.history.clone(), 0.0);
        *nu = jump.force * (0.5 * theta * theta * dt2);
        *o = add(&f, &scaled(&jump, theta - 0.5));
        true
    }
}

#[inline(always)]
fn contact_state(
    k: &Kinematics,
    l: &Matrix3<f64>,
    i: usize,
    j: usize,
    r: Vector3<f64>,
    d: f64,
    touch: f64,
) -> ContactState {
    let n = r / d;
    let overlap = touch - d;
    let (ri, rj) = (k.radius[i], k.radius[j]);
    let (ai, aj) = (ri - 0.5 * overlap, rj - 0.5 * overlap);
    // The affine part L r does not depend on which periodic image of j touches i.
    let affine = l * r;
    let rel = k.v_pred[i] - k.v_pred[j] + affine;
    let rel_half = k.v[i] - k.v[j] + affine;
    let spin = k.w_pred[i] * ai + k.w_pred[j] * aj;
    let spin_half = k.w[i] * ai + k.w[j] * aj;
    let rn = n.dot(&rel);
    let rn_half = n.dot(&rel_half);
    ContactState {
        n,
        overlap,
        overlap_rate: -rn,
        vt: rel - n * rn + n.cross(&spin),
        vt_half: rel_half - n * rn_half + n.cross(&spin_half),
        w_rel: k.w_pred[i] - k.w_pred[j],
        w_rel_half: k.w[i] - k.w[j],
        radius_i: ri,
        radius_j: rj,
        m_red: 1.0 / (k.inv_mass[i] + k.inv_mass[j]),
        r_eff: ri * rj / (ri + rj),
    }
}

/// The fraction of a step between the instant of touching (|r| = touch, by linear
/// interpolation of |r|) and the evaluation where the pair is at `d2_in` (inside) having
/// been at `d2_out` (outside) at the other end of the step.
#[inline]
fn crossing(d2_in: f64, d2_out: f64, touch: f64) -> f64 {
    let inside = touch - d2_in.sqrt();
    let outside = d2_out.sqrt() - touch;
    let span = inside + outside;
    // A pair that rests at touching (the square roots round both to `touch`) gives
    // 0/0: take the leapfrog's own assumption, mid-step.
    if span > 0.0 {
        (inside / span).clamp(0.0, 1.0)
    } else {
        0.5
    }
}

#[inline]
fn add(a: &PairForce, b: &PairForce) -> PairForce {
    PairForce {
        force: a.force + b.force,
        torque_i: a.torque_i + b.torque_i,
        torque_j: a.torque_j + b.torque_j,
    }
}

#[inline]
fn scaled(f: &PairForce, w: f64) -> PairForce {
    PairForce {
        force: f.force * w,
        torque_i: f.torque_i * w,
        torque_j: f.torque_j * w,
    }
}

/// Work items per rayon task: large enough that scheduling costs little, and a single
/// chunk when there is one thread.
fn chunk_len(n: usize) -> usize {
    let threads = rayon::current_num_threads().max(1);
    if threads == 1 {
        return n.max(1);
    }
    (n / (4 * threads)).max(512)
}

fn validate_particles(p: &Particles) -> Result<(), EngineError> {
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
fn sort_along_curve(p: &mut Particles, cell: &Cell) {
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

#[cfg(test)]
mod tests {
    use super::crossing;

    /// A pair resting exactly at touching rounds both distances to `touch`: the
    /// fraction must stay finite (it was 0/0 = NaN, found in a relaxation at rest).
    #[test]
    fn crossing_of_a_pair_at_rest_at_touching_is_finite() {
        let touch: f64 = 1.0;
        let d2 = touch * touch;
        assert_eq!(crossing(d2, d2, touch), 0.5);
        let theta = crossing(0.81, 1.21, touch);
        assert!((theta - 0.5).abs() < 1e-12, "{theta}");
    }
}
