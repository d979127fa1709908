//! Global (cell-averaged) tensors and scalars of one snapshot.
//!
//! Definitions (Luding 2004, 2008; Weinhart et al. 2012):
//! - stress `σ = −(1/V) [Σ_p m_p v'_p ⊗ v'_p + Σ_c l_c ⊗ f_c]`, `l_c` from j to i,
//!   `f_c` the force on i; the contact sum is kept whole (not symmetrised) so that its
//!   antisymmetric part can be reported, and the reported `stress` is the symmetric part;
//! - Luding's volume-weighted fabric `F = (1/V) Σ_p V_p Σ_{c∈p} n_c ⊗ n_c`;
//! - the contact-normal fabric `φ = (1/N_c) Σ_c n ⊗ n` (trace 1) and the
//!   Ouadfel & Rothenburg (2001) anisotropies of contact normals, branch lengths,
//!   normal and tangential forces (the four tensors of LAMMPS' `compute fabric`),
//!   written out in [`Anisotropies`].

use crate::invariants::{
    deviator, deviatoric_magnitude, lode_angle, mean_stress, principal, signed_deviator, skew_norm,
    sym,
};
use crate::rattlers::{Network, RattlerRule};
use crate::{Contact, Snapshot};
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Everything the cell-averaged coarse graining reports for one snapshot.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Tensors {
    pub volume: f64,
    /// Contact part, whole (not symmetrised).
    pub stress_contact: Matrix3<f64>,
    pub stress_kinetic: Matrix3<f64>,
    /// Symmetric part of contact + kinetic.
    pub stress: Matrix3<f64>,
    /// Frobenius norm of the antisymmetric part of the contact stress.
    pub stress_antisymmetric: f64,
    /// Mean stress `p = −tr σ/3` (compression positive).
    pub p: f64,
    /// `q = sqrt(3/2 s:s)`.
    pub q: f64,
    /// `q/p` (0 when p = 0).
    pub stress_ratio: f64,
    /// Lode angle of `−σ`, θ ∈ [0, π/3], 0 in triaxial compression.
    pub lode_angle: f64,
    /// Principal stresses, descending (tension positive), and their directions as columns.
    pub principal_stress: Vector3<f64>,
    pub principal_directions: Matrix3<f64>,
    /// Luding's volume-weighted fabric.
    pub fabric: Matrix3<f64>,
    /// The same over the strong (f_n above the mean) and the weak contacts.
    pub fabric_strong: Matrix3<f64>,
    pub fabric_weak: Matrix3<f64>,
    /// Signed `sqrt(3/2 F':F')` of `fabric`: positive when contacts gather along the
    /// major compressive principal direction of the stress.
    pub anisotropy: f64,
    pub anisotropies: Anisotropies,
    pub volume_fraction: f64,
    pub contacts: usize,
    /// `2 N_c / N`.
    pub coordination: f64,
    /// `2 N_c* / N*` after rattlers are removed iteratively ([`crate::rattlers`]).
    pub coordination_corrected: f64,
    pub rattlers: usize,
    /// `rattlers / N`.
    pub rattler_fraction: f64,
    /// The minimum contact count of a non-rattler that was applied: 2 (frictional) or 4
    /// (frictionless) when read from the forces, else the caller's.
    pub rattler_min_contacts: usize,
    /// Mean normal force over the contacts, the strong/weak threshold.
    pub mean_normal_force: f64,
}

/// Ouadfel & Rothenburg (2001) second-order anisotropies, each traceless.
///
/// With `φ = ⟨n⊗n⟩` and `w_c = 1/(1 + a^c : n⊗n)`:
/// - contact normals: `a^c = 15/2 (φ − I/3)`;
/// - branch lengths: `D = ⟨w l n⊗n⟩`, `a^l = 15/(2 tr D) (D − tr D I/3)`;
/// - normal forces: `N = ⟨w f_n n⊗n⟩`, `a^n = 15/(2 tr N) (N − tr N I/3)`;
/// - tangential forces: `T = sym⟨w f_t ⊗ n⟩`, `a^t = 5 T / tr N`, from
///   `f_t(n) = f̄_0 (a^t n − (n·a^t n) n)` averaged over the sphere.
///
/// LAMMPS' documentation prints different prefactors for the last three (15/6, 15/9);
/// these are derived here from the distributions they fit, so that a distribution of
/// that form is recovered exactly.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Anisotropies {
    pub normal_fabric: Matrix3<f64>,
    pub contact: Matrix3<f64>,
    pub branch: Matrix3<f64>,
    pub normal_force: Matrix3<f64>,
    pub tangential_force: Matrix3<f64>,
}

