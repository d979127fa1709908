//! Calibration of continuum elasto-plastic laws on whole DEM element-test paths.
//!
//! Everything here is axisymmetric about z, the axis every calibration path drives:
//! compression positive, p = (σ_a + 2σ_r)/3, signed q = σ_a − σ_r, ε_v = ε_a + 2ε_r,
//! ε_q = 2(ε_a − ε_r)/3 (conjugate to p and q). A law is a `Material` updated by a
//! strain increment (Δε_v, Δε_q); `simulate` replays a DEM path on it with the path's
//! own control (drained triaxial: axial strain with σ_r held; oedometric and isotropic:
//! both strains prescribed).

pub mod cam_clay;
pub mod drucker_prager;
pub mod opensees_dp;
pub mod sanisand;

use rayon::prelude::*;
use serde::Serialize;

/// Which element test a path is, for the control that replays it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Test {
    /// Axial strain prescribed, radial stress held (drained triaxial compression).
    Triaxial,
    /// Both strains prescribed (oedometric, isotropic; loading and unloading).
    Strain,
}

/// One DEM path, in the axisymmetric invariants, from its prepared state (row 0).
#[derive(Clone, Debug)]
pub struct ElementPath {
    /// `NAME_STATE`, as the file `paths/NAME_STATE.csv`.
    pub label: String,
    /// The label of the state the path starts from (`STATE` of the file name).
    pub state: String,
    pub test: Test,
    /// Prepared by `sweep.loose` (loose) or frictionless (dense).
    pub loose: bool,
    /// Per row, compression positive, strains from row 0.
    pub eps_a: Vec<f64>,
    pub eps_v: Vec<f64>,
    pub eps_q: Vec<f64>,
    pub p: Vec<f64>,
    pub q: Vec<f64>,
    /// Void ratio 1/φ − 1.
    pub e: Vec<f64>,
    /// Row index where each stage starts (loading, unloading, …).
    pub stage_starts: Vec<usize>,
    /// The probed elastic (K, G) of the state, when it was probed.
    pub elastic: Option<(f64, f64)>,
}

impl ElementPath {
    pub fn len(&self) -> usize {
        self.p.len()
    }

    pub fn is_empty(&self) -> bool {
        self.p.is_empty()
    }

    /// The measure compared beside q/p: ε_v where the volume is free (triaxial), p
    /// where both strains are prescribed.
    pub fn volumetric(&self) -> &[f64] {
        match self.test {
            Test::Triaxial => &self.eps_v,
            Test::Strain => &self.p,
        }
    }

    /// Radial stress σ_r = p − q/3.
    pub fn sigma_r(&self, i: usize) -> f64 {
        self.p[i] - self.q[i] / 3.0
    }

    /// The rows of stage `k` of the path (0: the first stage, with the prepared row).
    pub fn stage_rows(&self, k: usize) -> std::ops::Range<usize> {
        let start = if k == 0 { 0 } else { self.stage_starts[k] };
        let end = self.stage_starts.get(k + 1).copied().unwrap_or(self.len());
        start..end
    }
}

/// A law in the axisymmetric invariants: state (p, q, internal variables), updated by
/// a strain increment.
pub trait Material: Clone {
    fn p(&self) -> f64;
    fn q(&self) -> f64;
    /// The elastic (K, G) now, for the elastic guess of the mixed control.
    fn elastic(&self) -> (f64, f64);
    fn update(&mut self, d_eps_v: f64, d_eps_q: f64) -> Result<(), String>;
}

/// What a law predicts at each row of a path.
#[derive(Clone, Debug, Default)]
pub struct Prediction {
    pub p: Vec<f64>,
    pub q: Vec<f64>,
    pub eps_v: Vec<f64>,
    pub eps_q: Vec<f64>,
}

impl Prediction {
    /// The counterpart of `ElementPath::volumetric` for a path of `test`.
    pub fn volumetric(&self, test: Test) -> &[f64] {
        match test {
            Test::Triaxial => &self.eps_v,
            Test::Strain => &self.p,
        }
    }
}

/// Substeps per DEM row: a row is ~1e-3 of axial strain on the triaxial paths; four
/// substeps keep the implicit laws' step error below 1e-3 of q (checked against 16).
const SUBSTEPS: usize = 4;

