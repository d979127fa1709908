//! Errors against the converged reference, kept in two parts: the statistical error
//! (the standard error of the mean over the seeds, s/√n) and the discretisation error
//! (the seeds' mean less the reference).
//!
//! **The reference.** The converged run (finest time step, largest system, slowest
//! compression, largest skin) would cost (N_max/N)(n_max/n)(I/I_min) times the
//! default run, 160× for the default file. It is estimated to first order from the
//! runs one knob at a time: the errors of different knobs add,
//! `Q* = Q(default) + Σ_k [Q(knob k at its converged end) − Q(default)]`, seed by seed
//! (so that runs from the same prepared packing are compared as pairs), then mean and
//! standard error over the seeds. The combinations (`[[accuracy.combination]]`) test
//! the additivity: their errors against the same Q* are what the sum predicts when it
//! holds. The binary collisions' reference is the law's closed form where it has one,
//! else the finest time step.

use super::file::{AccuracyFile, Key, Knob, Setting, KNOBS};
use super::runner::{Collision, Cost, Outcome, Run};
use crate::studies::compare::{mean_sem, run_summary, summary};
use std::collections::BTreeMap;

/// The element test's quantities: (summary name of `grainlaw compare`, meaning).
pub const ELEMENT: [(&str, &str); 5] = [
    ("peak_stress_ratio", "largest q/p along the compression"),
    (
        "residual_stress_ratio",
        "q/p averaged over the last fifth of the axial strain",
    ),
    ("residual_phi", "volume fraction, the same average"),
    (
        "residual_coordination",
        "contacts per particle 2N_c/N (with rattlers), the same average",
    ),
    (
        "residual_contact_anisotropy",
        "contact-normal anisotropy a_c, the same average",
    ),
];

/// The collision set's quantities.
pub const COLLISION: [(&str, &str); 2] = [
    (
        "collision_restitution",
        "normal restitution coefficient of a head-on collision of two mean spheres",
    ),
    ("collision_duration", "its contact duration"),
];

/// The quantities the tolerance is on: q/p at its peak and residual.
pub const STRESS_RATIOS: [usize; 2] = [0, 1];

/// One line of `accuracy.csv`.
#[derive(Clone, Debug)]
pub struct Line {
    pub knob: String,
    pub knob_value: String,
    pub setting: Setting,
    pub quantity: &'static str,
    pub seeds: usize,
    pub value: f64,
    pub reference: f64,
    pub reference_error: f64,
    pub discretisation_error: f64,
    pub statistical_error: f64,
    /// (|discretisation| + statistical) / |reference|.
    pub relative_error: f64,
    /// Totals over the seeds (the collisions: over the onset phases).
    pub cost: Cost,
    pub is_default: bool,
    /// Seeds whose run failed.
    pub failed: usize,
}

/// One setting's error on q/p (the larger of peak and residual, relative) and cost.
#[derive(Clone, Debug)]
pub struct Point {
    pub knob: String,
    pub knob_value: String,
    pub setting: Setting,
    pub qp_error: f64,
    /// The same without the statistical part.
    pub qp_discretisation: f64,
    pub cost: Cost,
    pub is_default: bool,
    pub failed: usize,
}

/// What the default setting's q/p error is made of (relative to Q*).
#[derive(Clone, Debug)]
pub struct Budget {
    /// Per varied knob: Q(default) − Q(converged end), peak and residual q/p.
    pub knobs: Vec<(Knob, [f64; 2])>,
    /// The default's statistical error, peak and residual q/p.
    pub statistical: [f64; 2],
}

pub struct Analysis {
    pub lines: Vec<Line>,
    /// Per curve (a knob, or a combination), its settings in order.
    pub curves: Vec<(String, Vec<Point>)>,
    pub budget: Budget,
    /// The references of the element quantities, with their standard errors.
    pub references: Vec<(f64, f64)>,
}