/// Geometry and force split of one contact.
struct Resolved {
    n: Vector3<f64>,
    length: f64,
    f_n: f64,
    f_t: Vector3<f64>,
}

fn resolve(c: &Contact) -> Option<Resolved> {
    let length = c.branch.norm();
    if length <= 0.0 {
        return None;
    }
    let n = c.branch / length;
    let f_n = c.force.dot(&n);
    Some(Resolved {
        n,
        length,
        f_n,
        f_t: c.force - n * f_n,
    })
}

/// Volume of a sphere of radius `r`: the one definition in the workspace.
pub fn sphere_volume(r: f64) -> f64 {
    4.0 / 3.0 * PI * r.powi(3)
}

/// Mass of a sphere of radius `r` and density `density`. Written out rather than as
/// `density * sphere_volume(r)`: this order of operations is the one every stored
/// reference result was computed with, and a one-ulp change of the masses makes a
/// sheared packing diverge (it is chaotic) from its reference.
pub fn sphere_mass(density: f64, r: f64) -> f64 {
    density * 4.0 / 3.0 * PI * r.powi(3)
}

/// Contacts per parallel chunk: the sums are added chunk by chunk in order, so the
/// result does not depend on the number of threads.
const CHUNK: usize = 8192;

/// Sums over contacts, in fixed-order chunks, added chunk by chunk.
fn chunked_sum<T: Send + Default + std::ops::AddAssign>(
    contacts: &[Contact],
    per_contact: impl Fn(&mut T, &Contact) + Sync,
) -> T {
    let parts: Vec<T> = contacts
        .par_chunks(CHUNK)
        .map(|chunk| {
            let mut acc = T::default();
            for c in chunk {
                per_contact(&mut acc, c);
            }
            acc
        })
        .collect();
    let mut total = T::default();
    for p in parts {
        total += p;
    }
    total
}

/// First pass: what needs no mean over the contacts.
#[derive(Default)]
struct FirstPass {
    stress: Matrix3<f64>,
    fabric: Matrix3<f64>,
    normal_fabric: Matrix3<f64>,
    f_n: f64,
    count: usize,
}

impl std::ops::AddAssign for FirstPass {
    fn add_assign(&mut self, o: Self) {
        self.stress += o.stress;
        self.fabric += o.fabric;
        self.normal_fabric += o.normal_fabric;
        self.f_n += o.f_n;
        self.count += o.count;
    }
}

/// Second pass: split by the mean normal force and weighted by the contact anisotropy.
#[derive(Default)]
struct SecondPass {
    /// Set after the sum: a^c, which weights it.
    contact_anisotropy: Matrix3<f64>,
    fabric_strong: Matrix3<f64>,
    branch: Matrix3<f64>,
    normal_force: Matrix3<f64>,
    tangential_force: Matrix3<f64>,
}

impl std::ops::AddAssign for SecondPass {
    fn add_assign(&mut self, o: Self) {
        self.fabric_strong += o.fabric_strong;
        self.branch += o.branch;
        self.normal_force += o.normal_force;
        self.tangential_force += o.tangential_force;
    }
}

