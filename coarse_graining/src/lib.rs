//! grainlaw-cg: coarse graining of particle snapshots into continuum quantities.
//!
//! It defines [`Snapshot`], the exchange type: the DEM engine emits it, and readers of
//! other codes' dumps produce it. It knows nothing of any engine.

mod snapshot;

pub use snapshot::{Contact, Snapshot};
