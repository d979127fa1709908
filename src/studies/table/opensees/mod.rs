//! `opensees/`: the calibrated laws as OpenSees materials (a Tcl and a Python snippet
//! per law), `materials.json` (the material of every triaxial path's state) and
//! `triaxial.py`, the one-element drained triaxial test that replays the DEM paths.
//!
//! OpenSees' `DruckerPrager` (Petek, Mackenzie-Helnwein & Arduino) is
//! f = ‖s‖ + ρ I₁ − √(2/3) σ_Y with flow potential ‖s‖ + ρ̄ I₁, tension positive. In
//! triaxial compression ‖s‖ = √(2/3) q and I₁ = −3p, so q = 3√(3/2) ρ p + σ_Y: a
//! critical stress ratio η and attraction a give ρ = η/(3√(3/2)) and σ_Y = η a, and a
//! dilatancy ratio d gives ρ̄ = d/(3√(3/2)). It hardens in σ_Y only, so the snippet is
//! the perfectly plastic law with the stress ratio the calibrated law reaches at the
//! end of the DEM paths (η_end: the asymptote η_cs is an extrapolation when the
//! softening is slower than the paths) and no dilatancy. A negative attraction (the
//! critical friction growing with p) has no OpenSees counterpart: σ_Y = 0 then, and the
//! snippet says so. `drucker_prager_states` is the same material fitted per state in
//! its own parameters (`calibrate::opensees_dp`: cohesion hardening, constant
//! dilatancy), which follows the DEM within a few per cent where the translation above
//! cannot.
//!
//! OpenSees' `ManzariDafalias` (Ghofrani & Arduino) integrates the tensor equations of
//! Dafalias & Manzari (2004) that `calibrate::sanisand` writes for triaxial states, with
//! the same parameters in the same order (nDMaterial ManzariDafalias tag G0 nu e_init Mc
//! c lambda_c e0 ksi P_atm m h0 ch nb A0 nd z_max cz Den IntScheme TanType JacoType TolF
//! TolR): one material per state, which differ in e_init only. IntScheme 1 (modified
//! Euler with error control): on DM04's Toyoura set (p0 = 200, e = 0.75, drained
//! triaxial to ε_a = 0.1) it ends at q/p 1.382, its forward Euler (5) at 2.30 and its
//! Runge–Kutta (3) at 1.57; modified Euler follows grainlaw's integrator on the
//! calibrated laws to 1–2 % (VALIDATION.md). TanType 0 (elastic tangent) with
//! Krylov–Newton: the continuum tangent (1) with Newton did not converge past the first
//! steps.
//!
//! OpenSees' `BoundingCamClay` (McGann, Petek & Arduino, after Borja, Lin & Montáns
//! 2001; read in its source BoundingCamClay.cpp, unchanged from 2016 to 3.7.1) bounds
//! a loading surface by a Modified Cam-Clay ellipse through the origin, tension
//! positive: f = (2/3) q² + C² (p − α)² − r², so its q/p axis ratio is √(3/2) C and
//! C = M √(2/3). The bounding surface hardens as R = R_n/(1 + Δε_v^p/(λ̃ − κ̃)) (λ̃, κ̃
//! volumetric-strain compressibilities, the backward-Euler form of Cam-Clay's
//! dp_c/p_c = dε_v^p/(λ̃ − κ̃)); elasticity is p = p_o exp((ε_v0 − ε_v^e)/κ̃) with
//! κ̃ = p/bulkMod at the end of the elastic stage, and q = 3 μ ε_q^e with alpha = 0. At
//! that stage switch it takes the loading surface's radius r0 from the circle through
//! the stress, r0 = (p² + (2/3) q²)/(2p), and R = OCR r0; inside the bounding surface it
//! is plastic with the extra hardening h κ^m, κ = R/r − 1. Modified Cam-Clay (grainlaw's
//! `calibrate::cam_clay`) per state (e0, p0, q0, its p_c): C as above, bulkMod =
//! (1 + e0) p0/κ, lambda = λ/(1 + e0), mu_o = G at p0 from ν, alpha = 0, OCR =
//! C p_c/(2 r0) (the bounding surface's apex 2R/C is p_c), h = 10 p0, m = 1. What
//! differs: G is constant (Cam-Clay's grows with p; alpha > 0 would make it grow but
//! couples p to ε_q^e, p = p̄ (1 + η̄²/(6 α κ̃)): +15 % in p at q/p = 0.69, ν = 0.27),
//! 1 + e is fixed at 1 + e0, and the elastic range inside p_c is bounding-surface
//! plasticity: the loading surface passes through the stress, so an overconsolidated
//! state deforms plastically from the start, the less the larger h (h = 50 p0 did not
//! converge at the yield of a normally consolidated state, 10 p0 converged on every
//! state tried), and, the top of its loading surface being at q/p = M, cannot rise past
//! M on the dry side unless R/r > 10 (OpenSees then holds r = 0.1 R: elastic).
//! `triaxial.py` therefore holds BoundingCamClay to grainlaw's Cam-Clay only on the
//! normally consolidated states (p_c within 5 % of the yield stress through the state)
//! and reports the others.

