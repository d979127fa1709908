//! Levenberg–Marquardt on any residual vector r(p): one curve y = f(x) (`fit::fit`) or
//! the calibration of a constitutive law on whole element-test paths. Each step solves
//! `[J; √λ D] δ = [−r; 0]` in the least-squares sense with faer's QR (D = the column
//! norms of J, Marquardt's scaling); the Jacobian of the residual vector is taken by
//! central differences, and the covariance is σ² (JᵀJ)⁻¹.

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

/// When the iteration stops: after `max_iterations`, or when an accepted step is below
/// `step` (relative, largest parameter), or improves the cost by less than
/// `improvement` (relative) with a step below `slow_step`.
#[derive(Clone, Copy, Debug)]
pub struct Stopping {
    pub max_iterations: usize,
    pub step: f64,
    pub improvement: f64,
    pub slow_step: f64,
}

impl Stopping {
    /// A calibration on element-test paths: each residual costs a return-mapping
    /// integration of every path, and the data scatter far above 1e-8.
    pub const PATHS: Stopping = Stopping {
        max_iterations: 200,
        step: 1e-12,
        improvement: 1e-14,
        slow_step: 1e-8,
    };
    /// One closed-form curve: cheap residuals, iterate to round-off.
    pub const CURVE: Stopping = Stopping {
        max_iterations: 500,
        step: 1e-13,
        improvement: 1e-15,
        slow_step: 1e-9,
    };
}

/// The minimum found and what the statistics need of it.
pub struct Minimum {
    pub params: Vec<f64>,
    /// Σ r² at the minimum.
    pub cost: f64,
    /// ∂r/∂p at the minimum.
    pub jacobian: Mat<f64>,
    pub iterations: usize,
}

fn cost(r: &[f64]) -> f64 {
    r.iter().map(|v| v * v).sum()
}

/// ∂r/∂p by central differences (relative step 1e-6: truncation and round-off both
/// near 1e-12 of r, enough for the Gauss–Newton direction and the covariance; the
/// residuals of an element test are smooth in the parameters when its return mapping
/// is solved to round-off).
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

/// Minimises Σ r(p)² from `start` (Levenberg–Marquardt); `what` names the problem in
/// errors. Refused when there are no more residuals than parameters.
pub fn minimise(
    what: &str,
    residual: &dyn Fn(&[f64]) -> Vec<f64>,
    start: Vec<f64>,
    stopping: Stopping,
) -> Result<Minimum, String> {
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
    for it in 0..stopping.max_iterations {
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
            if step < stopping.step
                || improvement <= stopping.improvement * c.max(1e-300) && step < stopping.slow_step
            {
                break;
            }
        } else {
            lambda *= 4.0;
            if lambda > 1e16 {
                break;
            }
        }
    }
    Ok(Minimum {
        jacobian: jacobian(residual, n, &p),
        params: p,
        cost: c,
        iterations,
    })
}

impl Minimum {
    /// The statistics of the minimum: the standard errors σ² (JᵀJ)⁻¹; refused when
    /// they or the parameters are not finite.
    pub fn statistics(self, what: &str) -> Result<LeastSquares, String> {
        let j = &self.jacobian;
        let (n, m) = (j.nrows(), j.ncols());
        let mut jtj = Mat::<f64>::zeros(m, m);
        for a in 0..m {
            for b in 0..m {
                jtj[(a, b)] = (0..n).map(|i| j[(i, a)] * j[(i, b)]).sum();
            }
        }
        let identity = Mat::<f64>::from_fn(m, m, |a, b| if a == b { 1.0 } else { 0.0 });
        let inv = jtj.qr().solve_lstsq(&identity);
        let sigma2 = self.cost / (n - m) as f64;
        let uncertainty: Vec<f64> = (0..m)
            .map(|k| (sigma2 * inv[(k, k)]).max(0.0).sqrt())
            .collect();
        if self
            .params
            .iter()
            .chain(&uncertainty)
            .any(|v| !v.is_finite())
        {
            return Err(format!(
                "{what}: the fit did not converge (parameters {:?})",
                self.params
            ));
        }
        Ok(LeastSquares {
            params: self.params,
            uncertainty,
            rms_residual: (self.cost / n as f64).sqrt(),
            points: n,
            iterations: self.iterations,
        })
    }
}

