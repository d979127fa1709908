//! The periodic deformable cell: a 3×3 matrix `H` whose columns are the cell vectors.
//!
//! The imposed velocity gradient `L` deforms it as `dH/dt = L H`. Over one step of
//! length `dt` with constant `L` the exact map is `A = exp(L dt)`; applying the same `A`
//! to the cell and to every position keeps reduced coordinates `s = H⁻¹ x` unchanged,
//! which is what "riding the affine field" means.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// A periodic cell. `h` holds the cell vectors as columns.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    h: Matrix3<f64>,
    h_inv: Matrix3<f64>,
}

impl Cell {
    /// A cell from its matrix of column vectors; `None` if it is singular or left-handed.
    pub fn new(h: Matrix3<f64>) -> Option<Self> {
        let det = h.determinant();
        if !(det.is_finite() && det > 0.0) {
            return None;
        }
        let h_inv = h.try_inverse()?;
        Some(Self { h, h_inv })
    }

    /// An orthogonal box with edge lengths `lx, ly, lz`.
    pub fn orthogonal(lx: f64, ly: f64, lz: f64) -> Option<Self> {
        Self::new(Matrix3::from_diagonal(&Vector3::new(lx, ly, lz)))
    }

    pub fn matrix(&self) -> &Matrix3<f64> {
        &self.h
    }

    pub fn inverse(&self) -> &Matrix3<f64> {
        &self.h_inv
    }

    pub fn volume(&self) -> f64 {
        self.h.determinant()
    }

    /// Reduced coordinates `s = H⁻¹ x` (not wrapped).
    pub fn to_reduced(&self, x: &Vector3<f64>) -> Vector3<f64> {
        self.h_inv * x
    }

    pub fn to_cartesian(&self, s: &Vector3<f64>) -> Vector3<f64> {
        self.h * s
    }

    /// The image of `x` inside the cell (`s ∈ [0,1)³`) and the integer shift that was removed.
    pub fn wrap(&self, x: &Vector3<f64>) -> (Vector3<f64>, [i32; 3]) {
        let s = self.to_reduced(x);
        let mut shift = [0i32; 3];
        let mut w = s;
        for k in 0..3 {
            let mut f = s[k].floor();
            w[k] = s[k] - f;
            // A tiny negative value rounds to exactly 1.0: that is the next image's 0.
            if w[k] >= 1.0 {
                w[k] = 0.0;
                f += 1.0;
            }
            shift[k] = f as i32;
        }
        (self.to_cartesian(&w), shift)
    }

    /// Widths of the cell perpendicular to each pair of faces: `V / |a_j × a_k|`.
    /// A sphere fits through the cell along axis `i` only if its diameter is below this.
    pub fn perpendicular_widths(&self) -> Vector3<f64> {
        let a = [
            self.h.column(0).into_owned(),
            self.h.column(1).into_owned(),
            self.h.column(2).into_owned(),
        ];
        let v = self.volume();
        Vector3::new(
            v / a[1].cross(&a[2]).norm(),
            v / a[2].cross(&a[0]).norm(),
            v / a[0].cross(&a[1]).norm(),
        )
    }

    /// Deform the cell by the map `A` (`H ← A H`).
    pub fn deform(&mut self, a: &Matrix3<f64>) {
        self.set_matrix(a * self.h);
    }

    fn set_matrix(&mut self, h: Matrix3<f64>) {
        self.h = h;
        self.h_inv = h
            .try_inverse()
            .expect("a cell deformed by exp(L dt) stays invertible");
    }

