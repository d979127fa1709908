//! grainlaw: DEM element tests, coarse graining and constitutive tables for granular
//! materials. This crate holds the command-line front end and the experiment runners;
//! the engine is `grainlaw-rve`, coarse graining `grainlaw-cg`.

pub mod bench;
pub mod cg;
pub mod collide;
pub mod control;
pub mod element;
pub mod fit;
pub mod generate;
pub mod output;
pub mod plot;
pub mod probe;
pub mod run;
pub mod scene;
pub mod series;
pub mod table;
pub mod vtk;
