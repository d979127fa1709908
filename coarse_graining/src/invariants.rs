//! Invariants and spectra of second-order tensors, in the sign convention of the
//! project: Cauchy stress, tension positive; `p` and `q` are reported for compression.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// The six independent components in the order of every table: xx yy zz yz xz xy.
pub const COMPONENTS: [&str; 6] = ["xx", "yy", "zz", "yz", "xz", "xy"];

/// The (row, column) of each of the [`COMPONENTS`]: the one definition of the order, for
/// the mixed control's slots, the Mandel vectors and every table.
pub const INDICES: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1)];

/// `[xx, yy, zz, yz, xz, xy]` of the symmetric part of `t`.
pub fn six(t: &Matrix3<f64>) -> [f64; 6] {
    let s = sym(t);
    INDICES.map(|rc| s[rc])
}

/// The tensor of six components in the order of [`COMPONENTS`].
pub fn from_six(c: &[f64; 6]) -> Matrix3<f64> {
    Matrix3::new(c[0], c[5], c[4], c[5], c[1], c[3], c[4], c[3], c[2])
}

pub fn sym(t: &Matrix3<f64>) -> Matrix3<f64> {
    (t + t.transpose()) * 0.5
}

/// Frobenius norm of the antisymmetric part.
pub fn skew_norm(t: &Matrix3<f64>) -> f64 {
    ((t - t.transpose()) * 0.5).norm()
}

pub fn deviator(t: &Matrix3<f64>) -> Matrix3<f64> {
    t - Matrix3::identity() * (t.trace() / 3.0)
}

/// Mean stress `p = −tr σ / 3`, positive in compression.
pub fn mean_stress(sigma: &Matrix3<f64>) -> f64 {
    -sigma.trace() / 3.0
}

/// `sqrt(3/2 s:s)` of the deviator `s` (von Mises); for stress it is `q`.
pub fn deviatoric_magnitude(t: &Matrix3<f64>) -> f64 {
    let s = deviator(&sym(t));
    (1.5 * s.component_mul(&s).sum()).sqrt()
}

/// Lode angle θ ∈ [0, π/3] of the compression-positive tensor `−σ`, from
/// cos 3θ = (3√3/2) J3 / J2^{3/2}: θ = 0 in triaxial compression (one major
/// compressive principal stress), π/3 in triaxial extension. NaN-free: an isotropic
/// tensor (J2 = 0) gets θ = 0.
pub fn lode_angle(sigma: &Matrix3<f64>) -> f64 {
    let s = deviator(&sym(&(-sigma)));
    let j2 = 0.5 * s.component_mul(&s).sum();
    if j2 <= f64::EPSILON * sigma.norm().powi(2) {
        return 0.0;
    }
    let c3 = 1.5 * 3f64.sqrt() * s.determinant() / j2.powf(1.5);
    c3.clamp(-1.0, 1.0).acos() / 3.0
}

/// Principal values in descending order with their unit eigenvectors as columns.
pub fn principal(t: &Matrix3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let e = SymmetricEigen::new(sym(t));
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| e.eigenvalues[b].total_cmp(&e.eigenvalues[a]));
    let values = Vector3::from_fn(|k, _| e.eigenvalues[order[k]]);
    let vectors = Matrix3::from_fn(|r, c| e.eigenvectors[(r, order[c])]);
    (values, vectors)
}

/// Signed deviatoric magnitude of a fabric: `sqrt(3/2 F':F')`, positive when the
/// fabric's deviator is larger along `direction` than on average (more contacts in
/// that direction), negative otherwise.
pub fn signed_deviator(fabric: &Matrix3<f64>, direction: &Vector3<f64>) -> f64 {
    let d = deviator(&sym(fabric));
    let along = direction.dot(&(d * direction));
    let magnitude = deviatoric_magnitude(fabric);
    if along < 0.0 {
        -magnitude
    } else {
        magnitude
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lode_angle_of_triaxial_compression_and_extension() {
        // σ = −diag(3, 1, 1): one major compression → θ = 0.
        let c = -Matrix3::from_diagonal(&Vector3::new(3.0, 1.0, 1.0));
        assert!(lode_angle(&c).abs() < 1e-7);
        // σ = −diag(3, 3, 1): two major compressions → θ = π/3.
        let e = -Matrix3::from_diagonal(&Vector3::new(3.0, 3.0, 1.0));
        assert!((lode_angle(&e) - std::f64::consts::FRAC_PI_3).abs() < 1e-7);
        assert_eq!(lode_angle(&Matrix3::identity()), 0.0);
    }

    #[test]
    fn six_components_round_trip() {
        let c = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        assert_eq!(six(&from_six(&c)), c);
    }
}
