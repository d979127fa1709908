//! The force evaluation: each pair once into a per-pair array and onto the particles
//! its segment of the pair list owns, then the entries across segments: per-particle
//! sums in a fixed order; the impulse corrections at touching and parting; the energy the
//! contacts dissipated, summed in blocks of pairs in a fixed order.

use super::prefetch::FarEnds;
use super::segments::{Cut, Given};
use super::System;
use crate::contact::{ContactLaw, ContactState, Dissipation, PairForce};
use crate::neighbor::{image_vectors, Pair};
use crate::particles::Particles;
use nalgebra::{Matrix3, Vector3};

/// Pairs per block of the dissipation sums: each block is summed in pair order, the
/// blocks in block order, whatever the number of threads (the parallel chunks are
/// whole blocks), so the totals are bit-identical for any thread count.
pub(super) const BLOCK: usize = 256;

impl<L: ContactLaw> System<L> {
    /// Evaluate every pair and sum the forces per particle. `dt` is the spring
    /// increment time (zero for the evaluation at set-up, which dissipates nothing).
    ///
    /// Each segment of the pair list (`segments.rs`) is one task: it evaluates its
    /// pairs into `pair_force` and adds them to the particles it owns in pair order;
    /// the cross entries are summed after all of them. The tasks run side by side on
    /// several threads, in order on one, with the same sums.
    pub(super) fn compute_forces(&mut self, dt: f64) {
        if self.virial {
            self.pair_pass::<true>(dt);
        } else {
            self.pair_pass::<false>(dt);
        }
    }

    /// [`Self::compute_forces`], with the virial summed per block if `VIRIAL` (a
    /// parameter, not a flag tested per pair: the pass without it is the kernel alone).
    fn pair_pass<const VIRIAL: bool>(&mut self, dt: f64) {
        let blocks = self.pairs.len().div_ceil(BLOCK);
        self.block_dissipation
            .resize(blocks, Dissipation::default());
        self.block_nudged.resize(blocks, NudgeRange::default());
        // Sized even when unused, so that it zips with the other per-block arrays.
        self.block_virial.resize(blocks, Matrix3::zeros());
        let p = &mut self.particles;
        let images = image_vectors(&self.cell);
        let ctx = PairContext {
            law: &self.law,
            images: &images,
            l: self.velocity_gradient,
            corrected: self.impulse_correction && dt > 0.0,
            booked: self.law.viscous() && dt > 0.0,
            dt,
            far: &self.far_ends,
        };
        let kin = Kinematics {
            body: &self.bodies,
            half_dt: 0.5 * dt,
        };
        let (cut, given) = self.segments.tasks();
        let all = Segment {
            pairs: &mut self.pairs,
            out: &mut self.pair_force,
            nudge: &mut self.pair_nudge,
            dissipation: &mut self.block_dissipation,
            nudged: &mut self.block_nudged,
            virial: &mut self.block_virial,
            force: &mut p.force,
            torque: &mut p.torque,
            given,
            first: 0,
            block: 0,
        };
        let nudged = ctx.segments::<VIRIAL>(&kin, all, cut);
        self.segments.add_cross(&mut p.force, &mut p.torque);
        if nudged {
            self.apply_nudges();
        }
        if dt > 0.0 {
            for d in &self.block_dissipation {
                self.dissipated += *d;
            }
        }
    }

    /// Move the particles by the position corrections of touching/parting pairs, and
    /// clear them: in pair order, so each particle's corrections add up in the same
    /// order for any thread count; only the pairs of each block from its first to its
    /// last that set one are read (a step of a sheared packing has a handful: reading
    /// the whole blocks was 0.7 % of a step at N = 8000, 2.3 % at 64 000, on one
    /// thread).
    fn apply_nudges(&mut self) {
        let p = &mut self.particles;
        for ((pairs, nudge), n) in self
            .pairs
            .chunks(BLOCK)
            .zip(self.pair_nudge.chunks_mut(BLOCK))
            .zip(&self.block_nudged)
            .filter(|(_, n)| !n.is_empty())
        {
            let (start, end) = (n.start as usize, n.end as usize);
            for (pair, nu) in pairs[start..end].iter().zip(&mut nudge[start..end]) {
                if *nu != Vector3::zeros() {
                    let (i, j) = (pair.i as usize, pair.j as usize);
                    p.x[i] += *nu * p.inv_mass[i];
                    p.x[j] -= *nu * p.inv_mass[j];
                    *nu = Vector3::zeros();
                }
            }
        }
    }
}

