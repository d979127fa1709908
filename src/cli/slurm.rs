//! A study (`grainlaw table`, `grainlaw compare`) on a Slurm cluster: its plan's tasks
//! as two job arrays (the preparations, then the runs from them), and a merge job after
//! those that writes the outputs (`grainlaw task DIR merge`); `grainlaw status DIR`
//! reads the tasks' folders and, where Slurm answers, `squeue`.

use super::failure::Failure;
use super::outdir::holder_alive;
use crate::studies::plan::{folder, PlanFile, Task, PLAN};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The `--slurm` options of `grainlaw table` and `grainlaw compare`.
#[derive(clap::Args, Debug, Clone)]
pub struct SlurmArgs {
    /// Run as Slurm job arrays instead of here: write DIR/plan.json and
    /// DIR/slurm/*.sbatch, submit them with sbatch (a merge job after them writes the
    /// outputs) and return. With --resume, submits only the tasks not finished.
    #[arg(long)]
    pub slurm: bool,
    /// Slurm partition (default: the cluster's default).
    #[arg(long, requires = "slurm")]
    pub partition: Option<String>,
    /// Time limit per task, in Slurm's format (`30`, `1:30:00`, `1-00:00:00`).
    #[arg(long, requires = "slurm")]
    pub time: Option<String>,
    /// Cores per task: the threads of its RVE (results do not depend on them).
    #[arg(long, requires = "slurm", default_value_t = 1)]
    pub cpus_per_task: usize,
    /// At most this many array tasks at once (`--array=…%K`).
    #[arg(long, requires = "slurm")]
    pub max_parallel: Option<usize>,
    /// Write the plan and the scripts and print the sbatch commands, without submitting.
    #[arg(long, requires = "slurm")]
    pub dry_run: bool,
}

/// The folder of the scripts, logs and job ids in a sweep's `--out`.
pub const SLURM: &str = "slurm";
const JOBS: &str = "jobs.json";

/// One submission of a sweep (the first, then one per `--resume`).
#[derive(Serialize, Deserialize, Debug, Default)]
struct Submission {
    /// The job ids: of the preparations' array, the runs' array, the merge job.
    prepare: Option<String>,
    runs: Option<String>,
    merge: Option<String>,
    /// The plan's task indices submitted.
    tasks: Vec<usize>,
}

/// A shell word, quoted.
fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// Task indices as a Slurm array list: `0-3,7,9-10`.
fn array_list(indices: &[usize]) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut i = 0;
    while i < indices.len() {
        let mut j = i;
        while j + 1 < indices.len() && indices[j + 1] == indices[j] + 1 {
            j += 1;
        }
        parts.push(if i == j {
            indices[i].to_string()
        } else {
            format!("{}-{}", indices[i], indices[j])
        });
        i = j + 1;
    }
    parts.join(",")
}

fn absolute(path: &Path) -> Result<PathBuf, Failure> {
    std::path::absolute(path).map_err(|e| Failure::io(format!("{}: {e}", path.display())))
}

impl SlurmArgs {
    fn check(&self) -> Result<(), Failure> {
        if self.cpus_per_task == 0 {
            return Err(Failure::bad_input(
                "--cpus-per-task 0: must be at least 1".to_string(),
            ));
        }
        if self.max_parallel == Some(0) {
            return Err(Failure::bad_input(
                "--max-parallel 0: must be at least 1 (leave it out for no limit)".to_string(),
            ));
        }
        Ok(())
    }

