//! Initial states: LAMMPS data files (`atom_style sphere`), periodic tiling.

use crate::cell::Cell;
use crate::particles::Particles;
use nalgebra::{Matrix3, Vector3};
use std::io::Read;
use std::path::Path;

/// A packing: spheres in a periodic cell.
#[derive(Clone, Debug)]
pub struct Packing {
    pub particles: Particles,
    pub cell: Cell,
}

/// An atom id of a data file: a whole number (LAMMPS writes ids as integers).
fn data_id(text: &str, at: usize) -> Result<u64, String> {
    text.parse::<u64>()
        .map_err(|_| format!("line {at}: atom id '{text}' is not a whole number >= 0"))
}

impl Packing {
    /// Replicate the cell `nx × ny × nz` times: a valid packing of `nx ny nz N` spheres
    /// at the same volume fraction (used to scale benchmark scenes).
    pub fn tiled(&self, nx: usize, ny: usize, nz: usize) -> Packing {
        let h = *self.cell.matrix();
        let mut p = Particles::default();
        for a in 0..nx {
            for b in 0..ny {
                for c in 0..nz {
                    let shift = h * Vector3::new(a as f64, b as f64, c as f64);
                    for i in 0..self.particles.len() {
                        let k = p.len();
                        p.push_with_mass(
                            self.particles.x[i] + shift,
                            self.particles.radius[i],
                            self.particles.mass(i),
                        );
                        p.v[k] = self.particles.v[i];
                        p.w[k] = self.particles.w[i];
                    }
                }
            }
        }
        let big = h * Matrix3::from_diagonal(&Vector3::new(nx as f64, ny as f64, nz as f64));
        Packing {
            particles: p,
            cell: Cell::new(big).expect("a tiled cell is a valid cell"),
        }
    }

