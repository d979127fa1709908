//! Running a sweep: the states prepared one from the other, in order, and every probe
//! and path of a state, one RVE per rayon task, started as soon as the state is
//! prepared (beside the preparations of the states after it).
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
use std::sync::{Arc, Mutex};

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
        // One slot per state, filled by the task that ran its probe and paths.
        let results: Vec<Mutex<Option<Result<StateResult, Failure>>>> =
            self.states.iter().map(|_| Mutex::new(None)).collect();
        // The states are prepared one from the other (see `SweepScene::states`), so
        // that p(φ) and C*(φ) are those of one packing on one branch: a chain, run in
        // order on this thread. Each state's probe and paths are spawned as soon as it
        // is prepared, so they run beside the preparations of the states after it
        // (the tables are the same: every run is deterministic and lands in its slot).
        let prepared = rayon::scope(|scope| -> Result<(), Failure> {
            let mut last: Option<Experiment> = None;
            let mut chain: Vec<StateSpec> = Vec::new();
            // The key of a state: the hashes of the scenes of its chain (from the last
            // fresh start), so a state kept is taken only after the same states before
            // it.
            let mut lineage = String::new();
            for (index, &spec) in self.states.iter().enumerate() {
                let scene = self.sweep.scene(spec);
                // The loose states start from the gas again: a dense packing prepared
                // again with friction stays dense.
                let fresh_loose = matches!(spec, StateSpec::LoosePressure(_))
                    && !matches!(chain.last(), Some(StateSpec::LoosePressure(_)));
                chain.push(spec);
                if last.is_none() || fresh_loose {
                    lineage.clear();
                }
                lineage += &format!("{:016x} ", checkpoint::scene_hash(&scene));
                let key = checkpoint::fnv1a(&lineage);
                let file = self.file(format!("state_{}.bin", spec.label()));
                let exp = if self.store.is_some_and(|s| s.resume) && file.exists() {
                    let (saved, engine) =
                        checkpoint::read(&file, key).map_err(Failure::bad_input)?;
                    let mut exp = Experiment::new(&scene, self.stop.clone()).map_err(numerical)?;
                    exp.restore(&saved.at, saved.driver, &engine).map_err(|e| {
                        Failure::bad_input(format!("--resume: {}: {e}", file.display()))
                    })?;
                    self.taken[0].fetch_add(1, Ordering::Relaxed);
                    exp
                } else {
                    let mut exp = match last.as_ref().filter(|_| !fresh_loose) {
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
                    exp
                };
                self.bar.inc(1);
                let state = exp.clone();
                let slot = &results[index];
                scope.spawn(move |_| {
                    let result = self.probe_and_paths(&state, spec, key);
                    *slot.lock().unwrap_or_else(|e| e.into_inner()) = Some(result);
                });
                last = Some(exp);
            }
            Ok(())
        });
        prepared?;
        let mut r = results
            .into_iter()
            .map(|slot| {
                slot.into_inner()
                    .unwrap_or_else(|e| e.into_inner())
                    .expect("every prepared state's task ran")
            })
            .collect::<Result<Vec<StateResult>, Failure>>()?;
        // Reported in ascending order of p.
        r.sort_by(|a, b| a.prepared.tensors.p.total_cmp(&b.prepared.tensors.p));
        Ok(r)
    }

    /// The probe and the paths of one prepared state, in parallel.
    fn probe_and_paths(
        &self,
        exp: &Experiment,
        spec: StateSpec,
        key: u64,
    ) -> Result<StateResult, Failure> {
        let label = |e: String| Failure::numerical(format!("state {}: {e}", spec.label()));
        let (store, bar) = (self.store, self.bar);
        let (tangent, paths) = rayon::join(
            || -> Result<Option<Tangent>, Failure> {
                let Some(p) = self.sweep.sweep.probe.as_ref() else {
                    bar.inc(1);
                    return Ok(None);
                };
                let file = self.file(format!("probe_{}.bin", spec.label()));
                let t = match take(store, &file, key)? {
                    Some(t) => {
                        self.taken[1].fetch_add(1, Ordering::Relaxed);
                        t
                    }
                    None => {
                        let t = probe(exp, p).map_err(label)?;
                        if store.is_some() && !self.stop.load(Ordering::Relaxed) {
                            keep(&file, key, &t)?;
                        }
                        t
                    }
                };
                bar.inc(1);
                Ok(Some(t))
            },
            || {
                self.sweep
                    .stage_ranges()
                    .par_iter()
                    .enumerate()
                    .map(|(n, stages)| {
                        let file = self.file(format!("path_{}_{n}.bin", spec.label()));
                        let key = checkpoint::fnv1a(&format!("{key:016x} path {n}"));
                        if let Some(done) = take(store, &file, key)? {
                            self.taken[1].fetch_add(1, Ordering::Relaxed);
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
    }
}

/// Runs every state of the sweep: the preparations in sequence, each state's probe and
/// paths in parallel with them as soon as it is prepared (one RVE per rayon task).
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
