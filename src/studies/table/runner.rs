//! Running a sweep: the states prepared one from the other, then every probe and path
//! of every state in parallel, one RVE per rayon task.

use super::sweep::{StateSpec, SweepScene};
use crate::driver::experiment::{Experiment, Row};
use crate::driver::probe::{probe, Tangent};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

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

impl SweepRunner<'_> {
    fn run(self) -> Result<Vec<StateResult>, String> {
        // The states are prepared one from the other (see `SweepScene::states`), so
        // that p(φ) and C*(φ) are those of one packing on one branch.
        let mut prepared: Vec<Experiment> = Vec::new();
        let mut chain: Vec<StateSpec> = Vec::new();
        for &spec in &self.states {
            let scene = self.sweep.scene(spec);
            // The loose states start from the gas again: a dense packing prepared again
            // with friction stays dense.
            let fresh_loose = matches!(spec, StateSpec::LoosePressure(_))
                && !matches!(chain.last(), Some(StateSpec::LoosePressure(_)));
            chain.push(spec);
            let mut exp = match prepared.last().filter(|_| !fresh_loose) {
                Some(prev) => {
                    let mut e = prev.clone();
                    e.scene = scene;
                    e.rows.clear();
                    e.stages.clear();
                    e
                }
                None => Experiment::new(&scene, self.stop.clone())?,
            };
            exp.prepare(&mut |_, _, _| {})
                .map_err(|e| format!("state {}: {e}", spec.label()))?;
            self.bar.inc(1);
            prepared.push(exp);
        }
        let probe_spec = self.sweep.sweep.probe.as_ref();
        let ranges = self.sweep.stage_ranges();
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
                        ranges
                            .par_iter()
                            .map(|stages| {
                                let mut e = exp.clone();
                                for k in stages.clone() {
                                    e.run_stage(k, &mut |_, _, _| {})?;
                                }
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
    let stop = crate::cli::run::stop_flag();
    let runner = SweepRunner {
        sweep,
        states,
        bar: &bar,
        stop: stop.clone(),
    };
    let result = pool.install(|| runner.run());
    bar.finish_and_clear();
    if stop.load(Ordering::Relaxed) {
        return Err("interrupted: no table written".into());
    }
    result
}
