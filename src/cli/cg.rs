//! `grainlaw cg`: coarse graining of other codes' dumps into `tensors.csv` and, on
//! request, `fields.nc`.

use super::failure::{Failure, Kind, OrFail};
use crate::outputs::{atomically, Table};
use grainlaw_cg::fields::{field_unit, FIELD_NAMES};
use grainlaw_cg::invariants::{six, COMPONENTS};
use grainlaw_cg::lammps::{self, ContactRole, DumpFormat};
use grainlaw_cg::{Fields, Kernel, RattlerRule, Snapshot, Tensors};
use nalgebra::Matrix3;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct CgArgs {
    /// `dump custom` of atoms (id, x y z, radius or diameter, mass, vx vy vz [, omegax
    /// omegay omegaz]); read by its header names. `.gz` is read as gzip.
    #[arg(long)]
    pub atoms: PathBuf,
    /// `dump local` of pairs, one row per contact.
    #[arg(long)]
    pub contacts: PathBuf,
    /// Dialect of the pair dump: sets the default --contact-columns.
    #[arg(long, default_value = "lammps")]
    pub format: String,
    /// Role of each pair-dump column in file order: id1, id2, fx, fy, fz (force on
    /// id1), optionally ftx, fty, ftz (a tangential part, added) and skip.
    /// Default: id1,id2,fx,fy,fz,ftx,fty,ftz (lammps) or id1,id2,skip,fx,fy,fz (liggghts).
    #[arg(long)]
    pub contact_columns: Option<String>,
    /// Output folder (created if missing).
    #[arg(long)]
    pub out: PathBuf,
    /// Coarse-grained fields: gauss:WIDTH (standard deviation, cut at 3 WIDTH) or
    /// lucy:WIDTH (support radius).
    #[arg(long)]
    pub field: Option<String>,
    /// Grid of the fields, NX,NY,NZ points along the cell vectors.
    #[arg(long, default_value = "16,16,16")]
    pub grid: String,
    /// Velocity gradient of the mean flow, 9 numbers row by row (L_ab = ∂v_a/∂x_b);
    /// removed from the velocities before the kinetic stress. The mean velocity is
    /// always removed.
    #[arg(long)]
    pub velocity_gradient: Option<String>,
    /// Rattlers: particles with fewer contacts than N are removed, iteratively, before
    /// `coordination_corrected`; `auto` takes 2 if some contact carries a tangential
    /// force (frictional, Thornton 2000) and 4 otherwise (frictionless, d + 1).
    #[arg(long, default_value = "auto", value_name = "N|auto")]
    pub rattler_min_contacts: String,
}

fn parse_numbers(flag: &str, text: &str, count: usize) -> Result<Vec<f64>, String> {
    let v: Vec<f64> = text
        .split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .map_err(|_| format!("{flag} `{text}`: `{t}` is not a number"))
        })
        .collect::<Result<_, _>>()?;
    if v.len() != count {
        return Err(format!(
            "{flag} `{text}`: expected {count} comma-separated numbers, found {}",
            v.len()
        ));
    }
    Ok(v)
}

fn parse_grid(text: &str) -> Result<[usize; 3], String> {
    let v = parse_numbers("--grid", text, 3)?;
    let mut g = [0usize; 3];
    for (a, x) in v.iter().enumerate() {
        if !(x.fract() == 0.0 && *x >= 1.0 && *x <= 4096.0) {
            return Err(format!(
                "--grid `{text}`: {x} is not a whole number in the valid range 1..=4096"
            ));
        }
        g[a] = *x as usize;
    }
    Ok(g)
}

