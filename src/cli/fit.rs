//! `grainlaw fit`: one relation fitted to two columns of a series file.

use crate::analysis::fit::{fit, Model};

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

pub fn run(args: &FitArgs) -> Result<String, String> {
    use polars::prelude::{CsvReadOptions, DataType, SerReader};
    let model = Model::parse(&args.model)?;
    let path = &args.series;
    let frame = CsvReadOptions::default()
        .with_has_header(true)
        .try_into_reader_with_file_path(Some(path.clone()))
        .and_then(|r| r.finish())
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let column = |name: &str| -> Result<Vec<f64>, String> {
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
        let c = c
            .cast(&DataType::Float64)
            .map_err(|e| format!("{}: column `{name}`: {e}", path.display()))?;
        c.f64()
            .map_err(|e| e.to_string())?
            .iter()
            .enumerate()
            .map(|(row, v)| {
                v.ok_or_else(|| {
                    format!(
                        "{}: column `{name}`, data row {}: empty",
                        path.display(),
                        row + 1
                    )
                })
            })
            .collect()
    };
    let (mut xs, mut ys) = (column(&args.x)?, column(&args.y)?);
    if let Some(stage) = args.stage {
        let st = column("stage")?;
        let keep: Vec<bool> = st.iter().map(|&s| s == stage as f64).collect();
        xs = xs
            .iter()
            .zip(&keep)
            .filter(|(_, &k)| k)
            .map(|(v, _)| *v)
            .collect();
        ys = ys
            .iter()
            .zip(&keep)
            .filter(|(_, &k)| k)
            .map(|(v, _)| *v)
            .collect();
    }
    let f = fit(model, &xs, &ys, None)?;
    serde_json::to_string_pretty(&f).map_err(|e| e.to_string())
}
