//! SANISAND, the bounding-surface critical-state sand model of Dafalias & Manzari (2004,
//! J. Eng. Mech. 130(6), 622–634; "DM04" below), in triaxial (axisymmetric) form.
//!
//! The multiaxial equations of DM04 are written here for axisymmetric tensors: every
//! deviatoric tensor is a multiple of N = diag(−1, −1, 2)/√6 (z the axis), so that
//! r = s/p = √(2/3) η N, the back-stress ratio α = √(2/3) a N and the unit normal
//! n = s_n N (s_n = ±1: compression or extension side). The factors √(2/3) are kept so
//! that every parameter means what it means in DM04's tensor form, and in OpenSees'
//! `nDMaterial ManzariDafalias`, which integrates that form (Dafalias & Manzari 2004
//! Table 1; Ghofrani & Arduino's implementation):
//!
//! - elasticity (DM04 eq. 15): G = G0 p_at (2.97 − e)²/(1 + e) √(p/p_at),
//!   K = 2(1 + ν) G / (3(1 − 2ν)), hypoelastic;
//! - yield surface (eq. 16): f = ‖s − p α‖ − √(2/3) m p, i.e. |η − a| = m;
//! - critical state line (eq. 17, Li & Wang 1998): e_c = e_0 − λ_c (p/p_at)^ξ, state
//!   parameter ψ = e − e_c;
//! - bounding and dilatancy surfaces (eqs. 19–20): α^b_θ = g(θ, c) M exp(−n_b ψ) − m,
//!   α^d_θ = g(θ, c) M exp(n_d ψ) − m, g = 1 in triaxial compression and c = M_e/M_c in
//!   extension (eq. 21 at cos 3θ = ±1);
//! - plastic strain (eqs. 22–24): dε^p = ⟨L⟩ R, R = B n − C (n² − I/3) + D I/3, whose
//!   deviatoric part is s_n N in triaxial states (B − C tr n³ = 1 there), so that
//!   dε_q^p = √(2/3) s_n L and dε_v^p = L D;
//! - hardening (eqs. 25–27): dα = (2/3) ⟨L⟩ h b, b = √(2/3) α^b_θ n − α,
//!   h = b0 / ((α − α_in):n), b0 = G0 h0 (1 − c_h e) (p/p_at)^(−1/2), K_p = (2/3) p h b:n;
//!   α_in is α at the last load reversal (the sign of (α − α_in):dε changes);
//! - dilatancy (eqs. 28–29): D = A_d d:n, d = √(2/3) α^d_θ n − α, A_d = A0 (1 + ⟨z:n⟩).
//!   The fabric-dilatancy tensor z (eq. 30) grows only during dilation and acts only
//!   after a reversal that follows it: monotonic element tests cannot determine z_max and
//!   c_z, and this version switches fabric off (z_max = 0, A_d = A0).
//!
//! Integration: the strain-driven form of the loading index (DM04 eq. 31, L = (2G n:de −
//! K n:r dε_v)/(K_p + 2G(B − C tr n³) − K D n:r)), forward Euler over a fixed number of
//! sub-increments per update (a fixed count keeps the response smooth in the increment,
//! which the mixed control's secant iterations need), the elastic part of an increment
//! that starts inside the yield surface found exactly, and α put back on the yield
//! surface through the new stress after every sub-increment (drift correction).
//!
//! Calibration (DM04 §"Model calibration"; Taiebat & Dafalias 2008): G0 and ν from the
//! probed elastic tangents; the critical state line (e_0, λ_c, ξ) by least squares on the
//! end states of every drained triaxial path in e–p; M from the critical q/p; n_b from
//! the peak stress ratio against ψ at the peak of the dense paths (at the peak η = M^b,
//! since K_p = 0 there); n_d from the phase-transformation points (dε_v^p = 0, where
//! η = M^d) and A0 from the dilatancy slope d = dε_v^p/dε_q^p = A0 (M^d − η) along the
//! paths; h0 and c_h by Levenberg–Marquardt on the whole q/p–ε_a and ε_v–ε_a curves of
//! the loose and dense paths together (one set). The readings of e0, n_b, A0 and n_d are
//! that LM's start and are refined with h0 and c_h (on the law's own curves the readings
//! alone were 1–20 % off); what a sweep cannot read (no peak, no phase transformation)
//! starts from DM04's Toyoura values. The notes say which.

use super::{
    path_error, path_residuals, simulate, ElementPath, Material, Parameter, Quality, Test,
};
use crate::analysis::least_squares::{least_squares, linear, minimise, LeastSquares, Stopping};
use serde::Serialize;

/// √(2/3), the factor between triaxial and tensor invariants.
const R23: f64 = 0.816_496_580_927_726;

/// ξ when the end states cannot determine it (too few, or one pressure): the value of
/// Li & Wang (1998) and DM04's Toyoura sand.
pub const XI_DEFAULT: f64 = 0.7;

/// Radius of the yield surface in stress ratio (DM04 take m = 0.01: a small cone whose
/// size only sets where a reversal becomes plastic; not calibrated).
pub const M_YIELD: f64 = 0.01;

/// Forward-Euler sub-increments per update (on top of `simulate`'s four per DEM row):
/// 8 keep the step error on q/p below 3e-3 in the first rows (where h, infinite at the
/// start, changes fastest) and below 1e-4 past ε_a = 0.01 at the DEM's row size of 1e-3
/// (measured against 64; the error is first order).
const INTERNAL: usize = 8;

