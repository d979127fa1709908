//! Readers of LAMMPS and LIGGGHTS text dumps: a `dump custom` of atoms and a
//! `dump local` of pair forces, matched by timestep into [`Snapshot`]s.
//!
//! The atoms dump is read by its header names: `id`, positions (`x y z`, `xu yu zu`,
//! or scaled `xs ys zs` / `xsu ysu zsu`), `radius` or `diameter`, `mass`,
//! `vx vy vz`, and optionally `omegax omegay omegaz`; other columns are ignored. The
//! box may be orthogonal or triclinic (`ITEM: BOX BOUNDS xy xz yz ...`). The pair dump's
//! columns are given roles by the user ([`ContactRole`]), in file order.

use crate::{Contact, Snapshot};
use nalgebra::{Matrix3, Vector3};
use std::collections::HashMap;
use std::fmt;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

/// An error in a dump, with the file and the line it is on.
#[derive(Debug, Clone, PartialEq)]
pub struct DumpError {
    pub file: PathBuf,
    /// 1-based; 0 when the problem is the file as a whole.
    pub line: usize,
    pub message: String,
}

impl fmt::Display for DumpError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line > 0 {
            write!(f, "{}:{}: {}", self.file.display(), self.line, self.message)
        } else {
            write!(f, "{}: {}", self.file.display(), self.message)
        }
    }
}

impl std::error::Error for DumpError {}

/// Which dialect wrote the pair dump; it sets the default column roles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DumpFormat {
    /// `compute property/local patom1 patom2 cutoff radius` and `compute pair/local
    /// fx fy fz p1 p2 p3 cutoff radius` (pair gran/*/history: normal, then tangential).
    Lammps,
    /// LIGGGHTS' `compute pair/gran/local id force`: id1 id2 periodic-flag fx fy fz.
    Liggghts,
}

impl DumpFormat {
    pub fn parse(text: &str) -> Result<DumpFormat, String> {
        match text {
            "lammps" => Ok(DumpFormat::Lammps),
            "liggghts" => Ok(DumpFormat::Liggghts),
            other => Err(format!(
                "--format `{other}` is unknown; valid: lammps, liggghts"
            )),
        }
    }

    pub fn default_roles(self) -> Vec<ContactRole> {
        use ContactRole::*;
        match self {
            DumpFormat::Lammps => vec![Id1, Id2, Fx, Fy, Fz, Ftx, Fty, Ftz],
            DumpFormat::Liggghts => vec![Id1, Id2, Skip, Fx, Fy, Fz],
        }
    }
}

/// The role of one column of the pair dump.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ContactRole {
    Id1,
    Id2,
    /// Force on id1 from id2.
    Fx,
    Fy,
    Fz,
    /// A separately dumped tangential part, added to `f`.
    Ftx,
    Fty,
    Ftz,
    Skip,
}