/// What a contact reads of a particle, in one record of 136 bytes: three cache lines.
/// A pair's far end (one pair in five reaches beyond a few hundred particles along the
/// curve) missed a line in each of seven arrays when these were apart.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Body {
    /// With the radius in the first 32 bytes: all that a pair apart reads.
    pub(super) x: Vector3<f64>,
    pub(super) radius: f64,
    pub(super) inv_mass: f64,
    /// Half-step velocities (spring increments).
    pub(super) v: Vector3<f64>,
    pub(super) w: Vector3<f64>,
    /// Predicted end-of-step velocities (dashpots).
    pub(super) v_pred: Vector3<f64>,
    pub(super) w_pred: Vector3<f64>,
}

impl Body {
    /// The records of `p` as it is, its velocities standing for both sets.
    pub(super) fn of(p: &Particles) -> Vec<Body> {
        (0..p.len())
            .map(|k| Body {
                x: p.x[k],
                v: p.v[k],
                w: p.w[k],
                v_pred: p.v[k],
                w_pred: p.w[k],
                radius: p.radius[k],
                inv_mass: p.inv_mass[k],
            })
            .collect()
    }
}

/// What the contacts of a pass read of the particles.
pub(super) struct Kinematics<'a> {
    pub(super) body: &'a [Body],
    /// Half the step the springs advance by (zero: the geometry of now).
    pub(super) half_dt: f64,
}

/// What a pair's evaluation did.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Outcome {
    /// Apart beyond the law's reach: no force (`o` is zero).
    Apart,
    /// A force in `o`.
    Force,
    /// A force in `o` and a position correction in `nu`.
    Nudged,
}

/// The pairs of a block from the first to the last that set a position correction
/// (offsets in the block; empty if none did).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct NudgeRange {
    start: u16,
    end: u16,
}

impl NudgeRange {
    fn is_empty(&self) -> bool {
        self.end == self.start
    }

    /// Take in the pair at offset `m`, in order.
    fn add(&mut self, m: usize) {
        if self.is_empty() {
            self.start = m as u16;
        }
        self.end = m as u16 + 1;
    }
}

/// One segment's share of the pass: its pairs, their outputs and blocks, and the
/// particles it owns (from `first`).
struct Segment<'a, H> {
    pairs: &'a mut [Pair<H>],
    out: &'a mut [PairForce],
    nudge: &'a mut [Vector3<f64>],
    dissipation: &'a mut [Dissipation],
    nudged: &'a mut [NudgeRange],
    virial: &'a mut [Matrix3<f64>],
    force: &'a mut [Vector3<f64>],
    torque: &'a mut [Vector3<f64>],
    /// Its cross entries.
    given: &'a mut [Given],
    first: usize,
    /// The index of its first block in the list.
    block: usize,
}

/// What every pair evaluation of one step shares.
struct PairContext<'a, L> {
    law: &'a L,
    images: &'a [Vector3<f64>; 27],
    l: Matrix3<f64>,
    corrected: bool,
    /// Whether the touching and parting steps book the leapfrog's work
    /// ([`ContactLaw::viscous`]).
    booked: bool,
    dt: f64,
    far: &'a FarEnds,
}

