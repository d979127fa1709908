//! grainlaw: DEM element tests, coarse graining and constitutive tables for granular
//! materials. This crate holds the command-line front end and the experiment runners;
//! the engine is `grainlaw-rve`, coarse graining `grainlaw-cg`.

pub mod bench;
pub mod cg;
pub mod collide;
pub mod output;
