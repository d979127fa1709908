//! Running a sweep by its [`Plan`]: the preparation chains side by side, each state
//! prepared from the one before it, and every probe and path of a state, one RVE per
//! rayon task, started as soon as the state is prepared; or one task of the plan alone
//! (a Slurm array task, [`run_task`]).
//!
//! With a [`Store`] each prepared state (a checkpoint of its experiment), each
//! probe and each path is written to its task's folder (`tasks/INDEX/`) as it finishes,
//! atomically; a resumed sweep takes them from there instead of running them again,
//! and runs the rest from the same states, so the table is the one of the sweep
//! uninterrupted. A path that was stopped in its middle is run again from its state.

use super::plan::Plan;
use super::sweep::{StateSpec, SweepScene};
use crate::cli::failure::{Failure, Kind};
use crate::driver::checkpoint;
use crate::driver::experiment::{Experiment, Row, StageReport};
use crate::driver::probe::{probe, Tangent};
use crate::studies::plan::{pool, Store, Task, Work, TASKS};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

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

/// A path's rows and the warnings of its stages.
type PathRun = (Vec<Row>, Vec<String>);

struct SweepRunner<'a> {
    sweep: &'a SweepScene,
    plan: Plan,
    bar: &'a ProgressBar,
    stop: Arc<AtomicBool>,
    store: Option<&'a Store>,
    /// What a resumed sweep took from the store: states, and probes and paths.
    taken: [AtomicUsize; 2],
}

