//! Drucker–Prager in triaxial compression with friction hardening–softening and a
//! dilatancy that fades with plastic shear (the "strain-softening Mohr–Coulomb" of
//! geotechnical codes, written in p–q):
//!
//! - elasticity: the probed K and G of the state (constant along a path);
//! - yield: f = |q| − η(ξ) (p + a), a = c cot φ the attraction (c the cohesion);
//! - hardening–softening in the accumulated plastic shear strain ξ = Σ|Δε_q^p|, a
//!   difference of two exponentials (a fast hardening over ξ_h, a slow softening over ξ_s):
//!   η(ξ) = η_cs + (η_p − η_cs) e^(−r_s ξ) − (η_p − η_0) e^(−ξ/ξ_h) (r_s = 1/ξ_s),
//!   from the initial yield η_0 through a peak near η_p to the critical η_cs;
//! - non-associated flow with the same two scales: Δε_v^p = −d(ξ) |Δε_q^p|,
//!   d(ξ) = d_p e^(−r_s ξ) − (d_p − d_0) e^(−ξ/ξ_h) (positive d dilates; d → 0 at the
//!   critical state, the largest dilation near the peak stress ratio as Rowe's
//!   stress–dilatancy has it).
//!
//! The return mapping is implicit (backward Euler in ξ): one scalar equation in Δλ.

use super::{
    angle_deg, check_weights, newton, path_error, path_residuals, simulate, weigh, ElementPath,
    Material, Parameter, Quality, Test,
};
use crate::analysis::fit::{fit, Model};
use crate::analysis::least_squares::{minimise, minimise_largest, LeastSquares, Stopping};
use rayon::prelude::*;
use serde::Serialize;

/// The plastic parameters (the elastic ones are the state's).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hardening {
    pub eta0: f64,
    pub eta_p: f64,
    pub eta_cs: f64,
    pub xi_h: f64,
    /// Softening rate r_s = 1/ξ_s (0: no softening; a rate so that LM may reach it).
    pub r_s: f64,
    pub d0: f64,
    pub d_p: f64,
    /// Attraction a = c cot φ (stress).
    pub a: f64,
}

