//! `grainlaw table SWEEP.toml --out DIR`: RVEs prepared at a list of states, probed and
//! taken along load paths (one RVE per rayon task), then fitted and tabulated for
//! continuum codes: `table.csv`, `paths/*.csv`, `table.nc`, `params.json`, `report.png`.
//!
//! A sweep file is a scene without `[[stage]]` plus a `[sweep]` table:
//! ```toml
//! [sweep]
//! pressures = [50, 100, 200, 400]   # and/or volume_fractions = [...]
//! [sweep.probe]                     # tangent by probing (ProbeSpec's fields)
//! [[sweep.path]]                    # any number of stages, each run from each state
//! name = "triaxial"
//! path = "triaxial"
//! ```

use crate::control::{stage_control, SLOTS};
use crate::element::{with_law, Experiment, Friction, LawVisitor, Row};
use crate::fit::{fit, Fit, Model};
use crate::output::{atomically, Table};
use crate::probe::{probe, Moduli, ProbeSpec, Tangent};
use crate::scene::{invalid, Path as LoadPath, Scene, Stage};
use crate::{plot, series};
use grainlaw_cg::invariants::{deviator, sym};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

#[derive(clap::Args, Debug)]
pub struct TableArgs {
    /// Sweep file (TOML): a scene without stages, and a [sweep] table.
    pub sweep: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Threads (default: the scene's `threads`; 0 = all cores). One RVE per thread.
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// The `[sweep]` table.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Sweep {
    /// States prepared by isotropic compression to these pressures …
    #[serde(default)]
    pub pressures: Vec<f64>,
    /// … and/or to these volume fractions.
    #[serde(default)]
    pub volume_fractions: Vec<f64>,
    /// Probe the tangent at every state.
    #[serde(default)]
    pub probe: Option<ProbeSpec>,
    /// Load paths, each run from every state on its own copy.
    #[serde(default, rename = "path")]
    pub paths: Vec<Stage>,
}

/// A parsed sweep: the material scene and the sweep.
pub struct SweepScene {
    pub base: Scene,
    pub sweep: Sweep,
    pub text: String,
}

/// One prepared state: by pressure or by volume fraction.
#[derive(Clone, Copy, Debug)]
pub enum StateSpec {
    Pressure(f64),
    VolumeFraction(f64),
}

impl StateSpec {
    fn label(&self) -> String {
        match self {
            StateSpec::Pressure(p) => format!("p{p}"),
            StateSpec::VolumeFraction(f) => format!("phi{f}"),
        }
    }
}

impl SweepScene {
    pub fn from_toml(text: &str) -> Result<SweepScene, String> {
        let mut table: toml::Table = text.parse().map_err(|e| format!("sweep file: {e}"))?;
        let sweep = table
            .remove("sweep")
            .ok_or("sweep file: no [sweep] table (pressures, volume_fractions, probe, path)")?;
        if table.contains_key("stage") {
            return Err("sweep file: [[stage]] is not used in a sweep; \
                        the load paths go under [[sweep.path]]"
                .into());
        }
        let sweep: Sweep = sweep
            .try_into()
            .map_err(|e| format!("sweep file, [sweep]: {e}"))?;
        let base: Scene = toml::Value::Table(table)
            .try_into()
            .map_err(|e| format!("sweep file: {e}"))?;
        let s = SweepScene {
            base,
            sweep,
            text: text.to_string(),
        };
        s.validate()?;
        Ok(s)
    }

    /// The states in the order they are prepared, each from the one before: the
    /// pressures descending (compressed to the highest, then unloaded step by step: the
    /// unloading branch of a frictionless packing is reversible, while the first
    /// loading from the gas still compacts it, which scatters φ at a given p by up to
    /// 1e-2 between protocols), then the volume fractions ascending (compression).
    pub fn states(&self) -> Vec<StateSpec> {
        let mut p = self.sweep.pressures.clone();
        let mut f = self.sweep.volume_fractions.clone();
        p.sort_by(|a, b| b.total_cmp(a));
        f.sort_by(f64::total_cmp);
        let p = p.into_iter().map(StateSpec::Pressure);
        p.chain(f.into_iter().map(StateSpec::VolumeFraction))
            .collect()
    }

