//! Property-based fuzzing (issue 15, "the classes"): the scene parser and validation,
//! the LAMMPS dump readers, the LAMMPS data-file reader and the fit input, on generated
//! and mutated inputs. The properties: no panic, no hang (every reader is linear in its
//! input, the fit is capped at 500 iterations), and no `Ok` that carries a non-finite
//! number. A refusal is fine; a silent NaN is not.
//!
//! CI runs a short seeded run (256 cases per harness, seconds). A long run:
//! `GRAINLAW_FUZZ_CASES=100000 cargo test --release --test fuzz` (VALIDATION.md).

use grainlaw::analysis::fit::{fit, Model};
use grainlaw::scene::Scene;
use grainlaw_cg::lammps::{self, DumpFormat};
use grainlaw_rve::contact::{NormalSpec, RollingSpec, TangentialSpec, TorsionSpec};
use grainlaw_rve::packing::Packing;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Seeded, so a CI failure reproduces; `GRAINLAW_FUZZ_CASES` sets the count and
/// `GRAINLAW_FUZZ_SEED` another seed.
fn config() -> Config {
    let env = |name: &str| std::env::var(name).ok().and_then(|s| s.parse().ok());
    Config {
        cases: env("GRAINLAW_FUZZ_CASES").unwrap_or(256) as u32,
        rng_seed: RngSeed::Fixed(env("GRAINLAW_FUZZ_SEED").unwrap_or(15)),
        failure_persistence: None,
        ..Config::default()
    }
}

/// Numbers that break careless code: zero, signs, extremes, non-finite, near-limits.
fn nasty_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => -10.0..10.0f64,
        1 => 1e-6..1e6f64,
        2 => prop::sample::select(vec![
            0.0, -0.0, 1.0, -1.0, 0.5, 1e-300, 1e300, -1e300, f64::MAX, f64::MIN_POSITIVE,
            f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e5, 0.64, 0.75, 0.1, 1e30,
        ]),
    ]
}

/// A value for a TOML key: mostly a float, sometimes an integer, a string, a bool or an
/// array, so type errors are exercised too.
fn toml_value() -> impl Strategy<Value = toml::Value> {
    use toml::Value as V;
    prop_oneof![
        6 => nasty_f64().prop_map(V::Float),
        2 => (-3i64..2000).prop_map(V::Integer),
        1 => Just(V::String("text".into())),
        1 => any::<bool>().prop_map(V::Boolean),
        1 => prop::collection::vec(nasty_f64().prop_map(V::Float), 0..3).prop_map(V::Array),
    ]
}

/// The scene every case starts from: valid, with a custom stage so that the control
/// components are in reach of the mutations.
const BASE: &str = r#"
seed = 1
[particles]
count = 200
[contact.normal]
model = "linear"
stiffness = 1e5
restitution = 0.5
[contact.tangential]
model = "coulomb"
friction = 0.5
[preparation]
pressure = 100.0
[[stage]]
path = "triaxial"
strain = 0.01
[[stage]]
path = "custom"
time = 1.0
control.zz = { rate = -1e-5 }
control.xx = { stress = -100.0 }
"#;

/// Keys the mutations may set, by table.
const KEYS: &[(&str, &[&str])] = &[
    ("", &["seed", "threads", "stage", "unknown"]),
    (
        "particles",
        &[
            "count",
            "radius",
            "size_ratio",
            "sigma",
            "density",
            "distribution",
            "radii",
            "fractions",
        ],
    ),
    ("time_step", &["dt", "steps_per_contact", "allow_large_dt"]),
    (
        "preparation",
        &[
            "initial_volume_fraction",
            "pressure",
            "volume_fraction",
            "friction",
            "rate",
            "kinetic_ratio",
            "pressure_tolerance",
            "background_damping",
            "max_time",
            "allow_unconverged",
            "load",
        ],
    ),
    ("output", &["rows_per_stage", "vtk_per_stage", "plot"]),
];

