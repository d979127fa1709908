use nalgebra::{Matrix3, Vector3};

/// One contact (or interacting pair) of a snapshot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    pub i: usize,
    pub j: usize,
    /// Branch vector from the centre of j (the periodic image that touches i) to the
    /// centre of i: `x_i − x_j`.
    pub branch: Vector3<f64>,
    /// Force on i from j (j receives its negative).
    pub force: Vector3<f64>,
}

/// Particles and contacts at one instant in a periodic cell.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Snapshot {
    /// Simulated time, where the source knows it (LAMMPS dumps carry it only with
    /// `dump_modify time yes`).
    pub time: Option<f64>,
    pub timestep: u64,
    /// Cell vectors as columns.
    pub cell: Matrix3<f64>,
    pub positions: Vec<Vector3<f64>>,
    /// Velocity fluctuations about the mean (affine) field.
    pub velocities: Vec<Vector3<f64>>,
    pub angular_velocities: Vec<Vector3<f64>>,
    pub radii: Vec<f64>,
    pub masses: Vec<f64>,
    pub ids: Vec<u64>,
    pub contacts: Vec<Contact>,
}

impl Snapshot {
    pub fn volume(&self) -> f64 {
        self.cell.determinant()
    }
}