pub fn run(args: &CgArgs) -> Result<(), Failure> {
    let format = DumpFormat::parse(&args.format).or_fail(Kind::BadInput)?;
    let roles = match &args.contact_columns {
        Some(text) => ContactRole::parse_list(text).or_fail(Kind::BadInput)?,
        None => format.default_roles(),
    };
    let gradient = match &args.velocity_gradient {
        Some(text) => Matrix3::from_row_slice(
            &parse_numbers("--velocity-gradient", text, 9).or_fail(Kind::BadInput)?,
        ),
        None => Matrix3::zeros(),
    };
    let rule = RattlerRule::parse("--rattler-min-contacts", &args.rattler_min_contacts)
        .or_fail(Kind::BadInput)?;
    let field = match &args.field {
        Some(text) => Some((
            Kernel::parse(text).or_fail(Kind::BadInput)?,
            parse_grid(&args.grid).or_fail(Kind::BadInput)?,
        )),
        None => None,
    };
    let atoms = lammps::read_atoms(&args.atoms).or_fail(Kind::BadInput)?;
    let pairs = lammps::read_pairs(&args.contacts, &roles).or_fail(Kind::BadInput)?;
    let snapshots =
        lammps::snapshots(&atoms, &pairs, &args.contacts, &gradient).or_fail(Kind::BadInput)?;
    std::fs::create_dir_all(&args.out)
        .map_err(|e| Failure::io(format!("--out {}: {e}", args.out.display())))?;
    let tensors: Vec<Tensors> = snapshots
        .iter()
        .map(|s| Tensors::with_rattler_rule(s, rule))
        .collect();
    let fields = match field {
        Some((kernel, grid)) => Some(
            snapshots
                .iter()
                .map(|s| Fields::of(s, kernel, grid))
                .collect::<Result<Vec<_>, _>>()
                .or_fail(Kind::BadInput)?,
        ),
        None => None,
    };
    finite_tensors(&snapshots, &tensors)?;
    tensor_table(&snapshots, &tensors, fields.as_deref())
        .and_then(|t| t.write_csv(&args.out.join("tensors.csv")))
        .or_fail(Kind::Io)?;
    if let Some(f) = &fields {
        write_fields(&args.out.join("fields.nc"), &snapshots, f).or_fail(Kind::Io)?;
    }
    eprintln!(
        "grainlaw cg: {} frames, {} particles, {} contacts in the last → {}",
        snapshots.len(),
        snapshots.last().map_or(0, |s| s.positions.len()),
        snapshots.last().map_or(0, |s| s.contacts.len()),
        args.out.display()
    );
    Ok(())
}

/// The readers refuse non-finite input, so a non-finite tensor here is a numerical
/// failure (an overflow of huge but finite values): refused, never written.
fn finite_tensors(snapshots: &[Snapshot], tensors: &[Tensors]) -> Result<(), Failure> {
    for (s, t) in snapshots.iter().zip(tensors) {
        let scalars = [t.p, t.q, t.volume_fraction, t.coordination];
        if t.stress
            .iter()
            .chain(&t.fabric)
            .chain(&scalars)
            .any(|v| !v.is_finite())
        {
            return Err(Failure::numerical(format!(
                "timestep {}: the coarse-grained stress or fabric is not finite \
                 (p = {}, q = {}): the dumps hold values too large to sum",
                s.timestep, t.p, t.q
            )));
        }
    }
    Ok(())
}

/// The columns of `tensors.csv` (README, "tensors.csv").
pub fn tensor_table(
    snapshots: &[Snapshot],
    tensors: &[Tensors],
    fields: Option<&[Fields]>,
) -> Result<Table, String> {
    let mut t = Table::default();
    t.push_u64("timestep", snapshots.iter().map(|s| s.timestep).collect());
    if snapshots.iter().all(|s| s.time.is_some()) {
        t.push_f64(
            "time",
            snapshots.iter().map(|s| s.time.unwrap_or(0.0)).collect(),
        );
    }
    let mut tensor = |prefix: &str, get: &dyn Fn(&Tensors) -> Matrix3<f64>| {
        for (a, comp) in COMPONENTS.iter().enumerate() {
            t.push_f64(
                &format!("{prefix}_{comp}"),
                tensors.iter().map(|x| six(&get(x))[a]).collect(),
            );
        }
    };
    tensor("stress", &|x| x.stress);
    tensor("stress_contact", &|x| x.stress_contact);
    tensor("stress_kinetic", &|x| x.stress_kinetic);
    let scalar = |t: &mut Table, name: &str, get: &dyn Fn(&Tensors) -> f64| {
        t.push_f64(name, tensors.iter().map(get).collect());
    };
    scalar(&mut t, "p", &|x| x.p);
    scalar(&mut t, "q", &|x| x.q);
    scalar(&mut t, "phi", &|x| x.volume_fraction);
    scalar(&mut t, "coordination", &|x| x.coordination);
    scalar(&mut t, "coordination_corrected", &|x| {
        x.coordination_corrected
    });
    for (a, comp) in COMPONENTS.iter().enumerate() {
        t.push_f64(
            &format!("fabric_{comp}"),
            tensors.iter().map(|x| six(&x.fabric)[a]).collect(),
        );
    }
    scalar(&mut t, "anisotropy", &|x| x.anisotropy);
    scalar(&mut t, "stress_ratio", &|x| x.stress_ratio);
    scalar(&mut t, "lode_angle", &|x| x.lode_angle);
    scalar(&mut t, "stress_antisymmetric", &|x| x.stress_antisymmetric);
    t.push_u64(
        "contacts",
        tensors.iter().map(|x| x.contacts as u64).collect(),
    );
    t.push_u64(
        "rattlers",
        tensors.iter().map(|x| x.rattlers as u64).collect(),
    );
    scalar(&mut t, "rattler_fraction", &|x| x.rattler_fraction);
    t.push_u64(
        "rattler_min_contacts",
        tensors
            .iter()
            .map(|x| x.rattler_min_contacts as u64)
            .collect(),
    );
    if let Some(f) = fields {
        t.push_f64("homogeneity", f.iter().map(Fields::homogeneity).collect());
    }
    Ok(t)
}