impl ContactRole {
    const NAMES: [(&'static str, ContactRole); 9] = [
        ("id1", ContactRole::Id1),
        ("id2", ContactRole::Id2),
        ("fx", ContactRole::Fx),
        ("fy", ContactRole::Fy),
        ("fz", ContactRole::Fz),
        ("ftx", ContactRole::Ftx),
        ("fty", ContactRole::Fty),
        ("ftz", ContactRole::Ftz),
        ("skip", ContactRole::Skip),
    ];

    /// Parses `id1,id2,fx,fy,fz[,ftx,fty,ftz]` with `skip` for ignored columns.
    pub fn parse_list(text: &str) -> Result<Vec<ContactRole>, String> {
        let roles = text
            .split(',')
            .map(|name| {
                let name = name.trim();
                Self::NAMES
                    .iter()
                    .find(|(n, _)| *n == name)
                    .map(|(_, r)| *r)
                    .ok_or_else(|| {
                        format!(
                            "--contact-columns: unknown column role `{name}`; valid: {}",
                            Self::NAMES.map(|(n, _)| n).join(", ")
                        )
                    })
            })
            .collect::<Result<Vec<_>, _>>()?;
        use ContactRole::*;
        for need in [Id1, Id2, Fx, Fy, Fz] {
            let count = roles.iter().filter(|&&r| r == need).count();
            if count != 1 {
                let name = Self::NAMES.iter().find(|(_, r)| *r == need).unwrap().0;
                return Err(format!(
                    "--contact-columns `{text}`: `{name}` must appear exactly once (found {count})"
                ));
            }
        }
        let tangential = [Ftx, Fty, Ftz].map(|t| roles.iter().filter(|&&r| r == t).count());
        if tangential != [0, 0, 0] && tangential != [1, 1, 1] {
            return Err(format!(
                "--contact-columns `{text}`: give all of ftx, fty, ftz once, or none"
            ));
        }
        Ok(roles)
    }
}

/// One frame of an atoms dump.
#[derive(Clone, Debug)]
pub struct AtomFrame {
    pub timestep: u64,
    pub time: Option<f64>,
    pub cell: Matrix3<f64>,
    pub ids: Vec<u64>,
    pub positions: Vec<Vector3<f64>>,
    pub radii: Vec<f64>,
    pub masses: Vec<f64>,
    pub velocities: Vec<Vector3<f64>>,
    pub angular_velocities: Vec<Vector3<f64>>,
}

/// One frame of a pair dump: (id1, id2, force on id1).
#[derive(Clone, Debug)]
pub struct PairFrame {
    pub timestep: u64,
    pub pairs: Vec<(u64, u64, Vector3<f64>)>,
    /// The 1-based line of each pair, for messages about it.
    pub lines: Vec<usize>,
}

fn open(path: &Path) -> Result<Vec<String>, DumpError> {
    let err = |e: std::io::Error| DumpError {
        file: path.to_path_buf(),
        line: 0,
        message: format!("cannot read: {e}"),
    };
    let file = std::fs::File::open(path).map_err(err)?;
    let reader: Box<dyn Read> = if path.extension().is_some_and(|e| e == "gz") {
        Box::new(flate2::read::GzDecoder::new(file))
    } else {
        Box::new(file)
    };
    BufReader::new(reader)
        .lines()
        .collect::<Result<_, _>>()
        .map_err(err)
}

/// A cursor over the lines of one dump, for messages with line numbers.
struct Lines<'a> {
    path: &'a Path,
    lines: &'a [String],
    at: usize,
}

impl<'a> Lines<'a> {
    fn error(&self, line: usize, message: impl Into<String>) -> DumpError {
        DumpError {
            file: self.path.to_path_buf(),
            line,
            message: message.into(),
        }
    }

    /// The next line and its 1-based number.
    fn next(&mut self, what: &str) -> Result<(usize, &'a str), DumpError> {
        let line = self.lines.get(self.at).ok_or_else(|| {
            self.error(self.at, format!("the file ends where {what} was expected"))
        })?;
        self.at += 1;
        Ok((self.at, line.as_str()))
    }

    fn number<T: std::str::FromStr>(&mut self, what: &str) -> Result<T, DumpError> {
        let (k, line) = self.next(what)?;
        line.trim()
            .parse()
            .map_err(|_| self.error(k, format!("{what}: `{}` is not a number", line.trim())))
    }
}

/// Header of one frame, up to and including its `ITEM: ATOMS`/`ITEM: ENTRIES` line.
struct FrameHeader {
    timestep: u64,
    time: Option<f64>,
    count: usize,
    cell: Option<(Matrix3<f64>, Vector3<f64>)>,
    box_line: usize,
    columns: Vec<String>,
    columns_line: usize,
}

