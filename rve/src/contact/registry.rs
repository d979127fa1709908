//! The registry: every law of every slot, one line each, and the dispatch that turns a
//! [`ContactSpec`] into a monomorphised kernel behind a [`Law`] handle.
//!
//! Dispatch grows by addition: a chain of visitors, one per slot, each with one arm per
//! law of its slot (normal + tangential + rolling + torsion arms), while the compiler
//! still makes one kernel per combination that a scene can choose.
//!
//! Adding a law: write its file (the law, its `Part`/slot trait impls, its spec with
//! `LawSpec`), and add one line to its slot below.

use super::error::ContactError;
use super::normal::{HertzSpec, LinearSpec};
use super::spec::{LawSpec, MeanPair, PartContext};
use super::tangential::{CoulombSpec, Frictionless};
use super::torque::NoTorque;
use super::{Composite, NormalLaw, TangentialLaw, TorqueLaw};
use crate::system::{Built, Law};
use serde::{Deserialize, Serialize};

/// One slot: the enum of its laws by name (`model = "..."` in `[contact.SLOT]`), its
/// visitor trait, and the dispatch to it.
macro_rules! slot {
    ($(#[$doc:meta])* $spec:ident, $visitor:ident: $bound:ident, $ctx:ty, $table:literal,
     default $default:expr, { $($variant:ident($law_spec:ty) = $name:literal,)+ }) => {
        $(#[$doc])*
        #[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
        #[serde(tag = "model", deny_unknown_fields)]
        pub enum $spec {
            $(#[serde(rename = $name)] $variant($law_spec),)+
        }

        /// What runs on the law of this slot, monomorphised.
        pub trait $visitor {
            type Output;
            fn visit<L: $bound>(self, law: L) -> Self::Output;
        }

        impl $spec {
            /// The `[contact.SLOT]` table this slot is read from.
            pub const TABLE: &'static str = $table;
            /// The names a scene may give as `model`.
            pub const MODELS: &'static [&'static str] = &[$($name),+];

            pub fn model(&self) -> &'static str {
                match self { $($spec::$variant(_) => $name,)+ }
            }

            pub fn validate(&self) -> Result<(), ContactError> {
                match self { $($spec::$variant(s) => s.validate($table),)+ }
            }

            pub fn visit<V: $visitor>(&self, ctx: &$ctx, v: V) -> V::Output {
                match self { $($spec::$variant(s) => v.visit(s.build(ctx)),)+ }
            }
        }

        impl Default for $spec {
            fn default() -> Self {
                $default
            }
        }
    };
}

slot!(
    /// `[contact.normal]`: the normal force.
    NormalSpec, NormalVisitor: NormalLaw, MeanPair, "contact.normal",
    default NormalSpec::Linear(LinearSpec::default()), {
    Linear(LinearSpec) = "linear",
    Hertz(HertzSpec) = "hertz",
    Hysteretic(super::normal::hysteretic::HystereticSpec) = "hysteretic",
    Sinter(super::normal::sinter::SinterSpec) = "sinter",
});

slot!(
    /// `[contact.tangential]`: sliding friction.
    TangentialSpec, TangentialVisitor: TangentialLaw, PartContext, "contact.tangential",
    default TangentialSpec::Coulomb(CoulombSpec::default()), {
    None(Frictionless) = "none",
    Coulomb(CoulombSpec) = "coulomb",
});

slot!(
    /// `[contact.rolling]`: rolling resistance.
    RollingSpec, RollingVisitor: TorqueLaw, PartContext, "contact.rolling",
    default RollingSpec::None(NoTorque {}), {
    None(NoTorque) = "none",
    Coulomb(super::torque::rolling::RollingSpringSpec) = "coulomb",
});

slot!(
    /// `[contact.torsion]`: torsion resistance.
    TorsionSpec, TorsionVisitor: TorqueLaw, PartContext, "contact.torsion",
    default TorsionSpec::None(NoTorque {}), {
    None(NoTorque) = "none",
    Coulomb(super::torque::torsion::TorsionSpringSpec) = "coulomb",
});

/// The scene's `[contact]`: one law per slot, each chosen by name.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ContactSpec {
    pub normal: NormalSpec,
    pub tangential: TangentialSpec,
    pub rolling: RollingSpec,
    pub torsion: TorsionSpec,
}

impl ContactSpec {
    /// Every part's own checks, then the combinations.
    pub fn validate(&self) -> Result<(), ContactError> {
        self.normal.validate()?;
        self.tangential.validate()?;
        self.rolling.validate()?;
        self.torsion.validate()?;
        let rolls = !matches!(self.rolling, RollingSpec::None(_));
        let twists = !matches!(self.torsion, TorsionSpec::None(_));
        if (rolls || twists) && matches!(self.tangential, TangentialSpec::None(_)) {
            // Luding 2008: rolling and torsion resistance act beside sliding friction,
            // with limits μ_r, μ_o below μ; without sliding friction a pair would resist
            // rolling but slide freely, which no contact model of the lecture describes.
            return Err(ContactError::Combination {
                table: "contact".into(),
                why: format!(
                    "rolling = \"{}\" and torsion = \"{}\" need sliding friction: \
                     [contact.tangential] model = \"coulomb\" (now \"none\")",
                    self.rolling.model(),
                    self.torsion.model()
                ),
            });
        }
        Ok(())
    }

