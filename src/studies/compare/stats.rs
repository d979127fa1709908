//! What each run measures (the series along its path and its summary numbers) and
//! their mean and standard error over the seeds.
//!
//! Anisotropies are the scalars of the traceless Ouadfel & Rothenburg (2001) tensors
//! that `grainlaw_cg::Tensors` reports: `a = ±sqrt(3/2 a:a)`, positive when the tensor
//! is larger along the major compression (for an axisymmetric tensor a = a_1 − a_3). In
//! that form the stress–force–fabric relation of Azéma & Radjai (and Ouadfel &
//! Rothenburg) reads `q/p ≈ 2/5 (a_c + a_l + a_n + a_t)` to first order.

use super::file::CompareFile;
use super::runner::Run;
use crate::driver::experiment::Row;
use crate::scene::{Direction, Path as LoadPath, Stage};
use crate::studies::table::{curves, interpolate};
use grainlaw_cg::invariants::{deviator, signed_deviator};
use grainlaw_cg::{Snapshot, Tensors};
use nalgebra::{Matrix3, Vector3};

/// Points of the common strain axis of a path (0 to its strain end).
pub const GRID: usize = 101;

/// Bins of the contact-normal histogram over the polar angle θ ∈ [0, π/2] from z.
pub const HISTOGRAM_BINS: usize = 9;

/// A named quantity with its unit and meaning (the README's column tables).
#[derive(Clone, Debug)]
pub struct Quantity {
    pub name: String,
    pub unit: &'static str,
    pub meaning: String,
}

fn q(name: &str, unit: &'static str, meaning: &str) -> Quantity {
    Quantity {
        name: name.into(),
        unit,
        meaning: meaning.into(),
    }
}

/// The major compression direction of a row's stress (most negative principal stress).
fn loading(t: &Tensors) -> Vector3<f64> {
    t.principal_directions.column(2).into_owned()
}

/// The anisotropy tensor `15/2 (F/tr F − I/3)` of a (strong or weak) fabric, the
/// Ouadfel–Rothenburg form of its normalised contact-normal fabric.
fn normalised(f: &Matrix3<f64>) -> Matrix3<f64> {
    let tr = f.trace();
    if tr > 0.0 {
        deviator(f) * (7.5 / tr)
    } else {
        Matrix3::zeros()
    }
}

/// A row quantity: name, unit, meaning, and how a row's tensors give it.
type RowQuantity = (
    &'static str,
    &'static str,
    &'static str,
    fn(&Tensors) -> f64,
);

/// The row quantities of the series, in order (strains are added from the path).
const ROW_SERIES: [RowQuantity; 13] = [
    ("stress_ratio", "1", "q/p", |t| t.stress_ratio),
    (
        "p",
        "stress",
        "mean stress −tr σ/3, compression positive",
        |t| t.p,
    ),
    ("q", "stress", "deviatoric stress sqrt(3/2 s:s)", |t| t.q),
    ("phi", "1", "volume fraction", |t| t.volume_fraction),
    (
        "coordination",
        "1",
        "contacts per particle 2 N_c/N, with rattlers",
        |t| t.coordination,
    ),
    (
        "coordination_corrected",
        "1",
        "contacts per particle without rattlers (the coarse graining's rattler rule)",
        |t| t.coordination_corrected,
    ),
    (
        "fabric_anisotropy",
        "1",
        "signed sqrt(3/2 F':F') of Luding's fabric (not normalised: tr F = φ C)",
        |t| t.anisotropy,
    ),
    (
        "contact_anisotropy",
        "1",
        "a_c of the contact normals",
        |t| signed_deviator(&t.anisotropies.contact, &loading(t)),
    ),
    ("branch_anisotropy", "1", "a_l of the branch lengths", |t| {
        signed_deviator(&t.anisotropies.branch, &loading(t))
    }),
    (
        "normal_force_anisotropy",
        "1",
        "a_n of the normal forces",
        |t| signed_deviator(&t.anisotropies.normal_force, &loading(t)),
    ),
    (
        "tangential_force_anisotropy",
        "1",
        "a_t of the tangential forces",
        |t| signed_deviator(&t.anisotropies.tangential_force, &loading(t)),
    ),
    (
        "strong_anisotropy",
        "1",
        "a_c of the strong network (f_n above the mean)",
        |t| signed_deviator(&normalised(&t.fabric_strong), &loading(t)),
    ),
    (
        "weak_anisotropy",
        "1",
        "a_c of the weak network (f_n below the mean)",
        |t| signed_deviator(&normalised(&t.fabric_weak), &loading(t)),
    ),
];

/// Index of a series in [`series`] (and of its residual in [`summary`]).
pub const STRESS_RATIO: usize = 0;
pub const PHI: usize = 3;
pub const COORDINATION: usize = 4;
pub const COORDINATION_CORRECTED: usize = 5;
pub const CONTACT_ANISOTROPY: usize = 7;