const LAW_FIELDS: &[&str] = &[
    "stiffness",
    "contact_time",
    "restitution",
    "damping",
    "damping_per_mass",
    "youngs",
    "poisson",
    "loading_stiffness",
    "unloading_stiffness",
    "adhesion_stiffness",
    "plastic_flow_depth",
    "friction",
    "dynamic_friction",
    "stiffness_ratio",
    "damping_ratio",
    "unknown_field",
];

const STAGE_KEYS: &[&str] = &[
    "rate",
    "strain",
    "time",
    "cycles",
    "friction",
    "lateral_stress",
    "direction",
    "path",
    "until",
    "name",
];

const PATHS: &[&str] = &[
    "isotropic",
    "oedometric",
    "triaxial",
    "simple_shear",
    "pure_shear",
    "constant_volume",
    "custom",
    "bogus",
];

/// One change to the base scene.
#[derive(Clone, Debug)]
enum Mutation {
    /// A key of a top-level table set to a value (a nasty one, or a plausible one).
    Set(usize, usize, toml::Value),
    /// `[contact.SLOT]` replaced by a model of the registry (or a wrong name) with law
    /// fields.
    Contact(usize, String, Vec<(String, toml::Value)>),
    /// A stage's key set.
    Stage(usize, usize, toml::Value),
    /// A control component of a stage set to `{rate}`, `{stress}`, both, or neither.
    Control(usize, usize, u8, f64),
    /// A table or the stage list removed.
    Remove(usize),
}