    /// The scene of one state: the material, its preparation target and the paths.
    pub fn scene(&self, state: StateSpec) -> Scene {
        let mut s = self.base.clone();
        match state {
            StateSpec::Pressure(p) => {
                s.preparation.pressure = Some(p);
                s.preparation.volume_fraction = None;
            }
            StateSpec::VolumeFraction(f) => {
                s.preparation.pressure = None;
                s.preparation.volume_fraction = Some(f);
            }
        }
        s.stages = self.sweep.paths.clone();
        s
    }

    fn validate(&self) -> Result<(), String> {
        let states = self.states();
        if states.is_empty() {
            return Err(invalid(
                "sweep.pressures",
                "[]",
                "at least one state (sweep.pressures or sweep.volume_fractions)",
            ));
        }
        if self.sweep.probe.is_none() && self.sweep.paths.is_empty() {
            return Err(invalid(
                "sweep",
                "no probe and no path",
                "a [sweep.probe] table and/or [[sweep.path]] stages",
            ));
        }
        if let Some(p) = &self.sweep.probe {
            p.validate("sweep.probe")?;
        }
        let mut names: Vec<String> = self.sweep.paths.iter().map(path_name).collect();
        names.sort();
        names.dedup();
        if names.len() != self.sweep.paths.len() {
            return Err(invalid(
                "sweep.path.name",
                "repeated",
                "a distinct name for each path",
            ));
        }
        for s in states {
            self.scene(s)
                .validate()
                .map_err(|e| format!("state {}: {e}", s.label()))?;
        }
        Ok(())
    }
}

fn path_name(stage: &Stage) -> String {
    if stage.name.is_empty() {
        format!("{:?}", stage.path).to_lowercase()
    } else {
        stage
            .name
            .chars()
            .map(|c| if c.is_alphanumeric() { c } else { '_' })
            .collect()
    }
}

/// What one state produced.
pub struct StateResult {
    pub spec: StateSpec,
    pub prepared: Row,
    pub tangent: Option<Tangent>,
    /// Per path: the rows (the prepared row first).
    pub paths: Vec<Vec<Row>>,
    pub warnings: Vec<String>,
}

struct SweepRunner<'a> {
    sweep: &'a SweepScene,
    states: Vec<StateSpec>,
    bar: &'a ProgressBar,
    stop: Arc<AtomicBool>,
}

impl LawVisitor for SweepRunner<'_> {
    type Output = Result<Vec<StateResult>, String>;

    fn visit<L: Friction>(self, law: L) -> Self::Output {
        // The states are prepared one from the other (see `SweepScene::states`), so
        // that p(φ) and C*(φ) are those of one packing on one branch.
        let mut prepared: Vec<Experiment<L>> = Vec::new();
        for &spec in &self.states {
            let scene = self.sweep.scene(spec);
            let mut exp = match prepared.last() {
                Some(prev) => {
                    let mut e = prev.clone();
                    e.scene = scene;
                    e.rows.clear();
                    e.stages.clear();
                    e
                }
                None => Experiment::new(&scene, law.clone(), self.stop.clone())?,
            };
            exp.prepare(&mut |_, _, _| {})
                .map_err(|e| format!("state {}: {e}", spec.label()))?;
            self.bar.inc(1);
            prepared.push(exp);
        }
        let probe_spec = self.sweep.sweep.probe.as_ref();
        let n = self.sweep.sweep.paths.len();
        let bar = self.bar;
        prepared
            .par_iter()
            .zip(self.states.par_iter())
            .map(|(exp, &spec)| {
                let (tangent, paths) = rayon::join(
                    || {
                        let t = probe_spec.map(|p| probe(exp, p)).transpose();
                        bar.inc(1);
                        t
                    },
                    || {
                        (0..n)
                            .into_par_iter()
                            .map(|k| {
                                let mut e = exp.clone();
                                e.run_stage(k, &mut |_, _, _| {})?;
                                bar.inc(1);
                                Ok((e.rows, e.warnings))
                            })
                            .collect::<Result<Vec<_>, String>>()
                    },
                );
                let label = |e: String| format!("state {}: {e}", spec.label());
                let mut warnings = exp.warnings.clone();
                let mut rows = Vec::new();
                for (r, w) in paths.map_err(label)? {
                    rows.push(r);
                    warnings.extend(w.into_iter().filter(|x| !exp.warnings.contains(x)));
                }
                Ok(StateResult {
                    spec,
                    prepared: exp.rows[0].clone(),
                    tangent: tangent.map_err(label)?,
                    paths: rows,
                    warnings,
                })
            })
            .collect::<Result<Vec<StateResult>, String>>()
            .map(|mut r| {
                // Reported in ascending order of p.
                r.sort_by(|a, b| a.prepared.tensors.p.total_cmp(&b.prepared.tensors.p));
                r
            })
    }
}

