//! Spheres as a structure of arrays: the hot arrays (position, velocity, force) are
//! contiguous `f64` triples.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Polydisperse spheres. Velocities are fluctuations `v'` about the affine field `L x`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Particles {
    /// Positions, Cartesian, unwrapped between neighbour-list rebuilds.
    pub x: Vec<Vector3<f64>>,
    /// Velocity fluctuations about `L x`.
    pub v: Vec<Vector3<f64>>,
    /// Angular velocities (absolute).
    pub w: Vec<Vector3<f64>>,
    pub force: Vec<Vector3<f64>>,
    pub torque: Vec<Vector3<f64>>,
    pub radius: Vec<f64>,
    pub inv_mass: Vec<f64>,
    /// 1 / I with I = (2/5) m r² (solid sphere).
    pub inv_inertia: Vec<f64>,
    /// A label kept through sorting (the index in the input, or an id from a file).
    pub id: Vec<u64>,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Add a solid sphere at rest.
    pub fn push(&mut self, x: Vector3<f64>, radius: f64, density: f64) {
        let mass = grainlaw_cg::sphere_mass(density, radius);
        self.push_with_mass(x, radius, mass);
    }

    pub fn push_with_mass(&mut self, x: Vector3<f64>, radius: f64, mass: f64) {
        let id = self.x.len() as u64;
        self.x.push(x);
        self.v.push(Vector3::zeros());
        self.w.push(Vector3::zeros());
        self.force.push(Vector3::zeros());
        self.torque.push(Vector3::zeros());
        self.radius.push(radius);
        self.inv_mass.push(1.0 / mass);
        self.inv_inertia.push(1.0 / (0.4 * mass * radius * radius));
        self.id.push(id);
    }

    pub fn mass(&self, i: usize) -> f64 {
        1.0 / self.inv_mass[i]
    }

    pub fn volume(&self, i: usize) -> f64 {
        grainlaw_cg::sphere_volume(self.radius[i])
    }

    /// Total volume of the spheres.
    pub fn solid_volume(&self) -> f64 {
        (0..self.len()).map(|i| self.volume(i)).sum()
    }

    pub fn max_radius(&self) -> f64 {
        self.radius.iter().copied().fold(0.0, f64::max)
    }

    pub fn min_radius(&self) -> f64 {
        self.radius.iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// Reorder every array by `order` (`new[k] = old[order[k]]`).
    pub fn permute(&mut self, order: &[usize]) {
        fn apply<T: Copy>(v: &mut Vec<T>, order: &[usize]) {
            let old = std::mem::take(v);
            *v = order.iter().map(|&k| old[k]).collect();
        }
        apply(&mut self.x, order);
        apply(&mut self.v, order);
        apply(&mut self.w, order);
        apply(&mut self.force, order);
        apply(&mut self.torque, order);
        apply(&mut self.radius, order);
        apply(&mut self.inv_mass, order);
        apply(&mut self.inv_inertia, order);
        apply(&mut self.id, order);
    }
}
