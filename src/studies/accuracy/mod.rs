//! `grainlaw accuracy ACCURACY.toml --out DIR`: what each setting of the time step, the
//! neighbour skin, the system size and the strain rate costs, and what error it buys,
//! for a reference element test (a drained triaxial compression of a packing prepared
//! frictionless at the scene's pressure) and the binary collision of the scene's law.
//! Writes `accuracy.csv` (one row per setting and quantity), `pareto.png` (error
//! against cost) and the prepared packings `packings/N{n}_seed{s}.data`.
//!
//! An accuracy file is a scene without `[[stage]]` plus an `[accuracy]` table:
//! ```toml
//! [accuracy]
//! seeds = 3
//! strain = 0.03                         # axial strain of the compression
//! steps_per_contact = [10, 20, 50, 100, 200]
//! skin = [0.05, 0.1, 0.2]
//! particles = [250, 500, 1000]
//! inertial_number = [1e-2, 1e-3, 1e-4]
//! [accuracy.default]                    # what the knobs vary around
//! inertial_number = 1e-3
//! [[accuracy.combination]]              # a grid of two or more knobs
//! steps_per_contact = [10, 20]
//! inertial_number = [1e-2, 1e-4]
//! ```
//!
//! Every setting of a size starts from the same prepared packing per seed (prepared at
//! the default time step), so that a setting's difference to another is the test's
//! discretisation, not another preparation.

mod analysis;
mod file;
mod report;
mod runner;

pub use analysis::{analyse, Analysis, Budget, Line, Point, COLLISION, ELEMENT};
pub use file::{default_skin, AccuracyFile, Combination, Knob, Setting, KNOBS, MAX_SEEDS};
pub use runner::{run_accuracy, Collision, Cost, Outcome, Prepared, Run, RunError};

use crate::outputs::Table;
use std::path::Path;

/// What `accuracy` writes into `--out`.
pub const OUTPUTS: [&str; 3] = ["accuracy.csv", "pareto.png", "packings"];

/// The prepared packings' folder in `--out`.
pub const PACKINGS: &str = "packings";

/// `accuracy.csv`: one row per setting and quantity.
fn write_csv(a: &Analysis, path: &Path) -> Result<(), String> {
    let l = &a.lines;
    let f = |g: fn(&Line) -> f64| l.iter().map(g).collect::<Vec<f64>>();
    let mut t = Table::default();
    t.push_str("knob", l.iter().map(|x| x.knob.clone()).collect());
    t.push_str(
        "knob_value",
        l.iter().map(|x| x.knob_value.clone()).collect(),
    );
    t.push_u64("default", l.iter().map(|x| x.is_default as u64).collect());
    t.push_str(
        "quantity",
        l.iter().map(|x| x.quantity.to_string()).collect(),
    );
    t.push_u64("seeds", l.iter().map(|x| x.seeds as u64).collect());
    t.push_f64("value", f(|x| x.value));
    t.push_f64("reference", f(|x| x.reference));
    t.push_f64("reference_error", f(|x| x.reference_error));
    t.push_f64("discretisation_error", f(|x| x.discretisation_error));
    t.push_f64("statistical_error", f(|x| x.statistical_error));
    t.push_f64("relative_error", f(|x| x.relative_error));
    t.push_f64("particle_steps", f(|x| x.cost.particle_steps));
    t.push_f64("wall_s", f(|x| x.cost.wall_s));
    t.push_f64("core_s", f(|x| x.cost.core_s));
    t.write_csv(path)
}

/// Analyses the runs and writes `accuracy.csv` and `pareto.png` into `out`.
pub fn write(
    file: &AccuracyFile,
    outcome: &Outcome,
    tolerance: f64,
    out: &Path,
) -> Result<Analysis, String> {
    let a = analyse(file, outcome);
    write_csv(&a, &out.join("accuracy.csv"))?;
    report::report(
        &a,
        file.default.steps_per_contact,
        tolerance,
        &out.join("pareto.png"),
    )?;
    Ok(a)
}
