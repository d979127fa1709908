//! Contact laws, composed at compile time in the taxonomy of Luding's lectures and of
//! LAMMPS' granular sub-models: a normal part, a tangential (sliding) part, and slots
//! for rolling and torsion resistance. A part a scene does not use is a zero-sized type
//! whose force is a constant zero, so after inlining the compiler removes it from the
//! kernel: a scene pays only for the physics it uses.
//!
//! Conventions: the normal `n` points from `j` to `i`; forces and torques are those on
//! `i` unless named otherwise; the overlap `δ = r_i + r_j − |r_ij| > 0` in contact.

mod normal;
mod tangential;

pub use normal::{Hertz, LinearSpringDashpot, NormalForce, NormalLaw};
pub use tangential::{CoulombSpring, Frictionless, TangentialLaw};

use nalgebra::Vector3;
use std::fmt::Debug;

/// Geometry and kinematics of one contact at the force evaluation of step n+1.
///
/// Two velocities are carried: the half-step ones (`*_half`, consistent with the
/// position update `x_{n+1} = x_n + dt v_{n+1/2}`), which increment the elastic springs,
/// and the predicted end-of-step ones (`v_n + dt a_n`, second-order accurate), which
/// drive the dashpots. LAMMPS and MercuryDPM use the half-step velocity for both, which
/// lags the dashpot by dt/2 and makes restitution and contact duration first-order in dt.
#[derive(Clone, Copy, Debug)]
pub struct ContactState {
    /// Unit normal from j to i.
    pub n: Vector3<f64>,
    /// Overlap δ (negative: a gap, for long-range laws).
    pub overlap: f64,
    /// dδ/dt, positive while approaching (predicted end-of-step velocities).
    pub overlap_rate: f64,
    /// Relative tangential velocity of the contact points, i relative to j (predicted).
    pub vt: Vector3<f64>,
    /// The same at the half step, for spring increments.
    pub vt_half: Vector3<f64>,
    /// ω_i − ω_j (predicted), for rolling and torsion.
    pub w_rel: Vector3<f64>,
    /// ω_i − ω_j at the half step.
    pub w_rel_half: Vector3<f64>,
    pub radius_i: f64,
    pub radius_j: f64,
    /// Reduced mass m_i m_j / (m_i + m_j).
    pub m_red: f64,
    /// Effective radius R* = r_i r_j / (r_i + r_j).
    pub r_eff: f64,
}

impl ContactState {
    /// Distance from the centre of i to the contact point (`r_i − δ/2`, the lecture's a_i).
    pub fn arm_i(&self) -> f64 {
        self.radius_i - 0.5 * self.overlap
    }

    pub fn arm_j(&self) -> f64 {
        self.radius_j - 0.5 * self.overlap
    }

    /// a12 = 2 a_i a_j / (a_i + a_j), the length used by rolling and torsion resistance.
    pub fn a12(&self) -> f64 {
        let (ai, aj) = (self.arm_i(), self.arm_j());
        2.0 * ai * aj / (ai + aj)
    }
}

/// What one contact does to its two particles.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairForce {
    /// Force on i (the force on j is its negative).
    pub force: Vector3<f64>,
    pub torque_i: Vector3<f64>,
    pub torque_j: Vector3<f64>,
}

/// Rolling and torsion resistance: torques from the relative rotation, added to both
/// particles. The lecture's laws arrive with the next engine issue; a scene without
/// them uses [`NoTorque`].
pub trait TorqueLaw: Copy + Send + Sync + Debug + 'static {
    type History: Copy + Default + Send + Sync + Debug + PartialEq;
    /// Torque on i from the contact (the torque on j is its negative).
    fn torque(
        &self,
        s: &ContactState,
        normal: &NormalForce,
        h: &mut Self::History,
        dt: f64,
    ) -> Vector3<f64>;
    fn energy(&self, _s: &ContactState, _h: &Self::History) -> f64 {
        0.0
    }
}

