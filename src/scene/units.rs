//! The scene's unit system: what its numbers mean, so that axis labels and the NetCDF
//! `units` attributes (CF conventions, read by xarray, ncview, ParaView) say it.
//!
//! ```toml
//! units = "SI"        # m, kg, s; stress in Pa, energy in J, force in N
//! units = "reduced"   # the default: multiples of the scene's own scales l₀, m₀, t₀
//! [units]             # reduced, with the SI value of each scale
//! system = "reduced"
//! length = 1e-3       # m: one scene length unit (e.g. the mean diameter)
//! mass = 1e-6         # kg
//! time = 1e-5         # s
//! temperature = 1e3   # K (optional: the sinter law's temperature scale)
//! ```
//!
//! Derived scales follow from dimensional analysis: stress σ₀ = m₀/(l₀ t₀²), energy
//! E₀ = m₀ l₀²/t₀², force f₀ = m₀ l₀/t₀².

use serde::{Deserialize, Serialize};

/// The SI value of each reduced unit (all three base scales, temperature optional).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scales {
    /// m per scene length unit.
    pub length: f64,
    /// kg per scene mass unit.
    pub mass: f64,
    /// s per scene time unit.
    pub time: f64,
    /// K per scene temperature unit.
    pub temperature: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Default, Serialize, Deserialize)]
#[serde(try_from = "Form", into = "Form")]
pub enum Units {
    Si,
    /// Multiples of l₀, m₀, t₀; their SI values when the scene gives them.
    #[default]
    Reduced,
    ReducedWith(Scales),
}

/// What a column's unit tag measures. Tags are the SI symbols (`Pa`, `m`, …), the
/// dimension names (`stress`, `length`, …) or `1` for a dimensionless column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dim {
    One,
    Length,
    Mass,
    Time,
    Stress,
    Energy,
    Force,
    Temperature,
}

impl Dim {
    pub fn from_tag(tag: &str) -> Option<Dim> {
        Some(match tag {
            "1" | "" | "–" => Dim::One,
            "m" | "length" => Dim::Length,
            "kg" | "mass" => Dim::Mass,
            "s" | "time" => Dim::Time,
            "Pa" | "stress" => Dim::Stress,
            "J" | "energy" => Dim::Energy,
            "N" | "force" => Dim::Force,
            "K" | "temperature" => Dim::Temperature,
            _ => return None,
        })
    }

    /// The SI symbol (udunits spelling).
    pub fn si(self) -> &'static str {
        match self {
            Dim::One => "1",
            Dim::Length => "m",
            Dim::Mass => "kg",
            Dim::Time => "s",
            Dim::Stress => "Pa",
            Dim::Energy => "J",
            Dim::Force => "N",
            Dim::Temperature => "K",
        }
    }

    /// The name of the reduced scale.
    pub fn reduced(self) -> &'static str {
        match self {
            Dim::One => "1",
            Dim::Length => "l₀",
            Dim::Mass => "m₀",
            Dim::Time => "t₀",
            Dim::Stress => "σ₀",
            Dim::Energy => "E₀",
            Dim::Force => "f₀",
            Dim::Temperature => "T₀",
        }
    }

    /// Exponents of (length, mass, time) of the mechanical dimensions.
    fn lmt(self) -> Option<(i32, i32, i32)> {
        Some(match self {
            Dim::One => (0, 0, 0),
            Dim::Length => (1, 0, 0),
            Dim::Mass => (0, 1, 0),
            Dim::Time => (0, 0, 1),
            Dim::Stress => (-1, 1, -2),
            Dim::Energy => (2, 1, -2),
            Dim::Force => (1, 1, -2),
            Dim::Temperature => return None,
        })
    }

    /// The reduced scale in terms of the base scales, e.g. `σ₀ = m₀ l₀⁻¹ t₀⁻²`.
    fn definition(self) -> Option<&'static str> {
        match self {
            Dim::Stress => Some("σ₀ = m₀ l₀⁻¹ t₀⁻²"),
            Dim::Energy => Some("E₀ = m₀ l₀² t₀⁻²"),
            Dim::Force => Some("f₀ = m₀ l₀ t₀⁻²"),
            _ => None,
        }
    }
}

const VALID: &str = "\"SI\", \"reduced\", or a [units] table with system = \"reduced\" and \
                     length (m), mass (kg), time (s), optional temperature (K): the SI values \
                     of the scene's units";