/// Smallest (α − α_in):n: h = b0/(α − α_in):n is infinite at a reversal (DM04's
/// "memory" of the last reversal); the response there is elastic with α following the
/// stress, and the clamp (OpenSees uses the same 1e-10) keeps it finite.
const SMALL: f64 = 1e-10;

/// Below this n_b or n_d is its bound 0: it changes M^b or M^d by less than 1e-6 ψ.
const BOUND: f64 = 1e-6;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sanisand {
    pub g0: f64,
    pub nu: f64,
    /// Critical stress ratio in triaxial compression M_c.
    pub m_c: f64,
    /// M_e/M_c.
    pub c: f64,
    pub lambda_c: f64,
    /// e_0 of the critical state line (its void ratio at p = 0).
    pub e_c0: f64,
    pub xi: f64,
    /// Reference pressure p_at (OpenSees P_atm), in the scene's stress unit.
    pub p_at: f64,
    pub m: f64,
    pub h0: f64,
    pub c_h: f64,
    pub n_b: f64,
    pub a0: f64,
    pub n_d: f64,
}

impl Sanisand {
    pub fn e_critical(&self, p: f64) -> f64 {
        self.e_c0 - self.lambda_c * (p / self.p_at).powf(self.xi)
    }

    pub fn psi(&self, e: f64, p: f64) -> f64 {
        e - self.e_critical(p)
    }

    /// (K, G) at (p, e), DM04 eq. 15.
    pub fn moduli(&self, p: f64, e: f64) -> (f64, f64) {
        let g = self.g0 * self.p_at * (2.97 - e).powi(2) / (1.0 + e) * (p / self.p_at).sqrt();
        let k = 2.0 * (1.0 + self.nu) / (3.0 * (1.0 - 2.0 * self.nu)) * g;
        (k, g)
    }

    /// The material point of a state (e, p, q): α on the stress ratio (the yield surface
    /// centred on it, as OpenSees leaves it after its elastic stage), α_in = α.
    pub fn point(&self, e: f64, p: f64, q: f64) -> Point {
        Point {
            law: *self,
            p,
            q,
            a: q / p,
            a_in: q / p,
            e,
        }
    }

    /// Which inputs are out of the model's range: the field, the value and the range.
    pub fn validate(&self) -> Result<(), String> {
        let checks = [
            ("G0", self.g0, self.g0 > 0.0, "> 0"),
            (
                "nu",
                self.nu,
                self.nu > -1.0 && self.nu < 0.5,
                "in (−1, 0.5)",
            ),
            ("Mc", self.m_c, self.m_c > self.m, "> m"),
            ("c", self.c, self.c > 0.0 && self.c <= 1.0, "in (0, 1]"),
            ("P_atm", self.p_at, self.p_at > 0.0, "> 0"),
            ("xi", self.xi, self.xi > 0.0, "> 0"),
            ("h0", self.h0, self.h0 > 0.0, "> 0"),
            ("nb", self.n_b, self.n_b >= 0.0, "≥ 0"),
            ("nd", self.n_d, self.n_d >= 0.0, "≥ 0"),
        ];
        for (name, v, ok, range) in checks {
            if !(ok && v.is_finite()) {
                return Err(format!(
                    "SANISAND: {name} = {v:e} is out of range ({range})"
                ));
            }
        }
        Ok(())
    }
}

#[derive(Clone, Debug)]
pub struct Point {
    pub law: Sanisand,
    pub p: f64,
    pub q: f64,
    /// Back-stress ratio α = √(2/3) a N.
    pub a: f64,
    /// α at the last load reversal.
    pub a_in: f64,
    pub e: f64,
}

impl Point {
    /// One sub-increment from a state on or inside the yield surface.
    fn step(&mut self, dv: f64, dq: f64) {
        let l = self.law;
        let (k, g) = l.moduli(self.p, self.e);
        let (p_t, q_t) = (self.p + k * dv, self.q + 3.0 * g * dq);
        let outside = |p: f64, q: f64, a: f64| (q / p - a).abs() - l.m;
        if p_t > 0.0 && outside(p_t, q_t, self.a) <= 0.0 {
            self.elastic(dv, p_t, q_t);
            return;
        }
        // The elastic part up to the surface: q + 3Gβ dq = (a ± m)(p + Kβ dv), exact
        // for the moduli of the sub-increment's start.
        let mut beta = 0.0;
        if outside(self.p, self.q, self.a) < -1e-12 {
            let s = (q_t / p_t - self.a).signum();
            let edge = self.a + s * l.m;
            let den = 3.0 * g * dq - edge * k * dv;
            if den != 0.0 {
                beta = ((edge * self.p - self.q) / den).clamp(0.0, 1.0);
            }
            self.elastic(
                beta * dv,
                self.p + k * beta * dv,
                self.q + 3.0 * g * beta * dq,
            );
        }
        self.plastic((1.0 - beta) * dv, (1.0 - beta) * dq);
    }

    fn elastic(&mut self, dv: f64, p: f64, q: f64) {
        self.p = p;
        self.q = q;
        self.e = (1.0 + self.e) * (-dv).exp() - 1.0;
    }

