//! `grainlaw compare COMPARE.toml --out DIR`: one base scene (particles, preparation,
//! load paths) run with several contact-law variants over several seeds, one RVE per
//! rayon task; the variants that differ only in friction coefficients a stage can set
//! start from one common preparation per seed. Writes `compare.csv` (mean and standard
//! error over the seeds per variant and path), `curves/VARIANT.csv` and `curves.nc` (the
//! series on the common strain axis), `compare.png` and `summary.json`.
//!
//! A compare file is a scene without `[[stage]]` plus a `[compare]` table:
//! ```toml
//! [compare]
//! seeds = 4
//! [[compare.path]]                  # stages, each run from the prepared state
//! name = "triaxial"
//! path = "triaxial"
//! strain = 0.15
//! [[compare.variant]]
//! name = "mu0.1"
//! contact.tangential = { friction = 0.1 }   # laid over the base [contact]
//! [[compare.variant]]
//! name = "hertz"
//! scene = "hertz.toml"              # or the [contact] of another scene
//! ```

mod file;
mod netcdf;
mod report;
mod runner;
mod stats;

pub use file::{CompareFile, Preparation, Variant, MAX_SEEDS};
pub use runner::{run_compare, run_task, task_count, Outcome, Plan, Run};
pub use stats::{
    analyse, mean_sem, run_summary, second_order_density, series, summary, Analysis, Quantity,
    Stat, VariantPath, GRID,
};

use crate::outputs::{atomically, Table};
use crate::studies::table::path_name;
use serde::Serialize;
use std::path::Path;

/// What `compare` writes into `--out`.
pub const OUTPUTS: [&str; 5] = [
    "compare.csv",
    "curves",
    "curves.nc",
    "compare.png",
    "summary.json",
];

/// `compare.csv`: one row per variant and path (variant, path, preparation, seeds, then
/// per summary quantity its `_mean` and `_sem`).
fn write_compare_csv(file: &CompareFile, a: &Analysis, path: &Path) -> Result<(), String> {
    let mut variant = Vec::new();
    let mut path_col = Vec::new();
    let mut prep = Vec::new();
    let mut seeds = Vec::new();
    let quantities = summary();
    let mut values: Vec<(Vec<f64>, Vec<f64>)> = vec![(Vec::new(), Vec::new()); quantities.len()];
    for (p, stage) in file.paths.iter().enumerate() {
        for (v, var) in file.variants.iter().enumerate() {
            let vp = &a.paths[p][v];
            variant.push(var.name.clone());
            path_col.push(path_name(stage));
            prep.push(var.preparation.label().to_string());
            seeds.push(vp.per_seed.len() as u64);
            for (k, s) in vp.summary.iter().enumerate() {
                values[k].0.push(s.mean);
                values[k].1.push(s.sem);
            }
        }
    }
    let mut t = Table::default();
    t.push_str("variant", variant);
    t.push_str("path", path_col);
    t.push_str("preparation", prep);
    t.push_u64("seeds", seeds);
    for (q, (m, e)) in quantities.iter().zip(values) {
        t.push_f64(&format!("{}_mean", q.name), m);
        t.push_f64(&format!("{}_sem", q.name), e);
    }
    t.write_csv(path)
}

/// `curves/VARIANT.csv`: per path (a `path` column) the grid, the seeds that reached
/// each point, and per series quantity its `_mean` and `_sem`.
fn write_curves_csv(file: &CompareFile, a: &Analysis, dir: &Path) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let quantities = series();
    for (v, var) in file.variants.iter().enumerate() {
        let mut t = Table::default();
        let mut path_col = Vec::new();
        let mut strain = Vec::new();
        let mut reached = Vec::new();
        let mut cols: Vec<(Vec<f64>, Vec<f64>)> = vec![(Vec::new(), Vec::new()); quantities.len()];
        for (p, stage) in file.paths.iter().enumerate() {
            let vp = &a.paths[p][v];
            for (i, &x) in a.grids[p].iter().enumerate() {
                path_col.push(path_name(stage));
                strain.push(x);
                reached.push(vp.reached[i] as u64);
                for (k, c) in vp.curves.iter().enumerate() {
                    cols[k].0.push(c[i].mean);
                    cols[k].1.push(c[i].sem);
                }
            }
        }
        t.push_str("path", path_col);
        t.push_f64("strain", strain);
        t.push_u64("seeds", reached);
        for (q, (m, e)) in quantities.iter().zip(cols) {
            t.push_f64(&format!("{}_mean", q.name), m);
            t.push_f64(&format!("{}_sem", q.name), e);
        }
        t.write_csv(&dir.join(format!("{}.csv", var.name)))?;
    }
    Ok(())
}

#[derive(Serialize)]
struct VariantSummary<'a> {
    name: &'a str,
    preparation: &'static str,
    /// Why the variant was prepared on its own.
    #[serde(skip_serializing_if = "str::is_empty")]
    why_own_preparation: &'a str,
    source: &'a str,
    contact: &'a grainlaw_rve::contact::ContactSpec,
    /// Per path: per seed, the summary numbers (`summary_columns` order).
    per_seed: Vec<Vec<Vec<f64>>>,
}

#[derive(Serialize)]
struct Summary<'a> {
    grainlaw_version: &'static str,
    compare: &'a str,
    seeds: Vec<u64>,
    paths: Vec<String>,
    summary_columns: Vec<String>,
    variants: Vec<VariantSummary<'a>>,
    notes: &'a [String],
    warnings: &'a [String],
}

fn write_summary(
    file: &CompareFile,
    a: &Analysis,
    warnings: &[String],
    path: &Path,
) -> Result<(), String> {
    let s = Summary {
        grainlaw_version: env!("CARGO_PKG_VERSION"),
        compare: &file.text,
        seeds: (0..file.seeds).map(|k| file.seed(k)).collect(),
        paths: file.paths.iter().map(path_name).collect(),
        summary_columns: summary().into_iter().map(|q| q.name).collect(),
        variants: file
            .variants
            .iter()
            .enumerate()
            .map(|(v, var)| VariantSummary {
                name: &var.name,
                preparation: var.preparation.label(),
                why_own_preparation: &var.why_own,
                source: &var.source,
                contact: &var.contact,
                per_seed: a.paths.iter().map(|p| p[v].per_seed.clone()).collect(),
            })
            .collect(),
        notes: &file.notes,
        warnings,
    };
    // NaN (a quantity a path does not have) is written as null.
    let json = serde_json::to_string_pretty(&s).map_err(|e| e.to_string())?;
    atomically(path, |tmp| {
        std::fs::write(tmp, &json).map_err(|e| e.to_string())
    })
}

/// Writes every output of a compare run into `out`.
pub fn write(file: &CompareFile, outcome: &Outcome, out: &Path) -> Result<Analysis, String> {
    let a = analyse(file, &outcome.runs);
    write_compare_csv(file, &a, &out.join("compare.csv"))?;
    write_curves_csv(file, &a, &out.join("curves"))?;
    netcdf::write_netcdf(file, &a, &out.join("curves.nc"))?;
    write_summary(file, &a, &outcome.warnings, &out.join("summary.json"))?;
    report::report(file, &a, &out.join("compare.png"))?;
    Ok(a)
}