/// No rolling or torsion resistance: zero-sized, removed by the compiler.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NoTorque;

impl TorqueLaw for NoTorque {
    type History = ();
    #[inline(always)]
    fn torque(&self, _: &ContactState, _: &NormalForce, _: &mut (), _: f64) -> Vector3<f64> {
        Vector3::zeros()
    }
}

/// A complete contact law as the kernel sees it.
pub trait ContactLaw: Clone + Send + Sync + Debug + 'static {
    /// Per-contact state that must survive neighbour-list rebuilds.
    type History: Copy + Default + Send + Sync + Debug + PartialEq;

    fn interact(&self, s: &ContactState, h: &mut Self::History, dt: f64) -> PairForce;

    /// Elastic energy stored in the contact (for energy bookkeeping, not the time loop).
    fn energy(&self, s: &ContactState, h: &Self::History) -> f64;

    /// The duration of a binary collision at approach speed `speed` (the shortest time
    /// scale the integrator must resolve).
    fn contact_time(&self, m_red: f64, r_eff: f64, speed: f64) -> f64;

    /// How far beyond touching (`|r_ij| < r_i + r_j + reach`) the law still acts.
    fn reach(&self) -> f64 {
        0.0
    }

    /// Whether the force is discontinuous at touching (δ = 0).
    fn jumps_at_touch(&self) -> bool;
}

/// The composition of a normal, a tangential, a rolling and a torsion part.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Composite<N, T = Frictionless, R = NoTorque, O = NoTorque> {
    pub normal: N,
    pub tangential: T,
    pub rolling: R,
    pub torsion: O,
}

impl<N: NormalLaw> Composite<N> {
    pub fn normal_only(normal: N) -> Self {
        Composite {
            normal,
            tangential: Frictionless,
            rolling: NoTorque,
            torsion: NoTorque,
        }
    }
}

impl<N: NormalLaw, T: TangentialLaw> Composite<N, T> {
    pub fn with_friction(normal: N, tangential: T) -> Self {
        Composite {
            normal,
            tangential,
            rolling: NoTorque,
            torsion: NoTorque,
        }
    }
}

/// History of a composite law: one part per sub-law (zero-sized where a part is absent).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CompositeHistory<NH, TH, RH, OH> {
    pub normal: NH,
    pub tangential: TH,
    pub rolling: RH,
    pub torsion: OH,
}

impl<N, T, R, O> ContactLaw for Composite<N, T, R, O>
where
    N: NormalLaw,
    T: TangentialLaw,
    R: TorqueLaw,
    O: TorqueLaw,
{
    type History = CompositeHistory<N::History, T::History, R::History, O::History>;

    #[inline(always)]
    fn interact(&self, s: &ContactState, h: &mut Self::History, dt: f64) -> PairForce {
        let fnorm = self.normal.force(s, &mut h.normal);
        let ft = self.tangential.force(s, &fnorm, &mut h.tangential, dt);
        let tr = self.rolling.torque(s, &fnorm, &mut h.rolling, dt);
        let to = self.torsion.torque(s, &fnorm, &mut h.torsion, dt);
        let n_x_ft = s.n.cross(&ft);
        let extra = tr + to;
        PairForce {
            force: s.n * fnorm.force + ft,
            torque_i: -n_x_ft * s.arm_i() + extra,
            torque_j: -n_x_ft * s.arm_j() - extra,
        }
    }

    fn energy(&self, s: &ContactState, h: &Self::History) -> f64 {
        self.normal.energy(s, &h.normal)
            + self.tangential.energy(&h.tangential)
            + self.rolling.energy(s, &h.rolling)
            + self.torsion.energy(s, &h.torsion)
    }

    fn contact_time(&self, m_red: f64, r_eff: f64, speed: f64) -> f64 {
        self.normal.contact_time(m_red, r_eff, speed)
    }

    fn jumps_at_touch(&self) -> bool {
        self.normal.jumps_at_touch() || self.tangential.jumps_at_touch()
    }
}
