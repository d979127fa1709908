//! The end condition of a stage (`until = "q/p >= 0.5"`): parsed with the scene, tested
//! by the driver.

/// An end condition: `QUANTITY OP VALUE` with QUANTITY one of p, q, phi, q/p,
/// coordination and OP one of >=, <=, >, <.
#[derive(Clone, Debug, PartialEq)]
pub struct Condition {
    pub quantity: String,
    pub op: String,
    pub value: f64,
}

impl Condition {
    pub const QUANTITIES: [&'static str; 5] = ["p", "q", "phi", "q/p", "coordination"];

    pub fn parse(text: &str) -> Result<Condition, String> {
        let ops = [">=", "<=", ">", "<"];
        let (at, op) = ops
            .iter()
            .filter_map(|op| text.find(op).map(|i| (i, *op)))
            .min_by_key(|(i, op)| (*i, std::cmp::Reverse(op.len())))
            .ok_or_else(|| format!("`{text}`: expected QUANTITY >= VALUE (or <=, >, <)"))?;
        let quantity = text[..at].trim().to_string();
        let value_text = text[at + op.len()..].trim();
        if !Self::QUANTITIES.contains(&quantity.as_str()) {
            return Err(format!(
                "`{text}`: unknown quantity `{quantity}`; valid: {}",
                Self::QUANTITIES.join(", ")
            ));
        }
        let value: f64 = value_text
            .parse()
            .map_err(|_| format!("`{text}`: `{value_text}` is not a number"))?;
        Ok(Condition {
            quantity,
            op: op.to_string(),
            value,
        })
    }

    pub fn holds(&self, p: f64, q: f64, phi: f64, coordination: f64) -> bool {
        let x = match self.quantity.as_str() {
            "p" => p,
            "q" => q,
            "phi" => phi,
            "q/p" => {
                if p > 0.0 {
                    q / p
                } else {
                    0.0
                }
            }
            _ => coordination,
        };
        match self.op.as_str() {
            ">=" => x >= self.value,
            "<=" => x <= self.value,
            ">" => x > self.value,
            _ => x < self.value,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conditions_parse_and_hold() {
        let c = Condition::parse("q/p >= 0.5").unwrap();
        assert_eq!(
            (c.quantity.as_str(), c.op.as_str(), c.value),
            ("q/p", ">=", 0.5)
        );
        assert!(c.holds(100.0, 60.0, 0.6, 5.0));
        assert!(!Condition::parse("phi < 0.6")
            .unwrap()
            .holds(1.0, 0.0, 0.61, 0.0));
        assert!(Condition::parse("pressure > 3")
            .unwrap_err()
            .contains("valid: p, q"));
        assert!(Condition::parse("p >> 3").is_err());
    }
}
