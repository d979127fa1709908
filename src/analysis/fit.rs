//! Nonlinear least squares (Levenberg–Marquardt on faer's QR) for the constitutive
//! relations, with parameter uncertainties from the covariance σ² (JᵀJ)⁻¹ and the fit
//! residual.

use super::least_squares::{minimise, Stopping};
use faer::Mat;
use serde::Serialize;

/// A relation y = f(x; params).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Model {
    /// Isotropic pressure near jamming (Göncü, Durán & Luding 2010):
    /// `p = p0 ε (1 − γ ε)` with `ε = ln(φ/φ_c)` the volumetric strain from jamming.
    /// Params: p0, phi_c, gamma.
    JammingPressure,
    /// Corrected coordination `C* = 6 + C1 (φ/φ_c − 1)^α`. Params: c1, phi_c, alpha.
    Coordination,
    /// Exponential approach to saturation `y = y_inf − (y_inf − y0) exp(−x/x0)`.
    /// Params: y0, y_inf, x0.
    Saturation,
    /// Power law `y = a x^n`. Params: a, n.
    PowerLaw,
    /// Straight line `y = a + b x` (e.g. the critical-state line φ_cs(ln p)). Params: a, b.
    Linear,
}

impl Model {
    pub fn parse(text: &str) -> Result<Model, String> {
        Ok(match text {
            "jamming_pressure" => Model::JammingPressure,
            "coordination" => Model::Coordination,
            "saturation" => Model::Saturation,
            "power_law" => Model::PowerLaw,
            "linear" => Model::Linear,
            other => {
                return Err(format!(
                    "--model `{other}` is unknown; valid: jamming_pressure, coordination, saturation, power_law, linear"
                ))
            }
        })
    }

    pub fn names(&self) -> &'static [&'static str] {
        match self {
            Model::JammingPressure => &["p0", "phi_c", "gamma"],
            Model::Coordination => &["c1", "phi_c", "alpha"],
            Model::Saturation => &["y0", "y_inf", "x0"],
            Model::PowerLaw => &["a", "n"],
            Model::Linear => &["a", "b"],
        }
    }

    pub fn eval(&self, x: f64, p: &[f64]) -> f64 {
        match self {
            Model::JammingPressure => {
                let e = (x / p[1]).ln();
                p[0] * e * (1.0 - p[2] * e)
            }
            Model::Coordination => 6.0 + p[0] * (x / p[1] - 1.0).max(0.0).powf(p[2]),
            Model::Saturation => p[1] - (p[1] - p[0]) * (-x / p[2]).exp(),
            Model::PowerLaw => p[0] * x.powf(p[1]),
            Model::Linear => p[0] + p[1] * x,
        }
    }

    /// A starting point from the data alone.
    pub fn guess(&self, xs: &[f64], ys: &[f64]) -> Vec<f64> {
        let (x_min, x_max) = bounds(xs);
        let (y_min, y_max) = bounds(ys);
        let first = ys[0];
        let last = *ys.last().unwrap();
        match self {
            Model::JammingPressure => {
                let phi_c = x_min * 0.999;
                vec![y_max / (x_max / phi_c).ln(), phi_c, 0.0]
            }
            Model::Coordination => vec![
                (y_max - 6.0).max(0.1) / ((x_max / (x_min * 0.999)) - 1.0).sqrt(),
                x_min * 0.999,
                0.5,
            ],
            Model::Saturation => vec![first, last, (x_max - x_min) / 5.0],
            Model::PowerLaw => {
                // Straight line in log–log through the end points.
                let n = (y_max.max(f64::MIN_POSITIVE) / y_min.max(f64::MIN_POSITIVE)).ln()
                    / (x_max / x_min).ln();
                let n = if n.is_finite() { n } else { 1.0 };
                vec![first / xs[0].powf(n), n]
            }
            Model::Linear => {
                let b = (last - first) / (xs[xs.len() - 1] - xs[0]);
                let b = if b.is_finite() { b } else { 0.0 };
                vec![first - b * xs[0], b]
            }
        }
    }
}

/// Why a fit was refused.
#[derive(Clone, Debug, PartialEq)]
pub enum FitError {
    /// The data cannot be fitted: too few points, non-finite values, outside the
    /// model's domain.
    Data(String),
    /// The data do not determine a parameter (e.g. a constant y leaves the saturation
    /// length x0 free), or the optimum lies outside the model's domain.
    Undetermined(String),
    /// The iteration ended without a finite optimum.
    NotConverged(String),
}

impl std::fmt::Display for FitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FitError::Data(m) | FitError::Undetermined(m) | FitError::NotConverged(m) => {
                f.write_str(m)
            }
        }
    }
}

impl std::error::Error for FitError {}