impl SweepRunner<'_> {
    fn numerical(&self, state: usize) -> impl Fn(String) -> Failure + '_ {
        move |e| Failure::numerical(format!("state {}: {e}", self.plan.states[state].label()))
    }

    /// A prepared state from the store, if resuming and it is there.
    fn kept_state(&self, state: usize) -> Result<Option<Experiment>, Failure> {
        let Some(store) = self.store else {
            return Ok(None);
        };
        let scene = self.sweep.scene(self.plan.states[state]);
        store.take_state(
            self.plan.state_file(state),
            self.plan.keys[state],
            &scene,
            self.stop.clone(),
        )
    }

    /// Prepares the states `first .. first + count`, each from the one before it (the
    /// first from the gas), taking those kept when resuming, and hands each to `ready`.
    fn chain(
        &self,
        first: usize,
        count: usize,
        ready: &mut dyn FnMut(usize, &Experiment),
    ) -> Result<(), Failure> {
        let mut last: Option<Experiment> = None;
        for state in first..first + count {
            let exp = match self.kept_state(state)? {
                Some(exp) => {
                    self.taken[0].fetch_add(1, Ordering::Relaxed);
                    exp
                }
                None => {
                    let scene = self.sweep.scene(self.plan.states[state]);
                    let mut exp = match last.take() {
                        Some(mut e) => {
                            e.scene = scene;
                            e.rows.clear();
                            e.stages.clear();
                            e
                        }
                        None => Experiment::new(&scene, self.stop.clone())
                            .map_err(self.numerical(state))?,
                    };
                    exp.prepare(&mut |_, _, _| {})
                        .map_err(self.numerical(state))?;
                    if let Some(store) = self.store.filter(|_| !cut(&exp.stages)) {
                        store.keep_state(
                            self.plan.state_file(state),
                            self.plan.keys[state],
                            &exp,
                        )?;
                    }
                    exp
                }
            };
            self.bar.inc(1);
            ready(state, &exp);
            last = Some(exp);
        }
        Ok(())
    }

    /// A probe's (`path: None`) or a path's result from the store, if resuming and it
    /// is there.
    fn take<T: serde::de::DeserializeOwned>(
        &self,
        state: usize,
        path: Option<usize>,
    ) -> Result<Option<T>, Failure> {
        match self.store {
            Some(s) => s.take(self.plan.result_file(state, path), self.key(state, path)),
            None => Ok(None),
        }
    }

    /// Keeps a probe's or a path's result, when the sweep has a store.
    fn keep<T: serde::Serialize>(
        &self,
        state: usize,
        path: Option<usize>,
        value: &T,
    ) -> Result<(), Failure> {
        match self.store {
            Some(s) => s.keep(
                self.plan.result_file(state, path),
                self.key(state, path),
                value,
            ),
            None => Ok(()),
        }
    }

    /// The key a probe's or a path's result is kept under.
    fn key(&self, state: usize, path: Option<usize>) -> u64 {
        let key = self.plan.keys[state];
        match path {
            None => key,
            Some(n) => checkpoint::fnv1a(&format!("{key:016x} path {n}")),
        }
    }

    /// One state's probe, taken from the store when it is there.
    fn probe(&self, exp: &Experiment, state: usize) -> Result<Option<Tangent>, Failure> {
        let Some(p) = self.sweep.sweep.probe.as_ref() else {
            return Ok(None);
        };
        let t = match self.take(state, None)? {
            Some(t) => {
                self.taken[1].fetch_add(1, Ordering::Relaxed);
                t
            }
            None => {
                let t = probe(exp, p).map_err(self.numerical(state))?;
                if !self.stop.load(Ordering::Relaxed) {
                    self.keep(state, None, &t)?;
                }
                t
            }
        };
        self.bar.inc(1);
        Ok(Some(t))
    }

    /// One path of one state, taken from the store when it is there.
    fn path(&self, exp: &Experiment, state: usize, n: usize) -> Result<PathRun, Failure> {
        if let Some(done) = self.take(state, Some(n))? {
            self.taken[1].fetch_add(1, Ordering::Relaxed);
            self.bar.inc(1);
            return Ok(done);
        }
        let mut e = exp.clone();
        for k in self.sweep.stage_ranges()[n].clone() {
            e.run_stage(k, &mut |_, _, _| {})
                .map_err(self.numerical(state))?;
        }
        let done = (e.rows, e.warnings);
        if !cut(&e.stages) {
            self.keep(state, Some(n), &done)?;
        }
        self.bar.inc(1);
        Ok(done)
    }

    /// Every state: the chains side by side, each state's probe and paths spawned as
    /// soon as it is prepared, so that they run beside the preparations after it (the
    /// tables are the same: every run is deterministic and lands in its slot).
    fn run(&self) -> Result<Vec<StateResult>, Failure> {
        let slots: Vec<Mutex<Option<Result<StateResult, Failure>>>> =
            self.plan.states.iter().map(|_| Mutex::new(None)).collect();
        let chains: Vec<Mutex<Result<(), Failure>>> =
            self.plan.chains().map(|_| Mutex::new(Ok(()))).collect();
        rayon::scope(|scope| {
            for (task, outcome) in self.plan.chains().zip(&chains) {
                let Work::Chain { first, count } = task.work else {
                    unreachable!("chains() yields chains")
                };
                let slots = &slots;
                scope.spawn(move |scope| {
                    let r = self.chain(first, count, &mut |state, exp| {
                        let exp = exp.clone();
                        scope.spawn(move |_| {
                            let r = self.probe_and_paths(&exp, state);
                            *unwrap_poisoned(&slots[state]) = Some(r);
                        });
                    });
                    *unwrap_poisoned(outcome) = r;
                });
            }
        });
        for c in chains {
            c.into_inner().unwrap_or_else(|e| e.into_inner())?;
        }
        let mut r = slots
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
    fn probe_and_paths(&self, exp: &Experiment, state: usize) -> Result<StateResult, Failure> {
        let (tangent, paths) = rayon::join(
            || self.probe(exp, state),
            || {
                (0..self.sweep.sweep.paths.len())
                    .into_par_iter()
                    .map(|n| self.path(exp, state, n))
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
            spec: self.plan.states[state],
            prepared: exp.rows[0].clone(),
            tangent: tangent?,
            paths: rows,
            warnings,
        })
    }

    /// One task of the plan, on its own (a Slurm array task): a chain prepares and keeps
    /// its states; a probe or a path runs from its state as its chain kept it.
    fn task(&self, task: &Task) -> Result<(), Failure> {
        let (state, path) = match task.work {
            Work::Chain { first, count } => return self.chain(first, count, &mut |_, _| {}),
            Work::Probe { state } => (state, None),
            Work::Path { state, path } => (state, Some(path)),
            Work::Prepare { .. } | Work::Run { .. } => {
                unreachable!("a sweep's plan has chains, probes and paths")
            }
        };
        let Some(exp) = self.kept_state(state)? else {
            let chain = &self.plan.tasks[self.plan.chain_of[state]];
            return Err(Failure::bad_input(format!(
                "task {} ({}) needs state {}, which task {} ({}) prepares and has not \
                 finished",
                task.index,
                task.name,
                self.plan.states[state].label(),
                chain.index,
                chain.name
            )));
        };
        match path {
            None => self.probe(&exp, state).map(|_| ()),
            Some(n) => self.path(&exp, state, n).map(|_| ()),
        }
    }
}

