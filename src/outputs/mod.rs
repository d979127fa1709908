//! What grainlaw writes: the series of an element test ([`series`]: CSV, Parquet,
//! NetCDF), VTK frames ([`vtk`]), PNG plots ([`plot`]); and how: every file atomically,
//! written under a temporary name in its own folder and renamed into place, so a reader
//! never sees half a file and an interrupted run leaves the previous file (or none).

pub mod plot;
pub mod series;
pub mod vtk;

use polars::prelude::{Column, CsvWriter, DataFrame, SerWriter};
use std::path::{Path, PathBuf};

/// Runs `write` on a temporary path beside `path`, then renames it to `path`.
pub fn atomically(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), String>,
) -> Result<(), String> {
    let name = path
        .file_name()
        .ok_or_else(|| format!("{}: not a file path", path.display()))?;
    let tmp: PathBuf = path.with_file_name(format!(".{}.partial", name.to_string_lossy()));
    let result = write(&tmp)
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display())));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// A table of named columns, written with polars.
#[derive(Default)]
pub struct Table {
    columns: Vec<Column>,
}

impl Table {
    pub fn push_f64(&mut self, name: &str, values: Vec<f64>) {
        self.columns.push(Column::new(name.into(), values));
    }

    pub fn push_u64(&mut self, name: &str, values: Vec<u64>) {
        self.columns.push(Column::new(name.into(), values));
    }

    pub fn push_str(&mut self, name: &str, values: Vec<String>) {
        self.columns.push(Column::new(name.into(), values));
    }

    pub fn frame(&self) -> Result<DataFrame, String> {
        let height = self.columns.first().map_or(0, |c| c.len());
        DataFrame::new(height, self.columns.clone()).map_err(|e| e.to_string())
    }

    /// Writes the table as CSV (one header row, full-precision floats).
    pub fn write_csv(&self, path: &Path) -> Result<(), String> {
        let mut frame = self.frame()?;
        atomically(path, |tmp| {
            let mut file =
                std::fs::File::create(tmp).map_err(|e| format!("{}: {e}", path.display()))?;
            CsvWriter::new(&mut file)
                .include_header(true)
                .finish(&mut frame)
                .map_err(|e| format!("{}: {e}", path.display()))
        })
    }
}
