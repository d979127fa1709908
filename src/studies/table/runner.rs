//! Running a sweep: the states prepared one from the other, then every probe and path
//! of every state in parallel, one RVE per rayon task.
//!
//! With a [`SweepStore`] each prepared state (a checkpoint of its experiment), each
//! probe and each path is written to the store's folder as it finishes, atomically; a
//! resumed sweep takes them from there instead of running them again, and runs the
//! rest from the same states, so the table is the one of the sweep uninterrupted. A
//! path that was stopped in its middle is run again from its state.

use super::sweep::{StateSpec, SweepScene};
use crate::cli::failure::{Failure, Kind};
use crate::driver::checkpoint::{self, Position};
use crate::driver::experiment::{Experiment, Row, StageReport};
use crate::driver::probe::{probe, Tangent};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

/// The store's folder in a sweep's `--out`.
pub const STORE: &str = "checkpoints";

/// Where a sweep keeps what it finished, to resume after Ctrl-C, SIGTERM or SIGKILL.
#[derive(Clone, Debug)]
pub struct SweepStore {
    pub dir: PathBuf,
    /// Take the finished states, probes and paths found in `dir`.
    pub resume: bool,
}

/// A finished probe or path in the store, with the key of what it was run from.
#[derive(Serialize, Deserialize)]
struct Finished<T> {
    grainlaw_version: String,
    key: u64,
    value: T,
}

/// A probe's or a path's result from the store, if resuming and it is there; refused
/// when it was written by another version or for another sweep.
fn take<T: DeserializeOwned>(
    store: Option<&SweepStore>,
    file: &Path,
    key: u64,
) -> Result<Option<T>, Failure> {
    if !store.is_some_and(|s| s.resume) || !file.exists() {
        return Ok(None);
    }
    let bytes = std::fs::read(file).map_err(|e| Failure::io(format!("{}: {e}", file.display())))?;
    let f: Finished<T> = rmp_serde::from_slice(&bytes)
        .map_err(|e| Failure::bad_input(format!("--resume: {} is damaged: {e}", file.display())))?;
    if f.grainlaw_version != env!("CARGO_PKG_VERSION") || f.key != key {
        return Err(Failure::bad_input(format!(
            "--resume: {} was written by another grainlaw version or for another sweep \
             (or this sweep was changed since); run without --resume to start afresh",
            file.display()
        )));
    }
    Ok(Some(f.value))
}

/// Keeps a finished probe's or path's result in the store.
fn keep<T: Serialize>(file: &Path, key: u64, value: &T) -> Result<(), Failure> {
    let f = Finished {
        grainlaw_version: env!("CARGO_PKG_VERSION").to_string(),
        key,
        value,
    };
    let bytes = rmp_serde::to_vec_named(&f).map_err(|e| Failure::io(e.to_string()))?;
    checkpoint::write(file, &bytes).map_err(Failure::io)
}

/// Whether Ctrl-C or SIGTERM cut one of these stages (the preparation included).
fn cut(reports: &[StageReport]) -> bool {
    reports.iter().any(StageReport::is_interrupted)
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
    store: Option<&'a SweepStore>,
    /// What a resumed sweep took from the store: states, and probes and paths.
    taken: [AtomicUsize; 2],
}