fn nc(path: &Path) -> impl Fn(netcdf::Error) -> String + '_ {
    move |e| format!("{}: {e}", path.display())
}

/// `fields.nc`: dimensions (time, x, y, z), one variable per field with its unit, the
/// cell matrix per frame, and the kernel as attributes.
pub fn write_fields(path: &Path, snapshots: &[Snapshot], fields: &[Fields]) -> Result<(), String> {
    let first = &fields[0];
    let [nx, ny, nz] = first.shape;
    atomically(path, |tmp| {
        let e = nc(path);
        let mut file = netcdf::create(tmp).map_err(&e)?;
        file.add_attribute("title", "grainlaw coarse-grained fields")
            .map_err(&e)?;
        file.add_attribute("grainlaw_version", env!("CARGO_PKG_VERSION"))
            .map_err(&e)?;
        file.add_attribute("kernel", first.kernel.name())
            .map_err(&e)?;
        file.add_attribute("kernel_width", first.kernel.width())
            .map_err(&e)?;
        file.add_attribute(
            "kernel_width_meaning",
            match first.kernel {
                Kernel::Gauss { .. } => "standard deviation; cut at 3 widths",
                Kernel::Lucy { .. } => "support radius",
            },
        )
        .map_err(&e)?;
        file.add_attribute(
            "grid",
            "cell-centred points at reduced coordinates (i+0.5)/n along the cell vectors; \
             position = cell . reduced",
        )
        .map_err(&e)?;
        file.add_dimension("time", fields.len()).map_err(&e)?;
        file.add_dimension("x", nx).map_err(&e)?;
        file.add_dimension("y", ny).map_err(&e)?;
        file.add_dimension("z", nz).map_err(&e)?;
        file.add_dimension("vector", 3).map_err(&e)?;
        file.add_dimension("component", 3).map_err(&e)?;
        {
            let mut v = file
                .add_variable::<u64>("timestep", &["time"])
                .map_err(&e)?;
            v.put_values(
                &snapshots.iter().map(|s| s.timestep).collect::<Vec<_>>(),
                ..,
            )
            .map_err(&e)?;
        }
        for (dim, n) in [("x", nx), ("y", ny), ("z", nz)] {
            let mut v = file.add_variable::<f64>(dim, &[dim]).map_err(&e)?;
            v.put_attribute("units", "1").map_err(&e)?;
            v.put_attribute(
                "long_name",
                format!("reduced coordinate along cell vector {dim}"),
            )
            .map_err(&e)?;
            v.put_values(
                &(0..n)
                    .map(|i| (i as f64 + 0.5) / n as f64)
                    .collect::<Vec<_>>(),
                ..,
            )
            .map_err(&e)?;
        }
        {
            let mut v = file
                .add_variable::<f64>("cell", &["time", "vector", "component"])
                .map_err(&e)?;
            v.put_attribute("units", "m").map_err(&e)?;
            v.put_attribute("long_name", "cell vectors: cell[t, v, :] is vector v")
                .map_err(&e)?;
            let data: Vec<f64> = fields
                .iter()
                .flat_map(|f| (0..3).flat_map(move |c| (0..3).map(move |r| f.cell[(r, c)])))
                .collect();
            v.put_values(&data, ..).map_err(&e)?;
        }
        for (c, name) in FIELD_NAMES.iter().enumerate() {
            let mut v = file
                .add_variable::<f64>(name, &["time", "x", "y", "z"])
                .map_err(&e)?;
            v.put_attribute("units", field_unit(name)).map_err(&e)?;
            let data: Vec<f64> = fields
                .iter()
                .flat_map(|f| f.data[c].iter().copied())
                .collect();
            v.put_values(&data, ..).map_err(&e)?;
        }
        Ok(())
    })
}