/// Runs every state of the sweep: the preparations in sequence, then the probes and
/// paths of all states in parallel (one RVE per rayon task).
pub fn run_sweep(
    sweep: &SweepScene,
    threads: Option<usize>,
    quiet: bool,
) -> Result<Vec<StateResult>, String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(sweep.base.threads))
        .build()
        .map_err(|e| e.to_string())?;
    let states = sweep.states();
    let per_state = 1 + sweep.sweep.probe.is_some() as u64 + sweep.sweep.paths.len() as u64;
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(per_state * states.len() as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "sweep [{bar:30}] {pos}/{len} runs (preparations, probes, paths)  ETA {eta}",
        )
        .map_err(|e| e.to_string())?
        .progress_chars("=> "),
    );
    let stop = crate::run::stop_flag();
    let scene = sweep.scene(states[0]);
    let result = pool.install(|| {
        with_law(
            &scene,
            SweepRunner {
                sweep,
                states,
                bar: &bar,
                stop: stop.clone(),
            },
        )
    });
    bar.finish_and_clear();
    if stop.load(Ordering::Relaxed) {
        return Err("interrupted: no table written".into());
    }
    result
}

/// Summary of one path from one state.
#[derive(Clone, Debug, Serialize)]
pub struct PathSummary {
    pub path: String,
    pub state: String,
    pub peak_stress_ratio: f64,
    pub deviatoric_strain_at_peak: f64,
    /// Mean over the last fifth of the driving strain.
    pub residual_stress_ratio: f64,
    pub residual_phi: f64,
    pub residual_p: f64,
    /// Triaxial compression: `asin(3M/(6+M))` of the peak and residual M = q/p.
    pub peak_friction_angle_deg: Option<f64>,
    pub residual_friction_angle_deg: Option<f64>,
    /// Triaxial compression: largest `asin(−dε_v/(2 dε_1 − dε_v))` over windows of
    /// a tenth of the path (compression positive; positive: dilation).
    pub dilatancy_angle_deg: Option<f64>,
    /// Exponential saturation of q/p and of the signed fabric anisotropy with the
    /// deviatoric strain.
    pub stress_ratio_fit: Option<Fit>,
    pub anisotropy_fit: Option<Fit>,
}

/// Per-row curves of a path, strains from the prepared state.
struct Curves {
    drive: Vec<f64>,
    deviatoric: Vec<f64>,
    volumetric: Vec<f64>,
}

fn curves(stage: &Stage, rows: &[Row]) -> Curves {
    let start = rows[0].strain;
    // Only the driving slot is used, which does not depend on the rate's scale.
    let control = stage_control(stage, stage.rate, &rows[0].tensors.stress, 1.0);
    let mut c = Curves {
        drive: vec![],
        deviatoric: vec![],
        volumetric: vec![],
    };
    for r in rows {
        let e = sym(&(r.strain - start));
        let d = deviator(&e);
        c.deviatoric
            .push((2.0 / 3.0 * d.component_mul(&d).sum()).sqrt());
        c.volumetric.push(-e.trace());
        c.drive.push(match control.drive {
            Some(k) => e[SLOTS[k]].abs(),
            None => *c.deviatoric.last().unwrap(),
        });
    }
    c
}

