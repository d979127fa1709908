//! Contact laws, composed at compile time in the taxonomy of Luding's lectures and of
//! LAMMPS' granular sub-models: a normal part, a tangential (sliding) part, and slots
//! for rolling and torsion resistance. A part a scene does not use is a zero-sized type
//! whose force is a constant zero, so after inlining the compiler removes it from the
//! kernel: a scene pays only for the physics it uses.
//!
//! Each law lives in one file beside its spec (the scene's `[contact.SLOT]` table: its
//! fields, their validation and how the law is built for the mean pair); the
//! [`registry`] names every law of every slot in one line, and the dispatch that turns
//! a [`ContactSpec`] into a monomorphised kernel grows by addition, one arm per law.
//!
//! Conventions: the normal `n` points from `j` to `i`; forces and torques are those on
//! `i` unless named otherwise; the overlap `δ = r_i + r_j − |r_ij| > 0` in contact.

mod error;
pub mod normal;
mod registry;
mod spec;
pub mod tangential;
pub mod torque;

pub use error::ContactError;
pub use normal::{Hertz, HertzSpec, LinearSpec, LinearSpringDashpot, NormalForce, NormalLaw};
pub use registry::{
    ContactSpec, NormalSpec, NormalVisitor, RollingSpec, RollingVisitor, TangentialSpec,
    TangentialVisitor, TorsionSpec, TorsionVisitor,
};
pub use spec::{ClosedForm, Dashpot, LawSpec, MeanPair, PartContext, Scale};
pub use tangential::{CoulombSpec, CoulombSpring, Frictionless, TangentialLaw};
pub use torque::{NoTorque, TorqueLaw};

use nalgebra::Vector3;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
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
    /// dδ/dt at the half step (velocities and normal), for the dashpots' accounts.
    pub overlap_rate_half: f64,
    /// Relative tangential velocity of the contact points, i relative to j (predicted).
    pub vt: Vector3<f64>,
    /// The same at the half step (velocities and geometry), for spring increments.
    pub vt_half: Vector3<f64>,
    /// The normal at the half step (to first order; unit to O(dt²)), for the rolling
    /// and torsion increments.
    pub n_half: Vector3<f64>,
    /// The overlap at the half step.
    pub overlap_half: f64,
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
    /// |r_ij|² at the previous evaluation (NaN when unknown: a pair new to the list),
    /// for the laws whose dissipation needs the overlap at the step before.
    pub distance_prev_sq: f64,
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
        Self::a12_at(self.radius_i, self.radius_j, self.overlap)
    }

    /// a12 at the half step, for the rolling and torsion increments.
    pub fn a12_half(&self) -> f64 {
        Self::a12_at(self.radius_i, self.radius_j, self.overlap_half)
    }

    #[inline(always)]
    fn a12_at(ri: f64, rj: f64, overlap: f64) -> f64 {
        let (ai, aj) = (ri - 0.5 * overlap, rj - 0.5 * overlap);
        2.0 * ai * aj / (ai + aj)
    }

    /// The overlap at the previous evaluation, at least 0 (a pair that touched during
    /// this step was in contact from δ = 0); δ itself when unknown.
    #[inline]
    pub fn overlap_prev(&self) -> f64 {
        let prev = self.radius_i + self.radius_j - self.distance_prev_sq.sqrt();
        if prev.is_finite() {
            prev.max(0.0)
        } else {
            self.overlap
        }
    }
}

/// The energy contacts dissipated, by mechanism (Luding 2008 names them: viscous,
/// plastic, frictional, rolling and torsional). Each part adds what its own force
/// dissipated over the step, as the leapfrog integrates it: the work of its force,
/// trapezoid between the step's two ends over the step's displacement (the half-step
/// velocity times dt), less the change of the energy it stores. For a dashpot that is
/// `γ v_{n+1/2}² dt` (γ at the half step); for a Coulomb limit or a plastic branch the
/// trapezoid less the stored energy's change, exactly zero on an elastic branch. This
/// is the work the velocity-Verlet kick gives the particles, ½ (F_n + F_{n+1})·Δx, to
/// O(dt³) per step, so with energy `E` and input work `W`, `W = ΔK + ΔE + Σ D` holds to
/// the integrator's O(dt²). (`γ v_{n+1}² dt` instead misses it by (dt/2) d(γv²)/dt per
/// step: a first-order error wherever a dashpot's power ends without its force
/// jumping, e.g. a tangential dashpot held at a zero Coulomb limit.)
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Dissipation {
    /// Every dashpot: normal, tangential, rolling, torsion.
    pub viscous: f64,
    /// The normal law's plastic flow: hysteresis, the adhesive branch, sintering.
    pub plastic: f64,
    /// Sliding at the Coulomb limit, and the tangential spring a parting contact drops.
    pub sliding: f64,
    /// The same for rolling resistance.
    pub rolling: f64,
    /// The same for torsion resistance.
    pub torsion: f64,
}