    /// The law for the scene's mean pair, validated, behind a type-erased handle.
    pub fn build(&self, pair: &MeanPair) -> Result<Box<dyn Law>, ContactError> {
        self.validate()?;
        Ok(self.normal.visit(pair, WithNormal { spec: self, pair }))
    }
}

struct WithNormal<'a> {
    spec: &'a ContactSpec,
    pair: &'a MeanPair,
}

impl NormalVisitor for WithNormal<'_> {
    type Output = Box<dyn Law>;
    fn visit<N: NormalLaw>(self, normal: N) -> Box<dyn Law> {
        let ctx = PartContext {
            pair: *self.pair,
            normal: normal.scale(self.pair),
        };
        let next = WithTangential {
            spec: self.spec,
            ctx,
            normal,
        };
        self.spec.tangential.visit(&ctx, next)
    }
}

struct WithTangential<'a, N> {
    spec: &'a ContactSpec,
    ctx: PartContext,
    normal: N,
}

impl<N: NormalLaw> TangentialVisitor for WithTangential<'_, N> {
    type Output = Box<dyn Law>;
    fn visit<T: TangentialLaw>(self, tangential: T) -> Box<dyn Law> {
        let next = WithRolling {
            spec: self.spec,
            ctx: self.ctx,
            normal: self.normal,
            tangential,
        };
        self.spec.rolling.visit(&self.ctx, next)
    }
}

struct WithRolling<'a, N, T> {
    spec: &'a ContactSpec,
    ctx: PartContext,
    normal: N,
    tangential: T,
}

impl<N: NormalLaw, T: TangentialLaw> RollingVisitor for WithRolling<'_, N, T> {
    type Output = Box<dyn Law>;
    fn visit<R: TorqueLaw>(self, rolling: R) -> Box<dyn Law> {
        let next = WithTorsion {
            pair: self.ctx.pair,
            normal: self.normal,
            tangential: self.tangential,
            rolling,
        };
        self.spec.torsion.visit(&self.ctx, next)
    }
}

struct WithTorsion<N, T, R> {
    pair: MeanPair,
    normal: N,
    tangential: T,
    rolling: R,
}

impl<N: NormalLaw, T: TangentialLaw, R: TorqueLaw> TorsionVisitor for WithTorsion<N, T, R> {
    type Output = Box<dyn Law>;
    fn visit<O: TorqueLaw>(self, torsion: O) -> Box<dyn Law> {
        let law = Composite {
            normal: self.normal,
            tangential: self.tangential,
            rolling: self.rolling,
            torsion,
        };
        Box::new(Built::new(law, self.pair))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::normal::Hertz;
    use crate::contact::{CoulombSpring, LinearSpringDashpot, NormalLaw};

    fn pair() -> MeanPair {
        MeanPair::of_spheres(0.5, 6.0 / std::f64::consts::PI)
    }

    /// An empty `[contact]` is the default law of every earlier scene: k_n = 1e5 with
    /// the restitution 0.5 of the mean pair (LAMMPS' per-mass dashpot), Coulomb μ = 0.5,
    /// k_t = 2/7 k_n, no tangential dashpot.
    #[test]
    fn defaults_are_the_earlier_scene_defaults() {
        let built = format!("{:?}", ContactSpec::default().build(&pair()).unwrap());
        let n = LinearSpringDashpot::with_restitution(1e5, 0.5, pair().m_red);
        let t = CoulombSpring {
            k: 2.0 / 7.0 * 1e5,
            gamma: 0.0,
            gamma_per_mass: 0.0,
            mu_static: 0.5,
            mu_dynamic: 0.5,
        };
        assert!(
            built.contains(&format!("{:?}", Composite::with_friction(n, t))),
            "{built}"
        );
    }

    /// The tangential dashpot ratio refers to the normal law's dashpot at the mean pair,
    /// for Hertz too (it was accepted and ignored there before).
    #[test]
    fn tangential_damping_ratio_applies_to_hertz() {
        let hertz: Hertz = HertzSpec::default().build(&pair());
        let ctx = PartContext {
            pair: pair(),
            normal: hertz.scale(&pair()),
        };
        let spec = CoulombSpec {
            damping_ratio: 0.5,
            ..CoulombSpec::default()
        };
        let t = spec.build(&ctx);
        let gamma_n = ctx.normal.dashpot.gamma;
        assert!(gamma_n > 0.0, "damped Hertz has a dashpot scale");
        assert_eq!(t.gamma, 0.5 * gamma_n);
    }
}