impl Hardening {
    pub const NAMES: [&'static str; 7] = ["eta0", "eta_p", "eta_cs", "xi_h", "r_s", "d0", "d_p"];
    const MEANINGS: [&'static str; 7] = [
        "q/p at first yield (ξ = 0)",
        "amplitude of the peak of η(ξ) (the peak itself: phi_peak_deg)",
        "critical q/p (ξ → ∞)",
        "plastic shear strain scale of the hardening",
        "softening rate 1/ξ_s of η and of the fading dilatancy (0: none)",
        "dilatancy −dε_v^p/dε_q^p at first yield (positive: dilation)",
        "amplitude of the dilatancy near the peak",
    ];

    /// 1/ξ_h (ξ_h kept off zero: LM may try it).
    fn hardening_rate(&self) -> f64 {
        1.0 / self.xi_h.abs().max(1e-12)
    }

    pub fn eta(&self, xi: f64) -> f64 {
        self.at(xi).eta
    }

    pub fn dilatancy(&self, xi: f64) -> f64 {
        self.at(xi).d
    }

    fn from_vec(v: &[f64], a: f64) -> Hardening {
        Hardening {
            eta0: v[0],
            eta_p: v[1],
            eta_cs: v[2],
            xi_h: v[3],
            r_s: v[4],
            d0: v[5],
            d_p: v[6],
            a,
        }
    }

    fn to_vec(self) -> Vec<f64> {
        vec![
            self.eta0,
            self.eta_p,
            self.eta_cs,
            self.xi_h,
            self.r_s,
            self.d0,
            self.d_p,
        ]
    }

    /// The largest η and d over ξ ∈ [0, 10 max(ξ_h, ξ_s)], at most 1 (sampled finely:
    /// both are smooth with one extremum).
    pub fn peaks(&self) -> (f64, f64) {
        let soft = if self.r_s > 0.0 { 10.0 / self.r_s } else { 1.0 };
        let end = (10.0 * self.xi_h.abs()).max(soft.min(1.0));
        (0..=20000)
            .map(|i| end * i as f64 / 20000.0)
            .fold((f64::NEG_INFINITY, f64::NEG_INFINITY), |(e, d), x| {
                (e.max(self.eta(x)), d.max(self.dilatancy(x)))
            })
    }
}

/// A cone in p–q with one hardening variable, the accumulated plastic shear strain ξ:
/// its section at ξ, the yield strength q_y(p) (q/p times p + a here, η_o p + K_iso(ξ)
/// in OpenSees' form) with the dilatancy d(ξ) = −dε_v^p/dε_q^p. Both Drucker–Prager
/// forms are one.
pub trait Cone: Copy + std::fmt::Debug {
    fn at(&self, xi: f64) -> Section;
}

/// A cone at one ξ: q_y(p) = η (p + a) + c and the dilatancy d, with the derivatives
/// of η, c and d in ξ (the return mapping's Newton iterations). One evaluation of ξ's
/// exponentials gives all: they are most of a calibration's time.
#[derive(Clone, Copy, Debug)]
pub struct Section {
    pub eta: f64,
    pub a: f64,
    pub c: f64,
    pub d: f64,
    pub d_eta: f64,
    pub d_c: f64,
    pub d_d: f64,
}

impl Section {
    pub fn strength(&self, p: f64) -> f64 {
        self.eta * (p + self.a) + self.c
    }
}

impl Cone for Hardening {
    fn at(&self, xi: f64) -> Section {
        let rate_h = self.hardening_rate();
        let (h, s) = ((-xi * rate_h).exp(), (-xi * self.r_s).exp());
        Section {
            eta: self.eta_cs + (self.eta_p - self.eta_cs) * s - (self.eta_p - self.eta0) * h,
            a: self.a,
            c: 0.0,
            d: self.d_p * s - (self.d_p - self.d0) * h,
            d_eta: -self.r_s * (self.eta_p - self.eta_cs) * s
                + rate_h * (self.eta_p - self.eta0) * h,
            d_c: 0.0,
            d_d: -self.r_s * self.d_p * s + rate_h * (self.d_p - self.d0) * h,
        }
    }
}

/// A material point of a cone law.
#[derive(Clone, Debug)]
pub struct Point<L> {
    pub law: L,
    pub k: f64,
    pub g: f64,
    pub p: f64,
    pub q: f64,
    pub xi: f64,
}

impl<L: Cone> Material for Point<L> {
    fn p(&self) -> f64 {
        self.p
    }
    fn q(&self) -> f64 {
        self.q
    }
    fn elastic(&self) -> (f64, f64) {
        (self.k, self.g)
    }
    fn update(&mut self, dv: f64, dq: f64) -> Result<(), String> {
        let (k, g, l, xi) = (self.k, self.g, self.law, self.xi);
        let p_tr = self.p + k * dv;
        let q_tr = self.q + 3.0 * g * dq;
        if q_tr.abs() - l.at(xi).strength(p_tr) <= 0.0 {
            self.p = p_tr;
            self.q = q_tr;
            return Ok(());
        }
        // Backward Euler in Δλ = Δε_q^p: q falls by 3G Δλ, p moves by K d Δλ.
        let f = |dl: f64| {
            let cone = l.at(xi + dl);
            let p = p_tr + k * cone.d * dl;
            let slope = -3.0 * g
                - (cone.d_eta * (p + cone.a) + cone.eta * k * (cone.d_d * dl + cone.d) + cone.d_c);
            (q_tr.abs() - 3.0 * g * dl - cone.strength(p), slope)
        };
        let hi = q_tr.abs() / (3.0 * g);
        if f(hi).0 >= 0.0 {
            return Err(format!(
                "{l:?}: no plastic return from p = {p_tr:.4e}, q = {q_tr:.4e} \
                 (the stress is beyond the apex of the cone)"
            ));
        }
        let dl = newton(&f, 0.0, hi);
        self.q = q_tr.signum() * (q_tr.abs() - 3.0 * g * dl);
        self.p = p_tr + k * l.at(xi + dl).d * dl;
        self.xi = xi + dl;
        Ok(())
    }
}

/// The material point at the start of a path, with the state's probed elasticity.
pub fn start<L: Cone>(law: L, path: &ElementPath) -> Result<Point<L>, String> {
    let (k, g) = path.elastic.ok_or_else(|| {
        format!(
            "{}: the state has no probed tangent (the sweep needs [sweep.probe])",
            path.label
        )
    })?;
    Ok(Point {
        law,
        k,
        g,
        p: path.p[0],
        q: path.q[0],
        xi: 0.0,
    })
}

/// Residuals of the law on the fitted paths (q/p and ε_v or p, `path_residuals`).
fn residuals(law: Hardening, paths: &[&ElementPath]) -> Vec<f64> {
    path_residuals(paths, |path| start(law, path))
}

/// A calibrated Drucker–Prager set for one class of states (dense or loose).
#[derive(Clone, Debug, Serialize)]
pub struct Calibrated {
    pub model: &'static str,
    /// The class ("dense", "loose") or, for a set per state, the state's label.
    pub states: String,
    pub parameters: Vec<Parameter>,
    /// Derived: peak and critical friction angles, largest dilatancy angle, cohesion.
    pub derived: Vec<Parameter>,
    /// Per state the probed elasticity as E and ν (the law's elastic part).
    pub elastic: Vec<Elastic>,
    pub quality: Quality,
    /// Mean stress and volume fraction covered by the paths it was fitted to.
    pub p_range: (f64, f64),
    pub phi_range: (f64, f64),
    #[serde(skip)]
    pub law: Hardening,
    /// η of the law at the largest shear strain of the fitted triaxial paths.
    #[serde(skip)]
    pub eta_end: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Elastic {
    pub path: String,
    pub p: f64,
    pub youngs: f64,
    pub poisson: f64,
    pub bulk: f64,
    pub shear: f64,
}

/// The data-driven start: η_cs from the last fifth of the curves. Curves with a peak:
/// η_p and d_p from the largest q/p and dilatancy ratio, ξ_h from the strain at the
/// peak. Curves without one (η_p = η_cs, no softening): ξ_h from the strain where q/p
/// first reaches nine tenths of its end, d_p the dilatancy ratio of the second half of
/// the paths, where a class that contracts to the end (loose states) has its steady
/// rate; the largest ratio of such a curve is a fluctuation, and LM started from it
/// dilating runs off to r_s → ∞.
fn guess(paths: &[&ElementPath], a: f64, peaked: bool) -> Hardening {
    let mut eta_cs = 0.0;
    let mut eta_peak: f64 = 0.0;
    let mut q_peak_strain = 0.0;
    let mut rise_strain = 0.0;
    let mut dmax: f64 = f64::NEG_INFINITY;
    let mut d_tail = 0.0;
    for path in paths {
        let n = path.len();
        let eta: Vec<f64> = (0..n).map(|i| path.q[i] / path.p[i]).collect();
        let tail = eta[4 * n / 5..].iter().sum::<f64>() / (n - 4 * n / 5) as f64;
        eta_cs += tail;
        let k = (0..n).max_by(|&x, &y| eta[x].total_cmp(&eta[y])).unwrap();
        eta_peak = eta_peak.max(eta[k]);
        q_peak_strain += path.eps_q[k];
        let rise = (0..n).find(|&i| eta[i] >= 0.9 * tail).unwrap_or(n - 1);
        rise_strain += path.eps_q[rise];
        let w = (n / 10).max(2);
        for i in 0..n - w {
            let dq = path.eps_q[i + w] - path.eps_q[i];
            if dq > 0.0 {
                dmax = dmax.max(-(path.eps_v[i + w] - path.eps_v[i]) / dq);
            }
        }
        let (h, e) = (n / 2, n - 1);
        d_tail -= (path.eps_v[e] - path.eps_v[h]) / (path.eps_q[e] - path.eps_q[h]).max(1e-12);
    }
    let m = paths.len() as f64;
    eta_cs /= m;
    if peaked {
        Hardening {
            eta0: 0.3 * eta_cs,
            eta_p: eta_peak,
            eta_cs,
            xi_h: (q_peak_strain / m / 3.0).clamp(5e-4, 2e-2),
            r_s: 20.0,
            d0: 0.0,
            d_p: dmax,
            a,
        }
    } else {
        Hardening {
            eta0: 0.3 * eta_cs,
            eta_p: eta_cs,
            eta_cs,
            xi_h: (rise_strain / m / 3.0).clamp(5e-4, 2e-2),
            r_s: 1.0,
            d0: 0.0,
            d_p: d_tail / m,
            a,
        }
    }
}

/// Whether the q/p curves rise to a peak above their end: the largest q/p of the curve
/// averaged over a tenth of the path (the DEM fluctuates by several per cent from row to
/// row) lies before the last fifth and 5 % above the last fifth's mean, on most paths.
fn has_peak(paths: &[&ElementPath]) -> bool {
    let peaked = paths
        .iter()
        .filter(|path| {
            let n = path.len();
            let eta: Vec<f64> = (0..n).map(|i| path.q[i] / path.p[i]).collect();
            let w = (n / 10).max(1);
            let smooth: Vec<f64> = (0..n.saturating_sub(w))
                .map(|i| eta[i..i + w].iter().sum::<f64>() / w as f64)
                .collect();
            let tail = eta[4 * n / 5..].iter().sum::<f64>() / (n - 4 * n / 5) as f64;
            let k = (0..smooth.len()).max_by(|&a, &b| smooth[a].total_cmp(&smooth[b]));
            k.is_some_and(|k| k < 4 * n / 5 - w && smooth[k] > 1.05 * tail)
        })
        .count();
    2 * peaked > paths.len()
}

/// The critical envelope of a class of states.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Envelope {
    /// The slope M = η_cs of q = M (p + a); `None` from one pressure.
    pub eta: Option<f64>,
    /// The attraction a and its standard error.
    pub a: f64,
    pub a_err: f64,
}

/// The critical envelope q = η (p + a) through the last fifth of every path, with the
/// standard error of a. Fitted as q/p = M + M a (1/p), in the stress
/// ratio as LM fits the curves: in q the highest pressure would outweigh the others by
/// its p, and a sweep over a decade of p whose residual q/p grows with p (linear
/// springs: 1.03 at p = 60, 1.30 at 960) put the apex −a at three quarters of the
/// lowest state's p. One pressure cannot separate friction from cohesion: no
/// attraction.
pub fn envelope(fitted: &[&ElementPath]) -> Result<Envelope, String> {
    if fitted.len() < 2 {
        return Ok(Envelope {
            eta: None,
            a: 0.0,
            a_err: 0.0,
        });
    }
    let (mut inv_p, mut ratio) = (Vec::new(), Vec::new());
    for path in fitted {
        let n = path.len();
        for i in 4 * n / 5..n {
            inv_p.push(1.0 / path.p[i]);
            ratio.push(path.q[i] / path.p[i]);
        }
    }
    let f = fit(Model::Linear, &inv_p, &ratio, None).map_err(|e| format!("envelope: {e}"))?;
    let (m, b, b_err) = (f.params[0], f.params[1], f.uncertainty[1]);
    Ok(Envelope {
        eta: Some(m),
        a: b / m,
        a_err: b_err / m,
    })
}

/// Which of the law's parameters LM fits.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Form {
    /// All seven.
    Peaked,
    /// No peak: η_p = η_cs, one parameter less.
    Plateau,
    /// η_cs held at the class's critical envelope: a state whose softening is still
    /// under way at the path's end does not determine where it ends (LM runs η_cs down
    /// the valley of a linear drift, to negative values), its class's paths do.
    Critical(f64),
}

