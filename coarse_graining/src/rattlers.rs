//! Rattlers: particles that take no part in the load-bearing contact network, and the
//! coordination of what is left.
//!
//! A particle is a rattler when it has fewer contacts than mechanical equilibrium needs.
//! How many it needs depends on the packing:
//! - **frictionless** spheres transmit only normal forces, through the centre; in d = 3
//!   a stable equilibrium needs d + 1 = 4 of them (three central forces balance only in
//!   a plane), the rule of Göncü, Durán & Luding (2010) for the corrected coordination
//!   C* that reaches the isostatic 6 at jamming;
//! - **frictional** spheres carry tangential forces too, and two contacts can balance
//!   (equal and opposite forces along the line through both contact points); one cannot,
//!   unless its force is zero. Thornton (2000)'s "mechanical coordination number"
//!   excludes the particles with 0 or 1 contacts, the rule used here (Thornton, C. 2000,
//!   Géotechnique 50(1), 43–53). Peeling with 4 on a frictional packing, whose
//!   coordination is typically 4–5, removes nearly every particle.
//!
//! Removal is iterative in both cases: the contact of a removed particle carried no load
//! (its particle cannot be in equilibrium otherwise), so its partner loses it and may
//! fall below the threshold in turn. The survivors are the k-core of the contact graph
//! with k the minimum contact count (Thornton's one-pass count is the first step of
//! this).
//!
//! Which packing a snapshot is, is read from its forces when the caller does not say
//! ([`RattlerRule::Auto`]): it is frictional if some contact carries a tangential force
//! larger than [`FRICTION_TOLERANCE`] times the mean magnitude of the normal forces.
//! What the forces cannot show is friction not yet mobilised (a frictional stage
//! starting from a frictionless preparation has no tangential force at its first
//! instant, nor has a LAMMPS run at step 0 without a tangential dashpot): a caller that
//! knows should say so with [`RattlerRule::MinContacts`].

use crate::Snapshot;
use serde::Serialize;

/// Minimum contacts of a non-rattler among frictionless spheres in 3D: d + 1
/// (Göncü, Durán & Luding 2010).
pub const MIN_CONTACTS_FRICTIONLESS: usize = 4;

/// Minimum contacts of a non-rattler among frictional spheres: 2 (Thornton 2000).
pub const MIN_CONTACTS_FRICTIONAL: usize = 2;

/// A packing is frictional when some contact's tangential force exceeds this fraction of
/// the mean normal force magnitude. A frictionless law's tangential part is round-off
/// (8e-14 of it in the engine, 5e-15 in LAMMPS' dumps at step 0) except where the
/// branch vector and the force belong to different cells: in LAMMPS' sheared
/// frictionless run (data/lammps/cg, erate 0.1) the pairs across the sheared boundary,
/// and only they, are up to 3e-4 of it off their branch, as if `compute pair/local`
/// took them with the box tilt of the step before (`fix deform` moves the tilt at the
/// end of the step). Mobilised friction gives a largest tangential force of the order
/// of the mean normal force (0.7 to 1.2 in the frictional LAMMPS runs, 1.1 in a loose
/// engine packing); 1e-2 sits thirty times above the artefact and two orders below
/// friction.
pub const FRICTION_TOLERANCE: f64 = 1e-2;

/// Largest minimum contact count a caller may ask for. Far above any stability rule
/// (4 for frictionless spheres); a sphere among equal ones touches at most 12.
pub const MAX_MIN_CONTACTS: usize = 64;

/// How rattlers are told from the load-bearing network.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub enum RattlerRule {
    /// From the forces: [`MIN_CONTACTS_FRICTIONAL`] if the packing is frictional
    /// ([`is_frictional`]), [`MIN_CONTACTS_FRICTIONLESS`] otherwise.
    #[default]
    Auto,
    /// Particles with fewer contacts than this are rattlers (0: none is).
    MinContacts(usize),
}

impl RattlerRule {
    /// `auto` or a whole number 0..=[`MAX_MIN_CONTACTS`]; `flag` names the option in the
    /// message.
    pub fn parse(flag: &str, text: &str) -> Result<RattlerRule, String> {
        let t = text.trim();
        if t == "auto" {
            return Ok(RattlerRule::Auto);
        }
        match t.parse::<usize>() {
            Ok(n) if n <= MAX_MIN_CONTACTS => Ok(RattlerRule::MinContacts(n)),
            _ => Err(format!(
                "{flag} `{text}` is invalid; valid: auto, or a whole number of contacts \
                 0..={MAX_MIN_CONTACTS} (2 frictional, 4 frictionless)"
            )),
        }
    }

