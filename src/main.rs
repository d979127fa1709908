use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// grainlaw: from grains to constitutive laws.
#[derive(Parser)]
#[command(version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Two-sphere collision: measured contact duration, restitution, maximum overlap and
    /// tangential restitution beside their closed forms.
    Collide(grainlaw::cli::collide::CollideArgs),
    /// Speed benchmark of the dense, frictional, polydisperse periodic shear scene,
    /// optionally against LAMMPS in the same session.
    Bench(grainlaw::cli::bench::BenchArgs),
    /// Coarse graining of LAMMPS/LIGGGHTS dumps: stress, fabric, coordination per
    /// timestep into DIR/tensors.csv, and fields into DIR/fields.nc.
    Cg(grainlaw::cli::cg::CgArgs),
    /// An element test from a scene file: preparation, load path, series, summary,
    /// VTK and plot in DIR.
    Run(grainlaw::cli::run::RunArgs),
    /// Fit one relation (jamming_pressure, coordination, saturation, power_law) to two
    /// columns of a series; prints the parameters, their uncertainties and the residual.
    Fit(grainlaw::cli::fit::FitArgs),
    /// Constitutive tables from a sweep file: RVEs at several states, probed and loaded
    /// along paths in parallel; writes table.csv, paths/*.csv, table.nc, params.json and
    /// report.png in DIR.
    Table(grainlaw::cli::table::TableArgs),
    /// Contact-law variants of one base scene over several seeds, in parallel; writes
    /// compare.csv, curves/*.csv, curves.nc, compare.png and summary.json in DIR.
    Compare(grainlaw::cli::compare::CompareArgs),
    /// Speed against error: the time step, neighbour skin, system size and strain rate
    /// varied around a default; writes accuracy.csv and pareto.png in DIR and prints the
    /// cheapest setting within --tolerance on q/p.
    Accuracy(grainlaw::cli::accuracy::AccuracyArgs),
    /// One task of a sweep planned by `table --slurm` (what each Slurm array task runs),
    /// or `merge`: the tables from the finished tasks.
    Task(grainlaw::cli::task::TaskArgs),
    /// The tasks of a planned sweep: done, running, pending, failed, missing.
    Status(grainlaw::cli::task::StatusArgs),
}

/// Standard output that tolerates a closed pipe (`grainlaw fit … | head`): the
/// reader has what it wanted, so the rest is dropped instead of panicking.
fn out(text: &str) {
    use std::io::Write;
    let _ = std::io::stdout().lock().write_all(text.as_bytes());
}

fn main() -> ExitCode {
    use grainlaw::cli::failure::Failure;
    let cli = Cli::parse();
    let result: Result<(), Failure> = match cli.command {
        Command::Collide(args) => grainlaw::cli::collide::run(&args)
            .map_err(|e| e.to_string())
            .and_then(|r| {
                if args.json {
                    let json = serde_json::to_string_pretty(&r).map_err(|e| e.to_string())?;
                    out(&format!("{json}\n"));
                } else {
                    out(&grainlaw::cli::collide::table(&r));
                }
                Ok(())
            })
            .map_err(Failure::bad_input),
        Command::Bench(args) => grainlaw::cli::bench::run(&args).map_err(Failure::bad_input),
        Command::Cg(args) => grainlaw::cli::cg::run(&args),
        Command::Run(args) => grainlaw::cli::run::run(&args),
        Command::Table(args) => grainlaw::cli::table::run(&args),
        Command::Compare(args) => grainlaw::cli::compare::run(&args),
        Command::Accuracy(args) => grainlaw::cli::accuracy::run(&args),
        Command::Task(args) => grainlaw::cli::task::run(&args),
        Command::Status(args) => grainlaw::cli::task::status(&args),
        Command::Fit(args) => grainlaw::cli::fit::run(&args).map(|json| out(&format!("{json}\n"))),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.kind.code())
        }
    }
}
