//! Legacy VTK files for ParaView: particles as points (radius, velocity fluctuation,
//! force) and contacts as lines (normal force). Hand-written: the format is a few
//! lines of text, and the one crate for it (vtkio 0.6) pulls in an outdated parser.

use super::atomically;
use grainlaw_cg::Snapshot;
use nalgebra::Vector3;
use std::fmt::Write;
use std::path::Path;

fn header(title: &str) -> String {
    format!("# vtk DataFile Version 3.0\n{title}\nASCII\nDATASET POLYDATA\n")
}

fn vectors(out: &mut String, name: &str, v: &[Vector3<f64>]) {
    let _ = writeln!(out, "VECTORS {name} double");
    for x in v {
        let _ = writeln!(out, "{} {} {}", x.x, x.y, x.z);
    }
}

/// Writes `particles_NNNNNN.vtk` and `contacts_NNNNNN.vtk` into `dir`.
pub fn write(
    dir: &Path,
    index: usize,
    s: &Snapshot,
    forces: &[Vector3<f64>],
) -> Result<(), String> {
    let n = s.positions.len();
    let mut p = header(&format!("grainlaw particles, step {}", s.timestep));
    let _ = writeln!(p, "POINTS {n} double");
    for x in &s.positions {
        let _ = writeln!(p, "{} {} {}", x.x, x.y, x.z);
    }
    let _ = writeln!(p, "VERTICES {n} {}", 2 * n);
    for k in 0..n {
        let _ = writeln!(p, "1 {k}");
    }
    let _ = writeln!(
        p,
        "POINT_DATA {n}\nSCALARS radius double 1\nLOOKUP_TABLE default"
    );
    for r in &s.radii {
        let _ = writeln!(p, "{r}");
    }
    vectors(&mut p, "velocity", &s.velocities);
    vectors(&mut p, "force", forces);

    let m = s.contacts.len();
    let mut c = header(&format!("grainlaw contacts, step {}", s.timestep));
    let _ = writeln!(c, "POINTS {} double", 2 * m);
    for k in &s.contacts {
        let (a, b) = (s.positions[k.i], s.positions[k.i] - k.branch);
        let _ = writeln!(c, "{} {} {}\n{} {} {}", a.x, a.y, a.z, b.x, b.y, b.z);
    }
    let _ = writeln!(c, "LINES {m} {}", 3 * m);
    for k in 0..m {
        let _ = writeln!(c, "2 {} {}", 2 * k, 2 * k + 1);
    }
    let _ = writeln!(
        c,
        "CELL_DATA {m}\nSCALARS normal_force double 1\nLOOKUP_TABLE default"
    );
    for k in &s.contacts {
        let l = k.branch.norm();
        let _ = writeln!(
            c,
            "{}",
            if l > 0.0 {
                k.force.dot(&k.branch) / l
            } else {
                0.0
            }
        );
    }
    for (name, text) in [("particles", p), ("contacts", c)] {
        let path = dir.join(format!("{name}_{index:06}.vtk"));
        atomically(&path, |tmp| {
            std::fs::write(tmp, &text).map_err(|e| format!("{}: {e}", path.display()))
        })?;
    }
    Ok(())
}