/// Per setting and seed, the element quantities (NaN where the run failed).
fn per_seed(file: &AccuracyFile, runs: &[Run]) -> BTreeMap<Key, Vec<Vec<f64>>> {
    let names = summary();
    let index: Vec<usize> = ELEMENT
        .iter()
        .map(|(n, _)| names.iter().position(|q| q.name == *n).unwrap_or(0))
        .collect();
    let stage = &file.base.stages[0];
    let mut out: BTreeMap<Key, Vec<Vec<f64>>> = BTreeMap::new();
    for r in runs {
        let v = if r.failed.is_none() && r.rows.len() > 1 {
            let s = run_summary(stage, &r.rows);
            index.iter().map(|&i| s[i]).collect()
        } else {
            vec![f64::NAN; ELEMENT.len()]
        };
        let e = out
            .entry(r.setting.key())
            .or_insert_with(|| vec![vec![f64::NAN; ELEMENT.len()]; file.seeds]);
        e[r.seed] = v;
    }
    out
}

fn relative(d: f64, s: f64, reference: f64) -> f64 {
    let s = if s.is_finite() { s } else { 0.0 };
    (d.abs() + s) / reference.abs()
}

pub fn analyse(file: &AccuracyFile, outcome: &Outcome) -> Analysis {
    let values = per_seed(file, &outcome.runs);
    let missing = vec![vec![f64::NAN; ELEMENT.len()]; file.seeds];
    let of = |s: &Setting| values.get(&s.key()).unwrap_or(&missing);
    let cost_of = |s: &Setting| {
        outcome
            .runs
            .iter()
            .filter(|r| r.setting.key() == s.key())
            .fold(Cost::default(), |a, r| a + r.cost)
    };
    let failed_of = |s: &Setting| {
        outcome
            .runs
            .iter()
            .filter(|r| r.setting.key() == s.key() && r.failed.is_some())
            .count()
    };
    let varied: Vec<Knob> = KNOBS.into_iter().filter(|&k| file.varied(k)).collect();
    let def = of(&file.default);
    // Q* seed by seed.
    let references: Vec<(f64, f64)> = (0..ELEMENT.len())
        .map(|q| {
            let star: Vec<f64> = (0..file.seeds)
                .map(|k| {
                    def[k][q]
                        + varied
                            .iter()
                            .map(|&kn| of(&file.converged(kn))[k][q] - def[k][q])
                            .sum::<f64>()
                })
                .collect();
            mean_sem(&star)
        })
        .collect();
    let mut lines = Vec::new();
    let mut curves = Vec::new();
    let element_lines = |knob: &str, value: String, s: &Setting, lines: &mut Vec<Line>| {
        let v = of(s);
        let cost = cost_of(s);
        let failed = failed_of(s);
        let mut point = Point {
            knob: knob.to_string(),
            knob_value: value.clone(),
            setting: *s,
            qp_error: 0.0,
            qp_discretisation: 0.0,
            cost,
            is_default: s.key() == file.default.key(),
            failed,
        };
        for (q, (name, _)) in ELEMENT.iter().enumerate() {
            let xs: Vec<f64> = v.iter().map(|x| x[q]).collect();
            let (mean, sem) = mean_sem(&xs);
            let (reference, reference_error) = references[q];
            let d = mean - reference;
            let rel = relative(d, sem, reference);
            if STRESS_RATIOS.contains(&q) {
                // NaN (a failed setting) is kept: it meets no tolerance.
                point.qp_error = if rel.is_nan() {
                    f64::NAN
                } else {
                    point.qp_error.max(rel)
                };
                point.qp_discretisation = point.qp_discretisation.max(d.abs() / reference.abs());
            }
            lines.push(Line {
                knob: knob.to_string(),
                knob_value: value.clone(),
                setting: *s,
                quantity: name,
                seeds: xs.iter().filter(|x| x.is_finite()).count(),
                value: mean,
                reference,
                reference_error,
                discretisation_error: d,
                statistical_error: sem,
                relative_error: rel,
                cost,
                is_default: point.is_default,
                failed,
            });
        }
        if failed > 0 {
            point.qp_error = f64::NAN;
        }
        point
    };
    for k in KNOBS {
        if !file.varied(k) {
            continue;
        }
        let mut points = Vec::new();
        for s in file.knob_settings(k) {
            points.push(element_lines(
                k.name(),
                k.of(&s).to_string(),
                &s,
                &mut lines,
            ));
        }
        if k == Knob::StepsPerContact {
            collision_lines(file, &outcome.collisions, &mut lines);
        }
        curves.push((k.name().to_string(), points));
    }
    for c in &file.combinations {
        let points = c
            .settings
            .iter()
            .map(|s| element_lines(&c.name(), c.value(s), s, &mut lines))
            .collect();
        curves.push((c.name(), points));
    }
    let at = |s: &Setting, q: usize| mean_sem(&of(s).iter().map(|x| x[q]).collect::<Vec<_>>()).0;
    let budget = Budget {
        knobs: varied
            .iter()
            .map(|&k| {
                let d = STRESS_RATIOS.map(|q| {
                    (at(&file.default, q) - at(&file.converged(k), q)) / references[q].0.abs()
                });
                (k, d)
            })
            .collect(),
        statistical: STRESS_RATIOS.map(|q| {
            mean_sem(&def.iter().map(|x| x[q]).collect::<Vec<_>>()).1 / references[q].0.abs()
        }),
    };
    Analysis {
        lines,
        curves,
        budget,
        references,
    }
}