    /// Re-choose the cell basis as a shorter, less skewed basis of the same lattice
    /// (LAMMPS' `flip yes`, generalised): `H ← H M` with `M` unimodular. Returns `M`
    /// when the basis changed. Positions, periodic images and contacts are unaffected:
    /// the set of lattice translations `H n` is the same.
    ///
    /// A cell vector is replaced by `a_k − round(a_k·a_j / a_j·a_j) a_j` whenever that
    /// shortens it; this greedy size reduction terminates because the sum of squared
    /// lengths strictly decreases.
    pub fn reduce_basis(&mut self) -> Option<Matrix3<i32>> {
        let mut h = self.h;
        let mut m = Matrix3::<i32>::identity();
        let mut changed = false;
        loop {
            let mut improved = false;
            for k in 0..3 {
                for j in 0..3 {
                    if j == k {
                        continue;
                    }
                    let aj = h.column(j).into_owned();
                    let ak = h.column(k).into_owned();
                    let q = (ak.dot(&aj) / aj.dot(&aj)).round();
                    if q == 0.0 {
                        continue;
                    }
                    let candidate = ak - aj * q;
                    // 1e-12: only a real shortening counts, not round-off.
                    if candidate.norm_squared() < ak.norm_squared() * (1.0 - 1e-12) {
                        h.set_column(k, &candidate);
                        let mj = m.column(j).into_owned();
                        let mk = m.column(k).into_owned() - mj * (q as i32);
                        m.set_column(k, &mk);
                        improved = true;
                        changed = true;
                    }
                }
            }
            if !improved {
                break;
            }
        }
        if changed {
            self.set_matrix(h);
            Some(m)
        } else {
            None
        }
    }
}

/// `exp(L dt)` by its Taylor series; `|L dt|` is tiny in any stable DEM step, so a few
/// terms reach round-off. Exact (finite series) for nilpotent `L` such as simple shear.
pub fn affine_map(l: &Matrix3<f64>, dt: f64) -> Matrix3<f64> {
    let x = l * dt;
    let mut term = Matrix3::identity();
    let mut sum = Matrix3::identity();
    for n in 1..=20 {
        term = term * x / n as f64;
        sum += term;
        if term.abs().max() <= f64::EPSILON * 1e-3 {
            break;
        }
    }
    sum
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_puts_points_in_the_unit_reduced_cube() {
        let cell = Cell::new(Matrix3::new(2.0, 0.7, 0.0, 0.0, 2.0, 0.3, 0.0, 0.0, 2.0)).unwrap();
        for x in [
            Vector3::new(-0.1, 5.0, -3.0),
            Vector3::new(2.0, 2.0, 2.0),
            Vector3::new(-1e-17, 0.0, 0.0),
        ] {
            let (w, shift) = cell.wrap(&x);
            let s = cell.to_reduced(&w);
            assert!(s.iter().all(|&c| (0.0..1.0).contains(&c)), "{s:?}");
            let back =
                w + cell.matrix() * Vector3::new(shift[0] as f64, shift[1] as f64, shift[2] as f64);
            assert!((back - x).norm() < 1e-12);
        }
    }

    #[test]
    fn basis_reduction_keeps_the_lattice() {
        // Simple shear to strain 10: a2 = (10 L, L, 0).
        let l = 3.0;
        let h = Matrix3::new(l, 10.0 * l, 0.0, 0.0, l, 0.0, 0.0, 0.0, l);
        let mut cell = Cell::new(h).unwrap();
        let m = cell.reduce_basis().expect("a strain-10 cell is reducible");
        let mf = m.map(|v| v as f64);
        assert!((h * mf - cell.matrix()).abs().max() < 1e-12);
        assert_eq!(mf.determinant().round(), 1.0);
        let w = cell.perpendicular_widths();
        assert!(w.min() > 0.7 * l, "reduced widths {w:?}");
        assert!((cell.volume() - l * l * l).abs() < 1e-9);
    }

    #[test]
    fn affine_map_is_the_exponential() {
        let l = Matrix3::new(-0.3, 0.2, 0.0, 0.1, 0.4, 0.0, 0.0, 0.0, 0.05);
        let a = affine_map(&l, 0.01);
        // exp(L dt) exp(-L dt) = I
        let b = affine_map(&(-l), 0.01);
        assert!((a * b - Matrix3::identity()).abs().max() < 1e-15);
        // det exp(X) = exp(tr X)
        assert!((a.determinant() - (l.trace() * 0.01).exp()).abs() < 1e-15);
    }
}