    fn plastic(&mut self, dv: f64, dq: f64) {
        let l = self.law;
        let (k, g) = l.moduli(self.p, self.e);
        let eta = self.q / self.p;
        let s_n = (eta - self.a).signum();
        let psi = l.psi(self.e, self.p);
        let g_theta = if s_n > 0.0 { 1.0 } else { l.c };
        let alpha_b = g_theta * l.m_c * (-l.n_b * psi).exp() - l.m;
        let alpha_d = g_theta * l.m_c * (l.n_d * psi).exp() - l.m;
        let b_n = R23 * (alpha_b - s_n * self.a);
        let d_n = R23 * (alpha_d - s_n * self.a);
        let dil = l.a0 * d_n;
        let b0 = l.g0 * l.h0 * (1.0 - l.c_h * self.e) / (self.p / l.p_at).sqrt();
        let memory = (R23 * s_n * (self.a - self.a_in)).max(SMALL);
        let h = b0 / memory;
        let kp = 2.0 / 3.0 * self.p * h * b_n;
        let n_r = s_n * R23 * eta;
        let load = (2.0 * g * s_n * dq / R23 - k * n_r * dv) / (kp + 2.0 * g - k * dil * n_r);
        if load.is_nan() || load <= 0.0 {
            let (p_t, q_t) = (self.p + k * dv, self.q + 3.0 * g * dq);
            self.elastic(dv, p_t, q_t);
            return;
        }
        self.p += k * (dv - load * dil);
        self.q += 3.0 * g * dq - 6f64.sqrt() * g * load * s_n;
        self.e = (1.0 + self.e) * (-dv).exp() - 1.0;
        // dα = (2/3) L h b, then back onto the surface through the new stress.
        let a_new = self.a + 2.0 / 3.0 * load * h * (s_n * alpha_b - self.a);
        let s_new = (self.q / self.p - a_new).signum();
        self.a = self.q / self.p - s_new * l.m;
    }
}

impl Material for Point {
    fn p(&self) -> f64 {
        self.p
    }
    fn q(&self) -> f64 {
        self.q
    }
    fn elastic(&self) -> (f64, f64) {
        self.law.moduli(self.p, self.e)
    }
    fn update(&mut self, dv: f64, dq: f64) -> Result<(), String> {
        // A reversal: (α − α_in):dε < 0 resets the memory (OpenSees' rule, on the
        // deviatoric direction of the elastic trial).
        if (self.a - self.a_in) * dq < 0.0 {
            self.a_in = self.a;
        }
        let n = INTERNAL as f64;
        for _ in 0..INTERNAL {
            self.step(dv / n, dq / n);
            if !(self.p > 0.0 && self.q.is_finite() && self.e > -1.0) {
                return Err(format!(
                    "SANISAND: the state left the model's range (p = {:.4e}, q = {:.4e}, e = {:.4})",
                    self.p, self.q, self.e
                ));
            }
        }
        Ok(())
    }
}

/// What the calibration found.
#[derive(Clone, Debug, Serialize)]
pub struct Calibrated {
    pub model: &'static str,
    /// One set for the loose and the dense states together.
    pub states: &'static str,
    pub parameters: Vec<Parameter>,
    /// How each parameter was obtained where the published route could not be followed.
    pub notes: Vec<String>,
    /// The DEM end states the critical state line was fitted to: (path, p, e, ψ of the law).
    pub end_states: Vec<EndState>,
    /// The prepared state of each fitted path (p, e): a FEM model's initial state.
    pub initial_states: Vec<InitialState>,
    pub quality: Quality,
    pub p_range: (f64, f64),
    pub phi_range: (f64, f64),
    #[serde(skip)]
    pub law: Sanisand,
}

#[derive(Clone, Debug, Serialize)]
pub struct EndState {
    pub path: String,
    pub p: f64,
    pub e: f64,
    /// ψ of the calibrated law at the DEM's end state (0: on the critical state line).
    pub psi: f64,
    pub stress_ratio: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct InitialState {
    pub path: String,
    pub p: f64,
    pub e: f64,
}

/// Mean of the last `1/part` of a series (the DEM fluctuates by several per cent from
/// row to row).
fn tail_mean(v: &[f64], part: usize) -> f64 {
    let n = v.len();
    let from = n - (n / part).max(1);
    v[from..].iter().sum::<f64>() / (n - from) as f64
}

/// Centred moving average over `w` rows each side.
fn smooth(v: &[f64], w: usize) -> Vec<f64> {
    (0..v.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(w), (i + w + 1).min(v.len()));
            v[a..b].iter().sum::<f64>() / (b - a) as f64
        })
        .collect()
}

/// Plastic strains along a path: ε_v^p = ε_v − ∫dp/K, ε_q^p = ε_q − ∫dq/(3G), the
/// elastic parts by the trapezoid rule with the law's moduli at each row.
fn plastic_strains(law: &Sanisand, path: &ElementPath) -> (Vec<f64>, Vec<f64>) {
    let n = path.len();
    let (mut ev, mut eq) = (vec![0.0; n], vec![0.0; n]);
    let (mut ee_v, mut ee_q) = (0.0, 0.0);
    for i in 1..n {
        let (k0, g0) = law.moduli(path.p[i - 1], path.e[i - 1]);
        let (k1, g1) = law.moduli(path.p[i], path.e[i]);
        let dp = path.p[i] - path.p[i - 1];
        let dq = path.q[i] - path.q[i - 1];
        ee_v += 0.5 * dp * (1.0 / k0 + 1.0 / k1);
        ee_q += 0.5 * dq * (1.0 / (3.0 * g0) + 1.0 / (3.0 * g1));
        ev[i] = path.eps_v[i] - ee_v;
        eq[i] = path.eps_q[i] - ee_q;
    }
    (ev, eq)
}

