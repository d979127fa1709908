//! grainlaw-rve: a DEM engine for periodic, deformable representative volume elements
//! of spheres.
//!
//! - [`cell`]: the periodic cell `H`, its affine deformation and basis reduction;
//! - [`particles`]: spheres as a structure of arrays;
//! - [`contact`]: contact laws composed at compile time, chosen by name from a scene's
//!   `[contact]` tables through the registry;
//! - [`neighbor`]: linked cells in reduced coordinates, sorted pair lists with history;
//! - [`system`]: the time loop (velocity Verlet, SLLOD form), forces, energies, and the
//!   type-erased [`Rve`] the drivers hold;
//! - [`collision`]: the two-sphere collision experiment;
//! - [`packing`]: initial states (LAMMPS data files, tiling).

pub mod cell;
pub mod collision;
pub mod contact;
pub mod error;
pub mod neighbor;
pub mod packing;
pub mod particles;
pub mod system;

pub use cell::Cell;
pub use error::EngineError;
pub use particles::Particles;
pub use system::{Built, Law, Options, Rve, System, TimeStepPolicy};
