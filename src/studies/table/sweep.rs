//! The sweep file: a scene without stages plus `[sweep]` (the states, the probe, the
//! paths), and the scene of each state.

use crate::driver::probe::ProbeSpec;
use crate::scene::{invalid, Scene, Stage};
use serde::{Deserialize, Serialize};

/// The `[sweep]` table.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Sweep {
    /// States prepared by isotropic compression to these pressures …
    #[serde(default)]
    pub pressures: Vec<f64>,
    /// … and/or to these volume fractions.
    #[serde(default)]
    pub volume_fractions: Vec<f64>,
    /// Probe the tangent at every state.
    #[serde(default)]
    pub probe: Option<ProbeSpec>,
    /// Load paths, each run from every state on its own copy.
    #[serde(default, rename = "path")]
    pub paths: Vec<Stage>,
}

/// A parsed sweep: the material scene and the sweep.
pub struct SweepScene {
    pub base: Scene,
    pub sweep: Sweep,
    pub text: String,
}

/// One prepared state: by pressure or by volume fraction.
#[derive(Clone, Copy, Debug)]
pub enum StateSpec {
    Pressure(f64),
    VolumeFraction(f64),
}

impl StateSpec {
    pub fn label(&self) -> String {
        match self {
            StateSpec::Pressure(p) => format!("p{p}"),
            StateSpec::VolumeFraction(f) => format!("phi{f}"),
        }
    }
}

impl SweepScene {
    pub fn from_toml(text: &str) -> Result<SweepScene, String> {
        let mut table: toml::Table = text.parse().map_err(|e| format!("sweep file: {e}"))?;
        let sweep = table
            .remove("sweep")
            .ok_or("sweep file: no [sweep] table (pressures, volume_fractions, probe, path)")?;
        if table.contains_key("stage") {
            return Err("sweep file: [[stage]] is not used in a sweep; \
                        the load paths go under [[sweep.path]]"
                .into());
        }
        let sweep: Sweep = sweep
            .try_into()
            .map_err(|e| format!("sweep file, [sweep]: {e}"))?;
        let base = Scene::parse_table(table).map_err(|e| format!("sweep file: {e}"))?;
        let s = SweepScene {
            base,
            sweep,
            text: text.to_string(),
        };
        s.validate()?;
        Ok(s)
    }

    /// The states in the order they are prepared, each from the one before: the
    /// pressures descending (compressed to the highest, then unloaded step by step: the
    /// unloading branch of a frictionless packing is reversible, while the first
    /// loading from the gas still compacts it, which scatters φ at a given p by up to
    /// 1e-2 between protocols), then the volume fractions ascending (compression).
    pub fn states(&self) -> Vec<StateSpec> {
        let mut p = self.sweep.pressures.clone();
        let mut f = self.sweep.volume_fractions.clone();
        p.sort_by(|a, b| b.total_cmp(a));
        f.sort_by(f64::total_cmp);
        let p = p.into_iter().map(StateSpec::Pressure);
        p.chain(f.into_iter().map(StateSpec::VolumeFraction))
            .collect()
    }

    /// The scene of one state: the material, its preparation target and the paths.
    pub fn scene(&self, state: StateSpec) -> Scene {
        let mut s = self.base.clone();
        match state {
            StateSpec::Pressure(p) => {
                s.preparation.pressure = Some(p);
                s.preparation.volume_fraction = None;
            }
            StateSpec::VolumeFraction(f) => {
                s.preparation.pressure = None;
                s.preparation.volume_fraction = Some(f);
            }
        }
        s.stages = self.sweep.paths.clone();
        s
    }

    fn validate(&self) -> Result<(), String> {
        let states = self.states();
        if states.is_empty() {
            return Err(invalid(
                "sweep.pressures",
                "[]",
                "at least one state (sweep.pressures or sweep.volume_fractions)",
            ));
        }
        if self.sweep.probe.is_none() && self.sweep.paths.is_empty() {
            return Err(invalid(
                "sweep",
                "no probe and no path",
                "a [sweep.probe] table and/or [[sweep.path]] stages",
            ));
        }
        if let Some(p) = &self.sweep.probe {
            p.validate("sweep.probe")?;
        }
        let mut names: Vec<String> = self.sweep.paths.iter().map(path_name).collect();
        names.sort();
        names.dedup();
        if names.len() != self.sweep.paths.len() {
            return Err(invalid(
                "sweep.path.name",
                "repeated",
                "a distinct name for each path",
            ));
        }
        for s in states {
            self.scene(s)
                .validate()
                .map_err(|e| format!("state {}: {e}", s.label()))?;
        }
        Ok(())
    }
}

pub fn path_name(stage: &Stage) -> String {
    if stage.name.is_empty() {
        format!("{:?}", stage.path).to_lowercase()
    } else {
        stage
            .name
            .chars()
            .map(|c| if c.is_alphanumeric() { c } else { '_' })
            .collect()
    }
}
