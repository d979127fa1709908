//! The compare file: a scene without `[[stage]]` (particles, `[contact]`, preparation)
//! plus `[compare]` (seeds, load paths, contact-law variants), validated before
//! anything runs; and, per variant, whether it can start from the common preparation.

use crate::scene::{check_contact, invalid, Path as LoadPath, Scene, Stage};
use crate::studies::table::path_name;
use grainlaw_rve::contact::ContactSpec;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Most seeds a compare file may ask for (each is a full set of runs).
pub const MAX_SEEDS: usize = 1000;

/// The slots whose stage-settable coefficients (friction limits) a variant may change
/// and still start from the common preparation: they do not act while the packing is
/// prepared frictionless, and a stage sets them (`[stage.contact.SLOT]`).
const SETTABLE_SLOTS: [&str; 3] = ["tangential", "rolling", "torsion"];

/// `[compare]`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CompareTable {
    /// Seeds per variant: the packing generator's `seed`, `seed + 1`, ….
    seeds: usize,
    #[serde(rename = "path", default)]
    paths: Vec<Stage>,
    #[serde(rename = "variant", default)]
    variants: Vec<VariantTable>,
}

/// `[[compare.variant]]`: a name and a contact law, as a table laid over the base
/// `[contact]` or as the `[contact]` of another scene file.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct VariantTable {
    name: String,
    #[serde(default)]
    contact: Option<toml::Table>,
    #[serde(default)]
    scene: Option<PathBuf>,
}

/// Per slot, the coefficients a shared variant's paths set (`slot → name → value`).
pub type Coefficients = BTreeMap<String, BTreeMap<String, f64>>;

/// How a variant's RVEs are prepared.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Preparation {
    /// From the common preparation of the base law (same particles, preparation and
    /// normal law; only friction coefficients a stage can set differ).
    Shared,
    /// Prepared with its own law, from the same initial random packing of each seed.
    Own,
}

impl Preparation {
    pub fn label(self) -> &'static str {
        match self {
            Preparation::Shared => "shared",
            Preparation::Own => "own",
        }
    }
}

/// One contact-law variant, resolved.
#[derive(Clone, Debug)]
pub struct Variant {
    pub name: String,
    /// The variant's contact law in full.
    pub contact: ContactSpec,
    pub preparation: Preparation,
    /// For a shared variant: the coefficients its paths set at their start, per slot.
    pub coefficients: Coefficients,
    /// Where the law came from, for the summary.
    pub source: String,
    /// Why it is prepared on its own (empty when shared).
    pub why_own: String,
}

/// A parsed, validated compare file.
#[derive(Clone, Debug)]
pub struct CompareFile {
    /// The base scene (no stages).
    pub base: Scene,
    pub seeds: usize,
    /// Load paths, each run from the prepared state on its own copy.
    pub paths: Vec<Stage>,
    pub variants: Vec<Variant>,
    /// The file as run.
    pub text: String,
    /// Notes for the user (e.g. the parts of a variant's scene file that are not used).
    pub notes: Vec<String>,
}

/// The base law's `[contact]` as a TOML table, every field written out (so that a
/// variant's table can be laid over it slot by slot).
fn contact_table(spec: &ContactSpec) -> Result<toml::Table, String> {
    toml::Table::try_from(spec).map_err(|e| format!("contact: {e}"))
}

/// A variant's `contact` laid over the base's: a slot table naming another `model`
/// replaces the base's slot; otherwise its fields replace the base's fields of that slot.
fn overlay(base: &toml::Table, over: &toml::Table, field: &str) -> Result<toml::Table, String> {
    let mut merged = base.clone();
    for (slot, value) in over {
        let Some(table) = value.as_table() else {
            return Err(invalid(
                &format!("{field}.{slot}"),
                value,
                "a table, e.g. { friction = 0.1 } or { model = \"hertz\", ... }",
            ));
        };
        let base_slot = base.get(slot).and_then(|v| v.as_table());
        let same_model = match (table.get("model"), base_slot.and_then(|b| b.get("model"))) {
            (None, _) => true,
            (Some(a), Some(b)) => a == b,
            (Some(_), None) => false,
        };
        let slot_table = match (same_model, base_slot) {
            (true, Some(b)) => {
                let mut t = b.clone();
                t.extend(table.clone());
                t
            }
            _ => table.clone(),
        };
        merged.insert(slot.clone(), toml::Value::Table(slot_table));
    }
    Ok(merged)
}

/// A contact table read as a law, with the slot, field and value of what is refused.
fn contact_spec(table: toml::Table, field: &str) -> Result<ContactSpec, String> {
    let value = toml::Value::Table(table);
    check_contact(&value).map_err(|e| format!("{field}: {e}"))?;
    value
        .try_into::<ContactSpec>()
        .map_err(|e| format!("{field}: {e}"))
}