    /// A job script: `what` its name, `command` the grainlaw arguments after the binary.
    fn script(&self, out: &Path, what: &str, array: Option<&str>, command: &str) -> String {
        let mut s = String::from("#!/bin/bash\n");
        s += &format!("#SBATCH --job-name=grainlaw-{what}\n");
        let log = out.join(SLURM).join("logs");
        let pattern = if array.is_some() {
            "%x_%A_%a.out"
        } else {
            "%x_%j.out"
        };
        s += &format!("#SBATCH --output={}/{pattern}\n", log.display());
        s += &format!("#SBATCH --cpus-per-task={}\n", self.cpus_per_task);
        if let Some(p) = &self.partition {
            s += &format!("#SBATCH --partition={p}\n");
        }
        if let Some(t) = &self.time {
            s += &format!("#SBATCH --time={t}\n");
        }
        if let Some(a) = array {
            s += &format!("#SBATCH --array={a}\n");
        }
        s += "# Written by `grainlaw ... --slurm`: see plan.json for what each index is.\n";
        let exe = std::env::current_exe().map_or("grainlaw".into(), |e| e.display().to_string());
        s += &format!(
            "exec {} task {} {command} --threads \"${{SLURM_CPUS_PER_TASK:-1}}\"\n",
            quote(&exe),
            quote(&out.display().to_string())
        );
        s
    }
}

/// One sbatch call of a submission: its script and options; `after` the earlier calls
/// of the submission whose jobs it waits for.
struct Call {
    name: &'static str,
    script: PathBuf,
    options: Vec<String>,
    after: Vec<usize>,
}