/// A model's domain of x: its description and its test.
type Domain = (&'static str, fn(f64) -> bool);

impl Model {
    /// The model's name as `--model` takes it.
    pub fn name(&self) -> &'static str {
        match self {
            Model::JammingPressure => "jamming_pressure",
            Model::Coordination => "coordination",
            Model::Saturation => "saturation",
            Model::PowerLaw => "power_law",
            Model::Linear => "linear",
        }
    }

    /// Where x must lie: a volume fraction in (0, 1] for the jamming laws (they take
    /// ln φ and φ/φ_c), x > 0 for the power law (x^n of a negative x is not real).
    fn x_domain(&self) -> Option<Domain> {
        match self {
            Model::JammingPressure | Model::Coordination => {
                Some(("0 < x <= 1 (a volume fraction)", |x| x > 0.0 && x <= 1.0))
            }
            Model::PowerLaw => Some(("x > 0", |x| x > 0.0)),
            Model::Saturation | Model::Linear => None,
        }
    }

    /// A fitted φ_c must be a volume fraction too.
    fn params_in_domain(&self, p: &[f64]) -> Result<(), String> {
        match self {
            Model::JammingPressure | Model::Coordination if !(p[1] > 0.0 && p[1] <= 1.0) => {
                Err(format!(
                    "the fitted phi_c = {} is not a volume fraction (valid: 0 < phi_c <= 1)",
                    p[1]
                ))
            }
            _ => Ok(()),
        }
    }
}

/// The parameters the data leave free: those whose Jacobian column vanishes, and
/// those in the near-null direction of the scaled normal matrix (condition above
/// 1e12, far beyond the correlations of a well-posed fit). Their standard errors
/// would be meaningless (the covariance solve returns 0 or garbage there).
fn undetermined(j: &Mat<f64>, names: &[&'static str]) -> Vec<&'static str> {
    let (n, m) = (j.nrows(), j.ncols());
    let norms: Vec<f64> = (0..m)
        .map(|k| (0..n).map(|i| j[(i, k)] * j[(i, k)]).sum::<f64>().sqrt())
        .collect();
    let largest = norms.iter().cloned().fold(0.0, f64::max);
    let zero: Vec<&'static str> = (0..m)
        .filter(|&k| norms[k].is_nan() || norms[k] <= 1e-12 * largest)
        .map(|k| names[k])
        .collect();
    if !zero.is_empty() {
        return zero;
    }
    let scaled = nalgebra::DMatrix::from_fn(m, m, |a, b| {
        (0..n).map(|i| j[(i, a)] * j[(i, b)]).sum::<f64>() / (norms[a] * norms[b])
    });
    let eig = nalgebra::SymmetricEigen::new(scaled);
    let k = eig.eigenvalues.imin();
    if eig.eigenvalues[k] > 1e-12 {
        return Vec::new();
    }
    let v = eig.eigenvectors.column(k);
    (0..m)
        .filter(|&a| v[a].abs() > 0.1)
        .map(|a| names[a])
        .collect()
}

fn bounds(v: &[f64]) -> (f64, f64) {
    v.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        })
}

/// A fitted model.
#[derive(Clone, Debug, Serialize)]
pub struct Fit {
    pub model: Model,
    pub names: Vec<&'static str>,
    pub params: Vec<f64>,
    /// One standard error of each parameter, from σ² (JᵀJ)⁻¹ with σ² = Σr²/(n − m).
    pub uncertainty: Vec<f64>,
    /// Root-mean-square residual.
    pub rms_residual: f64,
    pub points: usize,
    pub iterations: usize,
    /// The x range of the data: where the fit is valid.
    pub x_range: (f64, f64),
}

