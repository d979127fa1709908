//! The end condition of a stage (`until = "q/p >= 0.5"`, `until = "stress_zz < 0.5 *
//! peak"`, `until = "failure"`): parsed with the scene, tested by the driver.

use nalgebra::{Matrix3, SymmetricEigen};

/// What a condition compares against: a number, or a fraction of the largest value the
/// quantity has taken in the stage so far (its peak).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Threshold {
    Value(f64),
    /// `F * peak`: armed only once the peak is positive (a stress component must have
    /// been tensile), so a stage that starts in compression does not end at once.
    Peak(f64),
}

/// An end condition: `QUANTITY OP VALUE` or `QUANTITY OP F * peak`, with QUANTITY one
/// of [`Condition::QUANTITIES`] and OP one of >=, <=, >, <; or the named condition
/// `failure`, which is `sigma_1 < 0.5 * peak`: the largest principal stress (tension
/// positive) has fallen below half of the largest tensile value it reached in the
/// stage, i.e. the sample has passed its tensile strength and lost half of it.
#[derive(Clone, Debug, PartialEq)]
pub struct Condition {
    pub quantity: String,
    pub op: String,
    pub threshold: Threshold,
}

/// What a condition reads (Cauchy stress, tension positive).
#[derive(Clone, Copy, Debug)]
pub struct Observed {
    pub stress: Matrix3<f64>,
    pub phi: f64,
    pub coordination: f64,
}

/// Fraction of the peak the named `failure` condition ends at.
pub const FAILURE_FRACTION: f64 = 0.5;

/// Largest principal value of a symmetric stress (tension positive).
pub fn largest_principal(stress: &Matrix3<f64>) -> f64 {
    SymmetricEigen::new(*stress).eigenvalues.max()
}

const STRESS: [(&str, (usize, usize)); 6] = [
    ("stress_xx", (0, 0)),
    ("stress_yy", (1, 1)),
    ("stress_zz", (2, 2)),
    ("stress_yz", (1, 2)),
    ("stress_xz", (0, 2)),
    ("stress_xy", (0, 1)),
];

impl Condition {
    pub const QUANTITIES: [&'static str; 12] = [
        "p",
        "q",
        "phi",
        "q/p",
        "coordination",
        "sigma_1",
        "stress_xx",
        "stress_yy",
        "stress_zz",
        "stress_yz",
        "stress_xz",
        "stress_xy",
    ];