fn read_header(l: &mut Lines, body: &str) -> Result<Option<FrameHeader>, DumpError> {
    let mut h = FrameHeader {
        timestep: 0,
        time: None,
        count: 0,
        cell: None,
        box_line: 0,
        columns: Vec::new(),
        columns_line: 0,
    };
    let mut seen_timestep = false;
    loop {
        if l.at >= l.lines.len() {
            return if seen_timestep {
                Err(l.error(
                    l.at,
                    format!("the frame ends before its `ITEM: {body}` line"),
                ))
            } else {
                Ok(None)
            };
        }
        let (k, line) = l.next("an ITEM line")?;
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let Some(item) = line.strip_prefix("ITEM:") else {
            return Err(l.error(k, format!("expected an `ITEM:` line, found `{line}`")));
        };
        let item = item.trim();
        if item == "TIMESTEP" {
            h.timestep = l.number("the timestep")?;
            seen_timestep = true;
        } else if item == "TIME" {
            let t: f64 = l.number("the time")?;
            if !t.is_finite() {
                return Err(l.error(l.at, format!("the time is {t} (valid: finite)")));
            }
            h.time = Some(t);
        } else if item.starts_with("NUMBER OF") {
            h.count = l.number("the number of rows")?;
        } else if let Some(bounds) = item.strip_prefix("BOX BOUNDS") {
            h.box_line = k;
            h.cell = Some(read_box(l, bounds)?);
        } else if let Some(cols) = item.strip_prefix(body) {
            h.columns = cols.split_whitespace().map(str::to_string).collect();
            h.columns_line = k;
            return Ok(Some(h));
        } else {
            return Err(l.error(
                k,
                format!("unexpected `ITEM: {item}` (this reader wants `ITEM: {body}`)"),
            ));
        }
    }
}

/// Cell vectors (columns) and origin from a LAMMPS box header; the triclinic bounds
/// are the bounding box of the tilted cell (LAMMPS' Howto triclinic).
fn read_box(l: &mut Lines, flags: &str) -> Result<(Matrix3<f64>, Vector3<f64>), DumpError> {
    let triclinic = flags.split_whitespace().next() == Some("xy");
    let mut rows = [[0.0; 3]; 3];
    for (a, row) in rows.iter_mut().enumerate() {
        let (k, line) = l.next("a box bounds line")?;
        let v: Vec<f64> = line
            .split_whitespace()
            .map(|t| t.parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| l.error(k, format!("box bounds `{line}` are not numbers")))?;
        if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
            return Err(l.error(k, format!("box bounds `{line}`: {bad} (valid: finite)")));
        }
        let want = if triclinic { 3 } else { 2 };
        if v.len() != want {
            return Err(l.error(
                k,
                format!(
                    "box bounds line {} has {} numbers, expected {want}",
                    a + 1,
                    v.len()
                ),
            ));
        }
        row[..v.len()].copy_from_slice(&v);
    }
    let (xy, xz, yz) = (rows[0][2], rows[1][2], rows[2][2]);
    let xlo = rows[0][0] - 0f64.min(xy).min(xz).min(xy + xz);
    let xhi = rows[0][1] - 0f64.max(xy).max(xz).max(xy + xz);
    let ylo = rows[1][0] - 0f64.min(yz);
    let yhi = rows[1][1] - 0f64.max(yz);
    let (zlo, zhi) = (rows[2][0], rows[2][1]);
    let h = Matrix3::new(xhi - xlo, xy, xz, 0.0, yhi - ylo, yz, 0.0, 0.0, zhi - zlo);
    Ok((h, Vector3::new(xlo, ylo, zlo)))
}

fn parse_row(l: &Lines, k: usize, line: &str, width: usize) -> Result<Vec<f64>, DumpError> {
    let v: Vec<f64> = line
        .split_whitespace()
        .enumerate()
        .map(|(c, t)| {
            t.parse::<f64>()
                .map_err(|_| l.error(k, format!("column {} `{t}` is not a number", c + 1)))
        })
        .collect::<Result<_, _>>()?;
    if v.len() != width {
        return Err(l.error(
            k,
            format!("{} columns, but the header names {width}", v.len()),
        ));
    }
    Ok(v)
}