use super::calibration::Calibration;
use crate::analysis::calibrate::cam_clay::{self, CamClay};
use crate::analysis::calibrate::opensees_dp::{self, REGULARISATION};
use crate::analysis::calibrate::sanisand::{self, Sanisand};
use crate::analysis::calibrate::{ElementPath, Material as _, Test};
use crate::outputs::atomically;
use serde::Serialize;
use std::path::Path;

const TRIAXIAL: &str = include_str!("triaxial.py");

#[derive(Serialize, Default)]
struct Material {
    model: String,
    path: String,
    p0: f64,
    eta_cs: f64,
    /// `ops.nDMaterial(*material)`.
    material: Vec<serde_json::Value>,
    /// SANISAND: the state's void ratio, set after the elastic confinement.
    #[serde(skip_serializing_if = "Option::is_none")]
    e_init: Option<f64>,
    /// Modified Cam-Clay and the DruckerPrager per state: the state's deviatoric stress
    /// (the confinement is the DEM's initial stress, not isotropic); Cam-Clay: p_c over
    /// the yield stress through it, and whether BoundingCamClay is Cam-Clay there
    /// (normally consolidated).
    #[serde(skip_serializing_if = "Option::is_none")]
    q0: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    overconsolidation: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    normally_consolidated: Option<bool>,
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    atomically(path, |tmp| {
        std::fs::write(tmp, text).map_err(|e| format!("{}: {e}", path.display()))
    })
}

/// The `nDMaterial ManzariDafalias` arguments after the tag, for a state of void ratio
/// `e_init`; the density is 0 (quasi-static element tests).
fn manzari_dafalias(law: &Sanisand, e_init: f64) -> Vec<f64> {
    vec![
        law.g0,
        law.nu,
        e_init,
        law.m_c,
        law.c,
        law.lambda_c,
        law.e_c0,
        law.xi,
        law.p_at,
        law.m,
        law.h0,
        law.c_h,
        law.n_b,
        law.a0,
        law.n_d,
        0.0,
        0.0,
        0.0,
        1.0,
        0.0,
        1.0,
        1e-7,
        1e-7,
    ]
}