fn friction_angle(m: f64) -> f64 {
    (3.0 * m / (6.0 + m)).clamp(-1.0, 1.0).asin().to_degrees()
}

fn summarise(stage: &Stage, state: &str, rows: &[Row]) -> PathSummary {
    let c = curves(stage, rows);
    let qp: Vec<f64> = rows.iter().map(|r| r.tensors.stress_ratio).collect();
    let end = *c.drive.last().unwrap_or(&0.0);
    let tail: Vec<usize> = (0..rows.len())
        .filter(|&i| c.drive[i] >= 0.8 * end)
        .collect();
    let mean =
        |f: &dyn Fn(usize) -> f64| tail.iter().map(|&i| f(i)).sum::<f64>() / tail.len() as f64;
    let peak = (0..qp.len())
        .max_by(|&a, &b| qp[a].total_cmp(&qp[b]))
        .unwrap_or(0);
    let residual = mean(&|i| qp[i]);
    let compression =
        stage.path == LoadPath::Triaxial && stage.direction == crate::scene::Direction::Loading;
    let dilatancy = compression.then(|| {
        // ε_1 = driving (axial) compression, ε_v compression positive.
        let w = (rows.len() / 10).max(3);
        (0..rows.len().saturating_sub(w))
            .map(|i| {
                let d1 = c.drive[i + w] - c.drive[i];
                let dv = c.volumetric[i + w] - c.volumetric[i];
                (-dv / (2.0 * d1 - dv)).clamp(-1.0, 1.0).asin().to_degrees()
            })
            .fold(f64::NEG_INFINITY, f64::max)
    });
    let saturation = |ys: Vec<f64>| {
        let xs = c.deviatoric[1..].to_vec();
        (xs.len() >= 4)
            .then(|| fit(Model::Saturation, &xs, &ys[1..], None).ok())
            .flatten()
    };
    PathSummary {
        path: path_name(stage),
        state: state.to_string(),
        peak_stress_ratio: qp[peak],
        deviatoric_strain_at_peak: c.deviatoric[peak],
        residual_stress_ratio: residual,
        residual_phi: mean(&|i| rows[i].tensors.volume_fraction),
        residual_p: mean(&|i| rows[i].tensors.p),
        peak_friction_angle_deg: compression.then(|| friction_angle(qp[peak])),
        residual_friction_angle_deg: compression.then(|| friction_angle(residual)),
        dilatancy_angle_deg: dilatancy,
        stress_ratio_fit: saturation(qp.clone()),
        anisotropy_fit: saturation(rows.iter().map(|r| r.tensors.anisotropy).collect()),
    }
}

/// `params.json`.
#[derive(Serialize)]
struct Params<'a> {
    grainlaw_version: &'static str,
    /// The sweep file as run.
    sweep: &'a str,
    /// Isotropic relations over the prepared states: p(φ), C*(φ).
    pressure_fit: Option<Fit>,
    coordination_fit: Option<Fit>,
    /// Power laws of the probed elastic moduli with p: K = a p^n, G = a p^n.
    bulk_modulus_fit: Option<Fit>,
    shear_modulus_fit: Option<Fit>,
    /// Critical state from the residual of the triaxial compressions: M = q/p (mean
    /// and its standard error), its friction angle, and φ_cs = a + b ln p.
    critical_stress_ratio: Option<(f64, f64)>,
    critical_friction_angle_deg: Option<f64>,
    critical_state_line: Option<Fit>,
    paths: Vec<PathSummary>,
    warnings: Vec<String>,
}

fn maybe_fit(model: Model, xs: &[f64], ys: &[f64]) -> Option<Fit> {
    (xs.len() > model.names().len())
        .then(|| fit(model, xs, ys, None).ok())
        .flatten()
}