/// Residuals on triaxial paths: q/p and ε_v at every row (`path_residuals`); a law
/// outside its valid range follows no path.
pub(super) fn residuals(law: &Sanisand, paths: &[&ElementPath]) -> Vec<f64> {
    path_residuals(paths, |path| {
        law.validate()
            .map(|_| law.point(path.e[0], path.p[0], path.q[0]))
    })
}

/// Least squares through the origin y = k x (faer, with its standard error).
fn slope(x: &[f64], y: &[f64]) -> Result<(f64, f64), String> {
    let rows: Vec<Vec<f64>> = x.iter().map(|&x| vec![x]).collect();
    if rows.len() < 2 {
        // One point: the slope itself, no standard error.
        return Ok((y[0] / x[0], f64::NAN));
    }
    let ls = linear(&rows, y)?;
    Ok((ls.params[0], ls.uncertainty[0]))
}

/// The critical state line through the end states: (e_0, λ_c, ξ), their standard
/// errors (ξ's None when it is fixed) and a note when ξ could not be fitted.
#[allow(clippy::type_complexity)]
fn critical_state_line(
    ends: &[(f64, f64)],
    p_at: f64,
) -> Result<((f64, f64, f64), (f64, f64, Option<f64>), Option<String>), String> {
    let at_xi = |xi: f64| -> Result<LeastSquares, String> {
        let rows: Vec<Vec<f64>> = ends
            .iter()
            .map(|&(p, _)| vec![1.0, -(p / p_at).powf(xi)])
            .collect();
        let b: Vec<f64> = ends.iter().map(|&(_, e)| e).collect();
        linear(&rows, &b)
    };
    let (lo, hi) = ends
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(a, b), &(p, _)| {
            (a.min(p), b.max(p))
        });
    let fixed = |why: String| -> Result<_, String> {
        let ls = at_xi(XI_DEFAULT)?;
        Ok((
            (ls.params[0], ls.params[1], XI_DEFAULT),
            (ls.uncertainty[0], ls.uncertainty[1], None),
            Some(why),
        ))
    };
    if ends.len() < 3 {
        return Err(format!(
            "SANISAND: the critical state line needs at least 3 end states, got {}",
            ends.len()
        ));
    }
    // Distinct pressures (5 % apart): three parameters need three of them.
    let mut ps: Vec<f64> = ends.iter().map(|&(p, _)| p).collect();
    ps.sort_by(f64::total_cmp);
    let distinct = 1 + ps.windows(2).filter(|w| w[1] > 1.05 * w[0]).count();
    if distinct < 3 || ends.len() < 4 || hi < 2.0 * lo {
        return fixed(format!(
            "xi fixed at {XI_DEFAULT} (Li & Wang 1998): end states at {distinct} distinct \
             pressures over p = {lo:.4}–{hi:.4} cannot determine it (needs 4 end states at \
             3 pressures spanning a ratio of 2)"
        ));
    }
    let start = at_xi(XI_DEFAULT)?;
    let free = least_squares(
        "SANISAND critical state line",
        &|v| {
            ends.iter()
                .map(|&(p, e)| v[0] - v[1] * (p / p_at).powf(v[2]) - e)
                .collect()
        },
        vec![start.params[0], start.params[1], XI_DEFAULT],
    );
    match free {
        Ok(ls) if ls.params[2] > 0.05 && ls.params[2] <= 2.0 && ls.params[1] > 0.0 => Ok((
            (ls.params[0], ls.params[1], ls.params[2]),
            (
                ls.uncertainty[0],
                ls.uncertainty[1],
                Some(ls.uncertainty[2]),
            ),
            None,
        )),
        Ok(ls) => fixed(format!(
            "xi fixed at {XI_DEFAULT} (Li & Wang 1998): the free fit of the end states gave \
             xi = {:.4}, lambda_c = {:.4e} (valid: 0.05 < xi ≤ 2, lambda_c > 0)",
            ls.params[2], ls.params[1]
        )),
        Err(e) => fixed(format!(
            "xi fixed at {XI_DEFAULT} (Li & Wang 1998): the free fit failed ({e})"
        )),
    }
}

/// The parameters LM adjusts, beyond h0 (on ln h0, which keeps it positive).
#[derive(Clone, Copy, PartialEq)]
enum Free {
    E0,
    Nb,
    A0,
    Nd,
}

fn set(law: &mut Sanisand, which: Free, v: f64) {
    match which {
        Free::E0 => law.e_c0 = v,
        Free::Nb => law.n_b = v,
        Free::A0 => law.a0 = v,
        Free::Nd => law.n_d = v,
    }
}

fn get(law: &Sanisand, which: Free) -> f64 {
    match which {
        Free::E0 => law.e_c0,
        Free::Nb => law.n_b,
        Free::A0 => law.a0,
        Free::Nd => law.n_d,
    }
}