fn write_sanisand(
    set: &sanisand::Calibrated,
    dir: &Path,
    units: &str,
    materials: &mut Vec<Material>,
) -> Result<(), String> {
    let law = set.law;
    let args = |e: f64| {
        manzari_dafalias(&law, e)
            .iter()
            .map(|v| format!("{v:.9e}"))
            .collect::<Vec<_>>()
    };
    let header = format!(
        "# SANISAND (Dafalias & Manzari 2004), calibrated by grainlaw on the loose and dense\n\
         # states together; stresses in {units} (P_atm = {:.6} is the reference pressure, not\n\
         # an atmosphere), tension positive in OpenSees. Fabric off (z_max = cz = 0). Confine\n\
         # in the elastic stage, set e to the state's void ratio (the confinement strain\n\
         # counts in OpenSees' e = e_init − (1 + e_init) ε_v), then updateMaterialStage 1.\n",
        law.p_at
    );
    let mut tcl = format!(
        "{header}# nDMaterial ManzariDafalias tag G0 nu e_init Mc c lambda_c e0 ksi P_atm m h0 ch nb \
         A0 nd z_max cz Den IntScheme TanType JacoType TolF TolR\n"
    );
    let mut py = format!(
        "{header}import openseespy.opensees as ops\n\n\n\
         def define(tag, state):\n    \"\"\"The material of one state (its void ratio).\"\"\"\n    \
         ops.nDMaterial(\"ManzariDafalias\", tag, *ARGS[state])\n\n\nARGS = {{\n"
    );
    for (tag, st) in set.initial_states.iter().enumerate() {
        let a = args(st.e);
        tcl.push_str(&format!(
            "# {} (p0 = {:.6}, e = {:.6})\nnDMaterial ManzariDafalias {} {}\n",
            st.path,
            st.p,
            st.e,
            tag + 1,
            a.join(" ")
        ));
        let state = st.path.split_once('_').map_or("", |(_, s)| s);
        py.push_str(&format!(
            "    \"{state}\": [{}],  # p0 = {:.6}\n",
            a.join(", "),
            st.p
        ));
        let mut material = vec![serde_json::json!("ManzariDafalias"), serde_json::json!(1)];
        material.extend(
            manzari_dafalias(&law, st.e)
                .into_iter()
                .map(|v| serde_json::json!(v)),
        );
        materials.push(Material {
            model: "sanisand".into(),
            path: st.path.clone(),
            p0: st.p,
            eta_cs: law.m_c,
            material,
            e_init: Some(st.e),
            ..Material::default()
        });
    }
    py.push_str("}\n");
    write(&dir.join("sanisand.tcl"), &tcl)?;
    write(&dir.join("sanisand.py"), &py)
}

/// BoundingCamClay's extra hardening inside the bounding surface, h/p0 (with m = 1).
const CAM_CLAY_H: f64 = 10.0;

/// A state counts as normally consolidated when its p_c is within this factor of the
/// yield stress through it.
const NORMALLY_CONSOLIDATED: f64 = 1.05;

/// The `nDMaterial BoundingCamClay` arguments after the tag (massDensity C bulkMod OCR
/// mu_o alpha lambda h m) for a state (e0, p0, q0), and its p_c over the yield stress
/// through it.
fn bounding_cam_clay(law: &CamClay, e0: f64, p0: f64, q0: f64) -> (Vec<f64>, f64) {
    let point = law.point(e0, p0, q0);
    let pc = point.pc;
    let (bulk, shear) = point.elastic();
    let c = law.m * (2.0f64 / 3.0).sqrt();
    let r0 = (p0 * p0 + 2.0 * q0 * q0 / 3.0) / (2.0 * p0);
    let through = p0 + q0 * q0 / (law.m * law.m * p0);
    (
        vec![
            0.0,
            c,
            bulk,
            c * pc / (2.0 * r0),
            shear,
            0.0,
            law.lambda / (1.0 + e0),
            CAM_CLAY_H * p0,
            1.0,
        ],
        pc / through,
    )
}