/// The series along a path: the row quantities, then the strains.
pub fn series() -> Vec<Quantity> {
    let mut s: Vec<Quantity> = ROW_SERIES.iter().map(|(n, u, m, _)| q(n, u, m)).collect();
    s.push(q(
        "volumetric_strain",
        "1",
        "−tr Δε from the prepared state (compression positive)",
    ));
    s.push(q(
        "deviatoric_strain",
        "1",
        "sqrt(2/3 e:e) of Δε from the prepared state",
    ));
    s
}

/// The summary numbers of one path (`compare.csv`, as mean and standard error).
pub fn summary() -> Vec<Quantity> {
    let mut s = vec![
        q("peak_stress_ratio", "1", "largest q/p along the path"),
        q("strain_at_peak", "1", "driving strain at the peak of q/p"),
        q("contact_anisotropy_at_peak", "1", "a_c at the peak of q/p"),
    ];
    for (n, u, m, _) in ROW_SERIES {
        s.push(Quantity {
            name: format!("residual_{n}"),
            unit: u,
            meaning: format!("{m}, mean over the last fifth of the driving strain"),
        });
    }
    s.push(q(
        "tensile_strength",
        "stress",
        "largest tension along a tension path (isotropic unloading: max −p; oedometric \
         unloading: max σ_zz); NaN on a path that is not one",
    ));
    s.push(q(
        "dilatancy",
        "1",
        "largest −Δε_v/Δε_q over windows of a tenth of the path (positive: dilation)",
    ));
    s
}

/// One run's series: per quantity of [`series`], one value per row; and the driving
/// strain of each row.
pub fn run_series(stage: &Stage, rows: &[Row]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let c = curves(stage, rows);
    let mut out: Vec<Vec<f64>> = ROW_SERIES
        .iter()
        .map(|(_, _, _, f)| rows.iter().map(|r| f(&r.tensors)).collect())
        .collect();
    out.push(c.volumetric);
    out.push(c.deviatoric);
    (c.drive, out)
}

/// One run's summary numbers, in the order of [`summary`].
pub fn run_summary(stage: &Stage, rows: &[Row]) -> Vec<f64> {
    let (drive, s) = run_series(stage, rows);
    let n = rows.len();
    let end = drive.last().copied().unwrap_or(0.0);
    // The residual: the last fifth of the driving strain (as `grainlaw table`).
    let tail: Vec<usize> = (0..n).filter(|&i| drive[i] >= 0.8 * end).collect();
    let mean = |ys: &[f64]| tail.iter().map(|&i| ys[i]).sum::<f64>() / tail.len() as f64;
    let qp = &s[STRESS_RATIO];
    let peak = (0..n).max_by(|&a, &b| qp[a].total_cmp(&qp[b])).unwrap_or(0);
    let mut out = vec![qp[peak], drive[peak], s[CONTACT_ANISOTROPY][peak]];
    out.extend(s[..ROW_SERIES.len()].iter().map(|ys| mean(ys)));
    let tension = match (stage.path, stage.direction) {
        (LoadPath::Isotropic, Direction::Unloading) => rows
            .iter()
            .map(|r| -r.tensors.p)
            .fold(f64::NEG_INFINITY, f64::max),
        (LoadPath::Oedometric, Direction::Unloading) => rows
            .iter()
            .map(|r| r.tensors.stress[(2, 2)])
            .fold(f64::NEG_INFINITY, f64::max),
        _ => f64::NAN,
    };
    out.push(tension);
    let (vol, dev) = (&s[s.len() - 2], &s[s.len() - 1]);
    let w = (n / 10).max(3);
    let dilatancy = (0..n.saturating_sub(w))
        .filter_map(|i| {
            let dq = dev[i + w] - dev[i];
            (dq > 0.0).then(|| -(vol[i + w] - vol[i]) / dq)
        })
        .fold(f64::NAN, f64::max);
    out.push(dilatancy);
    out
}