/// Replays `path` on `mat` (already at the path's initial stress).
pub fn simulate<M: Material>(mut mat: M, path: &ElementPath) -> Result<Prediction, String> {
    let mut out = Prediction::default();
    let (mut ev, mut eq) = (0.0, 0.0);
    let push = |out: &mut Prediction, m: &M, ev: f64, eq: f64| {
        out.p.push(m.p());
        out.q.push(m.q());
        out.eps_v.push(ev);
        out.eps_q.push(eq);
    };
    push(&mut out, &mat, ev, eq);
    let sigma_r = path.sigma_r(0);
    let mut radial = RadialControl::elastic(&mat);
    for i in 1..path.len() {
        match path.test {
            Test::Strain => {
                let dv = (path.eps_v[i] - path.eps_v[i - 1]) / SUBSTEPS as f64;
                let dq = (path.eps_q[i] - path.eps_q[i - 1]) / SUBSTEPS as f64;
                for _ in 0..SUBSTEPS {
                    mat.update(dv, dq)?;
                    ev += dv;
                    eq += dq;
                }
            }
            Test::Triaxial => {
                let da = (path.eps_a[i] - path.eps_a[i - 1]) / SUBSTEPS as f64;
                for _ in 0..SUBSTEPS {
                    let (dr, next) = radial.increment(&mat, da, sigma_r)?;
                    mat = next;
                    ev += da + 2.0 * dr;
                    eq += 2.0 * (da - dr) / 3.0;
                }
            }
        }
        push(&mut out, &mat, ev, eq);
    }
    Ok(out)
}

/// The mixed control of a drained triaxial path: the radial strain increment that keeps
/// σ_r at its target under an axial increment, by secant iterations started from the
/// increment before (its ratio Δε_r/Δε_a and its secant slope ∂σ_r/∂Δε_r): the flow
/// changes little from one substep to the next, so the start is close and the slope
/// right, where the elastic start (the first substep's) is far off in plastic flow.
struct RadialControl {
    ratio: f64,
    slope: f64,
}

impl RadialControl {
    /// The elastic start: Δσ_r = (K − 2G/3) Δε_a + 2(K + G/3) Δε_r = 0.
    fn elastic<M: Material>(mat: &M) -> Self {
        let (k, g) = mat.elastic();
        let slope = 2.0 * (k + g / 3.0);
        RadialControl {
            ratio: -(k - 2.0 * g / 3.0) / slope,
            slope,
        }
    }

    fn increment<M: Material>(
        &mut self,
        mat: &M,
        da: f64,
        target: f64,
    ) -> Result<(f64, M), String> {
        let trial = |dr: f64| -> Result<(f64, M), String> {
            let mut m = mat.clone();
            m.update(da + 2.0 * dr, 2.0 * (da - dr) / 3.0)?;
            Ok((m.p() - m.q() / 3.0 - target, m))
        };
        let tolerance = 1e-12 * target.abs().max(1e-300);
        let mut x0 = self.ratio * da;
        let (mut f0, m0) = trial(x0)?;
        if f0.abs() <= tolerance {
            return Ok((x0, m0));
        }
        let mut slope = self.slope;
        let mut x1 = x0 - f0 / slope;
        for _ in 0..60 {
            let (f1, m1) = trial(x1)?;
            if (x1 - x0).abs() > 0.0 && (f1 - f0) != 0.0 {
                slope = (f1 - f0) / (x1 - x0);
            }
            if f1.abs() <= tolerance {
                if da != 0.0 {
                    self.ratio = x1 / da;
                }
                if slope.is_finite() && slope != 0.0 {
                    self.slope = slope;
                }
                return Ok((x1, m1));
            }
            x0 = x1;
            f0 = f1;
            x1 -= f1 / slope;
        }
        Err(format!(
            "triaxial control: σ_r not held to 1e-12 after 60 iterations (axial increment {da:e})"
        ))
    }
}

/// Misfit measures of a prediction against its DEM path, each relative to the DEM
/// curve's own scale (its largest magnitude along the path), so that a volumetric strain
/// passing through zero is measured against its range and not against its value.
#[derive(Clone, Debug, Serialize)]
pub struct PathError {
    pub path: String,
    /// Largest |Δ(q/p)| / max |q/p| up to the DEM's peak q/p, and over the whole path.
    pub stress_ratio_to_peak: f64,
    pub stress_ratio_end: f64,
    /// The same for ε_v (triaxial) or for p (strain-controlled paths).
    pub volumetric_to_peak: f64,
    pub volumetric_end: f64,
    /// rms over the whole path of the same relative errors: the part of the largest
    /// error that is the DEM's own fluctuation shows as a max well above the rms.
    pub stress_ratio_rms: f64,
    pub volumetric_rms: f64,
}