fn write_cam_clay(
    law: &CamClay,
    set: &cam_clay::Calibrated,
    states: &[&ElementPath],
    dir: &Path,
    units: &str,
    materials: &mut Vec<Material>,
) -> Result<(), String> {
    let header = format!(
        "# Modified Cam-Clay (Roscoe & Burland 1968), calibrated by grainlaw on the {} states\n\
         # (λ = {:.6}, κ = {:.6}, M = {:.6}, N = {:.6}, ν = {:.4}), as OpenSees' bounding-surface\n\
         # BoundingCamClay (Borja, Lin & Montáns 2001), one material per state; stresses in\n\
         # {units}, tension positive. C = M √(2/3), bulkMod = (1 + e0) p0/κ, lambda = λ/(1 + e0),\n\
         # mu_o = G(p0) from ν (constant: alpha = 0), OCR = C p_c/(2 r0) with r0 = (p0² + (2/3) q0²)/(2 p0)\n\
         # (the bounding surface is Cam-Clay's yield surface), h = {CAM_CLAY_H} p0, m = 1. It is Cam-Clay on\n\
         # a normally consolidated state; inside the bounding surface it is plastic from the\n\
         # start and stops at q/p = M (no dry-side peak). Stages: setParameter -val 0 -ele $e\n\
         # materialState before the confinement to (p0, q0), 1 after; the flag is one for every\n\
         # BoundingCamClay and 1 at start, and a material point built while it is 1 (or, in\n\
         # OpenSees 3.7.1, whose unset p_o holds a NaN) starts with NaN stresses: build it after\n\
         # the flag is 0 and check its stress.\n",
        set.states, law.lambda, law.kappa, law.m, law.n, law.nu
    );
    let mut tcl = format!(
        "{header}# nDMaterial BoundingCamClay tag massDensity C bulkMod OCR mu_o alpha lambda h m\n"
    );
    let mut py = format!(
        "{header}import openseespy.opensees as ops\n\n\n\
         def define(tag, state):\n    \"\"\"The material of one state (its e0, p0, q0 and p_c).\"\"\"\n    \
         ops.nDMaterial(\"BoundingCamClay\", tag, *ARGS[state])\n\n\nARGS = {{\n"
    );
    for (tag, path) in states.iter().enumerate() {
        let (e0, p0, q0) = (path.e[0], path.p[0], path.q[0]);
        let (args, over) = bounding_cam_clay(law, e0, p0, q0);
        let a: Vec<String> = args.iter().map(|v| format!("{v:.9e}")).collect();
        let comment = format!(
            "p0 = {p0:.6}, q0 = {q0:.6}, e0 = {e0:.6}, p_c/p_y = {over:.4}{}",
            if over <= NORMALLY_CONSOLIDATED {
                ""
            } else {
                ": overconsolidated"
            }
        );
        tcl.push_str(&format!(
            "# {} ({comment})\nnDMaterial BoundingCamClay {} {}\n",
            path.label,
            tag + 1,
            a.join(" ")
        ));
        let state = path.label.split_once('_').map_or("", |(_, s)| s);
        py.push_str(&format!(
            "    \"{state}\": [{}],  # {comment}\n",
            a.join(", ")
        ));
        let mut material = vec![serde_json::json!("BoundingCamClay"), serde_json::json!(1)];
        material.extend(args.into_iter().map(|v| serde_json::json!(v)));
        materials.push(Material {
            model: "modified_cam_clay".into(),
            path: path.label.clone(),
            p0,
            eta_cs: law.m,
            material,
            q0: Some(q0),
            overconsolidation: Some(over),
            normally_consolidated: Some(over <= NORMALLY_CONSOLIDATED),
            ..Material::default()
        });
    }
    py.push_str("}\n");
    // A note of an earlier run into the same directory, when the law did not apply.
    let _ = std::fs::remove_file(dir.join("modified_cam_clay.txt"));
    write(&dir.join("modified_cam_clay.tcl"), &tcl)?;
    write(&dir.join("modified_cam_clay.py"), &py)
}

/// The `nDMaterial DruckerPrager` arguments after the tag (K G σ_Y ρ ρ̄ K_∞ K_0 δ₁ δ₂ H
/// θ density) of a set fitted in OpenSees' own form; density 0 (quasi-static tests).
fn opensees_drucker_prager(set: &opensees_dp::Calibrated) -> Vec<f64> {
    vec![
        set.bulk,
        set.shear,
        set.sigma_y,
        set.rho,
        set.rho_bar,
        set.k_inf,
        set.k0,
        set.delta1,
        set.delta2,
        set.hardening,
        set.theta,
        0.0,
    ]
}