/// The collision lines of the time-step knob: mean and standard error over the onset
/// phases, against the closed form (else the finest step).
fn collision_lines(file: &AccuracyFile, collisions: &[Collision], lines: &mut Vec<Line>) {
    let Ok(law) = file.base.law() else {
        return;
    };
    let pair = file.base.mean_pair();
    let closed = law.closed_form(pair.m_red, pair.r_eff, file.collision.speed, 0.0);
    let steps = &file.values[0];
    let finest = Knob::StepsPerContact.converged(steps);
    let get = |c: &Collision, q: usize| if q == 0 { c.restitution } else { c.duration };
    let stat = |n: f64, q: usize| {
        mean_sem(
            &collisions
                .iter()
                .filter(|c| c.steps_per_contact == n)
                .map(|c| get(c, q))
                .collect::<Vec<_>>(),
        )
    };
    for (q, (name, _)) in COLLISION.iter().enumerate() {
        let exact = if q == 0 {
            closed.restitution
        } else {
            closed.contact_duration
        };
        let (reference, reference_error) = exact.map_or_else(|| stat(finest, q), |x| (x, 0.0));
        for &n in steps {
            let (mean, sem) = stat(n, q);
            let cost = collisions
                .iter()
                .filter(|c| c.steps_per_contact == n)
                .fold(Cost::default(), |a, c| a + c.cost);
            let s = Knob::StepsPerContact.set(&file.default, n);
            let d = mean - reference;
            lines.push(Line {
                knob: Knob::StepsPerContact.name().into(),
                knob_value: n.to_string(),
                setting: s,
                quantity: name,
                seeds: file.collision.phases,
                value: mean,
                reference,
                reference_error,
                discretisation_error: d,
                statistical_error: sem,
                relative_error: relative(d, sem, reference),
                cost,
                is_default: n == file.default.steps_per_contact,
                failed: 0,
            });
        }
    }
}

impl Analysis {
    /// The cheapest setting (by core-seconds) whose q/p error is within `tolerance`.
    pub fn cheapest(&self, tolerance: f64) -> Option<&Point> {
        self.points()
            .filter(|p| p.failed == 0 && p.qp_error <= tolerance)
            .min_by(|a, b| a.cost.core_s.total_cmp(&b.cost.core_s))
    }

    /// Every setting once (a knob's default appears in each knob's curve).
    pub fn points(&self) -> impl Iterator<Item = &Point> {
        let mut seen = std::collections::BTreeSet::new();
        self.curves
            .iter()
            .flat_map(|(_, p)| p.iter())
            .filter(move |p| seen.insert(p.setting.key()))
    }

    /// The default setting's point.
    pub fn default_point(&self) -> Option<&Point> {
        self.points().find(|p| p.is_default)
    }
}