    pub fn parse(text: &str) -> Result<Condition, String> {
        if text.trim() == "failure" {
            return Ok(Condition {
                quantity: "sigma_1".into(),
                op: "<".into(),
                threshold: Threshold::Peak(FAILURE_FRACTION),
            });
        }
        let ops = [">=", "<=", ">", "<"];
        let (at, op) = ops
            .iter()
            .filter_map(|op| text.find(op).map(|i| (i, *op)))
            .min_by_key(|(i, op)| (*i, std::cmp::Reverse(op.len())))
            .ok_or_else(|| {
                format!(
                    "`{text}`: expected QUANTITY >= VALUE (or <=, >, <), \
                     QUANTITY < F * peak, or failure"
                )
            })?;
        let quantity = text[..at].trim().to_string();
        let value_text = text[at + op.len()..].trim();
        if !Self::QUANTITIES.contains(&quantity.as_str()) {
            return Err(format!(
                "`{text}`: unknown quantity `{quantity}`; valid: {}",
                Self::QUANTITIES.join(", ")
            ));
        }
        let number = |t: &str| -> Result<f64, String> {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("`{text}`: `{}` is not a finite number", t.trim()))
        };
        let threshold = match value_text.strip_suffix("peak") {
            Some(rest) => {
                let f = rest.trim().strip_suffix('*').ok_or_else(|| {
                    format!("`{text}`: a relative threshold is written F * peak, e.g. 0.5 * peak")
                })?;
                let f = number(f)?;
                if f <= 0.0 {
                    return Err(format!(
                        "`{text}`: invalid F = {f} in F * peak (valid: > 0)"
                    ));
                }
                Threshold::Peak(f)
            }
            None => Threshold::Value(number(value_text)?),
        };
        Ok(Condition {
            quantity,
            op: op.to_string(),
            threshold,
        })
    }

    /// The condition's quantity in a state.
    pub fn value(&self, s: &Observed) -> f64 {
        let p = -s.stress.trace() / 3.0;
        match self.quantity.as_str() {
            "p" => p,
            "q" => grainlaw_cg::invariants::deviatoric_magnitude(&s.stress),
            "phi" => s.phi,
            "q/p" => {
                if p > 0.0 {
                    grainlaw_cg::invariants::deviatoric_magnitude(&s.stress) / p
                } else {
                    0.0
                }
            }
            "coordination" => s.coordination,
            "sigma_1" => largest_principal(&s.stress),
            name => STRESS
                .iter()
                .find(|(n, _)| *n == name)
                .map_or(f64::NAN, |(_, rc)| s.stress[*rc]),
        }
    }

    /// Whether the condition holds for the value `x` of its quantity, `peak` being the
    /// largest value of it in the stage so far (including `x`).
    pub fn holds(&self, x: f64, peak: f64) -> bool {
        let bound = match self.threshold {
            Threshold::Value(v) => v,
            // A NaN peak (nothing measured yet) does not arm it either.
            Threshold::Peak(_) if peak.is_nan() || peak <= 0.0 => return false,
            Threshold::Peak(f) => f * peak,
        };
        match self.op.as_str() {
            ">=" => x >= bound,
            "<=" => x <= bound,
            ">" => x > bound,
            _ => x < bound,
        }
    }

    /// Whether the condition is relative to the stage's peak (a failure criterion).
    pub fn is_relative(&self) -> bool {
        matches!(self.threshold, Threshold::Peak(_))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(stress: Matrix3<f64>) -> Observed {
        Observed {
            stress,
            phi: 0.6,
            coordination: 5.0,
        }
    }

    #[test]
    fn conditions_parse_and_hold() {
        let c = Condition::parse("q/p >= 0.5").unwrap();
        assert_eq!(
            (c.quantity.as_str(), c.op.as_str(), c.threshold),
            ("q/p", ">=", Threshold::Value(0.5))
        );
        // p = 100, q = 60: σ = diag(−80, −80, −140).
        let s = state(Matrix3::from_diagonal(&nalgebra::Vector3::new(
            -80.0, -80.0, -140.0,
        )));
        assert!((c.value(&s) - 0.6).abs() < 1e-12);
        assert!(c.holds(c.value(&s), f64::NAN));
        let phi = Condition::parse("phi < 0.6").unwrap();
        assert!(!phi.holds(0.61, 0.61));
        assert!(Condition::parse("pressure > 3")
            .unwrap_err()
            .contains("valid: p, q"));
        assert!(Condition::parse("p >> 3").is_err());
        assert!(Condition::parse("p > inf").is_err());
    }

    /// A relative condition compares with F × the stage's peak and is armed only once
    /// the peak is positive; `failure` is sigma_1 < 0.5 × peak.
    #[test]
    fn relative_and_failure_conditions() {
        let c = Condition::parse("stress_zz < 0.5 * peak").unwrap();
        assert_eq!(c.threshold, Threshold::Peak(0.5));
        let s = state(Matrix3::from_diagonal(&nalgebra::Vector3::new(
            0.0, 0.0, 3.0,
        )));
        assert_eq!(c.value(&s), 3.0);
        assert!(c.holds(3.0, 7.0));
        assert!(!c.holds(4.0, 7.0));
        // Still compressive (peak −50): not armed, whatever the value.
        assert!(!c.holds(-60.0, -50.0));
        let f = Condition::parse("failure").unwrap();
        assert_eq!((f.quantity.as_str(), f.op.as_str()), ("sigma_1", "<"));
        assert!((f.value(&s) - 3.0).abs() < 1e-12);
        assert!(Condition::parse("q < 0.8 peak")
            .unwrap_err()
            .contains("F * peak"));
        assert!(Condition::parse("q < -1 * peak")
            .unwrap_err()
            .contains("valid: > 0"));
    }
}