impl Dissipation {
    /// Channel names, in the order of [`Dissipation::channels`].
    pub const NAMES: [&'static str; 5] = ["viscous", "plastic", "sliding", "rolling", "torsion"];

    pub fn channels(&self) -> [f64; 5] {
        [
            self.viscous,
            self.plastic,
            self.sliding,
            self.rolling,
            self.torsion,
        ]
    }

    pub fn total(&self) -> f64 {
        self.channels().iter().sum()
    }
}

impl std::ops::AddAssign for Dissipation {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        self.viscous += o.viscous;
        self.plastic += o.plastic;
        self.sliding += o.sliding;
        self.rolling += o.rolling;
        self.torsion += o.torsion;
    }
}

impl std::ops::Sub for Dissipation {
    type Output = Self;

    fn sub(self, o: Self) -> Self {
        Dissipation {
            viscous: self.viscous - o.viscous,
            plastic: self.plastic - o.plastic,
            sliding: self.sliding - o.sliding,
            rolling: self.rolling - o.rolling,
            torsion: self.torsion - o.torsion,
        }
    }
}

/// What one contact does to its two particles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PairForce {
    /// Force on i (the force on j is its negative).
    pub force: Vector3<f64>,
    pub torque_i: Vector3<f64>,
    pub torque_j: Vector3<f64>,
}

/// What every part of a law (normal, tangential, rolling, torsion) has: its history,
/// its stored energy, and the coefficients a stage may change. One signature across
/// slots, so the composite adds them up part by part.
pub trait Part: Copy + Send + Sync + Debug + 'static {
    /// Per-contact state that must survive neighbour-list rebuilds (and checkpoints:
    /// serialisable, so a resumed run continues bit for bit).
    type History: Copy + Default + Send + Sync + Debug + PartialEq + Serialize + DeserializeOwned;

    /// Elastic energy stored in the contact by this part.
    fn energy(&self, _s: &ContactState, _h: &Self::History) -> f64 {
        0.0
    }

    /// Whether this part's force at touching (δ → 0⁺) is non-zero (a dashpot that does
    /// not vanish there): the kernel then corrects the impulses at touching and parting.
    fn jumps_at_touch(&self) -> bool {
        false
    }

    /// Whether this part has a dashpot: the kernel then books, at the touching and
    /// parting steps, the work the leapfrog did rather than the parts' accounts (which
    /// assume a force continuous over the step).
    fn viscous(&self) -> bool {
        self.jumps_at_touch()
    }

    /// Names of the coefficients a stage may change (`[stage.contact.SLOT]`), with
    /// their valid ranges. Coefficients that set the time scale (stiffness, mass) are
    /// not among them: the time step is chosen once.
    fn coefficients(&self) -> &'static [(&'static str, &'static str)] {
        &[]
    }

    /// Change coefficient `name` (one of [`Part::coefficients`]) to `value`; the range
    /// was checked by the caller against the valid range it names.
    fn set(&mut self, _name: &str, _value: f64) -> Result<(), ContactError> {
        Ok(())
    }
}

/// The slots of a composite law, in the order of the scene's `[contact.SLOT]` tables.
pub const SLOTS: [&str; 4] = ["normal", "tangential", "rolling", "torsion"];

