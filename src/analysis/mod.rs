//! Constitutive relations fitted to DEM series.

pub mod fit;
