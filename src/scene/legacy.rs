//! Checks of a scene's `[contact]` before serde reads it, for messages that say what to
//! write: an old-form table (the flat keys of grainlaw 0.1) is shown in the new form,
//! and a slot's `model` that names no law lists the laws of that slot.

use grainlaw_rve::contact::{NormalSpec, RollingSpec, TangentialSpec, TorsionSpec};
use std::fmt::Write;

/// The keys `[contact]` had before laws were chosen per slot.
const OLD_KEYS: [&str; 10] = [
    "normal",
    "stiffness",
    "contact_time",
    "restitution",
    "youngs",
    "poisson",
    "friction",
    "dynamic_friction",
    "tangential_stiffness_ratio",
    "tangential_damping_ratio",
];

/// The slots, their tables and the laws each may name.
const SLOTS: [(&str, &[&str]); 4] = [
    ("normal", NormalSpec::MODELS),
    ("tangential", TangentialSpec::MODELS),
    ("rolling", RollingSpec::MODELS),
    ("torsion", TorsionSpec::MODELS),
];

pub fn check_contact(contact: &toml::Value) -> Result<(), String> {
    let Some(table) = contact.as_table() else {
        return Err("scene: [contact] must be a table of [contact.normal], \
                    [contact.tangential], [contact.rolling], [contact.torsion]"
            .into());
    };
    let old: Vec<&str> = OLD_KEYS
        .iter()
        .copied()
        .filter(|k| table.get(*k).is_some_and(|v| !v.is_table()))
        .collect();
    if !old.is_empty() {
        return Err(format!(
            "scene: [contact] has the old flat form ({}); contact laws are now chosen by \
             name, one table per slot. This scene's [contact] in the new form:\n\n{}",
            old.join(", "),
            new_form(table)
        ));
    }
    for (slot, models) in SLOTS {
        let Some(part) = table.get(slot) else {
            continue;
        };
        let name = part.get("model").and_then(|m| m.as_str());
        match name {
            Some(m) if models.contains(&m) => {}
            Some(m) => {
                return Err(format!(
                    "scene: [contact.{slot}] model = \"{m}\" is not a {slot} law (valid: {})",
                    models.join(", ")
                ))
            }
            None => {
                return Err(format!(
                    "scene: [contact.{slot}] needs model = one of {}",
                    models.join(", ")
                ))
            }
        }
    }
    Ok(())
}

/// The new-form tables of an old-form `[contact]`, with the old values and defaults.
fn new_form(old: &toml::Table) -> String {
    let get = |k: &str| old.get(k).map(|v| v.to_string());
    let mut s = String::new();
    let normal = old
        .get("normal")
        .and_then(|v| v.as_str())
        .unwrap_or("linear");
    let _ = writeln!(s, "[contact.normal]\nmodel = \"{normal}\"");
    let normal_keys: &[(&str, &str)] = if normal == "hertz" {
        &[
            ("youngs", "youngs"),
            ("poisson", "poisson"),
            ("restitution", "restitution"),
        ]
    } else {
        &[
            ("stiffness", "stiffness"),
            ("contact_time", "contact_time"),
            ("restitution", "restitution"),
        ]
    };
    for (from, to) in normal_keys {
        if let Some(v) = get(from) {
            let _ = writeln!(s, "{to} = {v}");
        }
    }
    // The old default friction was 0.5; friction 0 everywhere chose the frictionless
    // kernel, which is now `model = "none"`.
    let friction = old
        .get("friction")
        .and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)));
    if friction == Some(0.0) {
        let _ = writeln!(s, "\n[contact.tangential]\nmodel = \"none\"");
    } else {
        let _ = writeln!(s, "\n[contact.tangential]\nmodel = \"coulomb\"");
        for (from, to) in [
            ("friction", "friction"),
            ("dynamic_friction", "dynamic_friction"),
            ("tangential_stiffness_ratio", "stiffness_ratio"),
            ("tangential_damping_ratio", "damping_ratio"),
        ] {
            if let Some(v) = get(from) {
                let _ = writeln!(s, "{to} = {v}");
            }
        }
    }
    s
}
