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
//! snippet says so.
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

use super::calibration::Calibration;
use crate::analysis::calibrate::sanisand::{self, Sanisand};
use crate::outputs::atomically;
use serde::Serialize;
use std::path::Path;

const TRIAXIAL: &str = include_str!("triaxial.py");

/// Linear hardening H = 1e-4 G: perfectly plastic, OpenSees' Newton tangent of the
/// element under lateral load control turns singular at the limit (measured: the
/// one-element test stopped at ε_a = 0.007–0.03); this keeps it regular and raises q/p
/// by less than 0.2 % over the paths.
const REGULARISATION: f64 = 1e-4;

#[derive(Serialize)]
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
        });
    }
    py.push_str("}\n");
    write(&dir.join("sanisand.tcl"), &tcl)?;
    write(&dir.join("sanisand.py"), &py)
}

pub fn write_opensees(c: &Calibration, dir: &Path, units: &str) -> Result<(), String> {
    if c.drucker_prager.is_empty() && c.sanisand.is_none() {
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
                    e_init: None,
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
    if let Some(mcc) = &c.modified_cam_clay {
        let text = match &mcc.note {
            Some(note) => format!(
                "# Modified Cam-Clay ({} states): no OpenSees BoundingCamClay written.\n# {note}\n",
                mcc.states
            ),
            None => format!(
                "# Modified Cam-Clay ({} states): see params.json calibration.modified_cam_clay;\n\
                 # OpenSees' BoundingCamClay is a bounding-surface variant whose parameters do\n\
                 # not map one to one: not written by this version.\n",
                mcc.states
            ),
        };
        write(&dir.join("modified_cam_clay.txt"), &text)?;
    }
    if let Some(set) = &c.sanisand {
        write_sanisand(set, dir, units, &mut materials)?;
    }
    let json = serde_json::to_string_pretty(&materials).map_err(|e| e.to_string())?;
    write(&dir.join("materials.json"), &json)?;
    write(&dir.join("triaxial.py"), TRIAXIAL)
}