/// A complete contact law as the kernel sees it.
pub trait ContactLaw: Clone + Send + Sync + Debug + 'static {
    /// Per-contact state that must survive neighbour-list rebuilds (and checkpoints:
    /// serialisable, so a resumed run continues bit for bit).
    type History: Copy + Default + Send + Sync + Debug + PartialEq + Serialize + DeserializeOwned;

    /// The force of a pair in contact over a step of `dt`; what it dissipated is added
    /// to `d`.
    fn interact(
        &self,
        s: &ContactState,
        h: &mut Self::History,
        dt: f64,
        d: &mut Dissipation,
    ) -> PairForce;

    /// The force of a pair apart (δ < 0) but within [`ContactLaw::reach`]: the
    /// long-range part alone; the parts that act only while touching let their history
    /// go ([`ContactLaw::release`]).
    fn interact_gap(
        &self,
        s: &ContactState,
        h: &mut Self::History,
        d: &mut Dissipation,
    ) -> PairForce;

    /// The parts that act only while touching forget their history as the pair parts;
    /// the energy their springs still held is dissipated (the model drops it).
    fn release(&self, s: &ContactState, h: &mut Self::History, d: &mut Dissipation);

    /// Elastic energy stored in the contact (for energy bookkeeping, not the time loop).
    fn energy(&self, s: &ContactState, h: &Self::History) -> f64;

    /// The duration of a binary collision at approach speed `speed` (the shortest time
    /// scale the integrator must resolve).
    fn contact_time(&self, m_red: f64, r_eff: f64, speed: f64) -> f64;

    /// How far beyond touching (`|r_ij| < r_i + r_j + reach`) a contact between radii
    /// `r_i`, `r_j` with history `h` still acts; zero for laws that end at touching.
    #[inline(always)]
    fn reach(&self, _radius_i: f64, _radius_j: f64, _h: &Self::History) -> f64 {
        0.0
    }

    /// The largest [`ContactLaw::reach`] of any pair with radii up to `max_radius` and
    /// any history: what the neighbour search must cover.
    fn max_reach(&self, _max_radius: f64) -> f64 {
        0.0
    }

    /// Whether the force is discontinuous at touching (δ = 0).
    fn jumps_at_touch(&self) -> bool;

    /// Whether any part has a dashpot ([`Part::viscous`]).
    fn viscous(&self) -> bool;

    /// The normal stiffness scale of the mean pair: the time-step and servo scale.
    fn stiffness_scale(&self, pair: &MeanPair) -> f64;

    /// The `slot.name` coefficients a stage may change, with their valid ranges.
    fn coefficients(&self) -> Vec<(String, &'static str)>;

    /// Change coefficient `name` of `slot` (see [`ContactLaw::coefficients`]).
    fn set(&mut self, slot: &str, name: &str, value: f64) -> Result<(), ContactError>;

    /// Closed forms of a two-sphere collision, where they exist.
    fn closed_form(&self, _m_red: f64, _r_eff: f64, _v_n: f64, _v_t: f64) -> ClosedForm {
        ClosedForm::default()
    }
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
        Composite::with_friction(normal, Frictionless {})
    }
}

impl<N: NormalLaw, T: TangentialLaw> Composite<N, T> {
    pub fn with_friction(normal: N, tangential: T) -> Self {
        Composite {
            normal,
            tangential,
            rolling: NoTorque {},
            torsion: NoTorque {},
        }
    }
}

/// History of a composite law: one part per sub-law (zero-sized where a part is absent).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CompositeHistory<NH, TH, RH, OH> {
    pub normal: NH,
    pub tangential: TH,
    pub rolling: RH,
    pub torsion: OH,
}

