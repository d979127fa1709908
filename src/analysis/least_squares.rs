//! Levenberg–Marquardt on any residual vector r(p), for problems that are not one curve
//! y = f(x): the calibration of a constitutive law on whole element-test paths. The
//! same algorithm as `fit::fit` (faer QR steps, Marquardt scaling, covariance
//! σ² (JᵀJ)⁻¹), with the Jacobian of the residual vector taken by central differences.

use faer::linalg::solvers::SolveLstsq;
use faer::Mat;

/// The optimum and its statistics.
#[derive(Clone, Debug)]
pub struct LeastSquares {
    pub params: Vec<f64>,
    /// One standard error of each parameter, σ² (JᵀJ)⁻¹ with σ² = Σr²/(n − m).
    pub uncertainty: Vec<f64>,
    pub rms_residual: f64,
    pub points: usize,
    pub iterations: usize,
}

fn cost(r: &[f64]) -> f64 {
    r.iter().map(|v| v * v).sum()
}

/// ∂r/∂p, relative step 1e-6 (as `fit`): the residuals of an element test are smooth in
/// the parameters when its return mapping is solved to round-off.
fn jacobian(residual: &dyn Fn(&[f64]) -> Vec<f64>, n: usize, p: &[f64]) -> Mat<f64> {
    let m = p.len();
    let mut j = Mat::<f64>::zeros(n, m);
    for k in 0..m {
        let h = 1e-6 * p[k].abs().max(1e-6);
        let (mut up, mut down) = (p.to_vec(), p.to_vec());
        up[k] += h;
        down[k] -= h;
        let (ru, rd) = (residual(&up), residual(&down));
        for i in 0..n {
            j[(i, k)] = (ru[i] - rd[i]) / (2.0 * h);
        }
    }
    j
}

/// Minimises Σ r(p)² from `start`; `what` names the problem in errors.
pub fn least_squares(
    what: &str,
    residual: &dyn Fn(&[f64]) -> Vec<f64>,
    start: Vec<f64>,
) -> Result<LeastSquares, String> {
    let m = start.len();
    let mut p = start;
    let mut r = residual(&p);
    let n = r.len();
    if n <= m {
        return Err(format!(
            "{what}: {n} residuals cannot fit {m} parameters (need at least {})",
            m + 1
        ));
    }
    let mut c = cost(&r);
    if !c.is_finite() {
        return Err(format!(
            "{what}: the starting point {p:?} gives a non-finite residual"
        ));
    }
    let mut lambda: f64 = 1e-3;
    let mut iterations = 0;
    for it in 0..200 {
        iterations = it + 1;
        let j = jacobian(residual, n, &p);
        let mut a = Mat::<f64>::zeros(n + m, m);
        let mut b = Mat::<f64>::zeros(n + m, 1);
        for k in 0..m {
            let norm = (0..n)
                .map(|i| j[(i, k)] * j[(i, k)])
                .sum::<f64>()
                .sqrt()
                .max(1e-300);
            for i in 0..n {
                a[(i, k)] = j[(i, k)];
            }
            a[(n + k, k)] = lambda.sqrt() * norm;
        }
        for i in 0..n {
            b[(i, 0)] = -r[i];
        }
        let delta = a.qr().solve_lstsq(&b);
        let trial: Vec<f64> = (0..m).map(|k| p[k] + delta[(k, 0)]).collect();
        let rt = residual(&trial);
        let ct = cost(&rt);
        let step = (0..m)
            .map(|k| (delta[(k, 0)] / p[k].abs().max(1e-12)).abs())
            .fold(0.0, f64::max);
        if ct.is_finite() && ct <= c {
            let improvement = c - ct;
            p = trial;
            r = rt;
            c = ct;
            lambda = (lambda / 3.0).max(1e-12);
            if step < 1e-12 || improvement <= 1e-14 * c.max(1e-300) && step < 1e-8 {
                break;
            }
        } else {
            lambda *= 4.0;
            if lambda > 1e16 {
                break;
            }
        }
    }
    let j = jacobian(residual, n, &p);
    let mut jtj = Mat::<f64>::zeros(m, m);
    for a in 0..m {
        for b in 0..m {
            jtj[(a, b)] = (0..n).map(|i| j[(i, a)] * j[(i, b)]).sum();
        }
    }
    let identity = Mat::<f64>::from_fn(m, m, |a, b| if a == b { 1.0 } else { 0.0 });
    let inv = jtj.qr().solve_lstsq(&identity);
    let sigma2 = c / (n - m) as f64;
    let uncertainty: Vec<f64> = (0..m)
        .map(|k| (sigma2 * inv[(k, k)]).max(0.0).sqrt())
        .collect();
    if p.iter().chain(&uncertainty).any(|v| !v.is_finite()) {
        return Err(format!(
            "{what}: the fit did not converge (parameters {p:?})"
        ));
    }
    Ok(LeastSquares {
        params: p,
        uncertainty,
        rms_residual: (c / n as f64).sqrt(),
        points: n,
        iterations,
    })
}

/// Ordinary linear least squares A x ≈ b (faer QR), with the standard errors of x.
pub fn linear(rows: &[Vec<f64>], b: &[f64]) -> Result<LeastSquares, String> {
    let m = rows.first().map_or(0, |r| r.len());
    let start = vec![0.0; m];
    // A linear problem is one Gauss–Newton step from anywhere; the LM above takes it
    // and supplies the covariance.
    least_squares(
        "linear least squares",
        &|x| {
            rows.iter()
                .zip(b)
                .map(|(r, &bi)| r.iter().zip(x).map(|(a, x)| a * x).sum::<f64>() - bi)
                .collect()
        },
        start,
    )
}
