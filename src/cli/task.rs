//! `grainlaw task DIR INDEX` (one task of a planned study: what a Slurm array task
//! runs), `grainlaw task DIR merge` (the outputs from the finished tasks) and
//! `grainlaw status DIR`.

use super::failure::{Failure, Kind, OrFail};
use super::outdir::owner;
use super::slurm::{failed_file, running_file};
use crate::studies::compare::{self, CompareFile};
use crate::studies::plan::{folder, PlanFile, Store, Study};
use crate::studies::table::{self, SweepScene};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct TaskArgs {
    /// The study's output folder (holding plan.json).
    pub dir: PathBuf,
    /// The task's index in plan.json, or `merge`: the outputs from the finished tasks.
    pub task: String,
    /// Threads of the task's RVE.
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
}

#[derive(clap::Args, Debug)]
pub struct StatusArgs {
    /// The study's output folder (holding plan.json).
    pub dir: PathBuf,
}

/// The study a plan holds, parsed again; refused when its tasks are not those the plan
/// lists (the file was edited, or planned by another build).
enum Planned {
    Table(SweepScene),
    Compare(CompareFile),
}

fn planned(plan: &PlanFile) -> Result<Planned, Failure> {
    let refuse = |e: String| Failure::bad_input(format!("plan.json: the study it holds: {e}"));
    let (planned, tasks) = match plan.study {
        Study::Table => {
            let sweep = SweepScene::from_toml(&plan.input).map_err(refuse)?;
            let tasks = table::Plan::new(&sweep).tasks;
            (Planned::Table(sweep), tasks)
        }
        Study::Compare => {
            let file = CompareFile::from_toml(&plan.input, &plan.input_dir).map_err(refuse)?;
            let tasks = compare::Plan::new(&file).tasks;
            (Planned::Compare(file), tasks)
        }
    };
    if tasks != plan.tasks {
        return Err(refuse(
            "its tasks are not those plan.json lists (edited?): plan the study again".into(),
        ));
    }
    Ok(planned)
}

pub fn run(args: &TaskArgs) -> Result<(), Failure> {
    let plan = PlanFile::read(&args.dir).map_err(Failure::bad_input)?;
    let study = planned(&plan)?;
    let store = Store {
        out: args.dir.clone(),
        resume: true,
    };
    if args.task == "merge" {
        let unfinished = plan.unfinished(&args.dir);
        if !unfinished.is_empty() {
            return Err(Failure::bad_input(format!(
                "merge: {} of {} tasks have not finished: {}; see `grainlaw status {dir}`, \
                 and submit them again with --slurm --resume (--out {dir})",
                unfinished.len(),
                plan.tasks.len(),
                unfinished.join(", "),
                dir = args.dir.display()
            )));
        }
        return match study {
            Planned::Table(sweep) => {
                let results = table::run_sweep_in(&sweep, Some(args.threads), true, Some(&store))?;
                super::table::write_on(args.threads, &sweep, &results, &args.dir)?;
                println!(
                    "grainlaw task merge: {} states, {} tasks → {}",
                    results.len(),
                    plan.tasks.len(),
                    args.dir.display()
                );
                Ok(())
            }
            Planned::Compare(file) => {
                let outcome = compare::run_compare(&file, Some(args.threads), true, Some(&store))?;
                compare::write(&file, &outcome, &args.dir).or_fail(Kind::Io)?;
                println!(
                    "grainlaw task merge: {} runs, {} tasks → {}",
                    outcome.runs.len(),
                    plan.tasks.len(),
                    args.dir.display()
                );
                Ok(())
            }
        };
    }
    let task = plan.task(&args.task).map_err(Failure::bad_input)?;
    let dir = args.dir.join(folder(task.index));
    std::fs::create_dir_all(&dir).map_err(|e| Failure::io(format!("{}: {e}", dir.display())))?;
    let (failed, running) = (
        failed_file(&args.dir, task.index),
        running_file(&args.dir, task.index),
    );
    let _ = std::fs::remove_file(&failed);
    std::fs::write(&running, owner())
        .map_err(|e| Failure::io(format!("{}: {e}", running.display())))?;
    let result = match study {
        Planned::Table(sweep) => table::run_task(&sweep, &store, task.index, args.threads),
        Planned::Compare(file) => compare::run_task(&file, &store, task.index, args.threads),
    };
    let _ = std::fs::remove_file(&running);
    if let Err(f) = &result {
        // Kept for `grainlaw status`; the task run again removes it.
        let _ = std::fs::write(&failed, format!("{}\n", f.message));
    }
    result
}

pub fn status(args: &StatusArgs) -> Result<(), Failure> {
    super::slurm::status(&args.dir)
}