    /// The minimum contact count this rule applies to `s`.
    pub fn min_contacts(self, s: &Snapshot) -> usize {
        match self {
            RattlerRule::MinContacts(n) => n,
            RattlerRule::Auto if is_frictional(s) => MIN_CONTACTS_FRICTIONAL,
            RattlerRule::Auto => MIN_CONTACTS_FRICTIONLESS,
        }
    }
}

/// Whether some contact of `s` carries a tangential force above [`FRICTION_TOLERANCE`]
/// times the mean normal force magnitude. The tangential part is the force minus its
/// projection on the branch vector (the contact normal of spheres). No contact, or no
/// normal force: not frictional.
pub fn is_frictional(s: &Snapshot) -> bool {
    let mut normal = 0.0;
    let mut count = 0usize;
    let mut largest_tangential: f64 = 0.0;
    for c in &s.contacts {
        let length = c.branch.norm();
        if length <= 0.0 {
            continue;
        }
        let n = c.branch / length;
        let f_n = c.force.dot(&n);
        normal += f_n.abs();
        count += 1;
        largest_tangential = largest_tangential.max((c.force - n * f_n).norm());
    }
    count > 0 && normal > 0.0 && largest_tangential > FRICTION_TOLERANCE * normal / count as f64
}

/// The load-bearing network of one snapshot under one rule.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Network {
    /// The minimum contact count that was applied.
    pub min_contacts: usize,
    /// Particles removed.
    pub rattlers: usize,
    /// `rattlers / N` (0 for an empty snapshot).
    pub rattler_fraction: f64,
    /// `2 N_c* / N*` over the particles and contacts left; 0 when every particle rattles.
    pub coordination: f64,
}

impl Network {
    /// Peels `s` with the minimum contact count of `rule`.
    pub fn of(s: &Snapshot, rule: RattlerRule) -> Network {
        let min_contacts = rule.min_contacts(s);
        let (coordination, rattlers) = corrected_coordination(s, min_contacts);
        let n = s.positions.len();
        Network {
            min_contacts,
            rattlers,
            rattler_fraction: if n > 0 {
                rattlers as f64 / n as f64
            } else {
                0.0
            },
            coordination,
        }
    }
}

