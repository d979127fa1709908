//! grainlaw: DEM element tests, coarse graining and constitutive tables for granular
//! materials. This crate is laid out along the data flow:
//!
//! - [`scene`]: what a user asks for (particles, contact law by name, preparation,
//!   stages), validated before anything runs;
//! - [`driver`]: one RVE driven along a scene (mixed control, preparation, stages,
//!   probes), on a type-erased engine so it is compiled once;
//! - [`analysis`]: fits of constitutive relations;
//! - [`studies`]: many RVEs at once (the constitutive table of a sweep);
//! - [`outputs`]: series, NetCDF, VTK and plots, written atomically;
//! - [`cli`]: the commands, where errors become messages.
//!
//! The engine is `grainlaw-rve`, coarse graining `grainlaw-cg`.

pub mod analysis;
pub mod cli;
pub mod driver;
pub mod outputs;
pub mod scene;
pub mod studies;