fn plausible() -> impl Strategy<Value = toml::Value> {
    use toml::Value as V;
    prop_oneof![
        3 => toml_value(),
        2 => prop::sample::select(vec![0.5, 0.3, 1e5, 1e7, 0.2, 100.0, 1e-4, 1.5, 50.0, 2e4])
            .prop_map(V::Float),
        1 => prop::sample::select(PATHS).prop_map(|p| V::String(p.into())),
        1 => prop::sample::select(vec!["q/p >= 0.5", "p >", "phi <= nan", "coordination > 4"])
            .prop_map(|u| V::String(u.into())),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let slots = [
        NormalSpec::MODELS,
        TangentialSpec::MODELS,
        RollingSpec::MODELS,
        TorsionSpec::MODELS,
    ];
    let contact = (0usize..4, any::<prop::sample::Index>(), any::<bool>()).prop_flat_map(
        move |(slot, pick, wrong)| {
            let models = slots[slot];
            let model = if wrong {
                "no_such_law".to_string()
            } else {
                pick.get(models).to_string()
            };
            let fields = prop::collection::vec(
                (
                    prop::sample::select(LAW_FIELDS).prop_map(str::to_string),
                    plausible(),
                ),
                0..4,
            );
            (Just(slot), Just(model), fields)
        },
    );
    prop_oneof![
        4 => (0..KEYS.len(), any::<usize>(), plausible())
            .prop_map(|(t, k, v)| Mutation::Set(t, k % KEYS[t].1.len(), v)),
        3 => contact.prop_map(|(s, m, f)| Mutation::Contact(s, m, f)),
        3 => (0usize..3, 0..STAGE_KEYS.len(), plausible())
            .prop_map(|(s, k, v)| Mutation::Stage(s, k, v)),
        2 => (0usize..3, 0usize..6, 0u8..4, nasty_f64())
            .prop_map(|(s, c, kind, v)| Mutation::Control(s, c, kind, v)),
        1 => (0usize..7).prop_map(Mutation::Remove),
    ]
}

/// Stage `s` (modulo their number) of a scene, if it has a stage list.
fn stage_of(scene: &mut toml::Table, s: usize) -> Option<&mut toml::Table> {
    match scene.get_mut("stage") {
        Some(toml::Value::Array(a)) if !a.is_empty() => {
            let n = a.len();
            a[s % n].as_table_mut()
        }
        _ => None,
    }
}

fn apply_mutation(scene: &mut toml::Table, m: &Mutation) {
    use toml::Value as V;
    let table = |scene: &mut toml::Table, name: &str| -> Option<toml::Table> {
        match scene.get(name) {
            Some(V::Table(t)) => Some(t.clone()),
            None => Some(toml::Table::new()),
            _ => None,
        }
    };
    match m {
        Mutation::Set(t, k, v) => {
            let (name, keys) = KEYS[*t];
            if name.is_empty() {
                scene.insert(keys[*k].into(), v.clone());
            } else if let Some(mut tab) = table(scene, name) {
                tab.insert(keys[*k].into(), v.clone());
                scene.insert(name.into(), V::Table(tab));
            }
        }
        Mutation::Contact(slot, model, fields) => {
            let names = ["normal", "tangential", "rolling", "torsion"];
            let mut law = toml::Table::new();
            law.insert("model".into(), V::String(model.clone()));
            for (k, v) in fields {
                law.insert(k.clone(), v.clone());
            }
            if let Some(mut contact) = table(scene, "contact") {
                contact.insert(names[*slot].into(), V::Table(law));
                scene.insert("contact".into(), V::Table(contact));
            }
        }
        Mutation::Stage(s, k, v) => {
            if let Some(st) = stage_of(scene, *s) {
                st.insert(STAGE_KEYS[*k].into(), v.clone());
            }
        }
        Mutation::Control(s, c, kind, v) => {
            let comps = ["xx", "yy", "zz", "yz", "xz", "xy"];
            if let Some(st) = stage_of(scene, *s) {
                let mut value = toml::Table::new();
                if kind & 1 == 1 {
                    value.insert("rate".into(), V::Float(*v));
                }
                if kind & 2 == 2 {
                    value.insert("stress".into(), V::Float(-v.abs()));
                }
                let mut control = match st.get("control") {
                    Some(V::Table(t)) => t.clone(),
                    _ => toml::Table::new(),
                };
                control.insert(comps[*c].into(), V::Table(value));
                st.insert("control".into(), V::Table(control));
            }
        }
        Mutation::Remove(k) => {
            let names = [
                "particles",
                "contact",
                "preparation",
                "stage",
                "time_step",
                "output",
                "seed",
            ];
            scene.remove(names[*k]);
        }
    }
}

/// A scene: the base with up to four mutations (none: the base itself).
fn scene_text() -> impl Strategy<Value = String> {
    prop::collection::vec(mutation(), 0..5).prop_map(|ms| {
        let mut scene: toml::Table = BASE.parse().unwrap();
        for m in &ms {
            apply_mutation(&mut scene, m);
        }
        toml::to_string(&scene).unwrap_or_default()
    })
}

/// Every float of a serialisable value, as TOML holds it (NaN and inf included).
fn floats(v: &toml::Value, out: &mut Vec<f64>) {
    match v {
        toml::Value::Float(f) => out.push(*f),
        toml::Value::Array(a) => a.iter().for_each(|x| floats(x, out)),
        toml::Value::Table(t) => t.values().for_each(|x| floats(x, out)),
        _ => {}
    }
}

proptest! {
    #![proptest_config(config())]

    /// A scene either is refused, or every number in it and in its contact law is
    /// finite (validation lets no NaN or inf through to the engine).
    #[test]
    fn scenes_parse_or_are_refused(text in scene_text()) {
        if let Ok(scene) = Scene::from_toml(&text) {
            let mut all = Vec::new();
            floats(&toml::Value::try_from(&scene).unwrap(), &mut all);
            prop_assert!(all.iter().all(|f| f.is_finite()), "accepted a non-finite value:\n{text}");
            let law = scene.law().unwrap();
            let k = law.stiffness_scale();
            prop_assert!(k.is_finite() && k > 0.0, "stiffness scale {k}:\n{text}");
            prop_assert!(!scene.stages.is_empty());
        }
    }
}

// ---- LAMMPS dumps -----------------------------------------------------------------

/// A unique temporary file for one case (cases may run in parallel test threads).
fn temp(text: &str, ext: &str) -> std::path::PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let path = std::env::temp_dir().join(format!(
        "grainlaw_fuzz_{}_{}.{ext}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::write(&path, text).unwrap();
    path
}

/// Ways to damage a text: cut it, drop, repeat or garble a line, replace a token.
#[derive(Clone, Debug)]
enum Damage {
    None,
    Truncate(f64),
    DropLine(usize),
    RepeatLine(usize),
    Token(usize, String),
}

fn damage() -> impl Strategy<Value = Damage> {
    let token = prop_oneof![
        nasty_f64().prop_map(|v| format!("{v}")),
        prop::sample::select(
            &[
                "nan",
                "inf",
                "-inf",
                "",
                "x",
                "ITEM:",
                "ITEM: TIMESTEP",
                "1e999",
                "-1",
                "0"
            ][..]
        )
        .prop_map(str::to_string),
    ];
    prop_oneof![
        1 => Just(Damage::None),
        1 => (0.0..1.0f64).prop_map(Damage::Truncate),
        1 => any::<usize>().prop_map(Damage::DropLine),
        1 => any::<usize>().prop_map(Damage::RepeatLine),
        4 => (any::<usize>(), token).prop_map(|(k, t)| Damage::Token(k, t)),
    ]
}

fn apply(text: &str, d: &Damage) -> String {
    let lines: Vec<&str> = text.lines().collect();
    if lines.is_empty() {
        return text.to_string();
    }
    match d {
        Damage::None => text.to_string(),
        Damage::Truncate(f) => {
            let mut k = (text.len() as f64 * f) as usize;
            while !text.is_char_boundary(k) {
                k -= 1;
            }
            text[..k].to_string()
        }
        Damage::DropLine(k) => {
            let k = k % lines.len();
            lines
                .iter()
                .enumerate()
                .filter(|(i, _)| *i != k)
                .map(|(_, l)| format!("{l}\n"))
                .collect()
        }
        Damage::RepeatLine(k) => {
            let k = k % lines.len();
            lines
                .iter()
                .enumerate()
                .flat_map(|(i, l)| {
                    let n = if i == k { 2 } else { 1 };
                    std::iter::repeat_n(format!("{l}\n"), n)
                })
                .collect()
        }
        Damage::Token(k, t) => {
            let mut tokens: Vec<String> = text.split(' ').map(str::to_string).collect();
            let k = k % tokens.len();
            // Keep the line structure: replace within the token, before its newline.
            let tail = tokens[k]
                .find('\n')
                .map(|i| tokens[k][i..].to_string())
                .unwrap_or_default();
            tokens[k] = format!("{t}{tail}");
            tokens.join(" ")
        }
    }
}

/// An atoms dump of `rows` (id x y z radius mass vx vy vz) and a pair dump of `pairs`.
fn dumps(rows: &[[f64; 9]], pairs: &[(u64, u64, [f64; 6])], box_len: f64) -> (String, String) {
    let bounds = format!("0 {box_len}\n0 {box_len}\n0 {box_len}\n");
    let mut atoms = format!(
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n{}\nITEM: BOX BOUNDS pp pp pp\n{bounds}\
         ITEM: ATOMS id x y z radius mass vx vy vz\n",
        rows.len()
    );
    for r in rows {
        atoms += &r
            .iter()
            .map(|v| format!("{v}"))
            .collect::<Vec<_>>()
            .join(" ");
        atoms += "\n";
    }
    let mut p = format!(
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ENTRIES\n{}\nITEM: BOX BOUNDS pp pp pp\n{bounds}\
         ITEM: ENTRIES c_1 c_2 c_3 c_4 c_5 c_6 c_7 c_8\n",
        pairs.len()
    );
    for (a, b, f) in pairs {
        p += &format!(
            "{a} {b} {}\n",
            f.iter()
                .map(|v| format!("{v}"))
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
    (atoms, p)
}

fn atom_row() -> impl Strategy<Value = [f64; 9]> {
    let plain = prop_oneof![4 => 0.1..9.9f64, 1 => nasty_f64()];
    (1u64..8, prop::array::uniform8(plain)).prop_map(|(id, v)| {
        let mut r = [0.0; 9];
        r[0] = id as f64;
        r[1..].copy_from_slice(&v);
        r
    })
}

fn finite3(v: &[nalgebra::Vector3<f64>]) -> bool {
    v.iter().all(|x| x.iter().all(|c| c.is_finite()))
}

proptest! {
    #![proptest_config(config())]

    /// The dump readers on generated and damaged dumps: an error, or frames and
    /// snapshots with only finite numbers, no self-pairs and distinct ids.
    #[test]
    fn dumps_read_or_are_refused(
        rows in prop::collection::vec(atom_row(), 0..6),
        pairs in prop::collection::vec((1u64..8, 1u64..8, prop::array::uniform6(nasty_f64())), 0..5),
        box_len in prop_oneof![4 => Just(10.0), 1 => nasty_f64()],
        damage_atoms in damage(),
        damage_pairs in damage(),
    ) {
        let (a, p) = dumps(&rows, &pairs, box_len);
        let (a, p) = (apply(&a, &damage_atoms), apply(&p, &damage_pairs));
        let (pa, pp) = (temp(&a, "dump"), temp(&p, "pairs"));
        let atoms = lammps::read_atoms(&pa);
        let frames = lammps::read_pairs(&pp, &DumpFormat::Lammps.default_roles());
        let _ = std::fs::remove_file(&pa);
        let _ = std::fs::remove_file(&pp);
        if let Ok(atoms) = &atoms {
            for f in atoms {
                prop_assert!(finite3(&f.positions) && finite3(&f.velocities));
                prop_assert!(f.radii.iter().chain(&f.masses).all(|v| v.is_finite() && *v > 0.0));
                prop_assert!(f.cell.determinant() > 0.0);
                let ids: std::collections::HashSet<_> = f.ids.iter().collect();
                prop_assert_eq!(ids.len(), f.ids.len());
            }
        }
        if let Ok(frames) = &frames {
            for f in frames {
                for (i, j, force) in &f.pairs {
                    prop_assert!(i != j && force.iter().all(|c| c.is_finite()));
                }
            }
        }
        if let (Ok(atoms), Ok(frames)) = (atoms, frames) {
            let l = nalgebra::Matrix3::zeros();
            if let Ok(snaps) = lammps::snapshots(&atoms, &frames, &pp, &l) {
                for s in &snaps {
                    prop_assert!(finite3(&s.positions) && finite3(&s.velocities));
                    prop_assert!(s.contacts.iter().all(|c| c.branch.iter().chain(c.force.iter()).all(|v| v.is_finite())));
                    // The tensors of a finite snapshot must not panic (the CLI refuses
                    // a non-finite result of overflowing sums).
                    let _ = grainlaw_cg::Tensors::of(s);
                }
            }
        }
    }
}

// ---- LAMMPS data file ---------------------------------------------------------------

fn data_text(n: usize, speed: f64) -> String {
    let mut p = grainlaw_rve::Particles::default();
    for k in 0..n {
        p.push(
            nalgebra::Vector3::new(1.0 + 2.0 * k as f64, 5.0, 5.0),
            0.5,
            1.0,
        );
        p.v[k] = nalgebra::Vector3::new(speed, -speed, 0.5 * speed);
    }
    let cell = grainlaw_rve::Cell::orthogonal(2.0 * n as f64 + 2.0, 10.0, 10.0).unwrap();
    Packing { particles: p, cell }.to_lammps_data()
}

proptest! {
    #![proptest_config(config())]

    /// The data-file reader on damaged `prepared.data` files: an error, or a packing
    /// with finite positions, velocities, radii and masses.
    #[test]
    fn data_files_read_or_are_refused(
        n in 1usize..6,
        speed in -1.0..1.0f64,
        damages in prop::collection::vec(damage(), 1..3),
    ) {
        let mut text = data_text(n, speed);
        for d in &damages {
            text = apply(&text, d);
        }
        if let Ok(pack) = Packing::parse_lammps_data(&text) {
            let p = &pack.particles;
            prop_assert!(finite3(&p.x) && finite3(&p.v) && finite3(&p.w));
            for i in 0..p.len() {
                prop_assert!(p.radius[i].is_finite() && p.radius[i] > 0.0, "radius {}:\n{text}", p.radius[i]);
                prop_assert!(p.mass(i).is_finite() && p.mass(i) > 0.0, "mass {}:\n{text}", p.mass(i));
            }
            prop_assert!(pack.cell.volume().is_finite() && pack.cell.volume() > 0.0);
        }
    }
}

// ---- fits ---------------------------------------------------------------------------

fn model() -> impl Strategy<Value = Model> {
    prop::sample::select(vec![
        Model::JammingPressure,
        Model::Coordination,
        Model::Saturation,
        Model::PowerLaw,
        Model::Linear,
    ])
}

/// Points of a smooth curve with noise, or arbitrary (nasty) numbers.
fn points() -> impl Strategy<Value = (Vec<f64>, Vec<f64>)> {
    let smooth = (
        0.01..2.0f64,
        -3.0..3.0f64,
        0.0..0.1f64,
        2usize..30,
        any::<u64>(),
    )
        .prop_map(|(x0, slope, noise, n, seed)| {
            let mut s = seed;
            let mut u = move || {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            };
            let xs: Vec<f64> = (0..n).map(|k| x0 * (1.0 + 0.05 * k as f64)).collect();
            let ys = xs.iter().map(|x| slope * x + noise * u()).collect();
            (xs, ys)
        });
    let nasty = (
        prop::collection::vec(nasty_f64(), 0..12),
        prop::collection::vec(nasty_f64(), 0..12),
    );
    prop_oneof![smooth, nasty]
}

proptest! {
    #![proptest_config(config())]

    /// Every model on any points: an error, or finite parameters, standard errors and
    /// residual (never a ±0 or NaN presented as a result).
    #[test]
    fn fits_converge_or_are_refused(model in model(), (xs, ys) in points()) {
        if let Ok(f) = fit(model, &xs, &ys, None) {
            prop_assert!(f.params.iter().chain(&f.uncertainty).all(|v| v.is_finite()), "{f:?}");
            prop_assert!(f.rms_residual.is_finite());
        }
    }

    /// `grainlaw fit`'s CSV input: cells that are numbers, text, empty or non-finite.
    #[test]
    fn fit_csv_input_is_read_or_refused(
        cells in prop::collection::vec(
            (prop_oneof![4 => nasty_f64().prop_map(|v| format!("{v}")), 1 => Just("abc".to_string()), 1 => Just(String::new())],
             nasty_f64()),
            0..15),
    ) {
        let mut text = String::from("x,y\n");
        for (k, (y, _)) in cells.iter().enumerate() {
            text += &format!("{},{y}\n", 0.6 + 0.001 * k as f64);
        }
        let path = temp(&text, "csv");
        let args = grainlaw::cli::fit::FitArgs {
            series: path.clone(),
            model: "linear".into(),
            x: "x".into(),
            y: "y".into(),
            stage: None,
        };
        let result = grainlaw::cli::fit::run(&args);
        let _ = std::fs::remove_file(&path);
        if let Ok(json) = result {
            prop_assert!(!json.contains("null") && !json.contains("NaN"), "{json}");
        }
    }
}

/// The share of generated inputs each reader accepts, over 400 seeded draws: a
/// harness whose inputs are all refused would test only the refusals.
fn accepted<S: Strategy>(strategy: S, ok: impl Fn(&S::Value) -> bool) -> f64 {
    use proptest::strategy::ValueTree;
    let mut runner = proptest::test_runner::TestRunner::new(config());
    let n = 400;
    let hits = (0..n)
        .filter(|_| ok(&strategy.new_tree(&mut runner).unwrap().current()))
        .count();
    hits as f64 / n as f64
}

/// Each harness reaches both branches: some inputs accepted (at least 2 %), some
/// refused.
#[test]
fn the_generators_reach_accepted_and_refused_inputs() {
    let scenes = accepted(scene_text(), |t| Scene::from_toml(t).is_ok());
    let data = accepted((1usize..6, damage()), |(n, d)| {
        Packing::parse_lammps_data(&apply(&data_text(*n, 0.1), d)).is_ok()
    });
    let fits = accepted((model(), points()), |(m, (x, y))| {
        fit(*m, x, y, None).is_ok()
    });
    eprintln!("accepted: scenes {scenes}, data files {data}, fits {fits}");
    for (what, share) in [("scenes", scenes), ("data files", data), ("fits", fits)] {
        assert!((0.02..1.0).contains(&share), "{what}: {share} accepted");
    }
}
