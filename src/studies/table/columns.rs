//! The columns of `table.csv` and of the `state` dimension of `table.nc`.

use super::analysis::{Analysis, PathSummary};
use super::runner::StateResult;
use super::sweep::StateSpec;
use crate::driver::probe::{Moduli, Tangent};
use grainlaw_cg::invariants::{COMPONENTS, INDICES};

/// The columns of `table.csv` (name, unit, meaning, value per state).
pub type StateColumn = (String, &'static str, String, Vec<f64>);

pub fn state_columns(results: &[StateResult], analysis: &Analysis) -> Vec<StateColumn> {
    let summaries = analysis.by_state();
    let mut cols: Vec<StateColumn> = vec![(
        "state".into(),
        "1",
        "row index (ascending p)".into(),
        (0..results.len()).map(|k| k as f64).collect(),
    )];
    let mut add =
        |name: &str, unit: &'static str, meaning: &str, f: &dyn Fn(&StateResult) -> f64| {
            cols.push((
                name.into(),
                unit,
                meaning.into(),
                results.iter().map(f).collect(),
            ));
        };
    add(
        "target_pressure",
        "stress",
        "preparation target p (NaN: by φ)",
        &|r| r.spec.pressure().unwrap_or(f64::NAN),
    );
    add(
        "loose",
        "1",
        "1: prepared with sweep.loose.friction (loose), 0: frictionless (dense)",
        &|r| matches!(r.spec, StateSpec::LoosePressure(_)) as u8 as f64,
    );
    add(
        "target_phi",
        "1",
        "preparation target φ (NaN: by p)",
        &|r| match r.spec {
            StateSpec::VolumeFraction(f) => f,
            _ => f64::NAN,
        },
    );
    add(
        "p",
        "stress",
        "mean stress −tr σ/3 of the prepared state",
        &|r| r.prepared.tensors.p,
    );
    add("q", "stress", "deviatoric stress sqrt(3/2 s:s)", &|r| {
        r.prepared.tensors.q
    });
    add("phi", "1", "volume fraction", &|r| {
        r.prepared.tensors.volume_fraction
    });
    add("coordination", "1", "2 N_c / N", &|r| {
        r.prepared.tensors.coordination
    });
    add(
        "coordination_corrected",
        "1",
        "C* without rattlers (fewer than 2 contacts if frictional, else 4; iterative)",
        &|r| r.prepared.tensors.coordination_corrected,
    );
    add("rattler_fraction", "1", "rattlers / N", &|r| {
        r.prepared.tensors.rattler_fraction
    });
    add(
        "anisotropy",
        "1",
        "signed deviatoric fabric sqrt(3/2 F':F')",
        &|r| r.prepared.tensors.anisotropy,
    );
    for (n, (i, j)) in COMPONENTS.iter().zip(INDICES) {
        add(
            &format!("stress_{n}"),
            "stress",
            "Cauchy stress (tension positive)",
            &move |r| r.prepared.tensors.stress[(i, j)],
        );
    }
    if results.iter().all(|r| r.tangent.is_some()) {
        fn t(r: &StateResult) -> &Tangent {
            r.tangent.as_ref().expect("every state was probed")
        }
        type Of = fn(&Moduli) -> f64;
        let moduli: [(&str, &'static str, &str, bool, Of); 8] = [
            (
                "bulk_modulus",
                "stress",
                "elastic K = 1ᵀD1/9 (probe, with reversal)",
                true,
                |m| m.bulk,
            ),
            (
                "shear_modulus",
                "stress",
                "elastic G = (tr D − 3K)/10",
                true,
                |m| m.shear,
            ),
            (
                "coupling",
                "1",
                "volumetric–deviatoric coupling |P_dev D m|/|D m|",
                true,
                |m| m.coupling,
            ),
            (
                "asymmetry",
                "1",
                "|D − Dᵀ|/|D| of the elastic tangent",
                true,
                |m| m.asymmetry,
            ),
            (
                "tangent_anisotropy",
                "1",
                "|D − D_iso(K,G)|/|D|",
                true,
                |m| m.anisotropy,
            ),
            (
                "min_eigenvalue",
                "stress",
                "smallest eigenvalue of sym(D)",
                true,
                |m| m.min_eigenvalue,
            ),
            (
                "loading_bulk_modulus",
                "stress",
                "K of the loading tangent",
                false,
                |m| m.bulk,
            ),
            (
                "loading_shear_modulus",
                "stress",
                "G of the loading tangent",
                false,
                |m| m.shear,
            ),
        ];
        for (name, unit, meaning, elastic, of) in moduli {
            add(name, unit, meaning, &move |r| {
                let tg = t(r);
                of(if elastic {
                    &tg.elastic_moduli
                } else {
                    &tg.loading_moduli
                })
            });
        }
        for (prefix, which) in [("D", true), ("D_loading", false)] {
            for i in 0..6 {
                for j in 0..6 {
                    add(
                        &format!("{prefix}_{}{}", i + 1, j + 1),
                        "stress",
                        "Mandel tangent dσ_i/dε_j",
                        &move |r| {
                            let tg = t(r);
                            if which {
                                tg.elastic[i][j]
                            } else {
                                tg.loading[i][j]
                            }
                        },
                    );
                }
            }
        }
    }
    for (k, s) in summaries
        .first()
        .copied()
        .unwrap_or_default()
        .iter()
        .enumerate()
    {
        let name = &s.path;
        let v = |f: &dyn Fn(&PathSummary) -> f64| summaries.iter().map(|x| f(&x[k])).collect();
        cols.push((
            format!("{name}_peak_stress_ratio"),
            "1",
            "peak q/p".into(),
            v(&|s| s.peak_stress_ratio),
        ));
        cols.push((
            format!("{name}_residual_stress_ratio"),
            "1",
            "q/p over the last fifth".into(),
            v(&|s| s.residual_stress_ratio),
        ));
        cols.push((
            format!("{name}_residual_phi"),
            "1",
            "φ over the last fifth".into(),
            v(&|s| s.residual_phi),
        ));
    }
    cols
}