/// Submits the tasks of `plan` not finished in `out` (all of them when the sweep is
/// new), then a merge job after them; `--dry-run` prints the commands instead.
pub fn submit(plan: &PlanFile, out: &Path, args: &SlurmArgs) -> Result<(), Failure> {
    args.check()?;
    let out = absolute(out)?;
    let dir = out.join(SLURM);
    std::fs::create_dir_all(dir.join("logs"))
        .map_err(|e| Failure::io(format!("{}: {e}", dir.display())))?;
    let indices = |prepares: bool, missing: bool| -> Vec<usize> {
        plan.tasks
            .iter()
            .filter(|t| t.prepares() == prepares && !(missing && t.finished(&out)))
            .map(|t| t.index)
            .collect()
    };
    let (preps, runs) = (indices(true, true), indices(false, true));
    if preps.is_empty() && runs.is_empty() && out.join(plan.study.main_output()).exists() {
        println!(
            "--slurm: all {} tasks have finished and the outputs are written: nothing to \
             submit",
            plan.tasks.len()
        );
        return Ok(());
    }
    let (all_preps, all_runs) = (indices(true, false), indices(false, false));
    let write = |name: &str, text: String| -> Result<PathBuf, Failure> {
        let f = dir.join(name);
        crate::outputs::atomically(&f, |tmp| {
            std::fs::write(tmp, &text).map_err(|e| e.to_string())
        })
        .map_err(Failure::io)?;
        Ok(f)
    };
    let limit = args.max_parallel.map_or(String::new(), |k| format!("%{k}"));
    let prepare = write(
        "prepare.sbatch",
        args.script(
            &out,
            "prepare",
            Some(&array_list(&all_preps)),
            "\"$SLURM_ARRAY_TASK_ID\"",
        ),
    )?;
    let array = write(
        "array.sbatch",
        args.script(
            &out,
            "runs",
            Some(&format!("{}{limit}", array_list(&all_runs))),
            "\"$SLURM_ARRAY_TASK_ID\"",
        ),
    )?;
    let merge = write("merge.sbatch", args.script(&out, "merge", None, "merge"))?;

    let mut calls: Vec<Call> = Vec::new();
    if !preps.is_empty() {
        calls.push(Call {
            name: "prepare",
            script: prepare,
            options: vec![format!("--array={}", array_list(&preps))],
            after: vec![],
        });
    }
    if !runs.is_empty() {
        calls.push(Call {
            name: "runs",
            script: array,
            options: vec![format!("--array={}{limit}", array_list(&runs))],
            after: (0..calls.len()).collect(),
        });
    }
    // The merge runs only when every task of this submission succeeded; were one to
    // fail or be cancelled, Slurm removes it (`--kill-on-invalid-dep`) and `--resume`
    // submits what is missing and a merge again.
    calls.push(Call {
        name: "merge",
        script: merge,
        options: vec!["--kill-on-invalid-dep=yes".to_string()],
        after: (0..calls.len()).collect(),
    });
    let tasks: Vec<usize> = preps.iter().chain(&runs).copied().collect();
    println!(
        "--slurm: {} of {} tasks to run ({} preparations, {} runs from them), then the \
         merge; plan in {}",
        tasks.len(),
        plan.tasks.len(),
        preps.len(),
        runs.len(),
        out.join(PLAN).display()
    );
    if args.dry_run {
        for c in &calls {
            let dep = c
                .after
                .iter()
                .map(|&k| format!(":${}", calls[k].name))
                .collect::<String>();
            let dep = if dep.is_empty() {
                String::new()
            } else {
                format!(" --dependency=afterok{dep}")
            };
            println!(
                "{}=$(sbatch --parsable {}{dep} {})",
                c.name,
                c.options.join(" "),
                quote(&c.script.display().to_string())
            );
        }
        return Ok(());
    }
    let mut ids: Vec<String> = Vec::new();
    let mut submission = Submission {
        tasks,
        ..Default::default()
    };
    for c in &calls {
        let mut cmd = Command::new("sbatch");
        cmd.arg("--parsable").args(&c.options);
        if !c.after.is_empty() {
            let dep: Vec<&str> = c.after.iter().map(|&k| ids[k].as_str()).collect();
            cmd.arg(format!("--dependency=afterok:{}", dep.join(":")));
        }
        cmd.arg(&c.script).current_dir(&out);
        let output = cmd.output().map_err(|e| {
            Failure::io(format!(
                "sbatch: {e} (is Slurm installed and `sbatch` on PATH? --dry-run writes the \
                 scripts and prints the commands without it)"
            ))
        })?;
        if !output.status.success() {
            return Err(Failure::io(format!(
                "sbatch {} refused ({}): {}",
                c.script.display(),
                output.status,
                String::from_utf8_lossy(&output.stderr).trim()
            )));
        }
        let text = String::from_utf8_lossy(&output.stdout);
        let id = text.trim().split(';').next().unwrap_or("").to_string();
        if id.is_empty() {
            return Err(Failure::io(format!(
                "sbatch {}: no job id in its answer {text:?}",
                c.script.display()
            )));
        }
        let slot = match c.name {
            "prepare" => &mut submission.prepare,
            "runs" => &mut submission.runs,
            _ => &mut submission.merge,
        };
        *slot = Some(id.clone());
        println!("submitted {} as job {id}", c.name);
        ids.push(id);
    }
    let mut all = submissions(&out);
    all.push(submission);
    let json = serde_json::to_string_pretty(&all).map_err(|e| Failure::io(e.to_string()))?;
    crate::outputs::atomically(&dir.join(JOBS), |tmp| {
        std::fs::write(tmp, &json).map_err(|e| e.to_string())
    })
    .map_err(Failure::io)?;
    println!(
        "follow it with: grainlaw status {}",
        quote(&out.display().to_string())
    );
    Ok(())
}

fn submissions(out: &Path) -> Vec<Submission> {
    std::fs::read_to_string(out.join(SLURM).join(JOBS))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default()
}

/// What Slurm says of the sweep's jobs: per plan task index its state (`R`, `PD`, …),
/// and the merge job's; `None` when `squeue` is not there or does not answer.
struct Queue {
    tasks: BTreeMap<usize, String>,
    merge: Option<String>,
}