impl Units {
    /// The `units` entry of a scene (absent: reduced), with the field, the value and
    /// the valid values when it is wrong.
    pub fn from_value(v: Option<&toml::Value>) -> Result<Units, String> {
        use super::invalid;
        let Some(v) = v else {
            return Ok(Units::Reduced);
        };
        let system = |s: &str, field: &str| match s {
            "SI" => Ok(Units::Si),
            "reduced" => Ok(Units::Reduced),
            _ => Err(invalid(field, format!("{s:?}"), VALID)),
        };
        match v {
            toml::Value::String(s) => system(s, "units"),
            toml::Value::Table(t) => {
                for k in t.keys() {
                    if !["system", "length", "mass", "time", "temperature"].contains(&k.as_str()) {
                        return Err(invalid(&format!("units.{k}"), &t[k], VALID));
                    }
                }
                let base = match t.get("system") {
                    Some(toml::Value::String(s)) => system(s, "units.system")?,
                    Some(other) => return Err(invalid("units.system", other, VALID)),
                    None => return Err(invalid("units.system", "missing", VALID)),
                };
                let scale = |name: &str, si: &str| -> Result<Option<f64>, String> {
                    let field = format!("units.{name}");
                    let Some(x) = t.get(name) else {
                        return Ok(None);
                    };
                    let x = match x {
                        toml::Value::Float(f) => *f,
                        toml::Value::Integer(i) => *i as f64,
                        other => return Err(invalid(&field, other, &format!("a number in {si}"))),
                    };
                    if base == Units::Si {
                        return Err(invalid(
                            &field,
                            x,
                            "only with system = \"reduced\" (SI numbers are already in SI)",
                        ));
                    }
                    if !(x.is_finite() && x > 0.0) {
                        return Err(invalid(
                            &field,
                            x,
                            &format!("> 0, finite: {si} per scene {name} unit"),
                        ));
                    }
                    Ok(Some(x))
                };
                let (l, m, s) = (
                    scale("length", "m")?,
                    scale("mass", "kg")?,
                    scale("time", "s")?,
                );
                let temperature = scale("temperature", "K")?;
                match (l, m, s) {
                    (Some(length), Some(mass), Some(time)) => Ok(Units::ReducedWith(Scales {
                        length,
                        mass,
                        time,
                        temperature,
                    })),
                    (None, None, None) if temperature.is_none() => Ok(base),
                    _ => Err(invalid(
                        "units",
                        v,
                        "all three of length, mass and time, or none of the scales",
                    )),
                }
            }
            other => Err(invalid("units", other, VALID)),
        }
    }

    pub fn is_si(&self) -> bool {
        *self == Units::Si
    }

    /// The SI value of the reduced scale of `dim` (None: SI, or not given).
    pub fn scale(&self, dim: Dim) -> Option<f64> {
        let Units::ReducedWith(s) = self else {
            return None;
        };
        match dim.lmt() {
            Some((l, m, t)) => Some(s.length.powi(l) * s.mass.powi(m) * s.time.powi(t)),
            None => s.temperature,
        }
    }