/// The row of the DEM's peak q/p among the first `n`: where the errors "to the peak"
/// of `path_error` end (and the fits that weigh the rows by check 1 switch tolerance).
pub fn peak_row(path: &ElementPath, n: usize) -> usize {
    (0..n)
        .max_by(|&a, &b| (path.q[a] / path.p[a]).total_cmp(&(path.q[b] / path.p[b])))
        .unwrap_or(0)
}

/// The tolerances a FEM user holds a calibrated law to (issue 14's downstream checks):
/// the largest error of q/p and of ε_v (oedometric: of p), relative to the DEM curve's
/// largest magnitude, 5 % up to the DEM's peak q/p and 10 % over the rest of a drained
/// triaxial path (check 1), 5 % along an oedometric one (check 2).
pub const TO_PEAK: f64 = 0.05;
pub const WHOLE_PATH: f64 = 0.10;

/// The weights 1/tolerance of `path_residuals`' residuals on `paths` (its order: the
/// rows after the first, two residuals each): weighted, a residual of 1 is a row on
/// its tolerance, and the largest weighted residual is at most 1 exactly when every
/// row meets the checks.
pub fn check_weights(paths: &[&ElementPath]) -> Vec<f64> {
    paths
        .iter()
        .flat_map(|path| {
            let n = path.len();
            let peak = peak_row(path, n);
            let triaxial = path.test == Test::Triaxial;
            (1..n).flat_map(move |i| {
                let t = if triaxial && i > peak {
                    WHOLE_PATH
                } else {
                    TO_PEAK
                };
                [1.0 / t; 2]
            })
        })
        .collect()
}

/// Residuals times their `check_weights`.
pub fn weigh(residuals: Vec<f64>, weights: &[f64]) -> Vec<f64> {
    residuals.iter().zip(weights).map(|(r, w)| r * w).collect()
}

pub fn path_error(path: &ElementPath, pred: &Prediction) -> PathError {
    let n = path.len().min(pred.p.len());
    let eta = |p: &[f64], q: &[f64], i: usize| q[i] / p[i];
    let dem_eta: Vec<f64> = (0..n).map(|i| eta(&path.p, &path.q, i)).collect();
    let fem_eta: Vec<f64> = (0..n).map(|i| eta(&pred.p, &pred.q, i)).collect();
    let (dem_v, fem_v) = (&path.volumetric()[..n], &pred.volumetric(path.test)[..n]);
    let peak = peak_row(path, n);
    let worst = |a: &[f64], b: &[f64], upto: usize| {
        let scale = a.iter().map(|v| v.abs()).fold(0.0, f64::max).max(1e-300);
        (0..=upto.min(n - 1))
            .map(|i| (a[i] - b[i]).abs() / scale)
            .fold(0.0, f64::max)
    };
    let rms = |a: &[f64], b: &[f64]| {
        let scale = a.iter().map(|v| v.abs()).fold(0.0, f64::max).max(1e-300);
        ((0..n).map(|i| ((a[i] - b[i]) / scale).powi(2)).sum::<f64>() / n as f64).sqrt()
    };
    PathError {
        path: path.label.clone(),
        stress_ratio_rms: rms(&dem_eta, &fem_eta),
        volumetric_rms: rms(dem_v, fem_v),
        stress_ratio_to_peak: worst(&dem_eta, &fem_eta, peak),
        stress_ratio_end: worst(&dem_eta, &fem_eta, n - 1),
        volumetric_to_peak: worst(dem_v, fem_v, peak),
        volumetric_end: worst(dem_v, fem_v, n - 1),
    }
}