impl<H> Segment<'_, H> {
    /// The first of these, with `pairs` and `blocks`, their particles ending at
    /// `particle` and their `entries` cross entries, and the rest.
    fn split(
        self,
        (pairs, blocks, particle, entries): (usize, usize, usize, usize),
    ) -> (Self, Self) {
        let (pa, pb) = self.pairs.split_at_mut(pairs);
        let (oa, ob) = self.out.split_at_mut(pairs);
        let (na, nb) = self.nudge.split_at_mut(pairs);
        let (da, db) = self.dissipation.split_at_mut(blocks);
        let (ba, bb) = self.nudged.split_at_mut(blocks);
        let (va, vb) = self.virial.split_at_mut(blocks);
        let (fa, fb) = self.force.split_at_mut(particle - self.first);
        let (ta, tb) = self.torque.split_at_mut(particle - self.first);
        let (ga, gb) = self.given.split_at_mut(entries);
        let head = Segment {
            pairs: pa,
            out: oa,
            nudge: na,
            dissipation: da,
            nudged: ba,
            virial: va,
            force: fa,
            torque: ta,
            given: ga,
            first: self.first,
            block: self.block,
        };
        let tail = Segment {
            pairs: pb,
            out: ob,
            nudge: nb,
            dissipation: db,
            nudged: bb,
            virial: vb,
            force: fb,
            torque: tb,
            given: gb,
            first: particle,
            block: self.block + blocks,
        };
        (head, tail)
    }
}

