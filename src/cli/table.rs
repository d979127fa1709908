//! `grainlaw table SWEEP.toml --out DIR`.

use crate::studies::table::{run_sweep, write, SweepScene};
use std::path::PathBuf;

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