/// Both passes over the contacts.
fn contact_sums(s: &Snapshot, vp: &[f64]) -> (FirstPass, SecondPass) {
    let first: FirstPass = chunked_sum(&s.contacts, |acc: &mut FirstPass, c| {
        acc.stress -= c.branch * c.force.transpose();
        if let Some(r) = resolve(c) {
            let nn = r.n * r.n.transpose();
            acc.fabric += nn * (vp[c.i] + vp[c.j]);
            acc.normal_fabric += nn;
            acc.f_n += r.f_n;
            acc.count += 1;
        }
    });
    let mean_normal_force = first.mean_normal_force();
    let normal_fabric = first.normal_fabric * first.inv_count();
    let contact_anisotropy = (normal_fabric - Matrix3::identity() / 3.0) * 7.5;
    let mut second: SecondPass = chunked_sum(&s.contacts, |acc: &mut SecondPass, c| {
        let Some(r) = resolve(c) else { return };
        let nn = r.n * r.n.transpose();
        if r.f_n > mean_normal_force {
            acc.fabric_strong += nn * (vp[c.i] + vp[c.j]);
        }
        let w = 1.0 / (1.0 + r.n.dot(&(contact_anisotropy * r.n)));
        acc.branch += nn * (w * r.length);
        acc.normal_force += nn * (w * r.f_n);
        acc.tangential_force += r.f_t * r.n.transpose() * w;
    });
    second.contact_anisotropy = contact_anisotropy;
    (first, second)
}

impl FirstPass {
    fn inv_count(&self) -> f64 {
        if self.count > 0 {
            1.0 / self.count as f64
        } else {
            0.0
        }
    }

    fn mean_normal_force(&self) -> f64 {
        self.f_n * self.inv_count()
    }
}

impl Tensors {
    /// The tensors of `s`, rattlers told by [`RattlerRule::Auto`] (from the forces).
    pub fn of(s: &Snapshot) -> Tensors {
        Tensors::with_rattler_rule(s, RattlerRule::Auto)
    }

    /// The tensors of `s`, rattlers told by `rule`.
    pub fn with_rattler_rule(s: &Snapshot, rule: RattlerRule) -> Tensors {
        let volume = s.volume();
        let n = s.positions.len();
        let vp: Vec<f64> = s.radii.iter().map(|&r| sphere_volume(r)).collect();
        // The rattler peeling is independent of the sums: run them side by side.
        let ((first, second), network) =
            rayon::join(|| contact_sums(s, &vp), || Network::of(s, rule));
        let mean_normal_force = first.mean_normal_force();
        let inv_count = first.inv_count();

        let stress_contact = first.stress / volume;
        let mut stress_kinetic = Matrix3::zeros();
        for (v, m) in s.velocities.iter().zip(&s.masses) {
            stress_kinetic -= v * v.transpose() * *m;
        }
        stress_kinetic /= volume;
        let stress = sym(&(stress_contact + stress_kinetic));
        let fabric = first.fabric / volume;
        let fabric_strong = second.fabric_strong / volume;

        let (principal_stress, principal_directions) = principal(&stress);
        // Major compression = most negative principal stress (last, descending order).
        let loading = principal_directions.column(2).into_owned();
        let p = mean_stress(&stress);
        let q = deviatoric_magnitude(&stress);
        let scaled = |m: Matrix3<f64>| {
            let tr = m.trace();
            if tr != 0.0 {
                deviator(&m) * (7.5 / tr)
            } else {
                Matrix3::zeros()
            }
        };
        let f0 = second.normal_force.trace();
        let anisotropies = Anisotropies {
            normal_fabric: first.normal_fabric * inv_count,
            contact: second.contact_anisotropy,
            branch: scaled(second.branch * inv_count),
            normal_force: scaled(second.normal_force * inv_count),
            tangential_force: if f0 != 0.0 {
                sym(&second.tangential_force) * (5.0 / f0)
            } else {
                Matrix3::zeros()
            },
        };
        Tensors {
            volume,
            stress_antisymmetric: skew_norm(&stress_contact),
            stress_contact,
            stress_kinetic,
            stress,
            p,
            q,
            stress_ratio: if p != 0.0 { q / p } else { 0.0 },
            lode_angle: lode_angle(&stress),
            principal_stress,
            principal_directions,
            anisotropy: signed_deviator(&fabric, &loading),
            fabric,
            fabric_strong,
            fabric_weak: fabric - fabric_strong,
            anisotropies,
            volume_fraction: vp.iter().sum::<f64>() / volume,
            contacts: s.contacts.len(),
            coordination: if n > 0 {
                2.0 * s.contacts.len() as f64 / n as f64
            } else {
                0.0
            },
            coordination_corrected: network.coordination,
            rattlers: network.rattlers,
            rattler_fraction: network.rattler_fraction,
            rattler_min_contacts: network.min_contacts,
            mean_normal_force,
        }
    }
}