/// LM's vector for a law: the parameters of its `form`, and LM runs on t with
/// r_s = t² and on ±ξ_h, so that the bounds r_s ≥ 0 (a curve still rising at its end
/// has no softening, r_s = 0) and ξ_h > 0 cannot be crossed.
fn to_lm(law: Hardening, form: Form) -> Vec<f64> {
    let mut v = law.to_vec();
    v[4] = v[4].max(0.0).sqrt();
    shrink(v, form)
}

/// The parameters of the `form` (`widen` undoes it).
fn shrink(mut v: Vec<f64>, form: Form) -> Vec<f64> {
    match form {
        Form::Peaked => {}
        Form::Plateau => {
            v.remove(1);
        }
        Form::Critical(_) => {
            v.remove(2);
        }
    }
    v
}

/// The law of LM's vector (`to_lm`).
fn from_lm(v: &[f64], form: Form, a: f64) -> Hardening {
    let mut full = widen(v, form);
    full[3] = full[3].abs();
    full[4] *= full[4];
    Hardening::from_vec(&full, a)
}

/// The law's own parameters from LM's reduced vector: η_p = η_cs without a peak, η_cs
/// the class's (or, for an uncertainty, NaN: it is the class's, not this fit's).
fn widen(v: &[f64], form: Form) -> Vec<f64> {
    let mut full = v.to_vec();
    match form {
        Form::Peaked => {}
        Form::Plateau => full.insert(1, v[1]),
        Form::Critical(eta_cs) => full.insert(2, eta_cs),
    }
    full
}