/// Set coefficient `name` of one part after checking it is one of the part's.
fn set_part<P: Part>(part: &mut P, slot: &str, name: &str, value: f64) -> Result<(), ContactError> {
    if !part.coefficients().iter().any(|(n, _)| *n == name) {
        return Err(ContactError::UnknownCoefficient {
            slot: slot.to_string(),
            name: name.to_string(),
            valid: part
                .coefficients()
                .iter()
                .map(|(n, _)| *n)
                .collect::<Vec<_>>()
                .join(", "),
        });
    }
    part.set(name, value)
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
    fn interact(
        &self,
        s: &ContactState,
        h: &mut Self::History,
        dt: f64,
        d: &mut Dissipation,
    ) -> PairForce {
        let fnorm = self.normal.force(s, &mut h.normal, dt, d);
        let ft = self.tangential.force(s, &fnorm, &mut h.tangential, dt, d);
        let tr = self.rolling.torque(s, &fnorm, &mut h.rolling, dt, d);
        let to = self.torsion.torque(s, &fnorm, &mut h.torsion, dt, d);
        let n_x_ft = s.n.cross(&ft);
        let extra = tr + to;
        PairForce {
            force: s.n * fnorm.force + ft,
            torque_i: -n_x_ft * s.arm_i() + extra,
            torque_j: -n_x_ft * s.arm_j() - extra,
        }
    }

    #[inline(always)]
    fn interact_gap(
        &self,
        s: &ContactState,
        h: &mut Self::History,
        d: &mut Dissipation,
    ) -> PairForce {
        self.release(s, h, d);
        PairForce {
            force: s.n * self.normal.gap_force(s, &mut h.normal),
            torque_i: Vector3::zeros(),
            torque_j: Vector3::zeros(),
        }
    }

    #[inline(always)]
    fn release(&self, s: &ContactState, h: &mut Self::History, d: &mut Dissipation) {
        d.sliding += self.tangential.energy(s, &h.tangential);
        d.rolling += self.rolling.energy(s, &h.rolling);
        d.torsion += self.torsion.energy(s, &h.torsion);
        h.tangential = Default::default();
        h.rolling = Default::default();
        h.torsion = Default::default();
    }

    fn energy(&self, s: &ContactState, h: &Self::History) -> f64 {
        self.normal.energy(s, &h.normal)
            + self.tangential.energy(s, &h.tangential)
            + self.rolling.energy(s, &h.rolling)
            + self.torsion.energy(s, &h.torsion)
    }

    fn contact_time(&self, m_red: f64, r_eff: f64, speed: f64) -> f64 {
        self.normal.contact_time(m_red, r_eff, speed)
    }

    #[inline(always)]
    fn reach(&self, radius_i: f64, radius_j: f64, h: &Self::History) -> f64 {
        self.normal.reach(radius_i, radius_j, &h.normal)
    }

    fn max_reach(&self, max_radius: f64) -> f64 {
        self.normal.max_reach(max_radius)
    }

    fn jumps_at_touch(&self) -> bool {
        self.normal.jumps_at_touch()
            || self.tangential.jumps_at_touch()
            || self.rolling.jumps_at_touch()
            || self.torsion.jumps_at_touch()
    }

    fn viscous(&self) -> bool {
        self.normal.viscous()
            || self.tangential.viscous()
            || self.rolling.viscous()
            || self.torsion.viscous()
    }

    fn stiffness_scale(&self, pair: &MeanPair) -> f64 {
        self.normal.scale(pair).stiffness
    }

    fn coefficients(&self) -> Vec<(String, &'static str)> {
        let parts: [&'static [(&'static str, &'static str)]; 4] = [
            self.normal.coefficients(),
            self.tangential.coefficients(),
            self.rolling.coefficients(),
            self.torsion.coefficients(),
        ];
        SLOTS
            .iter()
            .zip(parts)
            .flat_map(|(slot, names)| {
                names
                    .iter()
                    .map(move |(name, valid)| (format!("{slot}.{name}"), *valid))
            })
            .collect()
    }

    fn set(&mut self, slot: &str, name: &str, value: f64) -> Result<(), ContactError> {
        match slot {
            "normal" => set_part(&mut self.normal, slot, name, value),
            "tangential" => set_part(&mut self.tangential, slot, name, value),
            "rolling" => set_part(&mut self.rolling, slot, name, value),
            "torsion" => set_part(&mut self.torsion, slot, name, value),
            _ => Err(ContactError::UnknownCoefficient {
                slot: slot.to_string(),
                name: name.to_string(),
                valid: SLOTS.join(", "),
            }),
        }
    }

    fn closed_form(&self, m_red: f64, r_eff: f64, v_n: f64, v_t: f64) -> ClosedForm {
        let mut c = self.normal.closed_form(m_red, r_eff, v_n);
        c.tangential_restitution =
            self.tangential
                .restitution_closed_form(&self.normal, m_red, v_n, v_t);
        c
    }
}