/// An atom id: a whole number ≥ 0 (a cast would turn −1, 2.5 or NaN into some id).
fn atom_id(l: &Lines, k: usize, v: f64) -> Result<u64, DumpError> {
    if v.fract() == 0.0 && (0.0..9.007e15).contains(&v) {
        Ok(v as u64)
    } else {
        Err(l.error(k, format!("atom id {v} is not a whole number >= 0")))
    }
}

/// Reads every frame of a LAMMPS/LIGGGHTS `dump custom` of atoms.
pub fn read_atoms(path: &Path) -> Result<Vec<AtomFrame>, DumpError> {
    let text = open(path)?;
    let mut l = Lines {
        path,
        lines: &text,
        at: 0,
    };
    let mut frames = Vec::new();
    while let Some(h) = read_header(&mut l, "ATOMS")? {
        let (cell, origin) = h
            .cell
            .ok_or_else(|| l.error(h.columns_line, "the frame has no `ITEM: BOX BOUNDS`"))?;
        if h.count == 0 {
            return Err(l.error(
                h.columns_line,
                format!("timestep {}: the frame has no atoms", h.timestep),
            ));
        }
        let volume = cell.determinant();
        if !(volume > 0.0 && volume.is_finite() && cell.try_inverse().is_some()) {
            return Err(l.error(
                h.box_line,
                format!(
                    "timestep {}: the box is singular (volume {volume:e}); \
                     each bound pair needs hi > lo",
                    h.timestep
                ),
            ));
        }
        let find = |names: &[&str]| h.columns.iter().position(|c| names.contains(&c.as_str()));
        let require = |names: &[&str]| {
            find(names).ok_or_else(|| {
                l.error(
                    h.columns_line,
                    format!("the atoms dump has no column `{}`", names.join("` or `")),
                )
            })
        };
        let id = require(&["id"])?;
        let (pos, scaled) = match find(&["x", "xu"]) {
            Some(_) => (
                [
                    require(&["x", "xu"])?,
                    require(&["y", "yu"])?,
                    require(&["z", "zu"])?,
                ],
                false,
            ),
            None => (
                [
                    require(&["x", "xu", "xs", "xsu"])?,
                    require(&["ys", "ysu"])?,
                    require(&["zs", "zsu"])?,
                ],
                true,
            ),
        };
        let (size, diameter) = match find(&["radius"]) {
            Some(c) => (c, false),
            None => (require(&["radius", "diameter"])?, true),
        };
        let mass = require(&["mass"])?;
        let vel = [require(&["vx"])?, require(&["vy"])?, require(&["vz"])?];
        let omega = match find(&["omegax"]) {
            Some(c) => Some([c, require(&["omegay"])?, require(&["omegaz"])?]),
            None => None,
        };
        let mut f = AtomFrame {
            timestep: h.timestep,
            time: h.time,
            cell,
            ids: Vec::with_capacity(h.count),
            positions: Vec::with_capacity(h.count),
            radii: Vec::with_capacity(h.count),
            masses: Vec::with_capacity(h.count),
            velocities: Vec::with_capacity(h.count),
            angular_velocities: Vec::with_capacity(h.count),
        };
        let mut seen: HashMap<u64, usize> = HashMap::with_capacity(h.count);
        for _ in 0..h.count {
            let (k, line) = l.next("an atom row")?;
            let v = parse_row(&l, k, line, h.columns.len())?;
            let atom = atom_id(&l, k, v[id])?;
            if let Some(first) = seen.insert(atom, k) {
                return Err(l.error(
                    k,
                    format!("atom id {atom} appears twice in this frame (first on line {first})"),
                ));
            }
            let mut used = vec![("position", pos.to_vec()), ("velocity", vel.to_vec())];
            used.push(("radius/diameter and mass", vec![size, mass]));
            if let Some(o) = omega {
                used.push(("angular velocity", o.to_vec()));
            }
            for (what, cols) in used {
                if let Some(&c) = cols.iter().find(|&&c| !v[c].is_finite()) {
                    return Err(l.error(
                        k,
                        format!(
                            "atom {atom}: {what} column `{}` is {} (valid: finite)",
                            h.columns[c], v[c]
                        ),
                    ));
                }
            }
            let p = Vector3::new(v[pos[0]], v[pos[1]], v[pos[2]]);
            f.ids.push(atom);
            f.positions.push(if scaled { origin + cell * p } else { p });
            let r = if diameter { 0.5 * v[size] } else { v[size] };
            if !(r > 0.0 && v[mass] > 0.0) {
                return Err(l.error(
                    k,
                    format!(
                        "atom {}: radius = {r} and mass = {} must be > 0",
                        v[id], v[mass]
                    ),
                ));
            }
            f.radii.push(r);
            f.masses.push(v[mass]);
            f.velocities
                .push(Vector3::new(v[vel[0]], v[vel[1]], v[vel[2]]));
            f.angular_velocities.push(match omega {
                Some(o) => Vector3::new(v[o[0]], v[o[1]], v[o[2]]),
                None => Vector3::zeros(),
            });
        }
        frames.push(f);
    }
    if frames.is_empty() {
        return Err(l.error(0, "no frame found (expected `ITEM: TIMESTEP`)"));
    }
    Ok(frames)
}

