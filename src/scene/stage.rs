//! The stages of a scene: a load path, its direction and rate, its end, and the
//! per-component control of a custom path.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Path {
    /// All three axes at the same rate (compression, or decompression).
    Isotropic,
    /// Uniaxial strain along z (lateral strains zero): compression, or tension.
    Oedometric,
    /// Axial strain along z, constant lateral stress σ_xx = σ_yy (servo).
    Triaxial,
    /// L_xy = γ̇ (x velocity grows with y), other components fixed.
    SimpleShear,
    /// Isochoric: L_xx = +rate, L_yy = −rate.
    PureShear,
    /// Axial compression along z with L_xx = L_yy = −L_zz/2 (volume constant).
    ConstantVolume,
    /// Per-component control given in `control`.
    Custom,
}

#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// Compression (isotropic, oedometric, triaxial, constant volume) or positive shear.
    Loading,
    /// Decompression, tension, extension, or negative shear.
    Unloading,
}

/// One component of the mixed control: a strain rate, or a stress target.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum Component {
    /// Prescribed velocity-gradient component.
    Rate(f64),
    /// Target Cauchy stress component (tension positive), held by the servo.
    Stress(f64),
}

/// Control of the six independent components (upper-triangular velocity gradient).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Control {
    pub xx: Option<Component>,
    pub yy: Option<Component>,
    pub zz: Option<Component>,
    pub yz: Option<Component>,
    pub xz: Option<Component>,
    pub xy: Option<Component>,
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Stage {
    pub name: String,
    pub path: Path,
    pub direction: Direction,
    /// Driving strain rate, as a fraction of 1/t_c (quasi-static: I < 1e-3).
    pub rate: f64,
    /// Triaxial: lateral stress (compression positive); default: the lateral stress at
    /// the stage start.
    /// Simple shear: optional constant normal stress σ_yy (compression positive).
    pub lateral_stress: Option<f64>,
    /// End when the driving strain of the stage reaches this (logarithmic; shear: γ).
    pub strain: Option<f64>,
    /// … or after this time.
    pub time: Option<f64>,
    /// … or when a condition holds: `p >= 200`, `phi <= 0.6`, `q/p > 0.5`.
    pub until: Option<String>,
    /// Cyclic: reverse the driving rate this many times at ±strain (0: monotonic).
    pub cycles: u32,
    /// Set μ_s (and μ_d) at the stage start: `contact.tangential.friction`.
    pub friction: Option<f64>,
    /// Contact-law coefficients set at the stage start, per slot
    /// (`[stage.contact.tangential] dynamic_friction = 0.3`); they stay for the stages
    /// after.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub contact: BTreeMap<String, BTreeMap<String, f64>>,
    /// Custom path: per-component control.
    pub control: Control,
}

impl Default for Stage {
    fn default() -> Self {
        Stage {
            name: String::new(),
            path: Path::Triaxial,
            direction: Direction::Loading,
            rate: 1e-5,
            lateral_stress: None,
            strain: Some(0.1),
            time: None,
            until: None,
            cycles: 0,
            friction: None,
            contact: BTreeMap::new(),
            control: Control::default(),
        }
    }
}