impl<L: ContactLaw> PairContext<'_, L> {
    /// Evaluate the segments `cut` lists, `s` their pairs and particles, halving them on
    /// two tasks (`rayon::join`, which on one thread runs the halves in order): whether
    /// a pair set a position correction. Nothing is allocated: the halves are slices of
    /// the step's arrays.
    fn segments<const VIRIAL: bool>(
        &self,
        k: &Kinematics,
        s: Segment<L::History>,
        cut: Cut,
    ) -> bool {
        let count = cut.first.len() - 1;
        if count == 1 {
            return self.segment::<VIRIAL>(k, s);
        }
        let mid = count / 2;
        let entries = cut.start[mid] - cut.start[0];
        let (a, b) = s.split((
            mid * cut.len,
            mid * cut.blocks(),
            cut.first[mid] as usize,
            entries as usize,
        ));
        let head = Cut {
            first: &cut.first[..=mid],
            start: &cut.start[..=mid],
            ..cut
        };
        let tail = Cut {
            first: &cut.first[mid..],
            start: &cut.start[mid..],
            ..cut
        };
        let (x, y) = rayon::join(
            || self.segments::<VIRIAL>(k, a, head),
            || self.segments::<VIRIAL>(k, b, tail),
        );
        x | y
    }

    /// Evaluate a segment's pairs, block by block, adding their forces to the
    /// particles it owns in pair order (the cross entries are left to the caller);
    /// whether a pair set a position correction.
    fn segment<const VIRIAL: bool>(&self, k: &Kinematics, s: Segment<L::History>) -> bool {
        s.force.fill(Vector3::zeros());
        s.torque.fill(Vector3::zeros());
        let (first, end) = (s.first, s.first + s.force.len());
        let mut given = s.given;
        let mut nudged = false;
        let mut ahead = s.pairs.first().map_or(0, |p| p.i as usize);
        self.far.fetch(s.block, k, &mut ahead);
        for (b, (((pairs, out), nudge), ((dis, block_nudged), virial))) in s
            .pairs
            .chunks_mut(BLOCK)
            .zip(s.out.chunks_mut(BLOCK))
            .zip(s.nudge.chunks_mut(BLOCK))
            .zip(
                s.dissipation
                    .iter_mut()
                    .zip(s.nudged.iter_mut())
                    .zip(s.virial.iter_mut()),
            )
            .enumerate()
        {
            // The next block's far ends come while this one is evaluated.
            self.far.fetch(s.block + b + 1, k, &mut ahead);
            let mut d = Dissipation::default();
            let mut w = Matrix3::zeros();
            let mut in_block = NudgeRange::default();
            let base = nudge.as_ptr() as usize;
            for ((pair, o), nu) in pairs.iter_mut().zip(out).zip(nudge) {
                let outcome = self.evaluate::<VIRIAL>(k, pair, o, nu, &mut d, &mut w);
                // i ≥ first by the cut; j > i.
                let (i, j) = (pair.i as usize, pair.j as usize);
                // A pair apart has a zero force, which its cross entries must hold too
                // (they keep the last step's otherwise).
                if i < end {
                    if outcome != Outcome::Apart {
                        s.force[i - first] += o.force;
                        s.torque[i - first] += o.torque_i;
                    }
                } else {
                    given[0] = [o.force, o.torque_i];
                    given = &mut given[1..];
                }
                if j < end {
                    if outcome != Outcome::Apart {
                        s.force[j - first] -= o.force;
                        s.torque[j - first] += o.torque_j;
                    }
                } else {
                    // −f added is f subtracted, bit for bit (IEEE 754).
                    given[0] = [-o.force, o.torque_j];
                    given = &mut given[1..];
                }
                if outcome == Outcome::Nudged {
                    // The pair's offset in the block, from the address of its
                    // correction: an index counted for every pair made the loop 60
                    // instructions a particle-step longer (callgrind, N = 8000).
                    let address = nu as *const Vector3<f64> as usize;
                    in_block.add((address - base) / std::mem::size_of::<Vector3<f64>>());
                }
            }
            *dis = d;
            nudged |= !in_block.is_empty();
            *block_nudged = in_block;
            if VIRIAL {
                *virial = w;
            }
        }
        nudged
    }

    /// Evaluate one pair into `o` (and `nu`, the position correction at touching or
    /// parting), adding what it dissipated to `d` and, if `VIRIAL`, its
    /// virial `−l ⊗ f` to `w` if it is a contact now (within the law's reach: the
    /// pairs and terms of [`System::stress_parts`]' own pass, where no law's reach
    /// changes with the history the evaluation leaves).
    #[inline(always)]
    fn evaluate<const VIRIAL: bool>(
        &self,
        k: &Kinematics,
        pair: &mut Pair<L::History>,
        o: &mut PairForce,
        nu: &mut Vector3<f64>,
        d: &mut Dissipation,
        w: &mut Matrix3<f64>,
    ) -> Outcome {
        let (i, j) = (pair.i as usize, pair.j as usize);
        let (bi, bj) = (&k.body[i], &k.body[j]);
        let r = bi.x - bj.x - self.images[pair.shift as usize];
        let d2 = r.norm_squared();
        let touch = bi.radius + bj.radius;
        let reach = touch + self.law.reach(bi.radius, bj.radius, &pair.history);
        let outcome = self.force(k, (i, j), r, d2, (touch, reach), pair, o, nu, d);
        if VIRIAL && outcome != Outcome::Apart && d2 < reach * reach {
            *w -= r * o.force.transpose();
        }
        outcome
    }

    /// The force of one pair at separation `r` (`d2 = |r|²`) with the contact distance
    /// `touch` and the law's `reach` beyond it, for [`Self::evaluate`].
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn force(
        &self,
        k: &Kinematics,
        (i, j): (usize, usize),
        r: Vector3<f64>,
        d2: f64,
        (touch, reach): (f64, f64),
        pair: &mut Pair<L::History>,
        o: &mut PairForce,
        nu: &mut Vector3<f64>,
        d: &mut Dissipation,
    ) -> Outcome {
        let (law, dt) = (self.law, self.dt);
        let prev_d2 = std::mem::replace(&mut pair.prev_d2, d2);
        let touched_before = prev_d2 < touch * touch;
        if d2 >= touch * touch {
            let within = d2 < reach * reach;
            if !within && (prev_d2.is_nan() || prev_d2 >= reach * reach) {
                *o = PairForce::default();
                pair.history = Default::default();
                return Outcome::Apart;
            }
            let state = contact_state(k, &self.l, (i, j), r, d2.sqrt(), prev_d2);
            if !touched_before {
                // Apart but within the law's reach (only laws with a reach get here):
                // the long-range force alone; or just out of it.
                *o = self.apart(&state, &mut pair.history, within, d);
                return Outcome::Force;
            }
            return self.parted(k, (i, j), r, &state, pair, within, o, nu, d);
        }
        let state = contact_state(k, &self.l, (i, j), r, d2.sqrt(), prev_d2);
        if touched_before || prev_d2.is_nan() {
            *o = law.interact(&state, &mut pair.history, dt, d);
            return Outcome::Force;
        }
        self.touched(k, (i, j), r, &state, pair, o, nu, d)
    }

    /// A pair that touched during this step, a fraction θ of the step before t_{n+1}:
    /// its springs have stretched over θ dt only. With a jumping law the jump J acts
    /// from t_{n+1} − θ dt, not from t_{n+1} − dt/2: correct the impulse by (θ − ½) J dt
    /// and the position by J/m (θ dt)²/2.
    ///
    /// The parts account their force as if it had acted from the touch over θ dt; the
    /// leapfrog gave the particles the work ½ (F_n + F_{n+1})·Δx over the step (F_n the
    /// long-range force, F_{n+1} = f + (θ − ½) J) and the correction's second kick in
    /// the next step (whose accounts cover the rest of f). This step books that work
    /// less the stored energy's change, the difference from the parts' accounts as
    /// viscous (the jump is a dashpot's). For a lone dashpot the difference is O(dt²).
    #[allow(clippy::too_many_arguments)]
    #[inline(never)]
    fn touched(
        &self,
        k: &Kinematics,
        (i, j): (usize, usize),
        r: Vector3<f64>,
        state: &ContactState,
        pair: &mut Pair<L::History>,
        o: &mut PairForce,
        nu: &mut Vector3<f64>,
        d: &mut Dissipation,
    ) -> Outcome {
        let (law, dt) = (self.law, self.dt);
        let prev = at_previous_step(state);
        let theta = crossing(state.overlap, prev.overlap);
        let before = pair.history;
        let accounted = *d;
        let f = law.interact(state, &mut pair.history, theta * dt, d);
        let at_touch = with_overlap(state, 0.0);
        let (jump, outside) = if self.corrected {
            let (inside, outside) = self.jump_ends(&at_touch, &pair.history);
            let jump = sub(&inside, &outside);
            *nu = jump.force * (0.5 * theta * theta * dt * dt);
            (jump, outside)
        } else {
            let scratch = &mut Dissipation::default();
            let outside = law.interact_gap(&at_touch, &mut before.clone(), scratch);
            (PairForce::default(), outside)
        };
        *o = add(&f, &scaled(&jump, theta - 0.5));
        if self.booked {
            let kicked = add(&f, &outside);
            let stored = law.energy(state, &pair.history) - law.energy(&prev, &before);
            self.book(k, (i, j), r, (&kicked, &jump, theta), stored, accounted, d);
        }
        self.event()
    }

    /// A pair that parted during this step, a fraction θ of the step after t_n: the
    /// springs it held are dropped (and the long-range force takes over if the pair is
    /// within reach). With a jumping law the jump J (the force at δ = 0) acted until
    /// t_n + θ dt, not t_n + dt/2: correct the impulse by (θ − ½) J dt and the position
    /// by −J/m (1 − θ)² dt²/2.
    ///
    /// The step books the leapfrog's work after the last step's accounts: the second
    /// half kick of the last force in contact, the first of the long-range force now,
    /// and both kicks of the correction; less the stored energy's change. The
    /// difference from the parts' accounts (the springs' released energy) is booked as
    /// viscous.
    #[allow(clippy::too_many_arguments)]
    #[inline(never)]
    fn parted(
        &self,
        k: &Kinematics,
        (i, j): (usize, usize),
        r: Vector3<f64>,
        state: &ContactState,
        pair: &mut Pair<L::History>,
        within: bool,
        o: &mut PairForce,
        nu: &mut Vector3<f64>,
        d: &mut Dissipation,
    ) -> Outcome {
        let (law, dt) = (self.law, self.dt);
        let last = at_previous_step(state);
        let theta = crossing(last.overlap, state.overlap);
        let before = pair.history;
        let accounted = *d;
        let gap = self.apart(state, &mut pair.history, within, d);
        let jump = if self.corrected {
            let jump = self.jump(&with_overlap(state, 0.0), &before);
            *nu = jump.force * (-0.5 * (1.0 - theta).powi(2) * dt * dt);
            jump
        } else {
            PairForce::default()
        };
        *o = add(&gap, &scaled(&jump, theta - 0.5));
        if self.booked {
            let kicked = add(&self.probe(&last, &before), &gap);
            let stored = law.energy(state, &pair.history) - law.energy(&last, &before);
            self.book(k, (i, j), r, (&kicked, &jump, theta), stored, accounted, d);
        }
        self.event()
    }

    /// Books, as viscous, the leapfrog's work at a touching or parting step less the
    /// stored energy's change, beyond what the parts accounted since `accounted`:
    /// the half kick ½ dt of the force `kicked` and both kicks (θ − ½) dt of the jump's
    /// correction.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn book(
        &self,
        k: &Kinematics,
        (i, j): (usize, usize),
        r: Vector3<f64>,
        (kicked, jump, theta): (&PairForce, &PairForce, f64),
        stored: f64,
        accounted: Dissipation,
        d: &mut Dissipation,
    ) {
        let dt = self.dt;
        let work = 0.5 * dt * self.power(k, i, j, r, kicked)
            + (theta - 0.5) * dt * self.power(k, i, j, r, jump);
        d.viscous += -work - stored - (*d - accounted).total();
    }

    /// What a touching or parting step did: with a jumping law it set a position
    /// correction.
    #[inline]
    fn event(&self) -> Outcome {
        if self.corrected {
            Outcome::Nudged
        } else {
            Outcome::Force
        }
    }

    /// The force of a pair apart: the long-range force within the law's reach; beyond
    /// it none, and the history goes (the springs' energy dissipated).
    #[inline]
    fn apart(
        &self,
        s: &ContactState,
        h: &mut L::History,
        within: bool,
        d: &mut Dissipation,
    ) -> PairForce {
        if within {
            self.law.interact_gap(s, h, d)
        } else {
            self.law.release(s, h, d);
            *h = Default::default();
            PairForce::default()
        }
    }

    /// The in-contact force at the state `s` with history `h`, a probe that leaves the
    /// history as it is.
    #[inline]
    fn probe(&self, s: &ContactState, h: &L::History) -> PairForce {
        let scratch = &mut Dissipation::default();
        self.law.interact(s, &mut h.clone(), 0.0, scratch)
    }

    /// The power of a pair force on the pair's motion (fluctuation and affine,
    /// predicted velocities): the jump of a law at touching is its dashpots, so the
    /// work of its impulse correction is dissipated with them.
    #[inline]
    fn power(&self, k: &Kinematics, i: usize, j: usize, r: Vector3<f64>, f: &PairForce) -> f64 {
        let (bi, bj) = (&k.body[i], &k.body[j]);
        let rel = bi.v_pred - bj.v_pred + self.l * r;
        f.force.dot(&rel) + f.torque_i.dot(&bi.w_pred) + f.torque_j.dot(&bj.w_pred)
    }

    /// The force's jump at touching: the contact force at δ = 0⁺ less the long-range
    /// force at 0⁻ (zero for laws without reach, so the subtraction is exact), without
    /// changing the history (a probe: it dissipates nothing).
    #[inline]
    fn jump(&self, at_touch: &ContactState, history: &L::History) -> PairForce {
        let (inside, outside) = self.jump_ends(at_touch, history);
        sub(&inside, &outside)
    }

    /// The force at δ = 0⁺ (in contact) and at 0⁻ (the long-range force), probes that
    /// leave the history as it is.
    #[inline]
    fn jump_ends(&self, at_touch: &ContactState, history: &L::History) -> (PairForce, PairForce) {
        let scratch = &mut Dissipation::default();
        let inside = self
            .law
            .interact(at_touch, &mut history.clone(), 0.0, scratch);
        let outside = self
            .law
            .interact_gap(at_touch, &mut history.clone(), scratch);
        (inside, outside)
    }
}

