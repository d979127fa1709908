//! `grainlaw table SWEEP.toml --out DIR`: RVEs prepared at a list of states, probed and
//! taken along load paths (one RVE per rayon task), then fitted and tabulated for
//! continuum codes: `table.csv`, `paths/*.csv`, `table.nc`, `params.json`, `report.png`.
//!
//! A sweep file is a scene without `[[stage]]` plus a `[sweep]` table:
//! ```toml
//! [sweep]
//! pressures = [50, 100, 200, 400]   # and/or volume_fractions = [...]
//! [sweep.probe]                     # tangent by probing (ProbeSpec's fields)
//! [[sweep.path]]                    # any number of stages, each run from each state
//! name = "triaxial"
//! path = "triaxial"
//! ```

mod analysis;
mod calibration;
mod columns;
mod netcdf;
mod opensees;
mod plan;
mod report;
mod runner;
mod sweep;

pub use analysis::{analyse, curves, Analysis, Curves, PathSummary};
pub(crate) use netcdf::interpolate;
pub use plan::Plan;
pub use runner::{run_sweep, run_sweep_in, run_task, StateResult};
pub use sweep::{path_name, StateSpec, Sweep, SweepScene};

use crate::outputs::{atomically, series, Table};
use serde::Serialize;
use std::path::Path;

/// `params.json`: the version and the sweep as run, then the analysis.
#[derive(Serialize)]
struct Params<'a> {
    grainlaw_version: &'static str,
    /// The sweep file as run.
    sweep: &'a str,
    #[serde(flatten)]
    analysis: &'a Analysis,
}

/// Writes `paths/*.csv`, `table.csv`, `table.nc`, `params.json` and `report.png`.
pub fn write(sweep: &SweepScene, results: &[StateResult], out: &Path) -> Result<(), String> {
    let paths_dir = out.join("paths");
    std::fs::create_dir_all(&paths_dir).map_err(|e| format!("{}: {e}", paths_dir.display()))?;
    for r in results {
        let label = r.spec.label();
        for (stage, rows) in sweep.sweep.paths.iter().zip(&r.paths) {
            let name = sweep::path_name(stage);
            series::table(rows).write_csv(&paths_dir.join(format!("{name}_{label}.csv")))?;
        }
    }
    let analysis = analyse(sweep, results);
    let cols = columns::state_columns(results, &analysis);
    let mut table = Table::default();
    for (name, _, _, v) in &cols {
        table.push_f64(name, v.clone());
    }
    table.write_csv(&out.join("table.csv"))?;
    netcdf::write_netcdf(sweep, results, &cols, &out.join("table.nc"))?;
    let params = Params {
        grainlaw_version: env!("CARGO_PKG_VERSION"),
        sweep: &sweep.text,
        analysis: &analysis,
    };
    let json = serde_json::to_string_pretty(&params).map_err(|e| e.to_string())?;
    let path = out.join("params.json");
    atomically(&path, |tmp| {
        std::fs::write(tmp, &json).map_err(|e| e.to_string())
    })?;
    calibration::write_curves(&analysis.calibration, &out.join("calibration"))?;
    opensees::write_opensees(
        &analysis.calibration,
        &out.join("opensees"),
        "the scene's units",
    )?;
    report::report(&out.join("report.png"), &analysis, results, sweep)
}