/// Reads every frame of a `dump local` of pairs, with one role per column.
pub fn read_pairs(path: &Path, roles: &[ContactRole]) -> Result<Vec<PairFrame>, DumpError> {
    let text = open(path)?;
    let mut l = Lines {
        path,
        lines: &text,
        at: 0,
    };
    let col = |r: ContactRole| roles.iter().position(|&x| x == r);
    use ContactRole::*;
    let (i1, i2) = (col(Id1).unwrap(), col(Id2).unwrap());
    let f = [col(Fx).unwrap(), col(Fy).unwrap(), col(Fz).unwrap()];
    let ft = col(Ftx).map(|x| [x, col(Fty).unwrap(), col(Ftz).unwrap()]);
    let mut frames = Vec::new();
    while let Some(h) = read_header(&mut l, "ENTRIES")? {
        if h.columns.len() != roles.len() {
            return Err(l.error(
                h.columns_line,
                format!(
                    "the pair dump has {} columns ({}) but --contact-columns names {} roles",
                    h.columns.len(),
                    h.columns.join(" "),
                    roles.len()
                ),
            ));
        }
        let mut pairs = Vec::with_capacity(h.count);
        let mut lines = Vec::with_capacity(h.count);
        for _ in 0..h.count {
            let (k, line) = l.next("a pair row")?;
            let v = parse_row(&l, k, line, roles.len())?;
            let (a, b) = (atom_id(&l, k, v[i1])?, atom_id(&l, k, v[i2])?);
            if a == b {
                return Err(l.error(
                    k,
                    format!("pair {a} {b}: an atom cannot be in contact with itself"),
                ));
            }
            let force_columns = f.iter().chain(ft.iter().flatten());
            if let Some(&c) = force_columns.clone().find(|&&c| !v[c].is_finite()) {
                return Err(l.error(
                    k,
                    format!(
                        "pair {a} {b}: force column {} is {} (valid: finite)",
                        c + 1,
                        v[c]
                    ),
                ));
            }
            let mut force = Vector3::new(v[f[0]], v[f[1]], v[f[2]]);
            if let Some(t) = ft {
                force += Vector3::new(v[t[0]], v[t[1]], v[t[2]]);
            }
            if !force.iter().all(|c| c.is_finite()) {
                return Err(l.error(
                    k,
                    format!("pair {a} {b}: the normal plus tangential force overflows"),
                ));
            }
            pairs.push((a, b, force));
            lines.push(k);
        }
        frames.push(PairFrame {
            timestep: h.timestep,
            pairs,
            lines,
        });
    }
    Ok(frames)
}

