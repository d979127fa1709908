//! `grainlaw table SWEEP.toml --out DIR [--slurm …]`.

use super::failure::{Failure, Kind, OrFail};
use super::outdir::OutDir;
use super::slurm::{SlurmArgs, SLURM};
use crate::studies::plan::{pool, Store, PLAN, TASKS};
use crate::studies::table::{run_sweep_in, write, Plan, StateResult, SweepScene};
use std::path::PathBuf;

/// What a sweep writes into `--out`: an earlier sweep's are removed when one starts
/// (its plan, the tasks' results and the Slurm scripts with them).
pub const OUTPUTS: [&str; 10] = [
    PLAN,
    TASKS,
    SLURM,
    "table.csv",
    "paths",
    "table.nc",
    "params.json",
    "report.png",
    "calibration",
    "opensees",
];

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
    /// Continue a sweep that was interrupted or killed: the states, probes and paths it
    /// finished (kept in `--out`/tasks) are taken, not run again.
    #[arg(long)]
    pub resume: bool,
    #[command(flatten)]
    pub slurm: SlurmArgs,
}

/// Writes the sweep's outputs on `threads` threads: the laws' calibration, most of the
/// writing's time, fits its sets side by side on the pool, and `--threads` bounds it as
/// it bounds the runs.
pub fn write_on(
    threads: usize,
    sweep: &SweepScene,
    results: &[StateResult],
    out: &std::path::Path,
) -> Result<(), Failure> {
    pool(threads)?
        .install(|| write(sweep, results, out))
        .or_fail(Kind::Io)
}

/// Runs the sweep and writes the outputs (or, with `--slurm`, submits it).
pub fn run(args: &TableArgs) -> Result<(), Failure> {
    let text = std::fs::read_to_string(&args.sweep)
        .map_err(|e| Failure::bad_input(format!("{}: {e}", args.sweep.display())))?;
    let sweep = SweepScene::from_toml(&text)
        .map_err(|e| Failure::bad_input(format!("{}: {e}", args.sweep.display())))?;
    // Claimed before the sweep: a read-only or busy folder fails now, not after it. A
    // resumed sweep keeps what the sweep it continues kept.
    let earlier: &[&str] = if args.resume { &[] } else { &OUTPUTS };
    let (_claim, removed) = OutDir::claim(&args.out, earlier)?;
    if !removed.is_empty() && !args.resume {
        eprintln!(
            "note: removed {} file(s) of an earlier sweep in {}",
            removed.len(),
            args.out.display()
        );
    }
    let plan = Plan::new(&sweep).file(&sweep);
    if args.resume {
        // The tasks kept belong to the plan written with them: a sweep changed since
        // is refused here rather than by the first result it cannot take.
        plan.check_kept(&args.out).map_err(Failure::bad_input)?;
    }
    plan.write(&args.out).or_fail(Kind::Io)?;
    if args.slurm.slurm {
        return super::slurm::submit(&plan, &args.out, &args.slurm);
    }
    let started = std::time::Instant::now();
    let store = Store {
        out: args.out.clone(),
        resume: args.resume,
    };
    let results = run_sweep_in(&sweep, args.threads, args.quiet, Some(&store));
    if crate::cli::run::stop_flag().load(std::sync::atomic::Ordering::Relaxed) {
        return Err(Failure::new(
            Kind::Interrupted,
            format!(
                "interrupted (Ctrl-C or SIGTERM): no table written; the states, probes and \
                 paths finished are kept in {}; continue with: grainlaw table {} --out {} \
                 --resume",
                args.out.join(TASKS).display(),
                args.sweep.display(),
                args.out.display()
            ),
        ));
    }
    let results = results?;
    let ran = started.elapsed().as_secs_f64();
    write_on(
        args.threads.unwrap_or(sweep.base.threads),
        &sweep,
        &results,
        &args.out,
    )?;
    crate::studies::plan::remove_kept(&args.out)?;
    let total = started.elapsed().as_secs_f64();
    println!(
        "grainlaw table: {} states, {} paths each, {total:.1} s (the runs {ran:.1} s, the \
         calibration and the tables {:.1} s) → {}",
        results.len(),
        sweep.sweep.paths.len(),
        total - ran,
        args.out.display()
    );
    for r in &results {
        for w in &r.warnings {
            eprintln!("warning: state {}: {w}", r.spec.label());
        }
    }
    Ok(())
}