/// The fit's statistics at `law`, in the law's own parameters (r_s, not t): at the
/// bound r_s = 0, where a class without softening puts its optimum, ∂r/∂t = 2t ∂r/∂r_s
/// vanishes, JᵀJ in t is singular and the fit, a valid law, would be refused.
fn statistics_at(
    what: &str,
    law: Hardening,
    form: Form,
    fitted: &[&ElementPath],
) -> Result<LeastSquares, String> {
    let a = law.a;
    let at = minimise(
        what,
        &|v| residuals(Hardening::from_vec(&widen(v, form), a), fitted),
        shrink(law.to_vec(), form),
        Stopping {
            max_iterations: 0,
            ..Stopping::PATHS
        },
    )?;
    let mut ls = at.statistics(what)?;
    ls.params = widen(&ls.params, form);
    ls.uncertainty = match form {
        Form::Critical(_) => widen(&ls.uncertainty, Form::Critical(f64::NAN)),
        _ => widen(&ls.uncertainty, form),
    };
    Ok(ls)
}

/// Whether a fitted law is one: η_cs > 0, 0 < ξ_h below the paths' largest shear
/// strain `reach`, r_s ≥ 0; and, with a peak, one whose softening acts within the
/// paths. A peak whose softening does not (r_s ξ ≪ 1 at their largest shear) is seen
/// only through (η_p − η_cs) r_s, a linear drift of η: η_cs is then any value along
/// that valley (LM stops anywhere on it), and the curves are the reduced law's, which
/// the other variant fits. Kept when the paths see at least a tenth of the drop to η_cs
/// (1 − e^(−r_s ξ) ≥ 0.1). With η_cs held at the class's there is no such valley.
fn admissible(law: Hardening, form: Form, reach: f64) -> Result<(), String> {
    if !(law.eta_cs > 0.0 && law.xi_h > 0.0 && law.xi_h < reach && law.r_s >= 0.0) {
        return Err(format!(
            "η_cs = {:.4}, ξ_h = {:.4e}, r_s = {:.4e} (valid: η_cs > 0, 0 < ξ_h < \
             {reach:.3e}, r_s ≥ 0)",
            law.eta_cs, law.xi_h, law.r_s
        ));
    }
    let softened = 1.0 - (-law.r_s * reach).exp();
    if form == Form::Peaked && softened < 0.1 {
        return Err(format!(
            "r_s = {:.4e}, the paths see {softened:.1e} of the softening (needed: 0.1): \
             η_cs = {:.4} is not determined",
            law.r_s, law.eta_cs
        ));
    }
    Ok(())
}