fn queue(out: &Path) -> Option<Queue> {
    let subs = submissions(out);
    let ids: Vec<&str> = subs
        .iter()
        .flat_map(|s| [&s.prepare, &s.runs, &s.merge])
        .flatten()
        .map(String::as_str)
        .collect();
    if ids.is_empty() {
        return None;
    }
    // One line per array element (`-r`): `JOB_INDEX STATE`, or `JOB STATE`.
    let output = Command::new("squeue")
        .args(["-h", "-r", "-o", "%i %t", "-j", &ids.join(",")])
        .output()
        .ok()?;
    // A job that has left the queue makes squeue answer with an error for `-j`; it
    // then lists nothing of it, which is what we want.
    let text = String::from_utf8_lossy(&output.stdout);
    let merges: Vec<&str> = subs.iter().filter_map(|s| s.merge.as_deref()).collect();
    let mut q = Queue {
        tasks: BTreeMap::new(),
        merge: None,
    };
    for line in text.lines() {
        let mut parts = line.split_whitespace();
        let (Some(id), Some(state)) = (parts.next(), parts.next()) else {
            continue;
        };
        match id.split_once('_') {
            Some((_, index)) => {
                if let Ok(i) = index.parse() {
                    q.tasks.insert(i, state.to_string());
                }
            }
            None if merges.contains(&id) => q.merge = Some(state.to_string()),
            None => {}
        }
    }
    Some(q)
}

/// Where a task is.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Standing {
    Done,
    Running,
    Pending,
    Failed,
    Missing,
}

/// The file a task leaves when it failed (its message), and the one it holds while it
/// runs (`pid host start`).
pub fn failed_file(out: &Path, index: usize) -> PathBuf {
    out.join(folder(index)).join("failed.txt")
}

pub fn running_file(out: &Path, index: usize) -> PathBuf {
    out.join(folder(index)).join("running")
}

fn standing(out: &Path, task: &Task, queue: Option<&Queue>) -> Standing {
    if task.finished(out) {
        return Standing::Done;
    }
    match queue
        .and_then(|q| q.tasks.get(&task.index))
        .map(String::as_str)
    {
        Some("PD") => return Standing::Pending,
        Some(_) => return Standing::Running,
        None => {}
    }
    if std::fs::read_to_string(running_file(out, task.index)).is_ok_and(|r| holder_alive(&r)) {
        return Standing::Running;
    }
    if failed_file(out, task.index).exists() {
        return Standing::Failed;
    }
    Standing::Missing
}

/// `grainlaw status DIR`: the tasks done, running, pending, failed and missing, the
/// failures' messages, and whether the outputs are written.
pub fn status(out: &Path) -> Result<(), Failure> {
    let plan = PlanFile::read(out).map_err(Failure::bad_input)?;
    let q = queue(out);
    let mut counts = [0usize; 5];
    let mut failures = Vec::new();
    for t in &plan.tasks {
        let s = standing(out, t, q.as_ref());
        if s == Standing::Failed {
            let why = std::fs::read_to_string(failed_file(out, t.index)).unwrap_or_default();
            failures.push(format!("  task {} ({}): {}", t.index, t.name, why.trim()));
        }
        counts[s as usize] += 1;
    }
    let [done, running, pending, failed, missing] = counts;
    let written = if out.join(plan.study.main_output()).exists() {
        "written".to_string()
    } else {
        match q.as_ref().and_then(|q| q.merge.as_deref()) {
            Some(s) => format!("not yet (merge job {s})"),
            None => "not written".to_string(),
        }
    };
    println!(
        "{}: {} tasks: {} done, {} running, {} pending, {} failed, {} missing; outputs \
         {written}{}",
        out.display(),
        plan.tasks.len(),
        done,
        running,
        pending,
        failed,
        missing,
        if q.is_none() {
            " (no squeue answer: from the task folders only)"
        } else {
            ""
        }
    );
    for f in failures {
        println!("{f}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_lists() {
        assert_eq!(array_list(&[0, 1, 2, 3, 7, 9, 10]), "0-3,7,9-10");
        assert_eq!(array_list(&[5]), "5");
        assert_eq!(array_list(&[]), "");
    }

    #[test]
    fn quoting() {
        assert_eq!(quote("a b"), "'a b'");
        assert_eq!(quote("it's"), r"'it'\''s'");
    }
}