#[inline(always)]
pub(super) fn contact_state(
    k: &Kinematics,
    l: &Matrix3<f64>,
    (i, j): (usize, usize),
    r: Vector3<f64>,
    d: f64,
    distance_prev_sq: f64,
) -> ContactState {
    let n = r / d;
    let (bi, bj) = (&k.body[i], &k.body[j]);
    let (ri, rj) = (bi.radius, bj.radius);
    let overlap = ri + rj - d;
    let (ai, aj) = (ri - 0.5 * overlap, rj - 0.5 * overlap);
    // The affine part L r does not depend on which periodic image of j touches i.
    let affine = l * r;
    let rel = bi.v_pred - bj.v_pred + affine;
    let rel_half = bi.v - bj.v + affine;
    let spin = bi.w_pred * ai + bj.w_pred * aj;
    let rn = n.dot(&rel);
    // The half-step velocities increment the springs over the step, so they take the
    // geometry of the half step, r − (dt/2) ṙ to first order (normal and arms): with
    // the geometry at the end of the step instead (LAMMPS' and MercuryDPM's choice) the
    // work the springs receive lags the particles' by O(dt) per step, and a sticking
    // packing's energy drifts at first order in dt (measured: rve/tests/energy.rs).
    let rn_half = n.dot(&rel_half);
    let n_half = n - (rel_half - n * rn_half) * (k.half_dt / d);
    let overlap_half = overlap + rn_half * k.half_dt;
    let (ai_half, aj_half) = (ri - 0.5 * overlap_half, rj - 0.5 * overlap_half);
    let spin_half = bi.w * ai_half + bj.w * aj_half;
    let rn_mid = n_half.dot(&rel_half);
    ContactState {
        n,
        overlap,
        overlap_rate: -rn,
        overlap_rate_half: -rn_mid,
        vt: rel - n * rn + n.cross(&spin),
        vt_half: rel_half - n_half * rn_mid + n_half.cross(&spin_half),
        n_half,
        overlap_half,
        w_rel: bi.w_pred - bj.w_pred,
        w_rel_half: bi.w - bj.w,
        radius_i: ri,
        radius_j: rj,
        m_red: 1.0 / (bi.inv_mass + bj.inv_mass),
        r_eff: ri * rj / (ri + rj),
        distance_prev_sq,
    }
}

