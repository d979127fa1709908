//! The series of an element test: one row per output step, as a table with documented
//! columns and units, written as CSV and Parquet (polars) and NetCDF.

use super::{atomically, Table};
use crate::driver::experiment::Row;
use crate::scene::Units;
use grainlaw_cg::invariants::{six, COMPONENTS};
use nalgebra::Matrix3;
use polars::prelude::ParquetWriter;
use std::path::Path;

/// A column: name, unit tag (the SI symbol; `Units::cf` turns it into the scene's
/// unit), meaning, and how a row gives it.
pub struct ColumnDef {
    pub name: String,
    pub unit: &'static str,
    pub meaning: String,
    pub value: Box<dyn Fn(&Row) -> f64>,
}

fn col(
    name: &str,
    unit: &'static str,
    meaning: &str,
    value: impl Fn(&Row) -> f64 + 'static,
) -> ColumnDef {
    ColumnDef {
        name: name.to_string(),
        unit,
        meaning: meaning.to_string(),
        value: Box::new(value),
    }
}

fn tensor_cols(
    out: &mut Vec<ColumnDef>,
    prefix: &str,
    unit: &'static str,
    meaning: &str,
    get: fn(&Row) -> Matrix3<f64>,
) {
    for (a, comp) in COMPONENTS.iter().enumerate() {
        out.push(col(&format!("{prefix}_{comp}"), unit, meaning, move |r| {
            six(&get(r))[a]
        }));
    }
}

/// Every column of `series.csv`, in order (the README's table is generated from it).
pub fn columns() -> Vec<ColumnDef> {
    let mut c = vec![
        col("stage", "1", "stage index (0: preparation)", |r| {
            r.stage as f64
        }),
        col("step", "1", "time step since the start", |r| r.step as f64),
        col("time", "s", "simulated time", |r| r.time),
    ];
    tensor_cols(
        &mut c,
        "strain",
        "1",
        "cumulative logarithmic strain of the cell, ½ ln(F Fᵀ), compression negative",
        |r| r.strain,
    );
    tensor_cols(
        &mut c,
        "stress",
        "Pa",
        "Cauchy stress, tension positive, contact + kinetic (symmetric part)",
        |r| r.tensors.stress,
    );
    c.extend([
        col(
            "p",
            "Pa",
            "mean stress −tr σ/3, compression positive",
            |r| r.tensors.p,
        ),
        col("q", "Pa", "deviatoric stress sqrt(3/2 s:s)", |r| {
            r.tensors.q
        }),
        col("stress_ratio", "1", "q/p", |r| r.tensors.stress_ratio),
        col("phi", "1", "volume fraction", |r| r.tensors.volume_fraction),
        col("coordination", "1", "contacts per particle 2 N_c/N", |r| {
            r.tensors.coordination
        }),
        col(
            "coordination_corrected",
            "1",
            "the same without rattlers, removed iteratively: fewer than 2 contacts if some contact carries a tangential force (frictional), else fewer than 4",
            |r| r.tensors.coordination_corrected,
        ),
        col("rattler_fraction", "1", "rattlers / N", |r| {
            r.tensors.rattler_fraction
        }),
    ]);
    tensor_cols(
        &mut c,
        "fabric",
        "1",
        "Luding's fabric (1/V) Σ_p V_p Σ_c n⊗n",
        |r| r.tensors.fabric,
    );
    c.extend([
        col("anisotropy", "1", "signed sqrt(3/2 F′:F′), positive along the major compression", |r| r.tensors.anisotropy),
        col("kinetic_energy", "J", "kinetic energy of the velocity fluctuations (translation + rotation)", |r| r.kinetic_energy),
        col("elastic_energy", "J", "elastic energy stored in the contacts", |r| r.elastic_energy),
        col("dissipated_energy", "J", "work of the contact forces not stored elastically, since the preparation", |r| r.dissipated_energy),
        col("input_work", "J", "work done on the cell by the imposed deformation, ∫ V tr(L σ) dt, since the preparation", |r| r.input_work),
        col("dissipated_viscous", "J", "dissipated by the dashpots of every slot, ∫ γ v² dt, since the preparation", |r| r.dissipation.viscous),
        col("dissipated_plastic", "J", "plastic work of the normal law (hysteresis, adhesive branch, sintering), since the preparation", |r| r.dissipation.plastic),
        col("dissipated_sliding", "J", "dissipated by Coulomb sliding, and the tangential springs of contacts that opened, since the preparation", |r| r.dissipation.sliding),
        col("dissipated_rolling", "J", "the same for rolling resistance", |r| r.dissipation.rolling),
        col("dissipated_torsion", "J", "the same for torsion resistance", |r| r.dissipation.torsion),
        col("energy_balance_error", "J", "input_work − Δkinetic − Δelastic − Σ dissipated_*: what the bookkeeping leaves open (the integrator's O(dt²))", |r| r.energy_balance_error),
        col("inertial_number", "1", "I = |D| d̄ / sqrt(P/ρ), P = max(p, Σ|f·l|/3V); quasi-static below 1e-3", |r| r.inertial_number),
        col("adhesive_fraction", "1", "fraction of the contacts whose normal force is attractive (f·l < 0)", |r| r.adhesive_fraction),
        col("mean_plastic_overlap", "m", "mean plastic overlap δ0 = δ − (f_n + f_a)/k2 of the touching contacts (hysteretic with constant k2, sinter; NaN for other laws)", |r| r.mean_plastic_overlap),
        col("temperature", "K", "the contact law's temperature as the stage set it (sinter; NaN for other laws)", |r| r.temperature),
    ]);
    c
}