/// Mean and standard error `s/sqrt(n)` (s the sample standard deviation) of the finite
/// values; NaN for both when none is finite, and a NaN error for a single value.
pub fn mean_sem(xs: &[f64]) -> (f64, f64) {
    let v: Vec<f64> = xs.iter().copied().filter(|x| x.is_finite()).collect();
    let n = v.len() as f64;
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let m = v.iter().sum::<f64>() / n;
    if v.len() < 2 {
        return (m, f64::NAN);
    }
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

/// Contact-normal density over the polar angle θ from z (n and −n alike), in bins of
/// equal solid angle (uniform in |cos θ|, so that each bin expects as many contacts
/// when isotropic), divided by that solid-angle fraction: 1 everywhere when isotropic.
pub fn normal_histogram(s: &Snapshot) -> [f64; HISTOGRAM_BINS] {
    let mut counts = [0.0; HISTOGRAM_BINS];
    let mut total = 0.0;
    for c in &s.contacts {
        let l = c.branch.norm();
        if l <= 0.0 {
            continue;
        }
        let cos = (c.branch.z / l).abs().min(1.0);
        let k = (((1.0 - cos) * HISTOGRAM_BINS as f64) as usize).min(HISTOGRAM_BINS - 1);
        counts[k] += 1.0;
        total += 1.0;
    }
    if total > 0.0 {
        for c in counts.iter_mut() {
            *c *= HISTOGRAM_BINS as f64 / total;
        }
    }
    counts
}

/// The polar angle of the centre of histogram bin `b` (by solid angle).
pub fn bin_angle(b: usize) -> f64 {
    (1.0 - (b as f64 + 0.5) / HISTOGRAM_BINS as f64).acos()
}

/// The second-order contact-normal density at polar angle θ from z of a tensor whose zz
/// component is `a_zz`, averaged over the azimuth: `1 + a_zz (3 cos²θ − 1)/2` (the
/// Ouadfel–Rothenburg form `1 + a:n⊗n` of a traceless a).
pub fn second_order_density(a_zz: f64, theta: f64) -> f64 {
    1.0 + 0.5 * a_zz * (3.0 * theta.cos().powi(2) - 1.0)
}

/// Mean ± standard error over the seeds of one variant on one path.
#[derive(Clone, Debug)]
pub struct Stat {
    pub mean: f64,
    pub sem: f64,
}

fn stat(xs: &[f64]) -> Stat {
    let (mean, sem) = mean_sem(xs);
    Stat { mean, sem }
}

/// One variant on one path, over its seeds.
pub struct VariantPath {
    /// Per quantity of [`summary`].
    pub summary: Vec<Stat>,
    /// Per seed, per quantity of [`summary`] (summary.json).
    pub per_seed: Vec<Vec<f64>>,
    /// Per quantity of [`series`], per point of the path's grid.
    pub curves: Vec<Vec<Stat>>,
    /// Seeds whose path reached each grid point.
    pub reached: Vec<usize>,
    /// a_zz of the contact-normal anisotropy at the peak of q/p and at the end.
    pub peak_azz: Stat,
    pub end_azz: Stat,
    /// Measured contact-normal density at the end, per bin.
    pub end_histogram: Vec<Stat>,
}

/// Everything the runs of a compare file measure, per path then per variant.
pub struct Analysis {
    /// Per path: its common strain axis.
    pub grids: Vec<Vec<f64>>,
    pub paths: Vec<Vec<VariantPath>>,
}

/// The common strain axis of a path: 0 to its strain end.
pub fn grid(stage: &Stage) -> Vec<f64> {
    let end = stage.strain.unwrap_or(0.0);
    (0..GRID)
        .map(|i| end * i as f64 / (GRID - 1) as f64)
        .collect()
}

pub fn analyse(file: &CompareFile, runs: &[Run]) -> Analysis {
    let grids: Vec<Vec<f64>> = file.paths.iter().map(grid).collect();
    let nseries = series().len();
    let paths = file
        .paths
        .iter()
        .enumerate()
        .map(|(p, stage)| {
            (0..file.variants.len())
                .map(|v| {
                    let mine: Vec<&Run> = runs
                        .iter()
                        .filter(|r| r.variant == v && r.path == p)
                        .collect();
                    let per_seed: Vec<Vec<f64>> =
                        mine.iter().map(|r| run_summary(stage, &r.rows)).collect();
                    let summary = (0..summary().len())
                        .map(|k| stat(&per_seed.iter().map(|s| s[k]).collect::<Vec<_>>()))
                        .collect();
                    // Per seed, per series, on the grid.
                    let on_grid: Vec<Vec<Vec<f64>>> = mine
                        .iter()
                        .map(|r| {
                            let (drive, s) = run_series(stage, &r.rows);
                            s.iter()
                                .map(|ys| {
                                    grids[p]
                                        .iter()
                                        .map(|&x| interpolate(&drive, ys, x))
                                        .collect()
                                })
                                .collect()
                        })
                        .collect();
                    let curves = (0..nseries)
                        .map(|k| {
                            (0..GRID)
                                .map(|i| stat(&on_grid.iter().map(|s| s[k][i]).collect::<Vec<_>>()))
                                .collect()
                        })
                        .collect();
                    let reached = (0..GRID)
                        .map(|i| on_grid.iter().filter(|s| s[0][i].is_finite()).count())
                        .collect();
                    let azz = |at_peak: bool| -> Stat {
                        stat(
                            &mine
                                .iter()
                                .map(|r| {
                                    let row = if at_peak {
                                        r.rows.iter().max_by(|a, b| {
                                            a.tensors
                                                .stress_ratio
                                                .total_cmp(&b.tensors.stress_ratio)
                                        })
                                    } else {
                                        r.rows.last()
                                    };
                                    row.map_or(f64::NAN, |x| x.tensors.anisotropies.contact[(2, 2)])
                                })
                                .collect::<Vec<_>>(),
                        )
                    };
                    let end_histogram = (0..HISTOGRAM_BINS)
                        .map(|b| stat(&mine.iter().map(|r| r.end_histogram[b]).collect::<Vec<_>>()))
                        .collect();
                    VariantPath {
                        summary,
                        per_seed,
                        curves,
                        reached,
                        peak_azz: azz(true),
                        end_azz: azz(false),
                        end_histogram,
                    }
                })
                .collect()
        })
        .collect();
    Analysis { grids, paths }
}
