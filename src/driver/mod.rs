//! One RVE driven along a scene: [`control`] (the mixed stress/strain control and its
//! servo), [`experiment`] (preparation, stages, energy bookkeeping, rows), [`probe`]
//! (the tangent stiffness by strain probes), [`network`] (adhesive contacts, plastic
//! overlap, the contact-force stress scale), [`checkpoint`] (the run's state on disk, to
//! resume it bit for bit).

pub mod checkpoint;
pub mod control;
pub mod experiment;
pub mod network;
pub mod probe;
