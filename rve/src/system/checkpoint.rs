//! The engine's state as bytes, so that a run killed between two steps continues bit
//! for bit: everything the next step reads and nothing derived that the step rebuilds
//! itself. The law is not stored: it is rebuilt from the scene, and its identity is
//! kept to refuse a state of another law.
//!
//! What the next step reads: positions, velocities and the forces and torques of the
//! last evaluation (the first half kick uses them), the cell, the velocity gradient,
//! the deformation, time and counters, the pair list in its order with each pair's
//! history and last distance, the per-pair forces and position corrections (carried
//! over at the next rebuild), the predicted velocities, the dissipation totals and the
//! reference of the rebuild criterion. What is read between steps: the per-block virial
//! of the last evaluation (taken at the positions before the step's position
//! corrections, so not recomputable from the state). Rebuilt on restore: the
//! segments of the pair list and their cross entries, and the far ends each block
//! fetches ahead (functions of the list). Not
//! state: the per-block dissipation of the last step (every block is overwritten by the
//! next force evaluation before it is read).
//!
//! The encoding is MessagePack (structs as arrays): an `f64` is its 8 bytes, so every
//! value (NaN and ±∞ included) comes back with the same bits.

use super::forces::{Body, BLOCK};
use super::prefetch::FarEnds;
use super::segments::Segments;
use super::{Counters, System};
use crate::cell::Cell;
use crate::contact::{ContactLaw, Dissipation, PairForce};
use crate::error::EngineError;
use crate::neighbor::Pair;
use crate::particles::Particles;
use nalgebra::{Matrix3, Vector3};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// The state of a [`System`], with the identity of the law it ran.
#[derive(Serialize, Deserialize)]
#[serde(bound(serialize = "H: Serialize", deserialize = "H: DeserializeOwned"))]
struct State<H> {
    law: String,
    particles: Particles,
    cell: Cell,
    velocity_gradient: Matrix3<f64>,
    deformation: Matrix3<f64>,
    dt: f64,
    contact_time: f64,
    time: f64,
    counters: Counters,
    skin: f64,
    list_cutoff: f64,
    pairs: Vec<Pair<H>>,
    pair_force: Vec<PairForce>,
    pair_nudge: Vec<Vector3<f64>>,
    v_pred: Vec<Vector3<f64>>,
    w_pred: Vec<Vector3<f64>>,
    dissipated: Dissipation,
    block_virial: Vec<Matrix3<f64>>,
    s_at_build: Vec<Vector3<f64>>,
    h_at_build_inv: Matrix3<f64>,
}

fn corrupt(what: impl std::fmt::Display) -> EngineError {
    EngineError::Checkpoint(format!("the engine state is damaged ({what})"))
}

impl<L: ContactLaw> System<L> {
    /// The state as bytes; `law` identifies the law as built (see
    /// [`System::restore`]).
    pub fn checkpoint(&self, law: &str) -> Vec<u8> {
        let state = State {
            law: law.to_string(),
            particles: self.particles.clone(),
            cell: self.cell.clone(),
            velocity_gradient: self.velocity_gradient,
            deformation: self.deformation,
            dt: self.dt,
            contact_time: self.contact_time,
            time: self.time,
            counters: self.counters,
            skin: self.skin,
            list_cutoff: self.list_cutoff,
            pairs: self.pairs.clone(),
            pair_force: self.pair_force.clone(),
            pair_nudge: self.pair_nudge.clone(),
            v_pred: self.bodies.iter().map(|b| b.v_pred).collect(),
            w_pred: self.bodies.iter().map(|b| b.w_pred).collect(),
            dissipated: self.dissipated,
            block_virial: self.block_virial.clone(),
            s_at_build: self.s_at_build.clone(),
            h_at_build_inv: self.h_at_build_inv,
        };
        // Encoding into memory fails only for types serde cannot describe (none here).
        rmp_serde::to_vec(&state).expect("the engine state encodes")
    }

    /// Replaces the state by one from [`System::checkpoint`]. Refused, with the state
    /// left as it was, when the bytes do not decode, are inconsistent, or were written
    /// with another law than `law`.
    pub fn restore(&mut self, bytes: &[u8], law: &str) -> Result<(), EngineError> {
        let s: State<L::History> = rmp_serde::from_slice(bytes).map_err(corrupt)?;
        if s.law != law {
            return Err(EngineError::Checkpoint(
                "the state was written with another contact law, or other parameters of \
                 it, than this scene's"
                    .into(),
            ));
        }
        let n = s.particles.len();
        let p = &s.particles;
        let per_particle = [
            p.v.len(),
            p.w.len(),
            p.force.len(),
            p.torque.len(),
            p.radius.len(),
            p.inv_mass.len(),
            p.inv_inertia.len(),
            p.id.len(),
            s.v_pred.len(),
            s.w_pred.len(),
            s.s_at_build.len(),
        ];
        if n == 0 || per_particle.iter().any(|&m| m != n) {
            return Err(corrupt("particle arrays of different lengths"));
        }
        let m = s.pairs.len();
        if s.pair_force.len() != m || s.pair_nudge.len() != m {
            return Err(corrupt("pair arrays of different lengths"));
        }
        if s.block_virial.len() != m.div_ceil(BLOCK) {
            return Err(corrupt("virial blocks for another number of pairs"));
        }
        if let Some(bad) = s
            .pairs
            .iter()
            .find(|q| q.i >= q.j || q.j as usize >= n || q.shift >= 27)
        {
            return Err(corrupt(format!(
                "pair ({}, {}) of {n} particles",
                bad.i, bad.j
            )));
        }
        // The segments of the sums are cut along the list's order.
        if s.pairs
            .windows(2)
            .any(|w| (w[0].i, w[0].j) >= (w[1].i, w[1].j))
        {
            return Err(corrupt("pair list out of order"));
        }
        self.particles = s.particles;
        self.cell = s.cell;
        self.velocity_gradient = s.velocity_gradient;
        self.deformation = s.deformation;
        self.dt = s.dt;
        self.contact_time = s.contact_time;
        self.time = s.time;
        self.counters = s.counters;
        self.skin = s.skin;
        self.list_cutoff = s.list_cutoff;
        self.pairs = s.pairs;
        self.pair_force = s.pair_force;
        self.pair_nudge = s.pair_nudge;
        self.segments = Segments::new(n, &self.pairs, self.shared());
        self.far_ends = FarEnds::new(&self.pairs);
        self.bodies = Body::of(&self.particles);
        for ((b, v), w) in self.bodies.iter_mut().zip(s.v_pred).zip(s.w_pred) {
            (b.v_pred, b.w_pred) = (v, w);
        }
        self.block_dissipation.clear();
        self.dissipated = s.dissipated;
        self.block_virial = s.block_virial;
        self.s_at_build = s.s_at_build;
        self.h_at_build_inv = s.h_at_build_inv;
        Ok(())
    }
}