fn unwrap_poisoned<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// Runs every state of the sweep: the preparation chains, each state's probe and paths
/// in parallel with them as soon as it is prepared (one RVE per rayon task).
pub fn run_sweep(
    sweep: &SweepScene,
    threads: Option<usize>,
    quiet: bool,
) -> Result<Vec<StateResult>, String> {
    run_sweep_in(sweep, threads, quiet, None).map_err(|f| f.message)
}

fn runner<'a>(
    sweep: &'a SweepScene,
    bar: &'a ProgressBar,
    store: Option<&'a Store>,
) -> SweepRunner<'a> {
    SweepRunner {
        sweep,
        plan: Plan::new(sweep),
        bar,
        stop: crate::cli::run::stop_flag(),
        store,
        taken: Default::default(),
    }
}

fn interrupted(stop: &AtomicBool) -> Result<(), Failure> {
    if stop.load(Ordering::Relaxed) {
        return Err(Failure::new(
            Kind::Interrupted,
            "interrupted: no table written",
        ));
    }
    Ok(())
}

/// [`run_sweep`], keeping what finishes in `store` (and taking what it kept, when
/// resuming). Refused with [`Kind::BadInput`] when a kept result is of another sweep.
pub fn run_sweep_in(
    sweep: &SweepScene,
    threads: Option<usize>,
    quiet: bool,
    store: Option<&Store>,
) -> Result<Vec<StateResult>, Failure> {
    let pool = pool(threads.unwrap_or(sweep.base.threads))?;
    let states = sweep.states().len();
    let per_state = 1 + sweep.sweep.probe.is_some() as u64 + sweep.sweep.paths.len() as u64;
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(per_state * states as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "sweep [{bar:30}] {pos}/{len} runs (preparations, probes, paths)  ETA {eta}",
        )
        .map_err(|e| Failure::io(e.to_string()))?
        .progress_chars("=> "),
    );
    let runner = runner(sweep, &bar, store);
    let result = pool.install(|| runner.run());
    bar.finish_and_clear();
    if let Some(s) = store.filter(|s| s.resume) {
        let [taken, runs] = runner.taken.each_ref().map(|t| t.load(Ordering::Relaxed));
        eprintln!(
            "note: resumed: {taken} of {states} prepared states and {runs} of {} probes and \
             paths taken from {}",
            states * (per_state as usize - 1),
            s.out.join(TASKS).display()
        );
    }
    interrupted(&runner.stop)?;
    result
}

/// Runs task `index` of the sweep's plan alone, keeping its results in `store` (a
/// chain takes the states an earlier attempt of it kept).
pub fn run_task(
    sweep: &SweepScene,
    store: &Store,
    index: usize,
    threads: usize,
) -> Result<(), Failure> {
    let bar = ProgressBar::hidden();
    let runner = runner(sweep, &bar, Some(store));
    let task = runner.plan.tasks.get(index).ok_or_else(|| {
        Failure::bad_input(format!(
            "task index {index}: the plan has tasks 0 to {}",
            runner.plan.tasks.len() - 1
        ))
    })?;
    let result = pool(threads)?.install(|| runner.task(task));
    interrupted(&runner.stop)?;
    result
}