/// Whether `variant` can start from the base law's preparation, and then the
/// coefficients its paths set; otherwise why not.
fn share(
    base: &ContactSpec,
    variant: &ContactSpec,
    settable: &[String],
) -> Result<Result<Coefficients, String>, String> {
    let b = contact_table(base)?;
    let v = contact_table(variant)?;
    if b.get("normal") != v.get("normal") {
        return Ok(Err(
            "another normal law (the prepared packing depends on it)".into(),
        ));
    }
    let mut set = Coefficients::new();
    for slot in SETTABLE_SLOTS {
        let empty = toml::Table::new();
        let bs = b.get(slot).and_then(|x| x.as_table()).unwrap_or(&empty);
        let vs = v.get(slot).and_then(|x| x.as_table()).unwrap_or(&empty);
        if bs.get("model") != vs.get("model") {
            return Ok(Err(format!(
                "another {slot} model ({} instead of the base's {}; to share the \
                 preparation, give the base the same model with friction = 0)",
                vs.get("model").map_or("none".into(), |m| m.to_string()),
                bs.get("model").map_or("none".into(), |m| m.to_string()),
            )));
        }
        let is_settable = |k: &str| settable.iter().any(|s| *s == format!("{slot}.{k}"));
        let rest = |t: &toml::Table| -> toml::Table {
            t.iter()
                .filter(|(k, _)| !is_settable(k))
                .map(|(k, x)| (k.clone(), x.clone()))
                .collect()
        };
        if rest(bs) != rest(vs) {
            return Ok(Err(format!(
                "{slot} coefficients that no stage can change differ (only {} can be \
                 set after the common preparation)",
                settable
                    .iter()
                    .filter(|s| s.starts_with(&format!("{slot}.")))
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        for (k, x) in vs.iter().filter(|(k, _)| is_settable(k)) {
            if let Some(x) = x.as_float().or_else(|| x.as_integer().map(|i| i as f64)) {
                set.entry(slot.to_string())
                    .or_default()
                    .insert(k.clone(), x);
            }
        }
    }
    Ok(Ok(set))
}

fn file_safe(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= 64
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
        && !name.starts_with('.')
}

impl CompareFile {
    /// Parses and validates a compare file; `dir` is where a variant's `scene` path is
    /// read from (the compare file's folder).
    pub fn from_toml(text: &str, dir: &Path) -> Result<CompareFile, String> {
        let mut table: toml::Table = text.parse().map_err(|e| format!("compare file: {e}"))?;
        let compare = table.remove("compare").ok_or(
            "compare file: no [compare] table (seeds, [[compare.path]], [[compare.variant]])",
        )?;
        if table.contains_key("stage") {
            return Err(
                "compare file: [[stage]] is not used in a compare file; the load \
                        paths go under [[compare.path]]"
                    .into(),
            );
        }
        let compare: CompareTable = compare
            .try_into()
            .map_err(|e| format!("compare file, [compare]: {e}"))?;
        let mut base = Scene::parse_table(table).map_err(|e| format!("compare file: {e}"))?;
        base.stages = compare.paths.clone();
        let mut file = CompareFile {
            base,
            seeds: compare.seeds,
            paths: compare.paths.clone(),
            variants: Vec::new(),
            text: text.to_string(),
            notes: Vec::new(),
        };
        file.validate_table(&compare)?;
        file.resolve_variants(&compare.variants, dir)?;
        for v in 0..file.variants.len() {
            file.scene(v, 0)
                .validate()
                .map_err(|e| format!("compare.variant \"{}\": {e}", file.variants[v].name))?;
        }
        Ok(file)
    }

    fn validate_table(&self, compare: &CompareTable) -> Result<(), String> {
        if !(2..=MAX_SEEDS).contains(&compare.seeds) {
            return Err(invalid(
                "compare.seeds",
                compare.seeds,
                "2 ..= 1000 (a standard error over the seeds needs at least two)",
            ));
        }
        if compare.paths.is_empty() {
            return Err(invalid(
                "compare.path",
                "none",
                "at least one [[compare.path]] (a stage run from the prepared state)",
            ));
        }
        if compare.variants.is_empty() {
            return Err(invalid(
                "compare.variant",
                "none",
                "at least one [[compare.variant]] with a name and a contact law",
            ));
        }
        for (k, p) in compare.paths.iter().enumerate() {
            let f = |name: &str| format!("compare.path[{k}].{name}");
            if p.strain.is_none() || p.time.is_some() || p.until.is_some() {
                return Err(invalid(
                    &f("strain"),
                    format!(
                        "strain {:?}, time {:?}, until {:?}",
                        p.strain, p.time, p.until
                    ),
                    "a strain end and no time or until: every seed and variant of a \
                     path share one strain axis",
                ));
            }
            if p.cycles > 0 {
                return Err(invalid(&f("cycles"), p.cycles, "0 (a monotonic path)"));
            }
            if p.friction.is_some() || !p.contact.is_empty() {
                return Err(invalid(
                    &f("friction"),
                    "a contact coefficient on a path",
                    "none: the variants set the contact law",
                ));
            }
            if p.path == LoadPath::Custom {
                return Err(invalid(
                    &f("path"),
                    "\"custom\"",
                    "isotropic, oedometric, triaxial, simple_shear, pure_shear, \
                     constant_volume",
                ));
            }
        }
        let mut names: Vec<String> = compare.paths.iter().map(path_name).collect();
        names.sort();
        names.dedup();
        if names.len() != compare.paths.len() {
            return Err(invalid(
                "compare.path.name",
                "repeated",
                "a distinct name for each path",
            ));
        }
        let mut seen: Vec<&str> = Vec::new();
        for v in &compare.variants {
            if !file_safe(&v.name) {
                return Err(invalid(
                    "compare.variant.name",
                    format!("\"{}\"", v.name),
                    "1 to 64 of A-Z a-z 0-9 _ - . (not first), it names curves/NAME.csv",
                ));
            }
            if seen.contains(&v.name.as_str()) {
                return Err(invalid(
                    "compare.variant.name",
                    format!("\"{}\" (twice)", v.name),
                    "a distinct name for each variant",
                ));
            }
            seen.push(&v.name);
        }
        Ok(())
    }

    fn resolve_variants(&mut self, tables: &[VariantTable], dir: &Path) -> Result<(), String> {
        let base_table = contact_table(&self.base.contact)?;
        let settable: Vec<String> = self
            .base
            .law()?
            .coefficients()
            .into_iter()
            .map(|(n, _)| n)
            .collect();
        for v in tables {
            let field = format!("compare.variant \"{}\"", v.name);
            let (contact, source) = match (&v.contact, &v.scene) {
                (Some(_), Some(_)) => {
                    return Err(invalid(
                        &format!("{field}: contact, scene"),
                        "both",
                        "one of them: a [contact] table laid over the base's, or a scene file",
                    ))
                }
                (Some(c), None) => (
                    contact_spec(overlay(&base_table, c, "contact")?, &field)?,
                    "the base [contact] with the variant's contact table laid over it".into(),
                ),
                (None, Some(path)) => {
                    let full = dir.join(path);
                    let text = std::fs::read_to_string(&full)
                        .map_err(|e| format!("{field}: scene = {}: {e}", full.display()))?;
                    let mut t: toml::Table = text
                        .parse()
                        .map_err(|e| format!("{field}: scene = {}: {e}", full.display()))?;
                    let c = match t.remove("contact") {
                        Some(toml::Value::Table(c)) => c,
                        _ => toml::Table::new(),
                    };
                    let unused: Vec<&str> = t.keys().map(String::as_str).collect();
                    if !unused.is_empty() {
                        self.notes.push(format!(
                            "{field}: only the [contact] of {} is used (not its {}): every \
                             variant runs on the base's particles, preparation and paths",
                            full.display(),
                            unused.join(", ")
                        ));
                    }
                    (
                        contact_spec(c, &format!("{field}, scene {}", full.display()))?,
                        format!("[contact] of {}", full.display()),
                    )
                }
                (None, None) => (self.base.contact.clone(), "the base [contact]".into()),
            };
            contact
                .build(&self.base.mean_pair())
                .map_err(|e| format!("{field}: {e}"))?;
            let (preparation, coefficients, why_own) =
                match share(&self.base.contact, &contact, &settable)? {
                    Ok(c) => (Preparation::Shared, c, String::new()),
                    Err(why) => (Preparation::Own, BTreeMap::new(), why),
                };
            self.variants.push(Variant {
                name: v.name.clone(),
                contact,
                preparation,
                coefficients,
                source,
                why_own,
            });
        }
        Ok(())
    }

    /// The seed of the packing generator for seed index `k` (the same for every
    /// variant, so seed k starts from one random packing whatever the law).
    pub fn seed(&self, k: usize) -> u64 {
        self.base.seed.wrapping_add(k as u64)
    }

    /// The scene of the common preparation for seed index `k`: the base law.
    pub fn base_scene(&self, k: usize) -> Scene {
        let mut s = self.base.clone();
        s.seed = self.seed(k);
        s
    }

    /// The scene variant `v` runs with at seed index `k`: for a shared variant the base
    /// law, whose paths set the variant's coefficients at their start (friction first,
    /// since setting it sets μ_d too); for another, its own law.
    pub fn scene(&self, v: usize, k: usize) -> Scene {
        let variant = &self.variants[v];
        let mut s = self.base_scene(k);
        match variant.preparation {
            Preparation::Own => s.contact = variant.contact.clone(),
            Preparation::Shared => {
                for stage in &mut s.stages {
                    let mut c = variant.coefficients.clone();
                    if let Some(t) = c.get_mut("tangential") {
                        stage.friction = t.remove("friction");
                    }
                    c.retain(|_, t| !t.is_empty());
                    stage.contact = c;
                }
            }
        }
        s
    }
}