/// Calibrates on the `fitted` paths: drained triaxial ones (one class of states, or
/// one state), with, for a set per state, the state's oedometric path beside them;
/// `predicted` are paths it is then run on without refitting. The start, the peak test,
/// the envelope and the reach of ξ_h come from the triaxial paths, which carry the
/// strength. The attraction is the envelope's through them unless `class` gives it: a
/// set per state takes its class's, which one path cannot determine, and is offered
/// the class's η_cs too (starts with η_cs held there, beside those that fit it).
pub fn calibrate(
    states: &str,
    fitted: &[&ElementPath],
    predicted: &[&ElementPath],
    class: Option<Envelope>,
) -> Result<Calibrated, String> {
    let triaxial: Vec<&ElementPath> = fitted
        .iter()
        .copied()
        .filter(|p| p.test == Test::Triaxial)
        .collect();
    if triaxial.is_empty() {
        return Err(format!(
            "Drucker–Prager ({states}): needs drained triaxial paths, got {:?}",
            fitted.iter().map(|p| &p.label).collect::<Vec<_>>()
        ));
    }
    let (a, a_err, class_eta) = match class {
        Some(e) => (e.a, e.a_err, e.eta),
        None => {
            let e = envelope(&triaxial)?;
            (e.a, e.a_err, None)
        }
    };
    // The fast scale ξ_h is the least determined (a few rows before the peak): LM from
    // three of them, the best optimum that is a law (η_cs > 0, 0 < ξ_h below the paths'
    // shear strain, r_s ≥ 0) kept.
    let reach = triaxial
        .iter()
        .map(|p| p.eps_q.last().copied().unwrap_or(0.0))
        .fold(0.0, f64::max);
    // Curves without a peak (loose states) leave the peak amplitude and the softening
    // scale trading off against each other: there η_p = η_cs, one parameter less.
    // The reduced law is tried too when the curves peak, and the full one when they do
    // not; a set per state also with η_cs held at its class's. The best valid optimum
    // of all starts is kept.
    let first = has_peak(&triaxial);
    let forms = [first, !first]
        .map(|peaked| if peaked { Form::Peaked } else { Form::Plateau })
        .into_iter()
        .chain(class_eta.map(Form::Critical));
    let starts: Vec<(Form, f64)> = forms
        .flat_map(|form| [1.0, 0.3, 3.0].map(|scale| (form, scale)))
        .collect();
    let what = format!("Drucker–Prager ({states})");
    // Each start's LM is independent (and costs seconds): on the pool, in order.
    let runs: Vec<Result<(LeastSquares, Form), String>> = starts
        .par_iter()
        .map(|&(form, scale)| {
            let mut start = guess(&triaxial, a, form != Form::Plateau);
            if let Form::Critical(eta_cs) = form {
                start.eta_cs = eta_cs;
            }
            start.xi_h *= scale;
            let v = to_lm(start, form);
            let found = minimise(
                &what,
                &|v| residuals(from_lm(v, form, a), fitted),
                v,
                Stopping::PATHS,
            )?;
            let law = from_lm(&found.params, form, a);
            let mut ls = statistics_at(&what, law, form, fitted)
                .map_err(|e| format!("{e} from ξ_h = {:.3e} ({form:?})", start.xi_h))?;
            ls.iterations = found.iterations;
            admissible(law, form, reach)
                .map_err(|e| format!("from ξ_h = {:.3e} ({form:?}): {e}", start.xi_h))?;
            Ok((ls, form))
        })
        .collect();
    let mut best: Option<(LeastSquares, Form)> = None;
    let mut failures = Vec::new();
    for run in runs {
        match run {
            Ok(r) => {
                if best
                    .as_ref()
                    .is_none_or(|b| r.0.rms_residual < b.0.rms_residual)
                {
                    best = Some(r);
                }
            }
            Err(e) => failures.push(e),
        }
    }
    let (ls, form) = best.ok_or_else(|| {
        format!(
            "Drucker–Prager ({states}): no start led to a valid law: {}",
            failures.join("; ")
        )
    })?;
    // Judged in the checks' norm: from the least-squares optimum, the largest residual
    // weighted by the checks' tolerances (`check_weights`) is minimised, and that set
    // is kept where it meets them and is a law the paths determine; least squares
    // otherwise, which does not give up the whole path to narrow an error it cannot
    // close. Least squares spends the hardening and dilatancy scales on the rows after
    // the peak, where the check is twice as lenient, and missed check 1 on two of five
    // realisations of the CI sweep; this fit meets it on all five (VALIDATION.md,
    // "Check 1 over realisations").
    let weights = check_weights(fitted);
    let weighted = |v: &[f64]| weigh(residuals(from_lm(v, form, a), fitted), &weights);
    let law = Hardening::from_vec(&ls.params, a);
    let chebyshev = minimise_largest(&what, &weighted, to_lm(law, form), Stopping::PATHS)
        .ok()
        .filter(|c| c.largest <= 1.0)
        .map(|c| from_lm(&c.params, form, a))
        .filter(|&law| admissible(law, form, reach).is_ok());
    let (ls, law) = match chebyshev {
        Some(law) => {
            let mut at = statistics_at(&what, law, form, fitted)?;
            at.iterations = ls.iterations;
            (at, law)
        }
        None => (ls, law),
    };
    let mut fitted_errors = Vec::new();
    for path in fitted {
        fitted_errors.push(path_error(path, &simulate(start(law, path)?, path)?));
    }
    let mut predicted_errors = Vec::new();
    for path in predicted {
        predicted_errors.push(path_error(path, &simulate(start(law, path)?, path)?));
    }
    let (eta_peak, d_peak) = law.peaks();
    let phi_cs = angle_deg(law.eta_cs);
    let cohesion = a * phi_cs.to_radians().tan();
    let par = |symbol, value, unc: Option<f64>, unit, meaning| Parameter {
        symbol,
        value,
        uncertainty: unc,
        unit,
        meaning,
    };
    let u = &ls.uncertainty;
    let mut parameters: Vec<Parameter> = Hardening::NAMES
        .iter()
        .zip(Hardening::MEANINGS)
        .zip(law.to_vec().into_iter().zip(u))
        .map(|((&symbol, meaning), (value, &unc))| {
            par(symbol, value, unc.is_finite().then_some(unc), "1", meaning)
        })
        .collect();
    parameters.extend([par(
        "a",
        a,
        Some(a_err),
        "stress",
        "attraction c cot φ_cs of the critical envelope q = η_cs (p + a)",
    )]);
    let derived = vec![
        par(
            "phi_end_deg",
            angle_deg(law.eta(reach)),
            None,
            "deg",
            "friction angle of the law at the largest shear strain of the fitted paths \
             (φ_cs is its asymptote, an extrapolation when 1/r_s exceeds the paths)",
        ),
        par(
            "phi_peak_deg",
            angle_deg(eta_peak),
            None,
            "deg",
            "peak friction angle asin(3η_peak/(6+η_peak))",
        ),
        par("phi_cs_deg", phi_cs, None, "deg", "critical friction angle"),
        par(
            "psi_deg",
            angle_deg(d_peak),
            None,
            "deg",
            "largest dilatancy angle asin(3d/(6+d))",
        ),
        par(
            "cohesion",
            cohesion,
            None,
            "stress",
            "Mohr–Coulomb cohesion c = a tan φ_cs",
        ),
    ];
    let elastic = fitted
        .iter()
        .chain(predicted)
        .filter_map(|path| {
            path.elastic.map(|(k, g)| {
                let (e, nu) = super::young_poisson(k, g);
                Elastic {
                    path: path.label.clone(),
                    p: path.p[0],
                    youngs: e,
                    poisson: nu,
                    bulk: k,
                    shear: g,
                }
            })
        })
        .collect();
    let range = |f: &dyn Fn(&ElementPath) -> Vec<f64>| {
        fitted
            .iter()
            .flat_map(|p| f(p))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            })
    };
    Ok(Calibrated {
        model: "drucker_prager",
        states: states.to_string(),
        parameters,
        derived,
        elastic,
        quality: Quality {
            rms_residual: ls.rms_residual,
            iterations: ls.iterations,
            fitted: fitted_errors,
            predicted: predicted_errors,
        },
        p_range: range(&|p| p.p.clone()),
        phi_range: range(&|p| p.e.iter().map(|e| 1.0 / (1.0 + e)).collect()),
        law,
        eta_end: law.eta(reach),
    })
}