/// Runs the sweep and writes the outputs.
pub fn run(args: &TableArgs) -> Result<(), String> {
    let text = std::fs::read_to_string(&args.sweep)
        .map_err(|e| format!("{}: {e}", args.sweep.display()))?;
    let sweep =
        SweepScene::from_toml(&text).map_err(|e| format!("{}: {e}", args.sweep.display()))?;
    let started = std::time::Instant::now();
    let results = run_sweep(&sweep, args.threads, args.quiet)?;
    write(&sweep, &results, &args.out)?;
    println!(
        "grainlaw table: {} states, {} paths each, {:.1} s → {}",
        results.len(),
        sweep.sweep.paths.len(),
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    for r in &results {
        for w in &r.warnings {
            eprintln!("warning: state {}: {w}", r.spec.label());
        }
    }
    Ok(())
}

/// The columns of `table.csv` (name, unit, meaning, value per state).
type StateColumn = (String, &'static str, String, Vec<f64>);

fn state_columns(results: &[StateResult], summaries: &[Vec<PathSummary>]) -> Vec<StateColumn> {
    let mut cols: Vec<StateColumn> = vec![(
        "state".into(),
        "1",
        "row index (ascending p)".into(),
        (0..results.len()).map(|k| k as f64).collect(),
    )];
    let mut add =
        |name: &str, unit: &'static str, meaning: &str, f: &dyn Fn(&StateResult) -> f64| {
            cols.push((
                name.into(),
                unit,
                meaning.into(),
                results.iter().map(f).collect(),
            ));
        };
    add(
        "target_pressure",
        "stress",
        "preparation target p (NaN: by φ)",
        &|r| match r.spec {
            StateSpec::Pressure(p) => p,
            _ => f64::NAN,
        },
    );
    add(
        "target_phi",
        "1",
        "preparation target φ (NaN: by p)",
        &|r| match r.spec {
            StateSpec::VolumeFraction(f) => f,
            _ => f64::NAN,
        },
    );
    add(
        "p",
        "stress",
        "mean stress −tr σ/3 of the prepared state",
        &|r| r.prepared.tensors.p,
    );
    add("q", "stress", "deviatoric stress sqrt(3/2 s:s)", &|r| {
        r.prepared.tensors.q
    });
    add("phi", "1", "volume fraction", &|r| {
        r.prepared.tensors.volume_fraction
    });
    add("coordination", "1", "2 N_c / N", &|r| {
        r.prepared.tensors.coordination
    });
    add("coordination_corrected", "1", "C* without rattlers", &|r| {
        r.prepared.tensors.coordination_corrected
    });
    add(
        "anisotropy",
        "1",
        "signed deviatoric fabric sqrt(3/2 F':F')",
        &|r| r.prepared.tensors.anisotropy,
    );
    for (k, n) in ["xx", "yy", "zz", "yz", "xz", "xy"].iter().enumerate() {
        let (i, j) = SLOTS[k];
        add(
            &format!("stress_{n}"),
            "stress",
            "Cauchy stress (tension positive)",
            &move |r| r.prepared.tensors.stress[(i, j)],
        );
    }
    if results.iter().all(|r| r.tangent.is_some()) {
        fn t(r: &StateResult) -> &Tangent {
            r.tangent.as_ref().expect("every state was probed")
        }
        type Of = fn(&Moduli) -> f64;
        let moduli: [(&str, &'static str, &str, bool, Of); 8] = [
            (
                "bulk_modulus",
                "stress",
                "elastic K = 1ᵀD1/9 (probe, with reversal)",
                true,
                |m| m.bulk,
            ),
            (
                "shear_modulus",
                "stress",
                "elastic G = (tr D − 3K)/10",
                true,
                |m| m.shear,
            ),
            (
                "coupling",
                "1",
                "volumetric–deviatoric coupling |P_dev D m|/|D m|",
                true,
                |m| m.coupling,
            ),
            (
                "asymmetry",
                "1",
                "|D − Dᵀ|/|D| of the elastic tangent",
                true,
                |m| m.asymmetry,
            ),
            (
                "tangent_anisotropy",
                "1",
                "|D − D_iso(K,G)|/|D|",
                true,
                |m| m.anisotropy,
            ),
            (
                "min_eigenvalue",
                "stress",
                "smallest eigenvalue of sym(D)",
                true,
                |m| m.min_eigenvalue,
            ),
            (
                "loading_bulk_modulus",
                "stress",
                "K of the loading tangent",
                false,
                |m| m.bulk,
            ),
            (
                "loading_shear_modulus",
                "stress",
                "G of the loading tangent",
                false,
                |m| m.shear,
            ),
        ];
        for (name, unit, meaning, elastic, of) in moduli {
            add(name, unit, meaning, &move |r| {
                let tg = t(r);
                of(if elastic {
                    &tg.elastic_moduli
                } else {
                    &tg.loading_moduli
                })
            });
        }
        for (prefix, which) in [("D", true), ("D_loading", false)] {
            for i in 0..6 {
                for j in 0..6 {
                    add(
                        &format!("{prefix}_{}{}", i + 1, j + 1),
                        "stress",
                        "Mandel tangent dσ_i/dε_j",
                        &move |r| {
                            let tg = t(r);
                            if which {
                                tg.elastic[i][j]
                            } else {
                                tg.loading[i][j]
                            }
                        },
                    );
                }
            }
        }
    }
    for (k, s) in summaries.first().into_iter().flatten().enumerate() {
        let name = &s.path;
        let v = |f: &dyn Fn(&PathSummary) -> f64| summaries.iter().map(|x| f(&x[k])).collect();
        cols.push((
            format!("{name}_peak_stress_ratio"),
            "1",
            "peak q/p".into(),
            v(&|s| s.peak_stress_ratio),
        ));
        cols.push((
            format!("{name}_residual_stress_ratio"),
            "1",
            "q/p over the last fifth".into(),
            v(&|s| s.residual_stress_ratio),
        ));
        cols.push((
            format!("{name}_residual_phi"),
            "1",
            "φ over the last fifth".into(),
            v(&|s| s.residual_phi),
        ));
    }
    cols
}

fn write(sweep: &SweepScene, results: &[StateResult], out: &Path) -> Result<(), String> {
    let paths_dir = out.join("paths");
    std::fs::create_dir_all(&paths_dir).map_err(|e| format!("{}: {e}", paths_dir.display()))?;
    let mut summaries: Vec<Vec<PathSummary>> = Vec::new();
    let mut warnings = Vec::new();
    for r in results {
        let label = r.spec.label();
        let mut per = Vec::new();
        for (stage, rows) in sweep.sweep.paths.iter().zip(&r.paths) {
            let name = path_name(stage);
            series::table(rows).write_csv(&paths_dir.join(format!("{name}_{label}.csv")))?;
            per.push(summarise(stage, &label, rows));
        }
        summaries.push(per);
        warnings.extend(r.warnings.iter().map(|w| format!("state {label}: {w}")));
    }
    let cols = state_columns(results, &summaries);
    let mut table = Table::default();
    for (name, _, _, v) in &cols {
        table.push_f64(name, v.clone());
    }
    table.write_csv(&out.join("table.csv"))?;
    write_netcdf(sweep, results, &cols, &out.join("table.nc"))?;

    // Fits over the states.
    let col = |n: &str| cols.iter().find(|c| c.0 == n).map(|c| c.3.clone());
    let phi = col("phi").unwrap();
    let p = col("p").unwrap();
    let pressure_fit = maybe_fit(Model::JammingPressure, &phi, &p);
    let coordination_fit = maybe_fit(
        Model::Coordination,
        &phi,
        &col("coordination_corrected").unwrap(),
    );
    let bulk_modulus_fit = col("bulk_modulus").and_then(|k| maybe_fit(Model::PowerLaw, &p, &k));
    let shear_modulus_fit = col("shear_modulus").and_then(|g| maybe_fit(Model::PowerLaw, &p, &g));
    let triax: Vec<&PathSummary> = summaries
        .iter()
        .flatten()
        .filter(|s| s.residual_friction_angle_deg.is_some())
        .collect();
    let critical_stress_ratio = (!triax.is_empty()).then(|| {
        let n = triax.len() as f64;
        let m = triax.iter().map(|s| s.residual_stress_ratio).sum::<f64>() / n;
        let var = triax
            .iter()
            .map(|s| (s.residual_stress_ratio - m).powi(2))
            .sum::<f64>()
            / (n - 1.0).max(1.0);
        (m, (var / n).sqrt())
    });
    let critical_state_line = maybe_fit(
        Model::Linear,
        &triax.iter().map(|s| s.residual_p.ln()).collect::<Vec<_>>(),
        &triax.iter().map(|s| s.residual_phi).collect::<Vec<_>>(),
    );
    let params = Params {
        grainlaw_version: env!("CARGO_PKG_VERSION"),
        sweep: &sweep.text,
        critical_friction_angle_deg: critical_stress_ratio.map(|(m, _)| friction_angle(m)),
        pressure_fit,
        coordination_fit,
        bulk_modulus_fit,
        shear_modulus_fit,
        critical_stress_ratio,
        critical_state_line,
        paths: summaries.iter().flatten().cloned().collect(),
        warnings,
    };
    let json = serde_json::to_string_pretty(&params).map_err(|e| e.to_string())?;
    let path = out.join("params.json");
    atomically(&path, |tmp| {
        std::fs::write(tmp, &json).map_err(|e| e.to_string())
    })?;
    report(
        &out.join("report.png"),
        &params,
        &phi,
        &p,
        &cols,
        results,
        sweep,
    )
}

/// `table.nc`: dimension `state` for the state table and, per path, its variables on a
/// common grid of 101 driving strains (dimension `strain`), NaN past a path's end.
fn write_netcdf(
    sweep: &SweepScene,
    results: &[StateResult],
    cols: &[StateColumn],
    path: &Path,
) -> Result<(), String> {
    const GRID: usize = 101;
    atomically(path, |tmp| {
        let e = |err: netcdf::Error| format!("{}: {err}", path.display());
        let mut file = netcdf::create(tmp).map_err(e)?;
        file.add_attribute("title", "grainlaw constitutive table")
            .map_err(e)?;
        file.add_attribute("grainlaw_version", env!("CARGO_PKG_VERSION"))
            .map_err(e)?;
        file.add_attribute("sweep", sweep.text.as_str())
            .map_err(e)?;
        file.add_attribute("conventions", "stress tension positive; strain logarithmic, compression negative; Mandel order xx yy zz yz xz xy")
            .map_err(e)?;
        file.add_dimension("state", results.len()).map_err(e)?;
        file.add_dimension("strain", GRID).map_err(e)?;
        for (name, unit, meaning, values) in cols {
            let mut v = file.add_variable::<f64>(name, &["state"]).map_err(e)?;
            v.put_attribute("units", *unit).map_err(e)?;
            v.put_attribute("long_name", meaning.as_str()).map_err(e)?;
            v.put_values(values, ..).map_err(e)?;
        }
        let series_cols = series::columns();
        for (k, stage) in sweep.sweep.paths.iter().enumerate() {
            let name = path_name(stage);
            let end = stage.strain.unwrap_or(0.0);
            let grid: Vec<f64> = (0..GRID)
                .map(|i| end * i as f64 / (GRID - 1) as f64)
                .collect();
            let mut g = file
                .add_variable::<f64>(&format!("{name}_strain"), &["strain"])
                .map_err(e)?;
            g.put_attribute("units", "1").map_err(e)?;
            g.put_attribute(
                "long_name",
                "driving strain of the path from the prepared state (magnitude)",
            )
            .map_err(e)?;
            g.put_values(&grid, ..).map_err(e)?;
            let drives: Vec<Vec<f64>> = results
                .iter()
                .map(|r| curves(stage, &r.paths[k]).drive)
                .collect();
            for c in series_cols
                .iter()
                .filter(|c| c.name != "stage" && c.name != "step")
            {
                let mut data = Vec::with_capacity(results.len() * GRID);
                for (r, drive) in results.iter().zip(&drives) {
                    let ys: Vec<f64> = r.paths[k].iter().map(|row| (c.value)(row)).collect();
                    data.extend(grid.iter().map(|&x| interpolate(drive, &ys, x)));
                }
                let mut v = file
                    .add_variable::<f64>(&format!("{name}_{}", c.name), &["state", "strain"])
                    .map_err(e)?;
                v.put_attribute("units", c.unit).map_err(e)?;
                v.put_attribute("long_name", c.meaning.as_str())
                    .map_err(e)?;
                v.put_values(&data, ..).map_err(e)?;
            }
        }
        Ok(())
    })
}

/// Linear interpolation in a table whose x grows (NaN outside it).
fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    match xs.windows(2).position(|w| w[0] <= x && x <= w[1]) {
        Some(i) => {
            let (x0, x1) = (xs[i], xs[i + 1]);
            let t = if x1 > x0 { (x - x0) / (x1 - x0) } else { 0.0 };
            ys[i] + t * (ys[i + 1] - ys[i])
        }
        None if xs.first() == Some(&x) => ys[0],
        None => f64::NAN,
    }
}

fn report(
    path: &Path,
    params: &Params,
    phi: &[f64],
    p: &[f64],
    cols: &[StateColumn],
    results: &[StateResult],
    sweep: &SweepScene,
) -> Result<(), String> {
    let model_curve = |f: &Option<Fit>, xs: &[f64]| -> Vec<(f64, f64)> {
        match f {
            Some(f) => {
                let (a, b) = f.x_range;
                (0..=50)
                    .map(|i| {
                        let x = a + (b - a) * i as f64 / 50.0;
                        (x, f.model.eval(x, &f.params))
                    })
                    .collect()
            }
            None => xs.iter().map(|_| (f64::NAN, f64::NAN)).collect(),
        }
    };
    let points = |xs: &[f64], ys: &[f64]| -> Vec<(f64, f64)> {
        let mut v: Vec<(f64, f64)> = xs.iter().copied().zip(ys.iter().copied()).collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        v
    };
    let col = |n: &str| cols.iter().find(|c| c.0 == n).map(|c| c.3.clone());
    let cstar = col("coordination_corrected").unwrap();
    let mut panels = vec![
        plot::Panel {
            title: "p(φ): states and jamming fit",
            x_label: "φ",
            y_label: "p",
            curves: vec![
                ("DEM", points(phi, p)),
                ("fit", model_curve(&params.pressure_fit, phi)),
            ],
        },
        plot::Panel {
            title: "C*(φ)",
            x_label: "φ",
            y_label: "C*",
            curves: vec![
                ("DEM", points(phi, &cstar)),
                ("fit", model_curve(&params.coordination_fit, phi)),
            ],
        },
    ];
    if let (Some(k), Some(g)) = (col("bulk_modulus"), col("shear_modulus")) {
        panels.push(plot::Panel {
            title: "probed moduli",
            x_label: "p",
            y_label: "K, G",
            curves: vec![
                ("K", points(p, &k)),
                ("K fit", model_curve(&params.bulk_modulus_fit, p)),
                ("G", points(p, &g)),
                ("G fit", model_curve(&params.shear_modulus_fit, p)),
            ],
        });
    }
    let labels: Vec<(String, String)> = results
        .iter()
        .map(|r| (r.spec.label(), format!("{} fit", r.spec.label())))
        .collect();
    if let Some(stage) = sweep.sweep.paths.first() {
        let mut curves = Vec::new();
        let first_path = params.paths.iter().step_by(sweep.sweep.paths.len());
        for ((r, s), (dem, fit)) in results.iter().zip(first_path).zip(&labels) {
            let c = self::curves(stage, &r.paths[0]);
            let qp: Vec<f64> = r.paths[0].iter().map(|x| x.tensors.stress_ratio).collect();
            curves.push((dem.as_str(), points(&c.deviatoric, &qp)));
            curves.push((
                fit.as_str(),
                model_curve(&s.stress_ratio_fit, &c.deviatoric),
            ));
        }
        panels.push(plot::Panel {
            title: "q/p along the first path, each state",
            x_label: "deviatoric strain",
            y_label: "q/p",
            curves,
        });
    }
    plot::panels(path, &panels)
}
