//! `grainlaw compare COMPARE.toml --out DIR`.

use super::failure::{Failure, Kind, OrFail};
use super::outdir::OutDir;
use super::slurm::{SlurmArgs, SLURM};
use crate::studies::compare::{run_compare, write, CompareFile, Plan, OUTPUTS};
use crate::studies::plan::{Store, PLAN, TASKS};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// Compare file (TOML): a scene without stages, and a [compare] table (seeds,
    /// [[compare.path]], [[compare.variant]]).
    pub compare: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Threads (default: the scene's `threads`; 0 = all cores). One RVE per task.
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Continue a compare that was interrupted or killed: the preparations and runs it
    /// finished (kept in `--out`/tasks) are taken, not run again.
    #[arg(long)]
    pub resume: bool,
    #[command(flatten)]
    pub slurm: SlurmArgs,
}

/// Runs every variant over the seeds and writes the outputs.
pub fn run(args: &CompareArgs) -> Result<(), Failure> {
    let shown = args.compare.display();
    let text = std::fs::read_to_string(&args.compare)
        .map_err(|e| Failure::bad_input(format!("{shown}: {e}")))?;
    let dir = args
        .compare
        .parent()
        .map(|d| d.to_path_buf())
        .unwrap_or_default();
    let file = CompareFile::from_toml(&text, &dir)
        .map_err(|e| Failure::bad_input(format!("{shown}: {e}")))?;
    for n in &file.notes {
        eprintln!("note: {n}");
    }
    for v in &file.variants {
        if !v.why_own.is_empty() {
            eprintln!(
                "note: variant \"{}\" is prepared with its own law: {}",
                v.name, v.why_own
            );
        }
    }
    // Claimed before the runs: a read-only or busy folder fails now, not after them. A
    // resumed compare keeps what the one it continues kept.
    let mut earlier = OUTPUTS.to_vec();
    earlier.extend([PLAN, TASKS, SLURM]);
    let earlier: &[&str] = if args.resume { &[] } else { &earlier };
    let (_claim, removed) = OutDir::claim(&args.out, earlier)?;
    if !removed.is_empty() {
        eprintln!(
            "note: removed {} file(s) of an earlier compare in {}",
            removed.len(),
            args.out.display()
        );
    }
    let plan = Plan::new(&file).file(&file, std::path::absolute(&dir).unwrap_or(dir));
    if args.resume {
        plan.check_kept(&args.out).map_err(Failure::bad_input)?;
    }
    plan.write(&args.out).or_fail(Kind::Io)?;
    if args.slurm.slurm {
        return super::slurm::submit(&plan, &args.out, &args.slurm);
    }
    let store = Store {
        out: args.out.clone(),
        resume: args.resume,
    };
    let started = std::time::Instant::now();
    let outcome = run_compare(&file, args.threads, args.quiet, Some(&store));
    if crate::cli::run::stop_flag().load(std::sync::atomic::Ordering::Relaxed) {
        return Err(Failure::new(
            Kind::Interrupted,
            format!(
                "interrupted (Ctrl-C or SIGTERM): no outputs written; the preparations and \
                 runs finished are kept in {}; continue with: grainlaw compare {} --out {} \
                 --resume",
                args.out.join(TASKS).display(),
                args.compare.display(),
                args.out.display()
            ),
        ));
    }
    let outcome = outcome?;
    write(&file, &outcome, &args.out).or_fail(Kind::Io)?;
    crate::studies::plan::remove_kept(&args.out)?;
    let shared = file
        .variants
        .iter()
        .filter(|v| v.preparation == crate::studies::compare::Preparation::Shared)
        .count();
    println!(
        "grainlaw compare: {} variants ({shared} from the common preparation), {} seeds, \
         {} paths, {} runs, {:.1} s → {}",
        file.variants.len(),
        file.seeds,
        file.paths.len(),
        outcome.runs.len(),
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    for w in &outcome.warnings {
        eprintln!("warning: {w}");
    }
    Ok(())
}
