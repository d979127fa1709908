//! The engine behind a type-erased handle, for drivers that should be compiled once
//! whatever the contact law: [`Law`] is a built law (from a `ContactSpec`), and [`Rve`]
//! a system running it. One dynamic call per step; the kernel inside stays
//! monomorphised.

use super::{Counters, Options, System};
use crate::cell::Cell;
use crate::contact::{ClosedForm, ContactError, ContactLaw, Dissipation, MeanPair};
use crate::error::EngineError;
use crate::particles::Particles;
use grainlaw_cg::Snapshot;
use nalgebra::{Matrix3, Vector3};
use std::fmt::Debug;

/// A contact law built for a scene's mean pair.
pub trait Law: Send + Sync + Debug {
    /// Binary collision duration of a pair (reduced mass, effective radius) at `speed`.
    fn contact_time(&self, m_red: f64, r_eff: f64, speed: f64) -> f64;
    /// The normal stiffness scale of the mean pair (time step, servo).
    fn stiffness_scale(&self) -> f64;
    /// The `slot.name` coefficients a stage may change, with their valid ranges.
    fn coefficients(&self) -> Vec<(String, &'static str)>;
    /// Closed forms of a two-sphere collision, where they exist.
    fn closed_form(&self, m_red: f64, r_eff: f64, v_n: f64, v_t: f64) -> ClosedForm;
    /// A periodic system of `particles` in `cell` with this law.
    fn system(
        &self,
        particles: Particles,
        cell: Cell,
        options: Options,
    ) -> Result<Box<dyn Rve>, EngineError>;
    fn clone_box(&self) -> Box<dyn Law>;
}

/// A law with the mean pair it was built for.
#[derive(Clone, Debug)]
pub struct Built<L> {
    law: L,
    pair: MeanPair,
}

impl<L: ContactLaw> Built<L> {
    pub fn new(law: L, pair: MeanPair) -> Self {
        Built { law, pair }
    }

    /// The law's type and every parameter as built, for the mean pair (`{:?}` writes
    /// an `f64` so that it reads back exactly: equal strings, equal laws).
    fn identity(&self) -> String {
        format!(
            "{} {:?} {:?}",
            std::any::type_name::<L>(),
            self.law,
            self.pair
        )
    }
}

impl<L: ContactLaw> Law for Built<L> {
    fn contact_time(&self, m_red: f64, r_eff: f64, speed: f64) -> f64 {
        self.law.contact_time(m_red, r_eff, speed)
    }

    fn stiffness_scale(&self) -> f64 {
        self.law.stiffness_scale(&self.pair)
    }

    fn coefficients(&self) -> Vec<(String, &'static str)> {
        self.law.coefficients()
    }

    fn closed_form(&self, m_red: f64, r_eff: f64, v_n: f64, v_t: f64) -> ClosedForm {
        self.law.closed_form(m_red, r_eff, v_n, v_t)
    }

    fn system(
        &self,
        particles: Particles,
        cell: Cell,
        options: Options,
    ) -> Result<Box<dyn Rve>, EngineError> {
        let sys = System::new(particles, cell, self.law.clone(), options)?;
        Ok(Box::new(Running {
            sys,
            built: self.clone(),
        }))
    }

    fn clone_box(&self) -> Box<dyn Law> {
        Box::new(self.clone())
    }
}

impl Clone for Box<dyn Law> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}

