//! What the contact network of a cohesive sample says, read from a [`Snapshot`] (the
//! contacts' branch vectors and forces): the fraction of adhesive contacts, the
//! contact-force stress scale, and the mean plastic overlap δ0 of Luding's hysteretic
//! and sintering laws, plus the temperature a stage has set.

use grainlaw_cg::Snapshot;
use grainlaw_rve::contact::NormalSpec;

/// One pass over the contacts of a snapshot.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Network {
    /// Fraction of the snapshot's contacts (the ones `coordination` counts) whose
    /// normal force is attractive, f·l < 0 with l the branch vector from j to i and f
    /// the force on i (0 without contacts).
    pub adhesive_fraction: f64,
    /// `(1/3V) Σ_c |f_c·l_c|`: the mean stress the contact forces would carry if all
    /// pushed. Equal to the contact part of p when no contact pulls; positive in a
    /// stress-free cohesive sample, where compressive and adhesive contacts balance and
    /// p = 0 measures nothing.
    pub stress_scale: f64,
    /// Mean δ0 over the touching contacts, when the law lets the snapshot give it.
    pub mean_plastic_overlap: Option<f64>,
}

/// What δ0 is read with: the (constant) un-/reloading stiffness k2 and the constant
/// attraction f_a of Luding's law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlasticReadout {
    pub k2: f64,
    pub attraction: f64,
}

impl PlasticReadout {
    /// For the hysteretic law with a constant k2 and the sintering law. With a constant
    /// k2 every branch of the law (Luding 2008) gives the same δ0 from the overlap and
    /// the force: virgin loading k1 δ = k2 (δ − δ0) with δ0 = (1 − k1/k2) δ, un-/reloading
    /// f = k2 (δ − δ0), and the adhesive branch, where δ_max is reset so that
    /// −kc δ = k2 (δ − δ0); so δ0 = δ − (f_n + f_a)/k2. The dashpot's part γ δ̇ of f_n
    /// enters as an error γ δ̇/k2, negligible in a quasi-static test. A k2 that grows
    /// with δ_max (`plastic_flow_depth`) is not known from a snapshot: None.
    pub fn of(spec: &NormalSpec) -> Option<PlasticReadout> {
        match spec {
            NormalSpec::Hysteretic(h) if h.plastic_flow_depth.is_none() => Some(PlasticReadout {
                k2: h.unloading_stiffness,
                attraction: h.attraction_force,
            }),
            NormalSpec::Sinter(s) => Some(PlasticReadout {
                k2: s.unloading_stiffness,
                attraction: 0.0,
            }),
            _ => None,
        }
    }
}

/// The temperature of a law that has one (sinter), as the scene builds it.
pub fn law_temperature(spec: &NormalSpec) -> Option<f64> {
    match spec {
        NormalSpec::Sinter(s) => Some(s.temperature.unwrap_or(s.reference_temperature)),
        _ => None,
    }
}

impl Network {
    pub fn of(snapshot: &Snapshot, plastic: Option<PlasticReadout>) -> Network {
        let (mut adhesive, mut absolute) = (0usize, 0.0);
        let (mut touching, mut plastic_sum) = (0usize, 0.0);
        for c in &snapshot.contacts {
            let fl = c.force.dot(&c.branch);
            if fl < 0.0 {
                adhesive += 1;
            }
            absolute += fl.abs();
            if let Some(law) = plastic {
                let length = c.branch.norm();
                let overlap = snapshot.radii[c.i] + snapshot.radii[c.j] - length;
                if overlap > 0.0 && length > 0.0 {
                    let normal_force = fl / length;
                    plastic_sum += overlap - (normal_force + law.attraction) / law.k2;
                    touching += 1;
                }
            }
        }
        let n = snapshot.contacts.len();
        Network {
            adhesive_fraction: if n > 0 {
                adhesive as f64 / n as f64
            } else {
                0.0
            },
            stress_scale: absolute / (3.0 * snapshot.volume()),
            mean_plastic_overlap: plastic.map(|_| {
                if touching > 0 {
                    plastic_sum / touching as f64
                } else {
                    0.0
                }
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use grainlaw_cg::Contact;
    use nalgebra::{Matrix3, Vector3};

    /// Two contacts of unit spheres (r = 0.5) in a unit cell: one pushing with f = 30 at
    /// δ = 1e-3, one pulling with f = −10 at δ = 2e-4. With k2 = 1e5: δ0 = δ − f/k2 =
    /// 7e-4 and 3e-4 (mean 5e-4); half of them adhesive; (|30·0.999| + |10·0.9998|)/3.
    #[test]
    fn adhesive_fraction_scale_and_plastic_overlap() {
        let contact = |overlap: f64, f: f64| Contact {
            i: 0,
            j: 1,
            branch: Vector3::z() * (1.0 - overlap),
            force: Vector3::z() * f,
        };
        let s = Snapshot {
            cell: Matrix3::identity(),
            radii: vec![0.5, 0.5],
            contacts: vec![contact(1e-3, 30.0), contact(2e-4, -10.0)],
            ..Snapshot::default()
        };
        let law = PlasticReadout {
            k2: 1e5,
            attraction: 0.0,
        };
        let n = Network::of(&s, Some(law));
        assert_eq!(n.adhesive_fraction, 0.5);
        let scale = (30.0 * 0.999 + 10.0 * 0.9998) / 3.0;
        assert!((n.stress_scale - scale).abs() < 1e-12);
        assert!((n.mean_plastic_overlap.unwrap() - 5e-4).abs() < 1e-12);
        assert_eq!(Network::of(&s, None).mean_plastic_overlap, None);
    }
}
