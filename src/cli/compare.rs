//! `grainlaw compare COMPARE.toml --out DIR`.

use super::failure::{Failure, Kind, OrFail};
use super::outdir::OutDir;
use crate::studies::compare::{run_compare, write, CompareFile, RunError, OUTPUTS};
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
    // Claimed before the runs: a read-only or busy folder fails now, not after them.
    let (_claim, removed) = OutDir::claim(&args.out, &OUTPUTS)?;
    if !removed.is_empty() {
        eprintln!(
            "note: removed {} file(s) of an earlier compare in {}",
            removed.len(),
            args.out.display()
        );
    }
    let started = std::time::Instant::now();
    let outcome = run_compare(&file, args.threads, args.quiet);
    if crate::cli::run::stop_flag().load(std::sync::atomic::Ordering::Relaxed) {
        return Err(Failure::new(
            Kind::Interrupted,
            format!(
                "interrupted (Ctrl-C or SIGTERM): nothing written to {}",
                args.out.display()
            ),
        ));
    }
    let outcome = outcome.map_err(|e| match e {
        RunError::Unprepared(m) => Failure::new(Kind::Unprepared, m),
        RunError::Failed(m) => Failure::numerical(m),
    })?;
    write(&file, &outcome, &args.out).or_fail(Kind::Io)?;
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