pub fn table(rows: &[Row]) -> Table {
    let mut t = Table::default();
    for c in columns() {
        if c.name == "stage" || c.name == "step" {
            t.push_u64(&c.name, rows.iter().map(|r| (c.value)(r) as u64).collect());
        } else {
            t.push_f64(&c.name, rows.iter().map(|r| (c.value)(r)).collect());
        }
    }
    t
}

pub fn write_parquet(table: &Table, path: &Path) -> Result<(), String> {
    let mut frame = table.frame()?;
    atomically(path, |tmp| {
        let file = std::fs::File::create(tmp).map_err(|e| format!("{}: {e}", path.display()))?;
        ParquetWriter::new(file)
            .finish(&mut frame)
            .map(|_| ())
            .map_err(|e| format!("{}: {e}", path.display()))
    })
}

/// The unit attributes of a NetCDF variable with unit tag `tag`: CF `units` from the
/// scene's system (`Pa`, `m`, `s`, `J`, `1`; in reduced units the scale in SI, or `1`
/// with `reduced_units` naming the scale the value is a multiple of).
pub fn put_units(
    v: &mut netcdf::VariableMut,
    tag: &str,
    units: &Units,
) -> Result<(), netcdf::Error> {
    v.put_attribute("units", units.cf(tag))?;
    if let Some(r) = units.reference(tag) {
        v.put_attribute("reduced_units", r)?;
    }
    Ok(())
}

/// The global attributes of the unit system (`units_system`, and the reference scales
/// in reduced units).
pub fn put_unit_attributes(file: &mut netcdf::FileMut, units: &Units) -> Result<(), netcdf::Error> {
    for (name, value) in units.attributes() {
        file.add_attribute(name, value)?;
    }
    Ok(())
}

/// `series.nc`: dimension `time` (one entry per row), one variable per column with its
/// CF `units` (from the scene's unit system) and `long_name`, and the scene as run
/// (TOML) as a global attribute.
pub fn write_netcdf(
    rows: &[Row],
    scene_toml: &str,
    units: &Units,
    path: &Path,
) -> Result<(), String> {
    atomically(path, |tmp| {
        let e = |err: netcdf::Error| format!("{}: {err}", path.display());
        let mut file = netcdf::create(tmp).map_err(e)?;
        file.add_attribute("title", "grainlaw element-test series")
            .map_err(e)?;
        file.add_attribute("grainlaw_version", env!("CARGO_PKG_VERSION"))
            .map_err(e)?;
        file.add_attribute("scene", scene_toml).map_err(e)?;
        put_unit_attributes(&mut file, units).map_err(e)?;
        file.add_dimension("time", rows.len()).map_err(e)?;
        for c in columns() {
            let mut v = file.add_variable::<f64>(&c.name, &["time"]).map_err(e)?;
            put_units(&mut v, c.unit, units).map_err(e)?;
            v.put_attribute("long_name", c.meaning.as_str())
                .map_err(e)?;
            let data: Vec<f64> = rows.iter().map(|r| (c.value)(r)).collect();
            v.put_values(&data, ..).map_err(e)?;
        }
        Ok(())
    })
}
