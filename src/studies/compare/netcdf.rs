//! `curves.nc`: dimension `variant` (with the variant names as a string variable and
//! whether each shared the preparation), dimension `strain` (the common grid of each
//! path, `{path}_strain`), and per path and series quantity its mean and standard error
//! over the seeds, `{path}_{quantity}_mean` and `_sem` on (variant, strain).

use super::file::{CompareFile, Preparation};
use super::stats::{series, Analysis, GRID};
use crate::outputs::{atomically, series};
use crate::studies::table::path_name;
use std::path::Path;

pub fn write_netcdf(file: &CompareFile, a: &Analysis, path: &Path) -> Result<(), String> {
    atomically(path, |tmp| {
        let e = |err: netcdf::Error| format!("{}: {err}", path.display());
        let mut nc = netcdf::create(tmp).map_err(e)?;
        nc.add_attribute("title", "grainlaw compare: contact-law variants over seeds")
            .map_err(e)?;
        nc.add_attribute("grainlaw_version", env!("CARGO_PKG_VERSION"))
            .map_err(e)?;
        nc.add_attribute("compare", file.text.as_str()).map_err(e)?;
        nc.add_attribute("seeds", file.seeds as u64).map_err(e)?;
        series::put_unit_attributes(&mut nc, &file.base.units).map_err(e)?;
        nc.add_attribute(
            "conventions",
            "stress tension positive, p compression positive; strain logarithmic from the \
             prepared state; _mean and _sem: mean and standard error s/sqrt(n) over the seeds",
        )
        .map_err(e)?;
        nc.add_dimension("variant", file.variants.len())
            .map_err(e)?;
        nc.add_dimension("strain", GRID).map_err(e)?;
        {
            let mut names = nc.add_string_variable("variant", &["variant"]).map_err(e)?;
            for (k, v) in file.variants.iter().enumerate() {
                names.put_string(&v.name, [k]).map_err(e)?;
            }
        }
        let shared: Vec<f64> = file
            .variants
            .iter()
            .map(|v| (v.preparation == Preparation::Shared) as u8 as f64)
            .collect();
        let mut s = nc
            .add_variable::<f64>("shared_preparation", &["variant"])
            .map_err(e)?;
        s.put_attribute("units", "1").map_err(e)?;
        s.put_attribute(
            "long_name",
            "1: started from the common preparation of the base law; 0: prepared with its own law",
        )
        .map_err(e)?;
        s.put_values(&shared, ..).map_err(e)?;
        let quantities = series();
        for (p, stage) in file.paths.iter().enumerate() {
            let name = path_name(stage);
            let mut g = nc
                .add_variable::<f64>(&format!("{name}_strain"), &["strain"])
                .map_err(e)?;
            g.put_attribute("units", "1").map_err(e)?;
            g.put_attribute(
                "long_name",
                "driving strain of the path from the prepared state (its absolute value)",
            )
            .map_err(e)?;
            g.put_values(&a.grids[p], ..).map_err(e)?;
            let reached: Vec<f64> = a.paths[p]
                .iter()
                .flat_map(|vp| vp.reached.iter().map(|&n| n as f64))
                .collect();
            let mut r = nc
                .add_variable::<f64>(&format!("{name}_seeds"), &["variant", "strain"])
                .map_err(e)?;
            r.put_attribute("units", "1").map_err(e)?;
            r.put_attribute("long_name", "seeds whose path reached this strain")
                .map_err(e)?;
            r.put_values(&reached, ..).map_err(e)?;
            for (k, q) in quantities.iter().enumerate() {
                for (suffix, what, pick) in [
                    ("mean", "mean over the seeds", true),
                    ("sem", "standard error over the seeds", false),
                ] {
                    let data: Vec<f64> = a.paths[p]
                        .iter()
                        .flat_map(|vp| {
                            vp.curves[k]
                                .iter()
                                .map(move |s| if pick { s.mean } else { s.sem })
                        })
                        .collect();
                    let mut v = nc
                        .add_variable::<f64>(
                            &format!("{name}_{}_{suffix}", q.name),
                            &["variant", "strain"],
                        )
                        .map_err(e)?;
                    series::put_units(&mut v, q.unit, &file.base.units).map_err(e)?;
                    v.put_attribute("long_name", format!("{}: {what}", q.meaning))
                        .map_err(e)?;
                    v.put_values(&data, ..).map_err(e)?;
                }
            }
        }
        Ok(())
    })
}