/// `drucker_prager_states.{tcl,py}`: OpenSees' DruckerPrager fitted per state in its
/// own parameters, and each state's entry of `materials.json`.
fn write_drucker_prager_states(
    sets: &[opensees_dp::Calibrated],
    dir: &Path,
    units: &str,
    materials: &mut Vec<Material>,
) -> Result<(), String> {
    let head = format!(
        "# OpenSees DruckerPrager fitted by grainlaw to each state's DEM drained triaxial\n\
         # path in its own parameters (isotropic hardening in σ_Y, θ = 1, constant\n\
         # dilatancy ρ̄); stresses in {units}, tension positive.\n"
    );
    let mut tcl = format!(
        "{head}# nDMaterial DruckerPrager tag K G sigmaY rho rhoBar Kinf Ko delta1 delta2 H theta density\n"
    );
    let mut py = format!(
        "{head}import openseespy.opensees as ops\n\n\n\
         def define(tag, state):\n    \"\"\"The material of one state.\"\"\"\n    \
         ops.nDMaterial(\"DruckerPrager\", tag, *STATES[state])\n\n\nSTATES = {{\n"
    );
    for (tag, set) in sets.iter().enumerate() {
        let args = opensees_drucker_prager(set);
        let list = args.iter().map(|v| format!("{v:.9e}")).collect::<Vec<_>>();
        let p0 = set.fitted_p0;
        tcl.push_str(&format!(
            "# {} (p0 = {p0:.6}; fit: q/p within {:.3}, ε_v within {:.3} of the DEM)\nnDMaterial DruckerPrager {} {}\n",
            set.path,
            set.fitted.stress_ratio_end,
            set.fitted.volumetric_end,
            tag + 1,
            list.join(" ")
        ));
        py.push_str(&format!(
            "    \"{}\": ({}),  # p0 = {p0:.6}\n",
            set.states,
            list.join(", ")
        ));
        let mut material = vec![serde_json::json!("DruckerPrager"), serde_json::json!(1)];
        material.extend(args.iter().map(|v| serde_json::json!(v)));
        materials.push(Material {
            model: "drucker_prager_state".into(),
            path: set.path.clone(),
            p0,
            eta_cs: set.law.eta,
            material,
            q0: Some(set.fitted_q0),
            ..Material::default()
        });
    }
    py.push_str("}\n");
    write(&dir.join("drucker_prager_states.tcl"), &tcl)?;
    write(&dir.join("drucker_prager_states.py"), &py)
}