/// Coordination without rattlers: particles with fewer than `min_contacts` contacts are
/// removed, with their contacts, until none is left. Returns `(2 N_c*/N*, number of
/// rattlers)`; 0 when every particle rattles.
pub fn corrected_coordination(s: &Snapshot, min_contacts: usize) -> (f64, usize) {
    let n = s.positions.len();
    let mut degree = vec![0u32; n];
    for c in &s.contacts {
        degree[c.i] += 1;
        degree[c.j] += 1;
    }
    // Adjacency in CSR form so that a removal can update the partners.
    let mut start = vec![0u32; n + 1];
    for i in 0..n {
        start[i + 1] = start[i] + degree[i];
    }
    let mut fill = start.clone();
    let mut adjacent = vec![0u32; start[n] as usize];
    for c in &s.contacts {
        adjacent[fill[c.i] as usize] = c.j as u32;
        fill[c.i] += 1;
        adjacent[fill[c.j] as usize] = c.i as u32;
        fill[c.j] += 1;
    }
    let min = u32::try_from(min_contacts).unwrap_or(u32::MAX);
    let mut removed: Vec<bool> = degree.iter().map(|&d| d < min).collect();
    let mut stack: Vec<u32> = (0..n as u32).filter(|&i| removed[i as usize]).collect();
    while let Some(i) = stack.pop() {
        let i = i as usize;
        for &j in &adjacent[start[i] as usize..start[i + 1] as usize] {
            let j = j as usize;
            if removed[j] {
                continue;
            }
            degree[j] -= 1;
            if degree[j] < min {
                removed[j] = true;
                stack.push(j as u32);
            }
        }
    }
    let rattlers = removed.iter().filter(|&&r| r).count();
    let kept_contacts = s
        .contacts
        .iter()
        .filter(|c| !removed[c.i] && !removed[c.j])
        .count();
    let kept = n - rattlers;
    let z = if kept > 0 {
        2.0 * kept_contacts as f64 / kept as f64
    } else {
        0.0
    };
    (z, rattlers)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Contact;
    use nalgebra::Vector3;

    /// 14 particles, 21 contacts (degrees in brackets):
    /// - a core, the complete graph on 0..=4 (0 [6], 1 [5], 2 [5], 3 [5], 4 [4]);
    /// - a ring 5–6–7–8–5 hanging on core particle 3 by 5 (5 [3], 6, 7, 8 [2]);
    /// - a hub 9 on 0, 1, 2 [4] with a pendant 10 [1];
    /// - a chain 0–11–12 (11 [2], 12 [1]);
    /// - 13 with no contact.
    ///
    /// Frictional rule (< 2 out): 10, 12 and 13 go; 11 follows (left with 1); the hub keeps
    /// 3. Left: 0..=9 with 10 + 3 + 4 + 1 = 18 contacts, C* = 36/10 = 3.6, 4 rattlers.
    /// Frictionless rule (< 4 out): the ring, 10, 11, 12, 13 go; the hub follows (left
    /// with 3) and the core keeps 4 each. Left: the core, C* = 2·10/5 = 4, 9 rattlers.
    fn graph(tangential: f64) -> Snapshot {
        let mut s = Snapshot::default();
        for _ in 0..14 {
            s.positions.push(Vector3::zeros());
            s.radii.push(0.5);
            s.masses.push(1.0);
        }
        let mut link = |i: usize, j: usize| {
            s.contacts.push(Contact {
                i,
                j,
                branch: Vector3::x(),
                force: Vector3::x(),
            })
        };
        for i in 0..5 {
            for j in i + 1..5 {
                link(i, j);
            }
        }
        for (i, j) in [(5, 6), (6, 7), (7, 8), (8, 5), (5, 3)] {
            link(i, j);
        }
        for (i, j) in [(9, 0), (9, 1), (9, 2), (9, 10), (0, 11), (11, 12)] {
            link(i, j);
        }
        // One contact (the last) carries a tangential force `tangential` ⟨f_n⟩.
        s.contacts.last_mut().unwrap().force.y = tangential;
        s
    }

    #[test]
    fn the_rules_peel_the_hand_built_graph_as_counted_by_hand() {
        let s = graph(0.0);
        assert_eq!(s.contacts.len(), 21);
        assert_eq!(corrected_coordination(&s, 2), (3.6, 4));
        assert_eq!(corrected_coordination(&s, 4), (4.0, 9));
        // 0: nothing is removed, C* = C = 2·21/14.
        assert_eq!(corrected_coordination(&s, 0), (3.0, 0));
        // 6: the core itself has only 4 each; every particle rattles.
        assert_eq!(corrected_coordination(&s, 6), (0.0, 14));
        let frictional = Network::of(&s, RattlerRule::MinContacts(2));
        assert_eq!(frictional.rattler_fraction, 4.0 / 14.0);
        assert_eq!(frictional.min_contacts, 2);
    }

    /// Auto: normal forces only → 4; a tangential force of 0.3 ⟨f_n⟩ on one contact → 2;
    /// 1e-3 ⟨f_n⟩ (three times the LAMMPS image-lag artefact, below the tolerance) → 4.
    #[test]
    fn auto_reads_friction_from_the_tangential_forces() {
        let at = |t: f64| Network::of(&graph(t), RattlerRule::Auto);
        assert_eq!(at(0.0).min_contacts, MIN_CONTACTS_FRICTIONLESS);
        assert_eq!(at(0.0).coordination, 4.0);
        assert_eq!(at(0.3).min_contacts, MIN_CONTACTS_FRICTIONAL);
        assert_eq!(at(0.3).coordination, 3.6);
        assert_eq!(at(1e-3).min_contacts, MIN_CONTACTS_FRICTIONLESS);
        assert!(!is_frictional(&Snapshot::default()), "no contact");
        let empty = Network::of(&Snapshot::default(), RattlerRule::Auto);
        assert_eq!((empty.coordination, empty.rattler_fraction), (0.0, 0.0));
    }

    #[test]
    fn the_rule_parses_auto_or_a_count_and_names_the_flag_and_range() {
        assert_eq!(RattlerRule::parse("--r", "auto"), Ok(RattlerRule::Auto));
        assert_eq!(
            RattlerRule::parse("--r", " 3 "),
            Ok(RattlerRule::MinContacts(3))
        );
        for bad in ["-1", "65", "2.5", "frictional", ""] {
            let e = RattlerRule::parse("--r", bad).unwrap_err();
            assert!(e.contains("--r") && e.contains("0..=64"), "{bad}: {e}");
        }
    }
}