    /// The unit symbol of an axis or column: `Pa` in SI, `σ₀` in reduced units, "" for
    /// a dimensionless quantity.
    pub fn symbol(&self, dim: Dim) -> &'static str {
        match (dim, self) {
            (Dim::One, _) => "",
            (_, Units::Si) => dim.si(),
            _ => dim.reduced(),
        }
    }

    /// The CF `units` attribute of a column's unit tag: the SI symbol; in reduced units
    /// with scales the scale in SI (`2.5e5 Pa`, which udunits reads); in reduced units
    /// without scales `1`, the value being a ratio to the scale [`Units::reference`]
    /// names. An unknown tag is written as it is.
    pub fn cf(&self, tag: &str) -> String {
        let Some(dim) = Dim::from_tag(tag) else {
            return tag.to_string();
        };
        match (dim, self) {
            (Dim::One, _) | (_, Units::Si) => dim.si().to_string(),
            _ => match self.scale(dim) {
                Some(x) => format!("{x:e} {}", dim.si()),
                None => "1".to_string(),
            },
        }
    }

    /// The reduced scale a column is a multiple of (None: SI or dimensionless), for the
    /// variable attribute `reduced_units`.
    pub fn reference(&self, tag: &str) -> Option<String> {
        let dim = Dim::from_tag(tag)?;
        if self.is_si() || dim == Dim::One {
            return None;
        }
        Some(dim.definition().unwrap_or(dim.reduced()).to_string())
    }

    /// One line for a figure in reduced units: what the scale names mean.
    pub fn note(&self, dims: &[Dim]) -> Option<String> {
        if self.is_si() {
            return None;
        }
        let mut used: Vec<Dim> = dims.iter().copied().filter(|d| *d != Dim::One).collect();
        used.dedup();
        if used.is_empty() {
            return None;
        }
        let parts: Vec<String> = used
            .iter()
            .map(|&d| {
                let def = d.definition().unwrap_or(d.reduced()).to_string();
                match self.scale(d) {
                    Some(x) => format!("{def} = {x:.3e} {}", d.si()),
                    None => def,
                }
            })
            .collect();
        Some(format!(
            "reduced units: l₀, m₀, t₀ are the scene's units of length, mass and time; {}",
            parts.join(", ")
        ))
    }

    /// Global attributes of a NetCDF file: `units_system` and, in reduced units, each
    /// reference scale (its SI value, or a sentence saying it was not given).
    pub fn attributes(&self) -> Vec<(&'static str, String)> {
        let mut a = vec![(
            "units_system",
            match self {
                Units::Si => "SI".to_string(),
                _ => "reduced: every dimensional variable is a multiple of the scale named \
                      by its reduced_units attribute"
                    .to_string(),
            },
        )];
        if self.is_si() {
            return a;
        }
        for (name, dim) in [
            ("reference_length", Dim::Length),
            ("reference_mass", Dim::Mass),
            ("reference_time", Dim::Time),
            ("reference_stress", Dim::Stress),
            ("reference_energy", Dim::Energy),
            ("reference_temperature", Dim::Temperature),
        ] {
            let what = dim.definition().unwrap_or(dim.reduced());
            let value = match self.scale(dim) {
                Some(x) => format!("{what} = {x:e} {}", dim.si()),
                None => format!("{what} (not given: the scene has no [units] scales)"),
            };
            a.push((name, value));
        }
        a
    }
}

/// The TOML forms of `units`.
#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum Form {
    Name(String),
    Table(Table),
}

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Table {
    system: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    length: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    mass: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    time: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    temperature: Option<f64>,
}

impl TryFrom<Form> for Units {
    type Error = String;
    fn try_from(f: Form) -> Result<Units, String> {
        let value = toml::Value::try_from(&f).map_err(|e| e.to_string())?;
        Units::from_value(Some(&value))
    }
}

impl From<Units> for Form {
    fn from(u: Units) -> Form {
        match u {
            Units::Si => Form::Name("SI".into()),
            Units::Reduced => Form::Name("reduced".into()),
            Units::ReducedWith(s) => Form::Table(Table {
                system: "reduced".into(),
                length: Some(s.length),
                mass: Some(s.mass),
                time: Some(s.time),
                temperature: s.temperature,
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Units, String> {
        let t: toml::Table = text.parse().unwrap();
        Units::from_value(t.get("units"))
    }

    #[test]
    fn forms_and_refusals() {
        assert_eq!(parse("").unwrap(), Units::Reduced);
        assert_eq!(parse("units = \"SI\"").unwrap(), Units::Si);
        let u =
            parse("[units]\nsystem = \"reduced\"\nlength = 0.5\nmass = 2\ntime = 0.25").unwrap();
        // σ₀ = m₀/(l₀ t₀²) = 2 / (0.5 · 0.0625) = 64 Pa; E₀ = m₀ l₀²/t₀² = 8 J (exact in
        // binary, so the strings are).
        assert_eq!(u.cf("stress"), "6.4e1 Pa");
        assert_eq!(u.cf("J"), "8e0 J");
        assert_eq!(u.cf("1"), "1");
        assert_eq!(Units::Reduced.cf("Pa"), "1");
        assert_eq!(Units::Si.cf("stress"), "Pa");
        let e = parse("units = \"cgs\"").unwrap_err();
        assert!(e.contains("units = \"cgs\"") && e.contains("\"SI\""), "{e}");
        let e = parse("[units]\nsystem = \"reduced\"\nlength = 1e-3").unwrap_err();
        assert!(e.contains("all three"), "{e}");
        let e =
            parse("[units]\nsystem = \"reduced\"\nlength = -1\nmass = 1\ntime = 1").unwrap_err();
        assert!(e.contains("units.length = -1"), "{e}");
        let e = parse("[units]\nsystem = \"SI\"\nlength = 1").unwrap_err();
        assert!(e.contains("units.length"), "{e}");
        let e = parse("[units]\nsystem = \"reduced\"\nlenght = 1").unwrap_err();
        assert!(e.contains("units.lenght"), "{e}");
    }
}
