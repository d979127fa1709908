//! `grainlaw accuracy ACCURACY.toml --out DIR [--tolerance 0.02]`.

use super::failure::{Failure, Kind, OrFail};
use super::outdir::OutDir;
use crate::studies::accuracy::{
    run_accuracy, write, AccuracyFile, Analysis, Point, RunError, OUTPUTS, PACKINGS,
};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct AccuracyArgs {
    /// Accuracy file (TOML): a scene without stages, and an [accuracy] table (seeds,
    /// strain, the values of steps_per_contact, skin, particles, inertial_number).
    pub accuracy: PathBuf,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// The relative error on q/p (peak and residual, discretisation plus statistical)
    /// the cheapest setting must meet; the command fails (exit 4) if none does.
    #[arg(long, default_value_t = 0.02)]
    pub tolerance: f64,
    /// Runs at a time, each on one core (default: the scene's `threads`; 0 = all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

fn percent(x: f64) -> String {
    if x.is_finite() {
        format!("{:.2} %", 100.0 * x)
    } else {
        "failed".into()
    }
}

fn describe(p: &Point) -> String {
    format!(
        "{} = {} ({}): q/p error {}, {:.3e} particle-steps, {:.1} core-s",
        p.knob,
        p.knob_value,
        p.setting.label(),
        percent(p.qp_error),
        p.cost.particle_steps,
        p.cost.core_s
    )
}

/// The report's lines on stdout: the default, its error budget, the cheapest settings.
pub fn summary(a: &Analysis, tolerance: f64) -> String {
    let mut s = String::new();
    if let Some(d) = a.default_point() {
        s += &format!(
            "default: {}: q/p error {} (discretisation {}), {:.3e} particle-steps, {:.1} core-s\n",
            d.setting.label(),
            percent(d.qp_error),
            percent(d.qp_discretisation),
            d.cost.particle_steps,
            d.cost.core_s
        );
    }
    s += "error of the default against the converged end of each knob (peak, residual q/p):\n";
    for (k, e) in &a.budget.knobs {
        s += &format!(
            "  {:<18} {:>9} {:>9}\n",
            k.name(),
            percent(e[0]),
            percent(e[1])
        );
    }
    s += &format!(
        "  {:<18} {:>9} {:>9}\n",
        "statistical (SEM)",
        percent(a.budget.statistical[0]),
        percent(a.budget.statistical[1])
    );
    let mut tolerances = vec![0.01, 0.05, tolerance];
    tolerances.sort_by(f64::total_cmp);
    tolerances.dedup();
    for t in tolerances {
        s += &match a.cheapest(t) {
            Some(p) => format!("cheapest within {}: {}\n", percent(t), describe(p)),
            None => format!("cheapest within {}: none of the settings\n", percent(t)),
        };
    }
    s
}

/// Runs every setting and writes the outputs.
pub fn run(args: &AccuracyArgs) -> Result<(), Failure> {
    let shown = args.accuracy.display();
    if !(args.tolerance.is_finite() && args.tolerance > 0.0 && args.tolerance < 1.0) {
        return Err(Failure::bad_input(format!(
            "invalid --tolerance = {} (valid: > 0 and < 1, a relative error on q/p)",
            args.tolerance
        )));
    }
    let text = std::fs::read_to_string(&args.accuracy)
        .map_err(|e| Failure::bad_input(format!("{shown}: {e}")))?;
    let file =
        AccuracyFile::from_toml(&text).map_err(|e| Failure::bad_input(format!("{shown}: {e}")))?;
    // Claimed before the runs: a read-only or busy folder fails now, not after them.
    let (_claim, removed) = OutDir::claim(&args.out, &OUTPUTS)?;
    if !removed.is_empty() {
        eprintln!(
            "note: removed {} file(s) of an earlier accuracy report in {}",
            removed.len(),
            args.out.display()
        );
    }
    let started = std::time::Instant::now();
    let outcome = run_accuracy(&file, args.threads, args.quiet, &args.out.join(PACKINGS));
    if crate::cli::run::stop_flag().load(std::sync::atomic::Ordering::Relaxed) {
        return Err(Failure::new(
            Kind::Interrupted,
            format!(
                "interrupted (Ctrl-C or SIGTERM): no report written to {}",
                args.out.display()
            ),
        ));
    }
    let outcome = outcome.map_err(|e| match e {
        RunError::Unprepared(m) => Failure::new(Kind::Unprepared, m),
        RunError::Failed(m) => Failure::numerical(m),
    })?;
    let a = write(&file, &outcome, args.tolerance, &args.out).or_fail(Kind::Io)?;
    let settings = file.settings().len();
    let prep: f64 = outcome.preparations.iter().map(|p| p.cost.core_s).sum();
    println!(
        "grainlaw accuracy: {settings} settings × {} seeds, {} preparations ({prep:.0} core-s), \
         {} collisions, {:.1} s → {}",
        file.seeds,
        outcome.preparations.len(),
        outcome.collisions.len(),
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    print!("{}", summary(&a, args.tolerance));
    for w in &outcome.warnings {
        eprintln!("warning: {w}");
    }
    if a.cheapest(args.tolerance).is_none() {
        return Err(Failure::numerical(format!(
            "no setting meets --tolerance {} on q/p (the smallest error is {}); the report \
             is written to {}: a larger system, more seeds or a slower compression are \
             what the error budget above asks for",
            args.tolerance,
            percent(
                a.points()
                    .filter(|p| p.failed == 0)
                    .map(|p| p.qp_error)
                    .fold(f64::INFINITY, f64::min)
            ),
            args.out.display()
        )));
    }
    Ok(())
}
