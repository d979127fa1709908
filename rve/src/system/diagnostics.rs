//! What the driver reads off a system between steps: stress, powers, energies, counts,
//! the snapshot for coarse graining. Not the time loop.

use super::forces::{contact_state, Body, Kinematics, BLOCK};
use super::System;
use crate::contact::{ContactLaw, ContactState, Dissipation, PairForce};
use crate::neighbor::{image_vectors, Pair};
use grainlaw_cg::{Contact, Snapshot};
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

impl<L: ContactLaw> System<L> {
    /// Contact and kinetic parts of the stress, `−(1/V) Σ_c l ⊗ f` (whole, not
    /// symmetrised) and `−(1/V) Σ_p m v' ⊗ v'`, over the pairs in contact at the last
    /// force evaluation — the same pairs and forces as `grainlaw_cg::Tensors` of
    /// [`System::snapshot`], without building one. (A pair that parted during the step
    /// carries an event correction of its impulse but is no longer a contact; neither
    /// counts it.)
    ///
    /// The contact part is summed per block of pairs, the blocks in order (bit-identical
    /// for any thread count). With [`Options::virial`](super::Options::virial) the force
    /// pass summed it, at the positions the forces were evaluated at; this differs from
    /// the snapshot's, at the positions after the step's O(dt²) corrections of the
    /// touching and parting pairs, in the last digits. Without, it is summed here at the
    /// current positions.
    pub fn stress_parts(&self) -> (Matrix3<f64>, Matrix3<f64>) {
        let contact = if self.virial {
            self.block_virial
                .iter()
                .fold(Matrix3::zeros(), |a, b| a + b)
        } else {
            self.virial_at_positions()
        };
        let p = &self.particles;
        // Symmetric: the upper triangle, mirrored (the same bits as the whole product).
        let mut kinetic = Matrix3::zeros();
        for (v, im) in p.v.iter().zip(&p.inv_mass) {
            for (a, b) in [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)] {
                kinetic[(a, b)] -= v[a] * v[b] / *im;
            }
        }
        for (a, b) in [(0, 1), (0, 2), (1, 2)] {
            kinetic[(b, a)] = kinetic[(a, b)];
        }
        let v = self.cell.volume();
        (contact / v, kinetic / v)
    }

    /// `−Σ_c l ⊗ f` at the current positions, per block of pairs as the force pass sums
    /// it.
    fn virial_at_positions(&self) -> Matrix3<f64> {
        let images = image_vectors(&self.cell);
        let p = &self.particles;
        let law = &self.law;
        self.pairs
            .par_chunks(BLOCK)
            .zip(self.pair_force.par_chunks(BLOCK))
            .map(|(pairs, forces)| {
                let mut acc = Matrix3::zeros();
                for (pair, f) in pairs.iter().zip(forces) {
                    // Most pairs of a list are apart and carry no force. Skipping them
                    // leaves every bit of the sum: subtracting r ⊗ 0 (±0 entries)
                    // changes neither a non-zero entry nor the +0 the sum starts at.
                    if f.force == Vector3::zeros() {
                        continue;
                    }
                    let (i, j) = (pair.i as usize, pair.j as usize);
                    let r = p.x[i] - p.x[j] - images[pair.shift as usize];
                    let limit = p.radius[i]
                        + p.radius[j]
                        + law.reach(p.radius[i], p.radius[j], &pair.history);
                    if r.norm_squared() < limit * limit {
                        acc -= r * f.force.transpose();
                    }
                }
                acc
            })
            .collect::<Vec<_>>()
            .into_iter()
            .fold(Matrix3::zeros(), |a, b| a + b)
    }

    /// Power of the contact forces and torques on the fluctuation motion,
    /// `Σ_p F_p·v'_p + T_p·ω_p`, at the current (full-step) velocities.
    pub fn fluctuation_power(&self) -> f64 {
        let p = &self.particles;
        (0..p.len())
            .map(|k| p.force[k].dot(&p.v[k]) + p.torque[k].dot(&p.w[k]))
            .sum()
    }

    /// Geometry and kinematics of every interacting pair, with its force on i.
    fn for_each_contact(
        &self,
        mut visit: impl FnMut(&Pair<L::History>, &ContactState, Vector3<f64>, &PairForce),
    ) {
        let images = image_vectors(&self.cell);
        let p = &self.particles;
        // Full-step velocities for both sets: this is a diagnostic, not a force.
        let body = Body::of(p);
        let kin = Kinematics {
            body: &body,
            half_dt: 0.0,
        };
        for (pair, f) in self.pairs.iter().zip(&self.pair_force) {
            let (i, j) = (pair.i as usize, pair.j as usize);
            let r = p.x[i] - p.x[j] - images[pair.shift as usize];
            let touch = p.radius[i] + p.radius[j];
            let reach = touch + self.law.reach(p.radius[i], p.radius[j], &pair.history);
            let d2 = r.norm_squared();
            if d2 >= reach * reach {
                continue;
            }
            let s = contact_state(
                &kin,
                &self.velocity_gradient,
                (i, j),
                r,
                d2.sqrt(),
                f64::NAN,
            );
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

    /// The energy the contacts dissipated since the start, by mechanism.
    pub fn dissipation(&self) -> Dissipation {
        self.dissipated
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