/// The fraction of a step spent in contact, by linear interpolation of the overlap
/// between its value `inside` (≥ 0) at one end of the step and `outside` (≤ 0) at
/// the other.
#[inline]
fn crossing(inside: f64, outside: f64) -> f64 {
    let span = inside - outside;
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

/// The contact state with the overlap of the previous evaluation (the arms follow).
#[inline]
fn at_previous_step(s: &ContactState) -> ContactState {
    with_overlap(s, s.radius_i + s.radius_j - s.distance_prev_sq.sqrt())
}

/// The contact state with its overlap set to `overlap` (the arms follow).
#[inline]
fn with_overlap(s: &ContactState, overlap: f64) -> ContactState {
    ContactState { overlap, ..*s }
}

#[inline]
fn sub(a: &PairForce, b: &PairForce) -> PairForce {
    PairForce {
        force: a.force - b.force,
        torque_i: a.torque_i - b.torque_i,
        torque_j: a.torque_j - b.torque_j,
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

#[cfg(test)]
mod tests {
    use super::crossing;

    /// A pair resting exactly at touching rounds both distances to `touch`: the
    /// fraction must stay finite (it was 0/0 = NaN, found in a relaxation at rest).
    #[test]
    fn crossing_of_a_pair_at_rest_at_touching_is_finite() {
        assert_eq!(crossing(0.0, 0.0), 0.5);
        let theta = crossing(0.1, -0.1);
        assert!((theta - 0.5).abs() < 1e-12, "{theta}");
    }
}