pub fn write_opensees(c: &Calibration, dir: &Path, units: &str) -> Result<(), String> {
    if c.drucker_prager.is_empty()
        && c.opensees_drucker_prager.is_empty()
        && c.sanisand.is_none()
        && c.modified_cam_clay.is_none()
    {
        return Ok(());
    }
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let s = 3.0 * 1.5f64.sqrt();
    let mut materials = Vec::new();
    for set in &c.drucker_prager {
        let law = set.law;
        let eta = set.eta_end;
        let (rho, sigma_y) = (eta / s, (eta * law.a).max(0.0));
        let attraction = if law.a < 0.0 {
            format!(
                "# The calibrated attraction a = {:.4e} is negative (the critical friction grows\n\
                 # with p over the fitted range): sigmaY = 0 here.\n",
                law.a
            )
        } else {
            String::new()
        };
        let mut tcl = format!(
            "# Perfectly plastic Drucker–Prager, calibrated by grainlaw on the {} states\n\
             # (q/p = {eta:.6} at the end of the DEM paths, attraction a = {:.6e});\n\
             # stresses in {units}, tension positive.\n{attraction}\
             # nDMaterial DruckerPrager tag K G sigmaY rho rhoBar Kinf Ko delta1 delta2 H theta density\n",
            set.states, law.a
        );
        let mut py = format!(
            "# Perfectly plastic Drucker–Prager, calibrated by grainlaw on the {} states\n\
             # (q/p = {eta:.6} at the end of the DEM paths, a = {:.6e}); stresses in {units},\n\
             # tension positive.\n{attraction}\
             import openseespy.opensees as ops\n\n\n\
             def define(tag, state):\n    \"\"\"The material of one state (its probed K and G).\"\"\"\n    K, G = STATES[state]\n    \
             ops.nDMaterial(\"DruckerPrager\", tag, K, G, {sigma_y:.9e}, {rho:.9e}, 0.0, 0.0, 0.0, 0.0, 0.0, 1e-4 * G, 1.0, 0.0)\n\n\n\
             STATES = {{\n",
            set.states, law.a
        );
        for (tag, el) in set.elastic.iter().enumerate() {
            tcl.push_str(&format!(
                "# {} (p0 = {:.6}, E = {:.6e}, ν = {:.4})\nnDMaterial DruckerPrager {} {:.9e} {:.9e} {sigma_y:.9e} {rho:.9e} 0.0 0.0 0.0 0.0 0.0 {:.9e} 1.0 0.0\n",
                el.path, el.p, el.youngs, el.poisson, tag + 1, el.bulk, el.shear, REGULARISATION * el.shear
            ));
            let state = el.path.split_once('_').map_or("", |(_, s)| s);
            py.push_str(&format!(
                "    \"{state}\": ({:.9e}, {:.9e}),  # p0 = {:.6}\n",
                el.bulk, el.shear, el.p
            ));
            if el.path.starts_with("triaxial") {
                materials.push(Material {
                    model: format!("drucker_prager_{}", set.states),
                    path: el.path.clone(),
                    p0: el.p,
                    eta_cs: eta,
                    material: serde_json::json!([
                        "DruckerPrager",
                        1,
                        el.bulk,
                        el.shear,
                        sigma_y,
                        rho,
                        0.0,
                        0.0,
                        0.0,
                        0.0,
                        0.0,
                        REGULARISATION * el.shear,
                        1.0,
                        0.0
                    ])
                    .as_array()
                    .cloned()
                    .unwrap_or_default(),
                    ..Material::default()
                });
            }
        }
        py.push_str("}\n");
        write(
            &dir.join(format!("drucker_prager_{}.tcl", set.states)),
            &tcl,
        )?;
        write(&dir.join(format!("drucker_prager_{}.py", set.states)), &py)?;
    }
    if !c.opensees_drucker_prager.is_empty() {
        write_drucker_prager_states(&c.opensees_drucker_prager, dir, units, &mut materials)?;
    }
    if let Some(mcc) = &c.modified_cam_clay {
        match (&mcc.law, &mcc.note) {
            (Some(law), _) => {
                let states: Vec<&ElementPath> = c
                    .curves
                    .iter()
                    .map(|(path, _)| path)
                    .filter(|path| path.test == Test::Triaxial)
                    .collect();
                write_cam_clay(law, mcc, &states, dir, units, &mut materials)?;
            }
            (None, note) => write(
                &dir.join("modified_cam_clay.txt"),
                &format!(
                    "# Modified Cam-Clay ({} states): no OpenSees BoundingCamClay written.\n# {}\n",
                    mcc.states,
                    note.as_deref().unwrap_or("no law calibrated")
                ),
            )?,
        }
    }
    if let Some(set) = &c.sanisand {
        write_sanisand(set, dir, units, &mut materials)?;
    }
    let json = serde_json::to_string_pretty(&materials).map_err(|e| e.to_string())?;
    write(&dir.join("materials.json"), &json)?;
    write(&dir.join("triaxial.py"), TRIAXIAL)
}

#[cfg(test)]
mod tests {
    use super::*;

    const LAW: CamClay = CamClay {
        lambda: 0.1,
        kappa: 0.02,
        m: 1.0,
        n: 1.5,
        nu: 0.25,
    };