    /// Read a LAMMPS data file written by `write_data` with `atom_style sphere`
    /// (`id type diameter density x y z [ix iy iz]`, optional `Velocities` section
    /// `id vx vy vz wx wy wz`). Gzip-compressed files (`.gz`) are read too.
    pub fn read_lammps_data(path: &Path) -> Result<Packing, String> {
        let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut text = String::new();
        let read = if path.extension().is_some_and(|e| e == "gz") {
            flate2::read::GzDecoder::new(file).read_to_string(&mut text)
        } else {
            std::io::BufReader::new(file).read_to_string(&mut text)
        };
        read.map_err(|e| format!("{}: {e}", path.display()))?;
        Self::parse_lammps_data(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Parses the text of a data file. A file cut short (fewer atom or velocity rows
    /// than the header's `N atoms`, a row cut mid-line) is refused with the line and
    /// what is missing, as are non-finite numbers, repeated ids and sizes ≤ 0.
    pub fn parse_lammps_data(text: &str) -> Result<Packing, String> {
        let mut lo = [0.0; 3];
        let mut len = [0.0; 3];
        let mut tilt = [0.0; 3];
        let mut declared: Option<(usize, usize)> = None;
        let mut atoms: Vec<(u64, f64, f64, Vector3<f64>)> = Vec::new();
        let mut atom_line: std::collections::HashMap<u64, usize> = Default::default();
        let mut vel: std::collections::HashMap<u64, (Vector3<f64>, Vector3<f64>)> =
            Default::default();
        let mut velocities_seen = false;
        let mut section = "";
        let mut last_line = 0;
        for (lineno, raw) in text.lines().enumerate() {
            let at = lineno + 1;
            last_line = at;
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let num = |s: &str| -> Result<f64, String> {
                match s.parse::<f64>() {
                    Ok(v) if v.is_finite() => Ok(v),
                    Ok(v) => Err(format!("line {at}: {v} (valid: a finite number)")),
                    Err(_) => Err(format!("line {at}: '{s}' is not a number")),
                }
            };
            let f: Vec<&str> = line.split_whitespace().collect();
            match f.as_slice() {
                [a, b, "xlo", "xhi"] => (lo[0], len[0]) = (num(a)?, num(b)? - num(a)?),
                [a, b, "ylo", "yhi"] => (lo[1], len[1]) = (num(a)?, num(b)? - num(a)?),
                [a, b, "zlo", "zhi"] => (lo[2], len[2]) = (num(a)?, num(b)? - num(a)?),
                [a, b, c, "xy", "xz", "yz"] => tilt = [num(a)?, num(b)?, num(c)?],
                [n, "atoms"] if !matches!(section, "atoms" | "velocities") => {
                    let n = n
                        .parse::<usize>()
                        .map_err(|_| format!("line {at}: '{n} atoms' is not a count"))?;
                    declared = Some((n, at));
                }
                ["Atoms", ..] => section = "atoms",
                ["Velocities", ..] => {
                    section = "velocities";
                    velocities_seen = true;
                }
                [word, ..] if word.chars().next().is_some_and(|c| c.is_alphabetic()) => {
                    section = "other"
                }
                _ if section == "atoms" => {
                    if f.len() != 7 && f.len() != 10 {
                        return Err(format!(
                            "line {at}: an atom_style sphere line needs 'id type diameter \
                             density x y z [ix iy iz]' (7 or 10 fields), got {} — \
                             a file cut mid-line?",
                            f.len()
                        ));
                    }
                    let id = data_id(f[0], at)?;
                    let d = num(f[2])?;
                    let rho = num(f[3])?;
                    let mass = std::f64::consts::PI / 6.0 * d * d * d * rho;
                    // The engine stores 1/m: both must be normal floats.
                    if !(d > 0.0 && rho > 0.0 && mass.is_normal() && mass.recip().is_normal()) {
                        return Err(format!(
                            "line {at}: atom {id}: diameter {d} and density {rho} \
                             (valid: > 0, with a mass π/6 d³ ρ = {mass:e} and its inverse \
                             normal finite numbers)"
                        ));
                    }
                    if let Some(first) = atom_line.insert(id, at) {
                        return Err(format!(
                            "line {at}: atom id {id} appears twice (first on line {first})"
                        ));
                    }
                    let x = Vector3::new(num(f[4])?, num(f[5])?, num(f[6])?);
                    atoms.push((id, d, rho, x));
                }
                _ if section == "velocities" => {
                    if f.len() != 7 {
                        return Err(format!(
                            "line {at}: a Velocities line needs 'id vx vy vz wx wy wz' \
                             (7 fields), got {} — a file cut mid-line?",
                            f.len()
                        ));
                    }
                    let id = data_id(f[0], at)?;
                    if !atom_line.contains_key(&id) {
                        return Err(format!(
                            "line {at}: velocities of atom {id}, which the Atoms section lacks"
                        ));
                    }
                    let v = Vector3::new(num(f[1])?, num(f[2])?, num(f[3])?);
                    let w = Vector3::new(num(f[4])?, num(f[5])?, num(f[6])?);
                    if vel.insert(id, (v, w)).is_some() {
                        return Err(format!("line {at}: velocities of atom {id} appear twice"));
                    }
                }
                _ => {}
            }
        }
        if atoms.is_empty() {
            return Err("no Atoms section with atom_style sphere lines".into());
        }
        if let Some((n, at)) = declared {
            if atoms.len() != n {
                return Err(format!(
                    "line {at} declares {n} atoms, the Atoms section has {} — \
                     a truncated file? (it ends at line {last_line})",
                    atoms.len()
                ));
            }
        }
        if velocities_seen && vel.len() != atoms.len() {
            let missing = atoms
                .iter()
                .find(|a| !vel.contains_key(&a.0))
                .map_or(0, |a| a.0);
            return Err(format!(
                "the Velocities section has {} rows for {} atoms (atom {missing} and \
                 others missing) — a truncated file? (it ends at line {last_line})",
                vel.len(),
                atoms.len()
            ));
        }
        let h = Matrix3::new(
            len[0], tilt[0], tilt[1], 0.0, len[1], tilt[2], 0.0, 0.0, len[2],
        );
        let cell = Cell::new(h).ok_or("the box is degenerate")?;
        let origin = Vector3::from(lo);
        let mut particles = Particles::default();
        for (id, d, rho, x) in atoms {
            let k = particles.len();
            particles.push(x - origin, 0.5 * d, rho);
            particles.id[k] = id;
            if let Some((v, w)) = vel.get(&id) {
                particles.v[k] = *v;
                particles.w[k] = *w;
            }
        }
        Ok(Packing { particles, cell })
    }

    /// Write a LAMMPS data file (`atom_style sphere`) of this packing.
    pub fn to_lammps_data(&self) -> String {
        use std::fmt::Write;
        let h = self.cell.matrix();
        let p = &self.particles;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "LAMMPS data file written by grainlaw\n\n{} atoms\n1 atom types\n",
            p.len()
        );
        let _ = writeln!(
            s,
            "0 {:.17e} xlo xhi\n0 {:.17e} ylo yhi\n0 {:.17e} zlo zhi",
            h[(0, 0)],
            h[(1, 1)],
            h[(2, 2)]
        );
        let _ = writeln!(
            s,
            "{:.17e} {:.17e} {:.17e} xy xz yz\n\nAtoms # sphere\n",
            h[(0, 1)],
            h[(0, 2)],
            h[(1, 2)]
        );
        for i in 0..p.len() {
            let d = 2.0 * p.radius[i];
            let rho = p.mass(i) / p.volume(i);
            let x = self.cell.wrap(&p.x[i]).0;
            let _ = writeln!(
                s,
                "{} 1 {:.17e} {:.17e} {:.17e} {:.17e} {:.17e}",
                i + 1,
                d,
                rho,
                x[0],
                x[1],
                x[2]
            );
        }
        let _ = writeln!(s, "\nVelocities\n");
        for i in 0..p.len() {
            let (v, w) = (p.v[i], p.w[i]);
            let _ = writeln!(
                s,
                "{} {:.17e} {:.17e} {:.17e} {:.17e} {:.17e} {:.17e}",
                i + 1,
                v[0],
                v[1],
                v[2],
                w[0],
                w[1],
                w[2]
            );
        }
        s
    }
}
