//! The neighbour list's upkeep: when to rebuild (displacement since the last build
//! against the skin), and the rebuild itself with the contact history carried over.

use super::prefetch::FarEnds;
use super::segments::Segments;
use super::System;
use crate::contact::ContactLaw;
use crate::error::EngineError;
use crate::neighbor::{build_pairs, carry_over};
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

/// The squared displacement of a particle at `x` from where it was at the last build,
/// `s0` in reduced coordinates, carried by the cell `h` of now (what the affine field
/// did is not a displacement); ∞ for a non-finite position, so that `f64::max`, which
/// drops a NaN, still forces the rebuild, whose check stops the run at this step.
pub(super) fn displacement2(x: &Vector3<f64>, h: &Matrix3<f64>, s0: &Vector3<f64>) -> f64 {
    let d2 = (x - h * s0).norm_squared();
    if d2.is_nan() {
        f64::INFINITY
    } else {
        d2
    }
}

impl<L: ContactLaw> System<L> {
    /// Whether any pair could have closed by more than the skin since the last build,
    /// `max_d2` the largest squared displacement of a particle ([`displacement2`]):
    /// twice the largest non-affine displacement plus the affine stretch of the cut-off.
    pub(super) fn rebuild_due(&self, max_d2: f64) -> bool {
        let h = self.cell.matrix();
        let stretch = (h * self.h_at_build_inv - Matrix3::identity()).norm();
        2.0 * max_d2.sqrt() + stretch * self.list_cutoff >= self.skin
    }

    /// The error of a state with `bad` non-finite positions: the first such particle
    /// (id, position, velocity, force), the step, and the likely causes.
    fn non_finite(&self, bad: usize) -> EngineError {
        let p = &self.particles;
        let finite = |v: &Vector3<f64>| v.iter().all(|c| c.is_finite());
        let i = (0..p.len()).find(|&i| !finite(&p.x[i])).unwrap_or(0);
        let ratio = self.contact_time / self.dt;
        EngineError::Unstable {
            step: self.counters.steps,
            what: format!(
                "particle id {} has a non-finite position (x = {:?}, v = {:?}, force = {:?}; \
                 {bad} particle(s) in all); likely cause: the time step too large for the \
                 stiffness (dt = {:e} = t_c/{ratio:.3}), or an overlap too large \
                 (particles pressed far into each other, e.g. by a pressure or strain rate \
                 too high for the stiffness)",
                p.id[i],
                p.x[i].as_slice(),
                p.v[i].as_slice(),
                p.force[i].as_slice(),
                self.dt
            ),
        }
    }

    /// Reduce the cell basis, wrap the positions, rebuild the pair list and carry the
    /// contact history over.
    pub(super) fn rebuild(&mut self) -> Result<(), EngineError> {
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
        let task = self.task_len(self.particles.len());
        let bad = self
            .particles
            .x
            .par_iter_mut()
            .zip(&mut self.bodies)
            .with_min_len(task)
            .map(|(x, b)| {
                if !x.iter().all(|c| c.is_finite()) {
                    return 1usize;
                }
                *x = cell.wrap(x).0;
                b.x = *x;
                0
            })
            .sum::<usize>();
        if bad > 0 {
            return Err(self.non_finite(bad));
        }
        let mut pairs = build_pairs(
            &self.cell,
            &self.particles.x,
            &self.particles.radius,
            self.law.max_reach(self.particles.max_radius()) + self.skin,
            if self.shared() { 64 } else { task },
        );
        self.pair_force = carry_over(&self.pairs, &self.pair_force, &mut pairs);
        self.pairs = pairs;
        self.pair_nudge = vec![Vector3::zeros(); self.pairs.len()];
        self.segments = Segments::new(self.particles.len(), &self.pairs, self.shared());
        self.far_ends = FarEnds::new(&self.pairs);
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
}
