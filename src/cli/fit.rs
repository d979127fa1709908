//! `grainlaw fit`: one relation fitted to two columns of a series file.

use super::failure::{Failure, Kind, OrFail};
use crate::analysis::fit::{fit, FitError, Model};

#[derive(clap::Args, Debug)]
pub struct FitArgs {
    /// A CSV with a header row (`series.csv` of `grainlaw run`, or any table).
    pub series: std::path::PathBuf,
    /// jamming_pressure, coordination, saturation or power_law.
    #[arg(long)]
    pub model: String,
    /// Column of the independent variable (e.g. phi).
    #[arg(long)]
    pub x: String,
    /// Column of the dependent variable (e.g. p).
    #[arg(long)]
    pub y: String,
    /// Use only rows whose `stage` column equals this.
    #[arg(long)]
    pub stage: Option<u64>,
}

pub fn run(args: &FitArgs) -> Result<String, Failure> {
    use polars::prelude::{CsvReadOptions, SerReader};
    let model = Model::parse(&args.model).or_fail(Kind::BadInput)?;
    let path = &args.series;
    let frame = CsvReadOptions::default()
        .with_has_header(true)
        .try_into_reader_with_file_path(Some(path.clone()))
        .and_then(|r| r.finish())
        .map_err(|e| Failure::bad_input(format!("{}: {e}", path.display())))?;
    let column = |name: &str| numbers(&frame, path, name).map_err(Failure::bad_input);
    let (mut xs, mut ys) = (column(&args.x)?, column(&args.y)?);
    if let Some(stage) = args.stage {
        let st = column("stage")?;
        let keep: Vec<bool> = st.iter().map(|&s| s == stage as f64).collect();
        let pick = |v: &[f64]| -> Vec<f64> {
            v.iter()
                .zip(&keep)
                .filter(|(_, &k)| k)
                .map(|(v, _)| *v)
                .collect()
        };
        xs = pick(&xs);
        ys = pick(&ys);
    }
    let f = fit(model, &xs, &ys, None).map_err(|e| {
        let kind = match e {
            FitError::Data(_) => Kind::BadInput,
            FitError::Undetermined(_) | FitError::NotConverged(_) => Kind::Numerical,
        };
        Failure::new(kind, format!("{}: {e}", path.display()))
    })?;
    serde_json::to_string_pretty(&f).or_fail(Kind::Io)
}

/// The values of column `name`: every cell a finite number, else the error names the
/// column, the data row and the cell's text.
pub fn numbers(
    frame: &polars::prelude::DataFrame,
    path: &std::path::Path,
    name: &str,
) -> Result<Vec<f64>, String> {
    use polars::prelude::DataType;
    let c = frame.column(name).map_err(|_| {
        format!(
            "{}: no column `{name}`; columns: {}",
            path.display(),
            frame
                .get_column_names()
                .iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )
    })?;
    let at = |row: usize, what: String| {
        format!(
            "{}: column `{name}`, data row {}: {what}",
            path.display(),
            row + 1
        )
    };
    if c.dtype() == &DataType::String {
        let texts = c.str().map_err(|e| e.to_string())?;
        return texts
            .iter()
            .enumerate()
            .map(|(row, t)| {
                let t = t.ok_or_else(|| at(row, "empty".into()))?;
                t.trim()
                    .parse::<f64>()
                    .map_err(|_| at(row, format!("`{t}` is not a number")))
            })
            .collect();
    }
    let c = c
        .cast(&DataType::Float64)
        .map_err(|e| format!("{}: column `{name}`: {e}", path.display()))?;
    c.f64()
        .map_err(|e| e.to_string())?
        .iter()
        .enumerate()
        .map(|(row, v)| v.ok_or_else(|| at(row, "empty".into())))
        .collect()
}