/// Levenberg–Marquardt from `start` ([`minimise`], to round-off: [`Stopping::CURVE`]),
/// refused where the data leave a parameter free or put it outside the model's domain.
pub fn fit(model: Model, xs: &[f64], ys: &[f64], start: Option<Vec<f64>>) -> Result<Fit, FitError> {
    let m = model.names().len();
    let n = xs.len();
    let name = model.name();
    if n != ys.len() {
        return Err(FitError::Data(format!(
            "{n} x values but {} y values",
            ys.len()
        )));
    }
    if n <= m {
        return Err(FitError::Data(format!(
            "{n} points cannot fit the {m} parameters of {name}: need at least {}",
            m + 1
        )));
    }
    for (what, v) in [("x", xs), ("y", ys)] {
        if let Some(k) = v.iter().position(|v| !v.is_finite()) {
            return Err(FitError::Data(format!(
                "{what} of point {} is {} (valid: finite)",
                k + 1,
                v[k]
            )));
        }
    }
    if let Some((valid, inside)) = model.x_domain() {
        if let Some(k) = xs.iter().position(|&x| !inside(x)) {
            return Err(FitError::Data(format!(
                "{name}: x of point {} is {}, outside the model's domain (valid: {valid})",
                k + 1,
                xs[k]
            )));
        }
    }
    let residual = |p: &[f64]| -> Vec<f64> {
        xs.iter()
            .zip(ys)
            .map(|(&x, &y)| model.eval(x, p) - y)
            .collect()
    };
    let start = start.unwrap_or_else(|| model.guess(xs, ys));
    let minimum =
        minimise(name, &residual, start, Stopping::CURVE).map_err(FitError::NotConverged)?;
    let free = undetermined(&minimum.jacobian, model.names());
    if !free.is_empty() {
        return Err(FitError::Undetermined(format!(
            "{name}: the data do not determine {} (the fit does not change when {} \
             change{}: e.g. a constant y, or x values that do not span the model); \
             no value or uncertainty can be given",
            free.join(", "),
            if free.len() == 1 { "it" } else { "they" },
            if free.len() == 1 { "s" } else { "" }
        )));
    }
    model
        .params_in_domain(&minimum.params)
        .map_err(|e| FitError::Undetermined(format!("{name}: {e}")))?;
    let ls = minimum.statistics(name).map_err(FitError::NotConverged)?;
    Ok(Fit {
        model,
        names: model.names().to_vec(),
        params: ls.params,
        uncertainty: ls.uncertainty,
        rms_residual: ls.rms_residual,
        points: ls.points,
        iterations: ls.iterations,
        x_range: bounds(xs),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn synthetic(model: Model, truth: &[f64], xs: &[f64], noise: f64, seed: u64) -> Vec<f64> {
        let mut s = seed;
        let mut gauss = || {
            // Box–Muller on a 64-bit LCG: reproducible noise of unit variance.
            let mut u = || {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
            };
            let (a, b) = (u(), u());
            (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        };
        xs.iter()
            .map(|&x| model.eval(x, truth) + noise * gauss())
            .collect()
    }

    fn cases() -> Vec<(Model, Vec<f64>, Vec<f64>)> {
        let lin = |a: f64, b: f64, n: usize| {
            (0..n)
                .map(|k| a + (b - a) * k as f64 / (n - 1) as f64)
                .collect::<Vec<_>>()
        };
        vec![
            (
                Model::JammingPressure,
                vec![4.0e4, 0.638, 3.0],
                lin(0.64, 0.70, 40),
            ),
            (
                Model::Coordination,
                vec![8.0, 0.638, 0.5],
                lin(0.642, 0.70, 40),
            ),
            (Model::Saturation, vec![0.1, 0.9, 0.02], lin(0.0, 0.2, 60)),
            (Model::PowerLaw, vec![3.0e3, 0.33], lin(10.0, 1000.0, 30)),
            // The critical-state line φ_cs = a + b ln p over ln p ∈ [ln 50, ln 800].
            (Model::Linear, vec![0.571, 0.0107], lin(3.9, 6.7, 20)),
        ]
    }

    /// Noise-free data generated by the model itself: the parameters come back to 1e-8
    /// relative (issue 5, item 2), from the data-driven starting point.
    #[test]
    fn noise_free_fits_recover_the_parameters() {
        for (model, truth, xs) in cases() {
            let ys = synthetic(model, &truth, &xs, 0.0, 1);
            let f = fit(model, &xs, &ys, None).unwrap();
            for (k, (got, want)) in f.params.iter().zip(&truth).enumerate() {
                assert!(
                    ((got - want) / want).abs() < 1e-8,
                    "{model:?} {}: {got} vs {want}",
                    f.names[k]
                );
            }
            assert!(f.rms_residual < 1e-8 * ys.iter().map(|y| y.abs()).fold(0.0, f64::max));
        }
    }

    /// With Gaussian noise of 1 % of the data scale, each parameter is within three
    /// reported standard errors of the truth (a 99.7 % band; the noise is seeded, so
    /// the test is reproducible), and the rms residual estimates the noise within 25 %.
    #[test]
    fn noisy_fits_are_within_their_reported_uncertainty() {
        for (model, truth, xs) in cases() {
            let clean = synthetic(model, &truth, &xs, 0.0, 1);
            let noise = 0.01 * clean.iter().map(|y| y.abs()).fold(0.0, f64::max);
            let ys = synthetic(model, &truth, &xs, noise, 7);
            let f = fit(model, &xs, &ys, None).unwrap();
            for (k, want) in truth.iter().enumerate() {
                let err = (f.params[k] - want).abs();
                assert!(
                    err < 3.0 * f.uncertainty[k],
                    "{model:?} {}: off by {err:e}, σ = {:e}",
                    f.names[k],
                    f.uncertainty[k]
                );
            }
            assert!(
                (f.rms_residual / noise - 1.0).abs() < 0.25,
                "{model:?}: rms {} vs noise {noise}",
                f.rms_residual
            );
        }
    }

    #[test]
    fn too_few_points_are_refused() {
        let e = fit(Model::Saturation, &[0.0, 1.0], &[0.0, 1.0], None).unwrap_err();
        assert!(e.to_string().contains("need at least 4"), "{e}");
    }
}