/// Calibrates one set on the drained triaxial paths (loose and dense together) and runs
/// it on `predicted` without refitting.
pub fn calibrate(
    triaxial: &[&ElementPath],
    predicted: &[&ElementPath],
) -> Result<Calibrated, String> {
    if triaxial.is_empty()
        || triaxial
            .iter()
            .any(|p| p.test != Test::Triaxial || p.len() < 5)
    {
        return Err(format!(
            "SANISAND: needs drained triaxial paths of at least 5 rows, got {:?}",
            triaxial.iter().map(|p| &p.label).collect::<Vec<_>>()
        ));
    }
    let mut notes = Vec::new();
    // The reference pressure: the geometric mean of the states' pressures, so that the
    // law does not depend on the scene's unit system (DM04's p_at = 101 kPa is a unit).
    let p_at = (triaxial.iter().map(|p| p.p[0].ln()).sum::<f64>() / triaxial.len() as f64).exp();
    let f_e = |e: f64| (2.97 - e).powi(2) / (1.0 + e);

    // 1. Elasticity from the probes: ν from each state's (K, G), G0 from G by DM04
    //    eq. 15 (least squares on ln G0: the states' geometric mean).
    let probes: Vec<(f64, f64, f64, f64)> = triaxial
        .iter()
        .filter_map(|p| p.elastic.map(|(k, g)| (k, g, p.p[0], p.e[0])))
        .collect();
    if probes.is_empty() {
        return Err(
            "SANISAND: no triaxial state has a probed tangent (the sweep needs \
                    [sweep.probe])"
                .into(),
        );
    }
    let ones: Vec<f64> = vec![1.0; probes.len()];
    let nus: Vec<f64> = probes
        .iter()
        .map(|&(k, g, _, _)| super::young_poisson(k, g).1)
        .collect();
    let ln_g0: Vec<f64> = probes
        .iter()
        .map(|&(_, g, p, e)| (g / (p_at * f_e(e) * (p / p_at).sqrt())).ln())
        .collect();
    let (nu, nu_err) = slope(&ones, &nus)?;
    let (ln_g0, ln_g0_err) = slope(&ones, &ln_g0)?;
    let g0 = ln_g0.exp();

    // 2. The critical state line through the end states (the last tenth of each path).
    let ends: Vec<(f64, f64)> = triaxial
        .iter()
        .map(|p| (tail_mean(&p.p, 10), tail_mean(&p.e, 10)))
        .collect();
    let ((e_c0, lambda_c, xi), (e_c0_err, lambda_err, xi_err), xi_note) =
        critical_state_line(&ends, p_at)?;
    notes.extend(xi_note);
    if lambda_c <= 0.0 {
        notes.push(format!(
            "lambda_c = {lambda_c:.4e} ≤ 0: the DEM end states do not lose void ratio with p \
             over this range"
        ));
    }

    // 3. M from the critical q/p: the last fifth of every path.
    let etas: Vec<f64> = triaxial
        .iter()
        .map(|p| {
            let eta: Vec<f64> = (0..p.len()).map(|i| p.q[i] / p.p[i]).collect();
            tail_mean(&eta, 5)
        })
        .collect();
    let (m_c, m_err) = slope(&vec![1.0; etas.len()], &etas)?;
    // No extension paths: c is the Mohr–Coulomb ratio of M_e to M_c at the same φ,
    // (3 − sin φ)/(3 + sin φ).
    let sin_phi = 3.0 * m_c / (6.0 + m_c);
    let c = (3.0 - sin_phi) / (3.0 + sin_phi);
    notes.push(format!(
        "c = (3 − sin φ_c)/(3 + sin φ_c) = {c:.4}: no extension paths (the Mohr–Coulomb ratio)"
    ));

    let mut law = Sanisand {
        g0,
        nu,
        m_c,
        c,
        lambda_c,
        e_c0,
        xi,
        p_at,
        m: M_YIELD,
        // DM04's Toyoura values as the start of what is fitted below.
        h0: 7.05,
        c_h: 0.0,
        n_b: 1.1,
        a0: 0.704,
        n_d: 3.5,
    };
    let mut free = vec![];

    // 4. n_b from the peaks of the dense paths: ln(η_peak/M) = −n_b ψ_peak.
    let (mut x, mut y) = (vec![], vec![]);
    for path in triaxial.iter().filter(|p| !p.loose) {
        let n = path.len();
        let eta: Vec<f64> = (0..n).map(|i| path.q[i] / path.p[i]).collect();
        let s = smooth(&eta, (n / 40).max(1));
        let k = (0..n).max_by(|&a, &b| s[a].total_cmp(&s[b])).unwrap_or(0);
        let psi = law.psi(path.e[k], path.p[k]);
        if k < 4 * n / 5 && s[k] > m_c * 1.01 && psi < -1e-3 {
            x.push(-psi);
            y.push((s[k] / m_c).ln());
        }
    }
    let mut nb_err = None;
    if x.is_empty() {
        notes.push(
            "n_b fitted with h0 by LM: no dense path has a peak above M before its last fifth \
             with ψ < 0"
                .into(),
        );
        free.push(Free::Nb);
    } else {
        let (nb, err) = slope(&x, &y)?;
        law.n_b = nb.max(0.0);
        nb_err = Some(err);
    }

    // 5. n_d from the phase transformation (where the plastic dilatancy
    //    dε_v^p/dε_q^p changes sign from compaction to dilation and η = M^d):
    //    ln(η_PT/M) = n_d ψ_PT, η and ψ interpolated at the sign change of the
    //    dilatancy (centred differences over ±w rows); then A0 from the dilatancy
    //    d = dε_v^p/dε_q^p = A0 (M^d − η) along every path past its first tenth.
    let (mut x, mut y) = (vec![], vec![]);
    let plastic: Vec<(Vec<f64>, Vec<f64>)> =
        triaxial.iter().map(|p| plastic_strains(&law, p)).collect();
    for (path, (ev, eq)) in triaxial.iter().zip(&plastic) {
        let n = path.len();
        // One row each side: the phase transformation of a dense state comes within a
        // few rows of 1e-3; a sign change counts when the next twentieth of the path
        // dilates on average (the DEM fluctuates).
        let w = 1;
        let ahead = (n / 20).max(2);
        let dil = |i: usize| {
            let deq = eq[i + w] - eq[i - w];
            (deq > 0.0).then(|| (ev[i + w] - ev[i - w]) / deq)
        };
        let found = (w..(4 * n / 5).min(n - ahead - 1)).find_map(|i| match (dil(i), dil(i + 1)) {
            (Some(a), Some(b)) if a > 0.0 && b <= 0.0 && ev[i + ahead] - ev[i + 1] < 0.0 => {
                Some((i, a / (a - b)))
            }
            _ => None,
        });
        if let Some((i, t)) = found {
            let lerp = |v: &dyn Fn(usize) -> f64| v(i) + t * (v(i + 1) - v(i));
            let eta = lerp(&|k| path.q[k] / path.p[k]);
            let psi = lerp(&|k| law.psi(path.e[k], path.p[k]));
            if psi < -1e-3 && eta < m_c && eta > 0.0 {
                x.push(psi);
                y.push((eta / m_c).ln());
            }
        }
    }
    let mut nd_err = None;
    if x.is_empty() {
        notes.push(
            "n_d and A0 fitted with h0 by LM: no path turns from compaction to dilation \
             (phase transformation) before its last fifth with ψ < 0"
                .into(),
        );
        free.extend([Free::A0, Free::Nd]);
    } else {
        let (nd, err) = slope(&x, &y)?;
        law.n_d = nd.max(0.0);
        nd_err = Some(err);
    }
    let mut a0_err = None;
    if !free.contains(&Free::A0) {
        let (mut x, mut y) = (vec![], vec![]);
        for (path, (ev, eq)) in triaxial.iter().zip(&plastic) {
            let n = path.len();
            let w = (n / 20).max(1);
            for i in (n / 10).max(w)..n - w {
                let (a, b) = (i - w, i + w);
                let deq = eq[b] - eq[a];
                if deq <= 1e-9 {
                    continue;
                }
                let md = m_c * (law.n_d * law.psi(path.e[i], path.p[i])).exp();
                x.push(md - path.q[i] / path.p[i]);
                y.push((ev[b] - ev[a]) / deq);
            }
        }
        if x.len() < 2 {
            notes.push("A0 fitted with h0 by LM: too few rows of plastic shear".into());
            free.push(Free::A0);
        } else {
            let (a0, err) = slope(&x, &y)?;
            law.a0 = a0;
            a0_err = Some(err);
        }
    }

    // 6. h0 and c_h by LM on the whole curves. LM runs on the logarithms of the
    //    hardening factor h0 (1 − c_h e) at the loosest and the densest state (nearly
    //    independent: the loose paths see one, the dense the other; h0 and c_h
    //    themselves trade off along a valley), from the best of a coarse scan. States
    //    within 0.02 of one void ratio cannot separate c_h from h0: c_h = 0 then.
    let (e_lo, e_hi) = triaxial
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.e[0]), b.max(p.e[0]))
        });
    let classes = triaxial.iter().any(|p| p.loose) && triaxial.iter().any(|p| !p.loose);
    let two = classes && e_hi - e_lo >= 0.02;
    if !two {
        notes.push(format!(
            "c_h = 0: {} (b0 ∝ h0 (1 − c_h e) (p/p_at)^(−1/2): states of one class differ in e \
             only with p, so c_h cannot be told from h0)",
            if classes {
                format!(
                    "the states' void ratios span {:.4} only (< 0.02)",
                    e_hi - e_lo
                )
            } else {
                "the sweep has no loose and dense states at the same pressures".to_string()
            }
        ));
    }
    // (h0, c_h) from the factors f_lo = h0 (1 − c_h e_lo), f_hi = h0 (1 − c_h e_hi);
    // with one factor (`two` false) c_h = 0.
    let hardening = |v: &[f64], two: bool| -> (f64, f64) {
        if !two {
            return (v[0].exp(), 0.0);
        }
        let (f_lo, f_hi) = (v[0].exp(), v[1].exp());
        let c_h = (f_lo - f_hi) / (f_lo * e_hi - f_hi * e_lo);
        (f_lo / (1.0 - c_h * e_lo), c_h)
    };
    let unpack = |v: &[f64], free: &[Free], two: bool| -> Sanisand {
        let lead = 1 + two as usize;
        let mut l = law;
        (l.h0, l.c_h) = hardening(v, two);
        for (k, &w) in free.iter().enumerate() {
            set(&mut l, w, v[k + lead]);
        }
        l
    };
    // DM04's range: 0 ≤ c_h < 1/e (a looser state hardens more slowly, never negatively).
    let valid = |l: &Sanisand| l.validate().is_ok() && l.c_h >= 0.0 && 1.0 - l.c_h * e_hi > 0.0;
    let fit = |free: &[Free], two: bool| -> Result<(LeastSquares, Sanisand), String> {
        let lead = 1 + two as usize;
        let cost = |v: &[f64]| {
            residuals(&unpack(v, free, two), triaxial)
                .iter()
                .map(|r| r * r)
                .sum::<f64>()
        };
        let mut start = vec![0.0; lead];
        start.extend(free.iter().map(|&w| get(&law, w)));
        let scan = [0.1f64, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0, 300.0]
            .iter()
            .map(|&f| {
                let mut v = start.clone();
                v[..lead].fill(f.ln());
                (cost(&v), v)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .map(|(_, v)| v)
            .unwrap_or(start);
        let ls = least_squares(
            "SANISAND hardening",
            &|v| residuals(&unpack(v, free, two), triaxial),
            scan,
        )?;
        let l = unpack(&ls.params, free, two);
        if !valid(&l) {
            return Err(format!(
                "LM ended outside the law's range: h0 = {:.4e}, c_h = {:.4}, n_b = {:.4}, \
                 A0 = {:.4}, n_d = {:.4} (valid: h0 > 0, 0 ≤ c_h < 1/e, n_b ≥ 0, n_d ≥ 0)",
                l.h0, l.c_h, l.n_b, l.a0, l.n_d
            ));
        }
        Ok((ls, l))
    };
    // The route's point readings (a peak, a phase transformation, both within a few
    // rows) are LM's start for e0, n_b, A0 and n_d, refined with h0 and c_h on the whole
    // curves: on the law's own curves the readings alone were 1–20 % off and left an rms
    // residual of 0.1 (ψ, on which everything volumetric hangs, moves with e0 by as much
    // as the end states miss the critical state). When the joint fit fails or leaves the
    // law's range, c_h = 0 is tried, then h0 (and c_h) alone with what the route could
    // not give.
    let route = (law.n_b, law.a0, law.n_d, law.e_c0);
    let joint = vec![Free::E0, Free::Nb, Free::A0, Free::Nd];
    let mut attempts = vec![(joint.clone(), two)];
    if two {
        attempts.push((joint.clone(), false));
    }
    attempts.push((free.clone(), two));
    if two {
        attempts.push((free.clone(), false));
    }
    let mut failures = vec![];
    let mut found = None;
    for (which, two) in attempts {
        match fit(&which, two) {
            Ok((ls, l)) => {
                found = Some((ls, l, which, two));
                break;
            }
            Err(e) => failures.push(format!(
                "{} with {}: {e}",
                if which == joint {
                    "the joint LM"
                } else {
                    "h0 alone"
                },
                if two { "c_h" } else { "c_h = 0" }
            )),
        }
    }
    let (ls, fitted_law, free, two) = found.ok_or_else(|| {
        format!(
            "SANISAND: no LM ended at a valid law: {}",
            failures.join("; ")
        )
    })?;
    law = fitted_law;
    notes.extend(failures);
    let refined = free == joint;
    // n_b and n_d have the bound 0 (DM04: ≥ 0), beyond which the residuals are
    // infinite: LM creeps up to that wall when the curves ask for less (n_d → 0 when no
    // phase transformation precedes the dilation) and stops within round-off of it,
    // where the central differences of the covariance step across the wall and every
    // standard error is lost. Such a parameter is the bound: fixed at 0, said, and the
    // covariance taken over the others at the same optimum.
    let mut free = free;
    let bounded: Vec<Free> = free
        .iter()
        .copied()
        .filter(|&w| matches!(w, Free::Nb | Free::Nd) && get(&law, w) < BOUND)
        .collect();
    let ls = if bounded.is_empty() {
        ls
    } else {
        for &w in &bounded {
            notes.push(format!(
                "{} = 0: LM ended on its bound (≥ 0; {:.1e} there), fixed at it",
                if w == Free::Nb { "n_b" } else { "n_d" },
                get(&law, w)
            ));
            set(&mut law, w, 0.0);
        }
        free.retain(|w| !bounded.contains(w));
        let lead = 1 + two as usize;
        let base = law;
        let unpack = |v: &[f64]| -> Sanisand {
            let mut l = base;
            (l.h0, l.c_h) = hardening(v, two);
            for (k, &w) in free.iter().enumerate() {
                set(&mut l, w, v[k + lead]);
            }
            l
        };
        let mut at = ls.params[..lead].to_vec();
        at.extend(free.iter().map(|&w| get(&law, w)));
        let mut fixed = minimise(
            "SANISAND hardening",
            &|v| residuals(&unpack(v), triaxial),
            at,
            Stopping {
                max_iterations: 0,
                ..Stopping::PATHS
            },
        )?
        .statistics("SANISAND hardening")?;
        fixed.iterations = ls.iterations;
        fixed
    };
    if bounded.contains(&Free::Nb) {
        nb_err = None;
    }
    if bounded.contains(&Free::Nd) {
        nd_err = None;
    }
    if refined {
        notes.push(format!(
            "e0, n_b, A0, n_d refined by LM with h0{} from the route's readings e0 = {:.5}, \
             n_b = {:.4}, A0 = {:.4}, n_d = {:.4}",
            if two { " and c_h" } else { "" },
            route.3,
            route.0,
            route.1,
            route.2
        ));
    }
    let lead = 1 + two as usize;
    if free.contains(&Free::Nb) {
        nb_err = None;
    }
    if free.contains(&Free::Nd) {
        nd_err = None;
    }
    if free.contains(&Free::A0) {
        a0_err = None;
    }
    // Standard errors of h0 and c_h from those of ln f_lo and ln f_hi (first order,
    // their correlation neglected).
    let (h0_err, ch_err) = {
        let d = |k: usize| {
            let h = 1e-6;
            let mut v = ls.params.clone();
            v[k] += h;
            let (a, b) = hardening(&v, two);
            v[k] -= 2.0 * h;
            let (c, d) = hardening(&v, two);
            ((a - c) / (2.0 * h), (b - d) / (2.0 * h))
        };
        let (mut sh, mut sc) = (0.0, 0.0);
        for k in 0..lead {
            let (dh, dc) = d(k);
            sh += (dh * ls.uncertainty[k]).powi(2);
            sc += (dc * ls.uncertainty[k]).powi(2);
        }
        (sh.sqrt(), if two { Some(sc.sqrt()) } else { None })
    };
    let lm_err = |w: Free| {
        free.iter()
            .position(|&f| f == w)
            .map(|k| ls.uncertainty[k + lead])
    };
    // A zero standard error is a singular covariance (faer's least-squares inverse of a
    // rank-deficient JᵀJ), not a perfect determination: null, and said.
    if ls.uncertainty.iter().any(|&u| u.is_nan() || u <= 0.0) {
        notes.push(
            "the LM covariance is singular: the curves do not determine the fitted \
             parameters separately (their uncertainties are null)"
                .into(),
        );
    }

    let run = |paths: &[&ElementPath]| -> Result<Vec<_>, String> {
        paths
            .iter()
            .map(|p| {
                Ok(path_error(
                    p,
                    &simulate(law.point(p.e[0], p.p[0], p.q[0]), p)?,
                ))
            })
            .collect()
    };
    let fitted = run(triaxial)?;
    // A path the law cannot follow to its end (the state leaves its range) is said in
    // the notes rather than losing the whole set.
    let mut predicted_errors = Vec::new();
    for p in predicted {
        match run(&[p]) {
            Ok(mut e) => predicted_errors.append(&mut e),
            Err(e) => notes.push(format!("{}: not predicted ({e})", p.label)),
        }
    }
    let par = |symbol, value, uncertainty: Option<f64>, unit, meaning| Parameter {
        symbol,
        value,
        uncertainty: uncertainty.filter(|u| u.is_finite() && *u > 0.0),
        unit,
        meaning,
    };
    let parameters = vec![
        par(
            "G0",
            g0,
            Some(g0 * ln_g0_err),
            "1",
            "shear modulus constant: G = G0 p_at (2.97 − e)²/(1 + e) √(p/p_at) (probes)",
        ),
        par(
            "nu",
            nu,
            Some(nu_err),
            "1",
            "Poisson's ratio (probes), K = 2(1 + ν)G/(3(1 − 2ν))",
        ),
        par(
            "Mc",
            m_c,
            Some(m_err),
            "1",
            "critical stress ratio q/p in triaxial compression",
        ),
        par(
            "c",
            c,
            None,
            "1",
            "M_e/M_c (Mohr–Coulomb ratio at φ_c: no extension paths)",
        ),
        par(
            "lambda_c",
            lambda_c,
            Some(lambda_err),
            "1",
            "critical state line e_c = e0 − λ_c (p/p_at)^ξ",
        ),
        par(
            "e0",
            law.e_c0,
            lm_err(Free::E0).or(Some(e_c0_err)),
            "1",
            "void ratio of the critical state line at p = 0",
        ),
        par(
            "xi",
            xi,
            xi_err,
            "1",
            "exponent ξ of the critical state line",
        ),
        par(
            "P_atm",
            p_at,
            None,
            "stress",
            "reference pressure p_at (geometric mean of the states' pressures)",
        ),
        par(
            "m",
            M_YIELD,
            None,
            "1",
            "yield surface radius in q/p (DM04's 0.01, not calibrated)",
        ),
        par(
            "h0",
            law.h0,
            Some(h0_err),
            "1",
            "hardening: h = G0 h0 (1 − c_h e)(p/p_at)^(−1/2) / ((α − α_in):n)",
        ),
        par(
            "ch",
            law.c_h,
            ch_err,
            "1",
            "void-ratio dependence of the hardening (0: not separable from h0)",
        ),
        par(
            "nb",
            law.n_b,
            nb_err.or(lm_err(Free::Nb)),
            "1",
            "bounding surface M^b = M exp(−n_b ψ)",
        ),
        par(
            "A0",
            law.a0,
            a0_err.or(lm_err(Free::A0)),
            "1",
            "dilatancy d = A0 (M^d − η)",
        ),
        par(
            "nd",
            law.n_d,
            nd_err.or(lm_err(Free::Nd)),
            "1",
            "dilatancy surface M^d = M exp(n_d ψ)",
        ),
        par(
            "z_max",
            0.0,
            None,
            "1",
            "fabric-dilatancy tensor: off (monotonic tests cannot determine it)",
        ),
        par("cz", 0.0, None, "1", "fabric-dilatancy rate: off"),
    ];
    let end_states = triaxial
        .iter()
        .zip(&ends)
        .zip(&etas)
        .map(|((path, &(p, e)), &eta)| EndState {
            path: path.label.clone(),
            p,
            e,
            psi: law.psi(e, p),
            stress_ratio: eta,
        })
        .collect();
    let range = |f: &dyn Fn(&ElementPath) -> Vec<f64>| {
        triaxial
            .iter()
            .flat_map(|p| f(p))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            })
    };
    Ok(Calibrated {
        model: "sanisand",
        states: "loose and dense",
        parameters,
        notes,
        end_states,
        initial_states: triaxial
            .iter()
            .map(|p| InitialState {
                path: p.label.clone(),
                p: p.p[0],
                e: p.e[0],
            })
            .collect(),
        quality: Quality {
            rms_residual: ls.rms_residual,
            iterations: ls.iterations,
            fitted,
            predicted: predicted_errors,
        },
        p_range: range(&|p| p.p.clone()),
        phi_range: range(&|p| p.e.iter().map(|e| 1.0 / (1.0 + e)).collect()),
        law,
    })
}
