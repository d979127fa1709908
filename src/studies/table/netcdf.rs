//! `table.nc`.

use super::analysis::curves;
use super::columns::StateColumn;
use super::runner::StateResult;
use super::sweep::{path_name, SweepScene};
use crate::outputs::{atomically, series};
use std::path::Path;

/// `table.nc`: dimension `state` for the state table and, per path, its variables on a
/// common grid of 101 driving strains (dimension `strain`), NaN past a path's end.
pub fn write_netcdf(
    sweep: &SweepScene,
    results: &[StateResult],
    cols: &[StateColumn],
    path: &Path,
) -> Result<(), String> {
    const GRID: usize = 101;
    atomically(path, |tmp| {
        let e = |err: netcdf::Error| format!("{}: {err}", path.display());
        let mut file = netcdf::create(tmp).map_err(e)?;
        file.add_attribute("title", "grainlaw constitutive table")
            .map_err(e)?;
        file.add_attribute("grainlaw_version", env!("CARGO_PKG_VERSION"))
            .map_err(e)?;
        file.add_attribute("sweep", sweep.text.as_str())
            .map_err(e)?;
        series::put_unit_attributes(&mut file, &sweep.base.units).map_err(e)?;
        file.add_attribute("conventions", "stress tension positive; strain logarithmic, compression negative; Mandel order xx yy zz yz xz xy")
            .map_err(e)?;
        file.add_dimension("state", results.len()).map_err(e)?;
        file.add_dimension("strain", GRID).map_err(e)?;
        for (name, unit, meaning, values) in cols {
            let mut v = file.add_variable::<f64>(name, &["state"]).map_err(e)?;
            series::put_units(&mut v, unit, &sweep.base.units).map_err(e)?;
            v.put_attribute("long_name", meaning.as_str()).map_err(e)?;
            v.put_values(values, ..).map_err(e)?;
        }
        let series_cols = series::columns();
        for (k, stage) in sweep.sweep.paths.iter().enumerate() {
            let name = path_name(stage);
            let end: f64 = std::iter::once(stage)
                .chain(&sweep.sweep.then[k])
                .map(|s| s.strain.unwrap_or(0.0))
                .sum();
            let grid: Vec<f64> = (0..GRID)
                .map(|i| end * i as f64 / (GRID - 1) as f64)
                .collect();
            let mut g = file
                .add_variable::<f64>(&format!("{name}_strain"), &["strain"])
                .map_err(e)?;
            g.put_attribute("units", "1").map_err(e)?;
            g.put_attribute(
                "long_name",
                "driving strain of the path from the prepared state (length along the path: it grows through an unloading)",
            )
            .map_err(e)?;
            g.put_values(&grid, ..).map_err(e)?;
            let drives: Vec<Vec<f64>> = results
                .iter()
                .map(|r| curves(stage, &r.paths[k]).drive)
                .collect();
            for c in series_cols
                .iter()
                .filter(|c| c.name != "stage" && c.name != "step")
            {
                let mut data = Vec::with_capacity(results.len() * GRID);
                for (r, drive) in results.iter().zip(&drives) {
                    let ys: Vec<f64> = r.paths[k].iter().map(|row| (c.value)(row)).collect();
                    data.extend(grid.iter().map(|&x| interpolate(drive, &ys, x)));
                }
                let mut v = file
                    .add_variable::<f64>(&format!("{name}_{}", c.name), &["state", "strain"])
                    .map_err(e)?;
                series::put_units(&mut v, c.unit, &sweep.base.units).map_err(e)?;
                v.put_attribute("long_name", c.meaning.as_str())
                    .map_err(e)?;
                v.put_values(&data, ..).map_err(e)?;
            }
        }
        Ok(())
    })
}

/// Linear interpolation in a table whose x grows (NaN outside it).
pub(crate) fn interpolate(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    match xs.windows(2).position(|w| w[0] <= x && x <= w[1]) {
        Some(i) => {
            let (x0, x1) = (xs[i], xs[i + 1]);
            let t = if x1 > x0 { (x - x0) / (x1 - x0) } else { 0.0 };
            ys[i] + t * (ys[i + 1] - ys[i])
        }
        None if xs.first() == Some(&x) => ys[0],
        None => f64::NAN,
    }
}
