//! OpenSees' `nDMaterial DruckerPrager` (Petek, Mackenzie-Helnwein & Arduino), written
//! in the triaxial invariants, and its parameters fitted to one state's DEM triaxial
//! path: the material a FEM user runs, calibrated in its own form instead of
//! translated from grainlaw's law (which hardens in friction, where OpenSees' hardens
//! in cohesion).
//!
//! With θ = 1 (isotropic hardening only) and the tension cut-off inactive, its yield
//! function ‖s‖ + ρ I₁ − √(2/3) K_iso(α) ≤ 0 (tension positive, I₁ = tr σ) is, with
//! p = −I₁/3 and q = √(3/2) ‖s‖,
//!   q ≤ η_o p + K_iso(ξ),  η_o = 3√(3/2) ρ,
//!   K_iso(ξ) = σ_Y + H ξ + (K_∞ − K_0)(1 − e^(−δ₁ ξ)),
//! its internal variable α = Σ √(2/3) γ the accumulated plastic shear strain ξ, and its
//! flow Δε^p = γ (n + ρ̄ 1) a constant dilatancy −Δε_v^p/Δε_q^p = d = 3√(3/2) ρ̄
//! (0 ≤ ρ̄ ≤ ρ: 0 ≤ d ≤ η_o). Its elasticity is the state's probed K and G. Here K_0 = 0.

use super::drucker_prager::{self, start, Cone, Section};
use super::{check_weights, path_error, path_residuals, simulate, weigh, ElementPath, PathError};
use crate::analysis::least_squares::{minimise_largest, Stopping};
use rayon::prelude::*;
use serde::Serialize;

/// The least linear hardening, H = 1e-4 G: perfectly plastic, OpenSees' Newton tangent
/// of the element under lateral load control turns singular at the limit (measured: the
/// one-element test stopped at ε_a = 0.007–0.03); this keeps it regular and raises q/p
/// by less than 0.2 % over the paths.
pub const REGULARISATION: f64 = 1e-4;

/// 3√(3/2): η_o = S ρ, d = S ρ̄.
const S: f64 = 3.674_234_614_174_767;

/// The plastic parameters in the triaxial form (stresses in the scene's units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cohesive {
    /// Friction η_o = 3√(3/2) ρ.
    pub eta: f64,
    pub sigma_y: f64,
    pub k_inf: f64,
    pub delta1: f64,
    pub h: f64,
    /// Dilatancy d = 3√(3/2) ρ̄.
    pub d: f64,
}

impl Cohesive {
    /// Within OpenSees' ranges: ρ > 0, 0 ≤ ρ̄ ≤ ρ, σ_Y, K_∞, δ₁, H ≥ 0.
    fn valid(&self) -> bool {
        self.eta > 0.0
            && (0.0..=self.eta).contains(&self.d)
            && [self.sigma_y, self.k_inf, self.delta1, self.h]
                .iter()
                .all(|v| *v >= 0.0 && v.is_finite())
    }
}

impl Cone for Cohesive {
    /// c = K_iso(ξ) = σ_Y + H ξ + K_∞ (1 − e^(−δ₁ ξ)), its exponential once for c and c′.
    fn at(&self, xi: f64) -> Section {
        let decay = (-self.delta1 * xi).exp();
        Section {
            eta: self.eta,
            a: 0.0,
            c: self.sigma_y + self.h * xi + self.k_inf * (1.0 - decay),
            d: self.d,
            d_eta: 0.0,
            d_c: self.h + self.k_inf * self.delta1 * decay,
            d_d: 0.0,
        }
    }
}

/// One start's two fits: the largest weighted error and its set, Σ r² of the weighted
/// least squares and its set.
struct Fits {
    largest: (f64, Cohesive),
    least_squares: (f64, Cohesive),
}

/// A material point of OpenSees' DruckerPrager.
pub type Point = drucker_prager::Point<Cohesive>;

/// A set for one state, in OpenSees' own parameters.
#[derive(Clone, Debug, Serialize)]
pub struct Calibrated {
    pub states: String,
    /// The path the OpenSees test replays and the set was fitted to, and its initial
    /// stress (p₀, q₀).
    pub path: String,
    pub fitted_p0: f64,
    pub fitted_q0: f64,
    pub bulk: f64,
    pub shear: f64,
    pub sigma_y: f64,
    pub rho: f64,
    pub rho_bar: f64,
    pub k_inf: f64,
    pub k0: f64,
    pub delta1: f64,
    pub delta2: f64,
    pub hardening: f64,
    pub theta: f64,
    pub rms_residual: f64,
    pub fitted: PathError,
    #[serde(skip)]
    pub law: Cohesive,
}

/// LM's vector, normalised by the state's p₀ and a strain of 1e-3, each non-negative
/// parameter as a square: v = (η_o, √(K_∞/p₀), √(10⁻³ δ₁), asin √(d/η_o)), so that
/// d = η_o sin² v₃ stays in OpenSees' 0 ≤ d ≤ η_o (a dense state's fit ends on d = η_o,
/// and a bound the Jacobian's differences step across stops LM there); σ_Y = η_o a
/// (the apex at p = −a) and H are held. On one drained triaxial path p = σ_r + q/3, so
/// q = (η_o σ_r + σ_Y + K_iso − σ_Y)/(1 − η_o/3) along the whole path: every
/// (η_o, σ_Y, K_∞) with the same (η_o σ_r + σ_Y)/(1 − η_o/3) and K_∞/(1 − η_o/3) gives
/// the same curves (measured: LM stopped at η_o 6–8 % off a synthetic path's at the
/// same residual), and so does a linear H ξ against the friction; the attraction is
/// the class's envelope's, as for grainlaw's sets per state.
fn from_vec(v: &[f64], p0: f64, a: f64, h: f64) -> Cohesive {
    Cohesive {
        eta: v[0],
        sigma_y: v[0] * a,
        k_inf: v[1] * v[1] * p0,
        delta1: v[2] * v[2] * 1e3,
        h,
        d: v[0] * v[3].sin().powi(2),
    }
}

