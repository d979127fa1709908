//! A sweep's plan (see [`crate::studies::plan`]): the preparation chains (each state
//! prepared from the one before it, from a fresh start), then every probe and path of
//! every state, each waiting for its state's chain.

use super::sweep::{path_name, StateSpec, SweepScene};
use crate::driver::checkpoint;
use crate::studies::plan::{folder, PlanFile, Study, Task, Work};
use std::path::PathBuf;

/// The tasks of a sweep, chains first, then per state its probe and its paths.
#[derive(Clone, Debug)]
pub struct Plan {
    pub states: Vec<StateSpec>,
    pub tasks: Vec<Task>,
    /// Per state, the key its checkpoint and results are kept under: the hashes of the
    /// scenes of its chain up to it, so that a result is taken only for the same states
    /// before it.
    pub keys: Vec<u64>,
    /// Per state, the index of the chain task that prepares it.
    pub chain_of: Vec<usize>,
}

impl Plan {
    pub fn new(sweep: &SweepScene) -> Plan {
        let states = sweep.states();
        let mut tasks: Vec<Task> = Vec::new();
        let mut keys = Vec::with_capacity(states.len());
        let mut chain_of = Vec::with_capacity(states.len());
        let mut lineage = String::new();
        for (i, &spec) in states.iter().enumerate() {
            // The loose states start from the gas again: a dense packing prepared again
            // with friction stays dense.
            let fresh = i == 0
                || (matches!(spec, StateSpec::LoosePressure(_))
                    && !matches!(states[i - 1], StateSpec::LoosePressure(_)));
            if fresh {
                lineage.clear();
                tasks.push(Task {
                    index: tasks.len(),
                    work: Work::Chain { first: i, count: 0 },
                    name: String::new(),
                    after: vec![],
                    outputs: vec![],
                });
            }
            let chain = tasks.last_mut().expect("a chain was started");
            if let Work::Chain { count, .. } = &mut chain.work {
                *count += 1;
            }
            chain.outputs.push(state_file(chain.index, spec));
            chain_of.push(chain.index);
            lineage += &format!("{:016x} ", checkpoint::scene_hash(&sweep.scene(spec)));
            keys.push(checkpoint::fnv1a(&lineage));
        }
        for t in &mut tasks {
            if let Work::Chain { first, count } = t.work {
                t.name = format!(
                    "chain {}…{}",
                    states[first].label(),
                    states[first + count - 1].label()
                );
            }
        }
        for (state, spec) in states.iter().enumerate() {
            let after = vec![chain_of[state]];
            let label = spec.label();
            let mut push = |work, name, file: &str| {
                let index = tasks.len();
                tasks.push(Task {
                    index,
                    work,
                    name,
                    after: after.clone(),
                    outputs: vec![folder(index).join(file).display().to_string()],
                });
            };
            if sweep.sweep.probe.is_some() {
                push(
                    Work::Probe { state },
                    format!("probe {label}"),
                    &format!("probe_{label}.bin"),
                );
            }
            for (path, stage) in sweep.sweep.paths.iter().enumerate() {
                push(
                    Work::Path { state, path },
                    format!("{} {label}", path_name(stage)),
                    &format!("path_{label}_{path}.bin"),
                );
            }
        }
        Plan {
            states,
            tasks,
            keys,
            chain_of,
        }
    }

    /// The chain tasks (the first ones).
    pub fn chains(&self) -> impl Iterator<Item = &Task> {
        self.tasks.iter().take_while(|t| t.prepares())
    }

    /// The file a prepared state is kept in, relative to `--out`.
    pub fn state_file(&self, state: usize) -> &str {
        let chain = &self.tasks[self.chain_of[state]];
        let Work::Chain { first, .. } = chain.work else {
            unreachable!("chain_of points at chains")
        };
        &chain.outputs[state - first]
    }

    /// The file a probe's (`path: None`) or a path's result is kept in, relative to
    /// `--out`.
    pub fn result_file(&self, state: usize, path: Option<usize>) -> &str {
        let task = self
            .tasks
            .iter()
            .find(|t| match (t.work, path) {
                (Work::Probe { state: s }, None) => s == state,
                (Work::Path { state: s, path: p }, Some(n)) => s == state && p == n,
                _ => false,
            })
            .expect("every probe and path of a state has its task");
        &task.outputs[0]
    }

    /// `plan.json` of this plan.
    pub fn file(&self, sweep: &SweepScene) -> PlanFile {
        let keys: String = self.keys.iter().map(|k| format!("{k:016x} ")).collect();
        PlanFile {
            grainlaw_version: env!("CARGO_PKG_VERSION").to_string(),
            study: Study::Table,
            input: sweep.text.clone(),
            input_dir: PathBuf::new(),
            key: format!("{:016x}", checkpoint::fnv1a(&keys)),
            tasks: self.tasks.clone(),
        }
    }
}

/// A prepared state's file, relative to `--out`, in its chain's folder.
fn state_file(chain: usize, spec: StateSpec) -> String {
    folder(chain)
        .join(format!("state_{}.bin", spec.label()))
        .display()
        .to_string()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    const SWEEP: &str = r#"
seed = 1
[particles]
count = 50
radius = 0.5
[contact.normal]
model = "linear"
stiffness = 1e5
restitution = 0.5
[sweep]
pressures = [100, 200]
[sweep.loose]
pressures = [100, 400]
friction = 0.3
[sweep.probe]
strain = 1e-4
[[sweep.path]]
name = "triaxial"
path = "triaxial"
strain = 0.01
[[sweep.path]]
name = "oedometric"
path = "oedometric"
strain = 0.01
"#;

    /// The dense states form one chain and the loose ones another (they start from the
    /// gas again); every probe and path waits for its state's chain; a state's key
    /// depends on the states before it in its chain only.
    #[test]
    fn chains_and_dependencies() {
        let sweep = SweepScene::from_toml(SWEEP).unwrap();
        let plan = Plan::new(&sweep);
        let labels: Vec<String> = plan.states.iter().map(StateSpec::label).collect();
        assert_eq!(labels.len(), 4, "{labels:?}");
        let chains: Vec<Work> = plan.chains().map(|t| t.work).collect();
        assert_eq!(
            chains,
            [
                Work::Chain { first: 0, count: 2 },
                Work::Chain { first: 2, count: 2 }
            ]
        );
        // 2 chains, then 4 states × (1 probe + 2 paths).
        assert_eq!(plan.tasks.len(), 2 + 4 * 3);
        for t in &plan.tasks[2..] {
            let state = match t.work {
                Work::Probe { state } | Work::Path { state, .. } => state,
                other => panic!("{other:?}: chains come first, then probes and paths"),
            };
            assert_eq!(t.after, [plan.chain_of[state]], "{}", t.name);
        }
        assert_eq!(plan.chain_of, [0, 0, 1, 1]);
        let all: std::collections::BTreeSet<u64> = plan.keys.iter().copied().collect();
        assert_eq!(all.len(), 4, "one key per state");
        // Every result file is in its own task's folder, and no two tasks share one.
        let mut files = std::collections::BTreeSet::new();
        for t in &plan.tasks {
            assert!(!t.outputs.is_empty(), "{}", t.name);
            for f in &t.outputs {
                assert!(Path::new(f).starts_with(folder(t.index)), "{f}");
                assert!(files.insert(f.clone()));
            }
        }
    }
}