    /// States (e0, p0, q0): on the NCL (e = N − λ ln p), below it (overconsolidated),
    /// and sheared.
    fn states() -> [(f64, f64, f64); 3] {
        let ncl = LAW.n - LAW.lambda * 100f64.ln();
        [(ncl, 100.0, 0.0), (0.85, 100.0, 0.0), (0.9, 250.0, 40.0)]
    }

    /// BoundingCamClay.cpp's bounding function, ξ:M:ξ − R² with ξ = σ + (R/C) I and
    /// M = II_co − (1/3 − C²/9) I⊗I, at the triaxial stress (p, q), tension positive.
    fn bounding(c: f64, big_r: f64, p: f64, q: f64) -> f64 {
        let (sa, sr) = (-(p + 2.0 * q / 3.0), -(p - q / 3.0));
        let xi = [sr + big_r / c, sr + big_r / c, sa + big_r / c];
        let trace: f64 = xi.iter().sum();
        xi.iter().map(|x| x * x).sum::<f64>()
            - (1.0 / 3.0 - c * c / 9.0) * trace * trace
            - big_r * big_r
    }

    #[test]
    fn bounding_surface_is_the_cam_clay_yield_surface() {
        // Modified Cam-Clay's yield surface q² = M² p (p_c − p) (Roscoe & Burland 1968)
        // must be OpenSees' bounding surface of the mapped C and OCR, R = OCR r0.
        for (e0, p0, q0) in states() {
            let (args, _) = bounding_cam_clay(&LAW, e0, p0, q0);
            let (c, ocr) = (args[1], args[3]);
            let r0 = (p0 * p0 + 2.0 * q0 * q0 / 3.0) / (2.0 * p0);
            let big_r = ocr * r0;
            let pc = LAW.point(e0, p0, q0).pc;
            for s in [0.05, 0.3, 0.5, 0.8, 1.0] {
                let p = s * pc;
                let q = LAW.m * (p * (pc - p)).sqrt();
                let f = bounding(c, big_r, p, q);
                assert!(
                    f.abs() < 1e-12 * big_r * big_r,
                    "state {e0}, {p0}: f = {f:e} at p = {p}"
                );
            }
            // and an inside point is inside.
            assert!(bounding(c, big_r, 0.5 * pc, 0.5 * LAW.m * 0.5 * pc) < 0.0);
        }
    }

    #[test]
    fn moduli_and_hardening_are_cam_clay_s_at_the_state() {
        // OpenSees takes κ̃ = p/bulkMod at the stage switch (p = p0), so K = p/κ̃, and
        // hardens R by 1/(1 + Δε_v^p/(λ̃ − κ̃)): at the state these must be grainlaw's
        // K = (1 + e) p/κ, G from ν and dp_c/p_c = (1 + e)/(λ − κ) dε_v^p.
        for (e0, p0, q0) in states() {
            let (args, over) = bounding_cam_clay(&LAW, e0, p0, q0);
            let point = LAW.point(e0, p0, q0);
            let (k, g) = point.elastic();
            let kappa_tilde = p0 / args[2];
            assert!((p0 / kappa_tilde - k).abs() < 1e-12 * k);
            assert!((args[4] - g).abs() < 1e-12 * g);
            let theta = 1.0 / (args[6] - kappa_tilde);
            let cam_clay = (1.0 + e0) / (LAW.lambda - LAW.kappa);
            assert!((theta - cam_clay).abs() < 1e-9 * cam_clay);
            let through = p0 + q0 * q0 / (LAW.m * LAW.m * p0);
            assert!((over - point.pc / through).abs() < 1e-12 * over);
        }
        // The NCL state is normally consolidated, the one below it is not.
        let [ncl, below, _] = states();
        assert!(bounding_cam_clay(&LAW, ncl.0, ncl.1, ncl.2).1 <= NORMALLY_CONSOLIDATED);
        assert!(bounding_cam_clay(&LAW, below.0, below.1, below.2).1 > 2.0);
    }
}
