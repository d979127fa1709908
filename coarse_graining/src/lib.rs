//! grainlaw-cg: coarse graining of particle snapshots into continuum quantities.
//!
//! It defines [`Snapshot`], the exchange type: the DEM engine emits it, and readers of
//! other codes' dumps ([`lammps`]) produce it. It knows nothing of any engine.

pub mod fields;
pub mod invariants;
pub mod lammps;
pub mod rattlers;
mod snapshot;
pub mod tensors;

pub use fields::{Fields, Kernel};
pub use rattlers::RattlerRule;
pub use snapshot::{Contact, Snapshot};
pub use tensors::{sphere_mass, sphere_volume, Tensors};