/// A periodic RVE as the driver sees it: steps, the state, and the law's coefficients.
pub trait Rve: Send + Sync {
    fn step(&mut self) -> Result<(), EngineError>;
    /// `n` steps in one call (the engine's loop, no dynamic call per step).
    fn run(&mut self, n: u64) -> Result<(), EngineError>;
    fn particles(&self) -> &Particles;
    /// Translational and angular fluctuation velocities, for background damping.
    fn velocities_mut(&mut self) -> (&mut [Vector3<f64>], &mut [Vector3<f64>]);
    fn cell(&self) -> &Cell;
    fn velocity_gradient(&self) -> Matrix3<f64>;
    fn set_velocity_gradient(&mut self, l: Matrix3<f64>);
    fn deformation(&self) -> &Matrix3<f64>;
    fn dt(&self) -> f64;
    fn contact_time(&self) -> f64;
    fn time(&self) -> f64;
    fn counters(&self) -> Counters;
    fn stress_parts(&self) -> (Matrix3<f64>, Matrix3<f64>);
    fn fluctuation_power(&self) -> f64;
    fn kinetic_energy(&self) -> f64;
    fn elastic_energy(&self) -> f64;
    /// The energy the contacts dissipated since the start, by mechanism.
    fn dissipation(&self) -> Dissipation;
    fn contact_count(&self) -> usize;
    fn volume_fraction(&self) -> f64;
    fn snapshot(&self) -> Snapshot;
    /// The law's normal stiffness scale at the mean pair (time step, servo).
    fn stiffness_scale(&self) -> f64;
    /// The `slot.name` coefficients a stage may change.
    fn coefficients(&self) -> Vec<(String, &'static str)>;
    /// Change one coefficient of the running law.
    fn set_coefficient(&mut self, slot: &str, name: &str, value: f64) -> Result<(), ContactError>;
    /// Every coefficient back to the law as built.
    fn reset_law(&mut self);
    /// The engine's whole state as bytes (not the law: it is rebuilt from the scene),
    /// to continue bit for bit with [`Rve::restore`].
    fn checkpoint(&self) -> Vec<u8>;
    /// Replaces the state by one from [`Rve::checkpoint`] of a system with the same
    /// law as built; refused (the state unchanged) otherwise. The coefficients a stage
    /// changed are not in it: the driver sets them again.
    fn restore(&mut self, bytes: &[u8]) -> Result<(), EngineError>;
    fn clone_box(&self) -> Box<dyn Rve>;
}

impl Clone for Box<dyn Rve> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}

#[derive(Clone)]
struct Running<L: ContactLaw> {
    sys: System<L>,
    built: Built<L>,
}

impl<L: ContactLaw> Rve for Running<L> {
    fn step(&mut self) -> Result<(), EngineError> {
        self.sys.step()
    }
    fn run(&mut self, n: u64) -> Result<(), EngineError> {
        self.sys.run(n)
    }
    fn particles(&self) -> &Particles {
        &self.sys.particles
    }
    fn velocities_mut(&mut self) -> (&mut [Vector3<f64>], &mut [Vector3<f64>]) {
        let p = &mut self.sys.particles;
        (&mut p.v, &mut p.w)
    }
    fn cell(&self) -> &Cell {
        self.sys.cell()
    }
    fn velocity_gradient(&self) -> Matrix3<f64> {
        self.sys.velocity_gradient
    }
    fn set_velocity_gradient(&mut self, l: Matrix3<f64>) {
        self.sys.velocity_gradient = l;
    }
    fn deformation(&self) -> &Matrix3<f64> {
        self.sys.deformation()
    }
    fn dt(&self) -> f64 {
        self.sys.dt()
    }
    fn contact_time(&self) -> f64 {
        self.sys.contact_time()
    }
    fn time(&self) -> f64 {
        self.sys.time
    }
    fn counters(&self) -> Counters {
        self.sys.counters
    }
    fn stress_parts(&self) -> (Matrix3<f64>, Matrix3<f64>) {
        self.sys.stress_parts()
    }
    fn fluctuation_power(&self) -> f64 {
        self.sys.fluctuation_power()
    }
    fn kinetic_energy(&self) -> f64 {
        self.sys.kinetic_energy()
    }
    fn elastic_energy(&self) -> f64 {
        self.sys.elastic_energy()
    }
    fn dissipation(&self) -> Dissipation {
        self.sys.dissipation()
    }
    fn contact_count(&self) -> usize {
        self.sys.contact_count()
    }
    fn volume_fraction(&self) -> f64 {
        self.sys.volume_fraction()
    }
    fn snapshot(&self) -> Snapshot {
        self.sys.snapshot()
    }
    fn stiffness_scale(&self) -> f64 {
        self.built.stiffness_scale()
    }
    fn coefficients(&self) -> Vec<(String, &'static str)> {
        self.sys.law().coefficients()
    }
    fn set_coefficient(&mut self, slot: &str, name: &str, value: f64) -> Result<(), ContactError> {
        self.sys.law_mut().set(slot, name, value)
    }
    fn reset_law(&mut self) {
        *self.sys.law_mut() = self.built.law.clone();
    }
    fn checkpoint(&self) -> Vec<u8> {
        self.sys.checkpoint(&self.built.identity())
    }
    fn restore(&mut self, bytes: &[u8]) -> Result<(), EngineError> {
        self.sys.restore(bytes, &self.built.identity())
    }
    fn clone_box(&self) -> Box<dyn Rve> {
        Box::new(self.clone())
    }
}