/// Fits OpenSees' DruckerPrager to the state's drained triaxial `path`, with the
/// attraction a of its class (σ_Y = η_o max(a, 0): OpenSees has no σ_Y < 0, a negative
/// a puts the apex at p = 0) and its linear hardening H held at `h_min` (OpenSees'
/// Newton tangent turns singular on a perfectly plastic element under lateral load
/// control). Fitted in the largest error weighted by the check's tolerances
/// (`check_weights`, `minimise_largest`) where a set meets them, so that it is judged in
/// the norm it was fitted in, by the weighted least squares otherwise. Least squares
/// alone spread one dilatancy rate's error over the whole path (measured on the CI
/// sweep's p300: 0.072 in ε_v up to the peak, against 0.046 by the largest-error fit,
/// 0.090 over the whole path). Started from the state's own friction-hardening set
/// (first yield η₀, critical η_cs, scale ξ_h, peak dilatancy d_p), with the friction η_o
/// at three fractions of the DEM's final q/p and the rest of the strength as cohesion
/// hardening; the best valid optimum kept.
pub fn calibrate(
    states: &str,
    path: &ElementPath,
    grainlaw: &drucker_prager::Hardening,
    attraction: f64,
    h_min: f64,
) -> Result<Calibrated, String> {
    let (bulk, shear) = path
        .elastic
        .ok_or_else(|| format!("{}: the state has no probed tangent", path.label))?;
    let n = path.len();
    let p0 = path.p[0];
    let eta_end = path.q[n - 1] / path.p[n - 1];
    let what = format!("OpenSees DruckerPrager ({states})");
    let a = attraction.max(0.0);
    let weights = check_weights(&[path]);
    let plain = |v: &[f64]| {
        let law = from_vec(v, p0, a, h_min);
        if !law.valid() {
            return vec![f64::INFINITY; 2 * (n - 1)];
        }
        path_residuals(&[path], |p| start(law, p))
    };
    let residual = |v: &[f64]| weigh(plain(v), &weights);
    // The starts are independent LM runs: on the pool, the best kept in their order.
    let runs: Vec<Result<Fits, String>> = [0.5, 0.75, 0.9]
        .par_iter()
        .map(|&fraction| {
            let eta = fraction * eta_end;
            let k_inf = ((eta_end - eta) * path.p[n - 1] - eta * a).max(0.05 * p0);
            let v0 = vec![
                eta,
                (k_inf / p0).sqrt(),
                (1e-3 / grainlaw.xi_h.max(1e-6)).sqrt(),
                (grainlaw.d_p / eta).clamp(0.01, 0.99).sqrt().asin(),
            ];
            let c = minimise_largest(&what, &residual, v0, Stopping::PATHS)?;
            Ok(Fits {
                largest: (c.largest, from_vec(&c.params, p0, a, h_min)),
                least_squares: (
                    c.least_squares.cost,
                    from_vec(&c.least_squares.params, p0, a, h_min),
                ),
            })
        })
        .collect();
    let mut fits = Vec::new();
    let mut failures = Vec::new();
    for run in runs {
        match run {
            Ok(f) => fits.push(f),
            Err(e) => failures.push(e),
        }
    }
    let best = |pick: fn(&Fits) -> (f64, Cohesive)| {
        fits.iter()
            .map(pick)
            .filter(|(_, law)| law.valid())
            .min_by(|x, y| x.0.total_cmp(&y.0))
    };
    // Within the check the largest-error fit; where no set of this form meets it (a
    // state that contracts to the end), least squares: the largest-error fit would
    // give up strength to narrow a volumetric error it cannot close (measured on the
    // main job's loose p120: q/p 0.53 off and ε_v 0.53 to the peak, against 0.20 and 0.59).
    let law = match (best(|f| f.largest), best(|f| f.least_squares)) {
        (Some((worst, law)), _) if worst <= 1.0 => law,
        (_, Some((_, law))) => law,
        (Some((_, law)), None) => law,
        (None, None) => {
            return Err(format!(
                "{what}: no start led to a valid material: {}",
                failures.join("; ")
            ))
        }
    };
    let pred = simulate(start(law, path)?, path)?;
    Ok(Calibrated {
        states: states.to_string(),
        path: path.label.clone(),
        fitted_p0: p0,
        fitted_q0: path.q[0],
        bulk,
        shear,
        sigma_y: law.sigma_y,
        rho: law.eta / S,
        rho_bar: law.d / S,
        k_inf: law.k_inf,
        k0: 0.0,
        delta1: law.delta1,
        delta2: 0.0,
        hardening: law.h,
        theta: 1.0,
        rms_residual: {
            let r = path_residuals(&[path], |p| start(law, p));
            (r.iter().map(|x| x * x).sum::<f64>() / r.len() as f64).sqrt()
        },
        fitted: path_error(path, &pred),
        law,
    })
}