impl SweepRunner<'_> {
    fn file(&self, name: String) -> PathBuf {
        self.store.map_or_else(PathBuf::new, |s| s.dir.join(name))
    }

    fn run(&self) -> Result<Vec<StateResult>, Failure> {
        let numerical = |e: String| Failure::numerical(e);
        // The states are prepared one from the other (see `SweepScene::states`), so
        // that p(φ) and C*(φ) are those of one packing on one branch.
        let mut prepared: Vec<Experiment> = Vec::new();
        let mut chain: Vec<StateSpec> = Vec::new();
        // The key of a state: the hashes of the scenes of its chain (from the last
        // fresh start), so a state kept is taken only after the same states before it.
        let mut keys: Vec<u64> = Vec::new();
        let mut lineage = String::new();
        for &spec in &self.states {
            let scene = self.sweep.scene(spec);
            // The loose states start from the gas again: a dense packing prepared again
            // with friction stays dense.
            let fresh_loose = matches!(spec, StateSpec::LoosePressure(_))
                && !matches!(chain.last(), Some(StateSpec::LoosePressure(_)));
            chain.push(spec);
            if prepared.is_empty() || fresh_loose {
                lineage.clear();
            }
            lineage += &format!("{:016x} ", checkpoint::scene_hash(&scene));
            let key = checkpoint::fnv1a(&lineage);
            keys.push(key);
            let file = self.file(format!("state_{}.bin", spec.label()));
            if self.store.is_some_and(|s| s.resume) && file.exists() {
                let (saved, engine) = checkpoint::read(&file, key).map_err(Failure::bad_input)?;
                let mut exp = Experiment::new(&scene, self.stop.clone()).map_err(numerical)?;
                exp.restore(&saved.at, saved.driver, &engine).map_err(|e| {
                    Failure::bad_input(format!("--resume: {}: {e}", file.display()))
                })?;
                self.taken[0].fetch_add(1, Ordering::Relaxed);
                self.bar.inc(1);
                prepared.push(exp);
                continue;
            }
            let mut exp = match prepared.last().filter(|_| !fresh_loose) {
                Some(prev) => {
                    let mut e = prev.clone();
                    e.scene = scene;
                    e.rows.clear();
                    e.stages.clear();
                    e
                }
                None => Experiment::new(&scene, self.stop.clone()).map_err(numerical)?,
            };
            exp.prepare(&mut |_, _, _| {})
                .map_err(|e| numerical(format!("state {}: {e}", spec.label())))?;
            if self.store.is_some() && !cut(&exp.stages) {
                let bytes = exp
                    .checkpoint_bytes(Position::Before(0), key)
                    .map_err(Failure::io)?;
                checkpoint::write(&file, &bytes).map_err(Failure::io)?;
            }
            self.bar.inc(1);
            prepared.push(exp);
        }
        let probe_spec = self.sweep.sweep.probe.as_ref();
        let ranges = self.sweep.stage_ranges();
        let bar = self.bar;
        let store = self.store;
        let this = self;
        prepared
            .par_iter()
            .zip(self.states.par_iter())
            .zip(keys.par_iter())
            .map(|((exp, &spec), &key)| {
                let label = |e: String| numerical(format!("state {}: {e}", spec.label()));
                let (tangent, paths) = rayon::join(
                    || -> Result<Option<Tangent>, Failure> {
                        let Some(p) = probe_spec else {
                            bar.inc(1);
                            return Ok(None);
                        };
                        let file = this.file(format!("probe_{}.bin", spec.label()));
                        let t = match take(store, &file, key)? {
                            Some(t) => {
                                this.taken[1].fetch_add(1, Ordering::Relaxed);
                                t
                            }
                            None => {
                                let t = probe(exp, p).map_err(label)?;
                                if store.is_some() && !this.stop.load(Ordering::Relaxed) {
                                    keep(&file, key, &t)?;
                                }
                                t
                            }
                        };
                        bar.inc(1);
                        Ok(Some(t))
                    },
                    || {
                        ranges
                            .par_iter()
                            .enumerate()
                            .map(|(n, stages)| {
                                let file = this.file(format!("path_{}_{n}.bin", spec.label()));
                                let key = checkpoint::fnv1a(&format!("{key:016x} path {n}"));
                                if let Some(done) = take(store, &file, key)? {
                                    this.taken[1].fetch_add(1, Ordering::Relaxed);
                                    bar.inc(1);
                                    return Ok(done);
                                }
                                let mut e = exp.clone();
                                for k in stages.clone() {
                                    e.run_stage(k, &mut |_, _, _| {}).map_err(label)?;
                                }
                                let done = (e.rows, e.warnings);
                                if store.is_some() && !cut(&e.stages) {
                                    keep(&file, key, &done)?;
                                }
                                bar.inc(1);
                                Ok(done)
                            })
                            .collect::<Result<Vec<_>, Failure>>()
                    },
                );
                let mut warnings = exp.warnings.clone();
                let mut rows = Vec::new();
                for (r, w) in paths? {
                    rows.push(r);
                    warnings.extend(w.into_iter().filter(|x| !exp.warnings.contains(x)));
                }
                Ok(StateResult {
                    spec,
                    prepared: exp.rows[0].clone(),
                    tangent: tangent?,
                    paths: rows,
                    warnings,
                })
            })
            .collect::<Result<Vec<StateResult>, Failure>>()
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
    run_sweep_in(sweep, threads, quiet, None).map_err(|f| f.message)
}

/// [`run_sweep`], keeping what finishes in `store` (and taking what it kept, when
/// resuming). Refused with [`Kind::BadInput`] when a kept result is of another sweep.
pub fn run_sweep_in(
    sweep: &SweepScene,
    threads: Option<usize>,
    quiet: bool,
    store: Option<&SweepStore>,
) -> Result<Vec<StateResult>, Failure> {
    if let Some(s) = store {
        std::fs::create_dir_all(&s.dir)
            .map_err(|e| Failure::io(format!("{}: {e}", s.dir.display())))?;
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(sweep.base.threads))
        .build()
        .map_err(|e| Failure::io(e.to_string()))?;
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
        .map_err(|e| Failure::io(e.to_string()))?
        .progress_chars("=> "),
    );
    let stop = crate::cli::run::stop_flag();
    let runner = SweepRunner {
        sweep,
        states,
        bar: &bar,
        stop: stop.clone(),
        store,
        taken: Default::default(),
    };
    let result = pool.install(|| runner.run());
    bar.finish_and_clear();
    if let Some(s) = store.filter(|s| s.resume) {
        let n = runner.states.len();
        let [states, runs] = runner.taken.each_ref().map(|t| t.load(Ordering::Relaxed));
        eprintln!(
            "note: resumed: {states} of {n} prepared states and {runs} of {} probes and \
             paths taken from {}",
            n * (per_state as usize - 1),
            s.dir.display()
        );
    }
    if stop.load(Ordering::Relaxed) {
        return Err(Failure::new(
            Kind::Interrupted,
            "interrupted: no table written",
        ));
    }
    result
}
