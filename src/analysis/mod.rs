//! Constitutive relations fitted to DEM series.

pub mod calibrate;
pub mod fit;
pub mod least_squares;