/// Minimises Σ r(p)² from `start` and gives the optimum's statistics ([`minimise`]
/// with [`Stopping::PATHS`]); `what` names the problem in errors.
pub fn least_squares(
    what: &str,
    residual: &dyn Fn(&[f64]) -> Vec<f64>,
    start: Vec<f64>,
) -> Result<LeastSquares, String> {
    minimise(what, residual, start, Stopping::PATHS)?.statistics(what)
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

/// The norms `minimise_largest` passes through after least squares: Σ |r|^k for
/// k = 8, 16, 32. The k-norm's minimiser tends to the Chebyshev one as k grows; each is
/// started from the one before, because LM on a high power from afar stalls where
/// |r| < 1 flattens the cost.
const NORMS: [f64; 3] = [8.0, 16.0, 32.0];

/// What [`minimise_largest`] found.
pub struct Chebyshev {
    /// The parameters with the smallest largest |r_i| met on the way (a stage of the
    /// continuation need not lower it), and that largest |r_i|.
    pub params: Vec<f64>,
    pub largest: f64,
    /// The least-squares stage the continuation started from.
    pub least_squares: Minimum,
}

/// Minimises the largest |r_i| (the Chebyshev fit, for a check that bounds every
/// residual rather than their sum): LM on Σ r², then on Σ |r|^k through `NORMS`, each
/// k-norm written as the sum of squares of |r|^(k/2).
pub fn minimise_largest(
    what: &str,
    residual: &dyn Fn(&[f64]) -> Vec<f64>,
    start: Vec<f64>,
    stopping: Stopping,
) -> Result<Chebyshev, String> {
    let largest = |p: &[f64]| residual(p).iter().map(|r| r.abs()).fold(0.0, f64::max);
    let least_squares = minimise(what, residual, start, stopping)?;
    let mut p = least_squares.params.clone();
    let mut best = (p.clone(), largest(&p));
    for k in NORMS {
        let powered =
            |q: &[f64]| -> Vec<f64> { residual(q).iter().map(|r| r.abs().powf(0.5 * k)).collect() };
        p = minimise(what, &powered, p, stopping)?.params;
        let worst = largest(&p);
        if worst < best.1 {
            best = (p.clone(), worst);
        }
    }
    Ok(Chebyshev {
        params: best.0,
        largest: best.1,
        least_squares,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The line closest to y = x² on [0, 1] in the largest error is x − 1/8, whose error
    /// alternates +1/8, −1/8, +1/8 at x = 0, 1/2, 1 (Chebyshev's equioscillation); least
    /// squares gives x − 0.165 on these 101 points (x − 1/6 on the interval), largest
    /// error 0.165. The 32-norm's minimiser lies within a few 1e-3 of the Chebyshev line
    /// (the k-norm's bias falls as 1/k): the tolerance 5e-3 keeps it 8 times closer to
    /// the Chebyshev line than least squares is.
    #[test]
    fn minimise_largest_finds_the_chebyshev_line() {
        let xs: Vec<f64> = (0..=100).map(|i| i as f64 / 100.0).collect();
        let residual = |p: &[f64]| xs.iter().map(|x| p[0] + p[1] * x - x * x).collect();
        let c = minimise_largest("line", &residual, vec![0.0, 0.5], Stopping::CURVE).unwrap();
        assert!(
            (c.params[0] + 0.125).abs() < 5e-3,
            "intercept {}",
            c.params[0]
        );
        assert!((c.params[1] - 1.0).abs() < 5e-3, "slope {}", c.params[1]);
        assert!(c.largest < 0.125 + 5e-3, "largest error {}", c.largest);
        let ls = &c.least_squares.params;
        assert!(
            (ls[0] + 0.165).abs() < 1e-9 && (ls[1] - 1.0).abs() < 1e-9,
            "{ls:?}"
        );
    }
}