/// The shortest periodic image of `r` in the cell `h` (the rounded reduced vector and
/// its 26 neighbours are compared, which is exact for the tilts LAMMPS allows).
pub fn minimum_image(h: &Matrix3<f64>, h_inv: &Matrix3<f64>, r: &Vector3<f64>) -> Vector3<f64> {
    let s = h_inv * r;
    let base = s.map(|x| x - x.round());
    let mut best = h * base;
    for a in -1..=1 {
        for b in -1..=1 {
            for c in -1..=1 {
                let cand = h * (base + Vector3::new(a as f64, b as f64, c as f64));
                if cand.norm_squared() < best.norm_squared() {
                    best = cand;
                }
            }
        }
    }
    best
}

/// Matches atoms and pairs by timestep into snapshots. Velocities become fluctuations:
/// the mean velocity is removed, and with a velocity gradient `l` also the affine field
/// `l (x − x̄)` (e.g. `fix deform ... remap v` streams with it).
pub fn snapshots(
    atoms: &[AtomFrame],
    pairs: &[PairFrame],
    pairs_path: &Path,
    l: &Matrix3<f64>,
) -> Result<Vec<Snapshot>, DumpError> {
    let by_step: HashMap<u64, &PairFrame> = pairs.iter().map(|p| (p.timestep, p)).collect();
    atoms
        .iter()
        .map(|a| {
            let missing = || DumpError {
                file: pairs_path.to_path_buf(),
                line: 0,
                message: format!(
                    "no pair frame for timestep {} of the atoms dump",
                    a.timestep
                ),
            };
            let p = by_step.get(&a.timestep).ok_or_else(missing)?;
            snapshot(a, p, pairs_path, l)
        })
        .collect()
}

fn snapshot(
    a: &AtomFrame,
    p: &PairFrame,
    pairs_path: &Path,
    l: &Matrix3<f64>,
) -> Result<Snapshot, DumpError> {
    let index: HashMap<u64, usize> = a.ids.iter().enumerate().map(|(k, &id)| (id, k)).collect();
    // The atoms reader refuses a singular box and an empty frame; these guard frames
    // built by hand, and sums that overflow.
    let atoms_error = |message: String| DumpError {
        file: PathBuf::from("(atoms dump)"),
        line: 0,
        message,
    };
    let h_inv = a.cell.try_inverse().ok_or_else(|| {
        atoms_error(format!(
            "timestep {}: the atoms dump's box is singular",
            a.timestep
        ))
    })?;
    let n = a.positions.len() as f64;
    let x_mean = a.positions.iter().sum::<Vector3<f64>>() / n;
    let v_mean = a.velocities.iter().sum::<Vector3<f64>>() / n;
    if !(x_mean.iter().chain(v_mean.iter()).all(|c| c.is_finite()) && n > 0.0) {
        return Err(atoms_error(format!(
            "timestep {}: the mean position or velocity of the atoms is not finite \
             (no atoms, or values too large to sum)",
            a.timestep
        )));
    }
    let velocities = a
        .velocities
        .iter()
        .zip(&a.positions)
        .map(|(v, x)| v - v_mean - l * (x - x_mean))
        .collect();
    let contacts = p
        .pairs
        .iter()
        .enumerate()
        .map(|(row, &(id1, id2, force))| {
            let find = |id: u64| {
                index.get(&id).copied().ok_or_else(|| DumpError {
                    file: pairs_path.to_path_buf(),
                    line: p.lines.get(row).copied().unwrap_or(0),
                    message: format!(
                        "timestep {}: pair names atom id {id}, which the atoms dump lacks",
                        a.timestep
                    ),
                })
            };
            let (i, j) = (find(id1)?, find(id2)?);
            let branch = minimum_image(&a.cell, &h_inv, &(a.positions[i] - a.positions[j]));
            Ok(Contact {
                i,
                j,
                branch,
                force,
            })
        })
        .collect::<Result<_, DumpError>>()?;
    Ok(Snapshot {
        time: a.time,
        timestep: a.timestep,
        cell: a.cell,
        positions: a.positions.clone(),
        velocities,
        angular_velocities: a.angular_velocities.clone(),
        radii: a.radii.clone(),
        masses: a.masses.clone(),
        ids: a.ids.clone(),
        contacts,
    })
}
