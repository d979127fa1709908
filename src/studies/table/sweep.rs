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
    /// Load paths, each run from every state on its own copy: the first stage of each.
    #[serde(default, rename = "path")]
    pub paths: Vec<Stage>,
    /// Loose states: prepared from the gas with friction, apart from the dense ones.
    #[serde(default)]
    pub loose: Option<LooseStates>,
    /// Per path, the stages run after its first on the same copy (`[[sweep.path.then]]`,
    /// e.g. the unloading after a loading); taken out of the path tables before they are
    /// read as stages, so a `Stage` stays what a scene has.
    #[serde(skip)]
    pub then: Vec<Vec<Stage>>,
}

/// `[sweep.loose]`: states prepared from the gas with the preparation friction μ (a
/// frictional packing jams loose, φ below the frictionless one), compressed to the
/// highest pressure and unloaded to each lower one, as the dense states are.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LooseStates {
    pub pressures: Vec<f64>,
    pub friction: f64,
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
    /// By pressure, prepared with `sweep.loose.friction`.
    LoosePressure(f64),
}

impl StateSpec {
    pub fn label(&self) -> String {
        match self {
            StateSpec::Pressure(p) => format!("p{p}"),
            StateSpec::VolumeFraction(f) => format!("phi{f}"),
            StateSpec::LoosePressure(p) => format!("loose_p{p}"),
        }
    }

    /// The target pressure, if the state is prepared by pressure.
    pub fn pressure(&self) -> Option<f64> {
        match self {
            StateSpec::Pressure(p) | StateSpec::LoosePressure(p) => Some(*p),
            StateSpec::VolumeFraction(_) => None,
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
        let mut sweep = sweep;
        let mut then = Vec::new();
        if let Some(toml::Value::Array(paths)) = sweep.get_mut("path") {
            for (k, path) in paths.iter_mut().enumerate() {
                let more = match path.as_table_mut().and_then(|t| t.remove("then")) {
                    Some(v) => v
                        .try_into::<Vec<Stage>>()
                        .map_err(|e| format!("sweep file, [[sweep.path]] {}: then: {e}", k + 1))?,
                    None => Vec::new(),
                };
                then.push(more);
            }
        }
        let mut sweep: Sweep = sweep
            .try_into()
            .map_err(|e| format!("sweep file, [sweep]: {e}"))?;
        sweep.then = then;
        sweep.then.resize(sweep.paths.len(), Vec::new());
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
        let mut loose = self
            .sweep
            .loose
            .as_ref()
            .map_or(Vec::new(), |l| l.pressures.clone());
        loose.sort_by(|a, b| b.total_cmp(a));
        let p = p.into_iter().map(StateSpec::Pressure);
        p.chain(f.into_iter().map(StateSpec::VolumeFraction))
            .chain(loose.into_iter().map(StateSpec::LoosePressure))
            .collect()
    }

    /// Per path, the range of its stages in a state's scene (`scene().stages`).
    pub fn stage_ranges(&self) -> Vec<std::ops::Range<usize>> {
        let mut start = 0;
        self.sweep
            .then
            .iter()
            .map(|more| {
                let r = start..start + 1 + more.len();
                start = r.end;
                r
            })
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
            StateSpec::LoosePressure(p) => {
                s.preparation.pressure = Some(p);
                s.preparation.volume_fraction = None;
                s.preparation.friction = self.sweep.loose.as_ref().map_or(0.0, |l| l.friction);
            }
            StateSpec::VolumeFraction(f) => {
                s.preparation.pressure = None;
                s.preparation.volume_fraction = Some(f);
            }
        }
        s.stages = self
            .sweep
            .paths
            .iter()
            .zip(&self.sweep.then)
            .flat_map(|(first, more)| std::iter::once(first).chain(more).cloned())
            .collect();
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
        if let Some(l) = &self.sweep.loose {
            if l.pressures.is_empty() || !(l.friction > 0.0 && l.friction.is_finite()) {
                return Err(invalid(
                    "sweep.loose",
                    format!("pressures {:?}, friction {}", l.pressures, l.friction),
                    "at least one pressure and a preparation friction > 0 (a frictionless \
                     preparation is the dense one)",
                ));
            }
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