/// Residuals of a law on paths, each started by `start`: q/p and the second measure
/// (`ElementPath::volumetric`) at every row after the first, each relative to the DEM
/// curve's largest magnitude, as `path_error` measures them. A path the law cannot
/// follow gives infinite residuals, from which LM steps back. The paths run in
/// parallel; rayon keeps their order, so the vector is the same on any number of
/// threads.
pub fn path_residuals<M: Material>(
    paths: &[&ElementPath],
    start: impl Fn(&ElementPath) -> Result<M, String> + Sync,
) -> Vec<f64> {
    let per_path: Vec<Vec<f64>> = paths
        .par_iter()
        .map(|path| {
            let pred = start(path).and_then(|m| simulate(m, path));
            let n = path.len();
            let eta: Vec<f64> = (0..n).map(|i| path.q[i] / path.p[i]).collect();
            let dem_v = path.volumetric();
            let scale = |v: &[f64]| v.iter().map(|x| x.abs()).fold(0.0, f64::max).max(1e-12);
            let (se, sv) = (scale(&eta), scale(dem_v));
            match pred {
                Ok(pr) => {
                    let v = pr.volumetric(path.test);
                    (1..n)
                        .flat_map(|i| [(pr.q[i] / pr.p[i] - eta[i]) / se, (v[i] - dem_v[i]) / sv])
                        .collect()
                }
                Err(_) => vec![f64::INFINITY; 2 * (n - 1)],
            }
        })
        .collect();
    per_path.concat()
}

/// A calibrated parameter: value, one standard error (None: taken from another fit or
/// derived), unit and meaning.
#[derive(Clone, Debug, Serialize)]
pub struct Parameter {
    pub symbol: &'static str,
    pub value: f64,
    pub uncertainty: Option<f64>,
    pub unit: &'static str,
    pub meaning: &'static str,
}

/// Fit and prediction quality of a calibrated law.
#[derive(Clone, Debug, Serialize)]
pub struct Quality {
    /// rms of the normalised residuals on the paths it was fitted to.
    pub rms_residual: f64,
    pub iterations: usize,
    pub fitted: Vec<PathError>,
    /// Paths it was not fitted to.
    pub predicted: Vec<PathError>,
}

/// Root of a scalar function with f(lo) > 0 > f(hi) (or the reverse), by the Illinois
/// variant of regula falsi: bracketed, superlinear, to round-off.
pub fn root(f: &dyn Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let (mut flo, mut fhi) = (f(lo), f(hi));
    let mut side = 0;
    for _ in 0..200 {
        let x = (lo * fhi - hi * flo) / (fhi - flo);
        let fx = f(x);
        if fx == 0.0 || (hi - lo).abs() <= 1e-15 * x.abs().max(1e-300) {
            return x;
        }
        if (fx > 0.0) == (flo > 0.0) {
            lo = x;
            flo = fx;
            if side == -1 {
                fhi *= 0.5;
            }
            side = -1;
        } else {
            hi = x;
            fhi = fx;
            if side == 1 {
                flo *= 0.5;
            }
            side = 1;
        }
    }
    0.5 * (lo + hi)
}

/// Root of `f` (which returns f and f′) with f(lo) > 0 > f(hi), by Newton's method
/// from `lo`, a step that leaves the bracket replaced by bisection: quadratic where f
/// is smooth (a return mapping from its elastic predictor), never outside the bracket;
/// to round-off (the last step below 1e-15 of the root).
pub fn newton(f: &dyn Fn(f64) -> (f64, f64), mut lo: f64, mut hi: f64) -> f64 {
    let mut x = lo;
    for _ in 0..200 {
        let (fx, slope) = f(x);
        if fx == 0.0 {
            return x;
        }
        if fx > 0.0 {
            lo = x;
        } else {
            hi = x;
        }
        let newton = x - fx / slope;
        let next = if newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        if (next - x).abs() <= 1e-15 * next.abs().max(1e-300) {
            return next;
        }
        x = next;
    }
    x
}

/// The friction angle of a triaxial-compression stress ratio M: asin(3M/(6 + M)); the
/// same form gives the dilatancy angle of a dilatancy ratio −dε_v^p/dε_q^p.
pub fn angle_deg(m: f64) -> f64 {
    (3.0 * m / (6.0 + m)).clamp(-1.0, 1.0).asin().to_degrees()
}

/// Isotropic elasticity from the probed moduli.
pub fn young_poisson(k: f64, g: f64) -> (f64, f64) {
    (
        9.0 * k * g / (3.0 * k + g),
        (3.0 * k - 2.0 * g) / (2.0 * (3.0 * k + g)),
    )
}

#[cfg(test)]
mod tests;
