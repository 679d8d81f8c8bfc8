//! The shading plan: which terms of the equation a scene needs, decided once at load.

use super::{Light, Material, Model};
use crate::math::Rgb;

/// The specular formula in use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Specular {
    /// `max(0, R·V)^n`.
    Phong,
    /// `max(0, N·H)^n`.
    Blinn,
}

/// The terms a scene evaluates, and why (see [`Plan::new`]).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Plan {
    /// The scene's `render.model`.
    pub model: Model,
    /// `ke` is added.
    pub emissive: bool,
    /// `I_a·ka` is added.
    pub ambient: bool,
    /// The Lambert sum is evaluated.
    pub diffuse: bool,
    /// The specular sum is evaluated, with this formula (`None`: no R or H is ever formed).
    pub specular: Option<Specular>,
    /// Some light has a position, so `d = |P_L − P|` is computed.
    pub distance: bool,
    /// Some light attenuates, so `f_att` is computed.
    pub attenuation: bool,
    /// Some light is a spot, so the cone factor is computed.
    pub spot: bool,
    /// One line per decision, for `refshade check`.
    pub reasons: Vec<String>,
}

impl Plan {
    /// Compiles the plan for a model, the scene's materials, its ambient intensity and lights.
    ///
    /// A term is evaluated only if the model includes it *and* some material has a non-zero
    /// coefficient for it *and* (for the light sums) some light has a non-zero intensity;
    /// per material, [`super::illuminate`] skips a term whose coefficients are zero.
    pub fn new(
        model: Model,
        materials: &[Material<f64>],
        ambient: Rgb<f64>,
        lights: &[Light<f64>],
    ) -> Plan {
        let mut reasons = Vec::new();
        let any =
            |f: &dyn Fn(&Material<f64>) -> Rgb<f64>| materials.iter().any(|m| !f(m).is_zero());
        let lit: Vec<&Light<f64>> = lights.iter().filter(|l| !l.intensity.is_zero()).collect();
        let mut term = |name: &str,
                        level: Model,
                        coef: bool,
                        coef_name: &str,
                        extra: Option<(bool, &str)>|
         -> bool {
            if model < level {
                reasons.push(format!(
                    "{name}: off (model \"{}\" stops below it)",
                    model.name()
                ));
                return false;
            }
            if !coef {
                reasons.push(format!("{name}: off (every material has {coef_name} = 0)"));
                return false;
            }
            if let Some((ok, why)) = extra {
                if !ok {
                    reasons.push(format!("{name}: off ({why})"));
                    return false;
                }
            }
            reasons.push(format!("{name}: on"));
            true
        };
        let emissive = term("emissive", Model::Emissive, any(&|m| m.ke), "ke", None);
        let ambient_on = term(
            "ambient",
            Model::Ambient,
            any(&|m| m.ka),
            "ka",
            Some((!ambient.is_zero(), "ambient intensity I_a = 0")),
        );
        let diffuse = term(
            "diffuse",
            Model::Lambert,
            any(&|m| m.kd),
            "kd",
            Some((!lit.is_empty(), "no light with non-zero intensity")),
        );
        let spec_on = term(
            "specular",
            Model::Phong,
            any(&|m| m.ks),
            "ks",
            Some((!lit.is_empty(), "no light with non-zero intensity")),
        );
        let specular = match (spec_on, model) {
            (true, Model::BlinnPhong) => Some(Specular::Blinn),
            (true, _) => Some(Specular::Phong),
            _ => None,
        };
        let sums = diffuse || specular.is_some();
        let distance = sums && lit.iter().any(|l| l.is_positional());
        let attenuation = sums && lit.iter().any(|l| l.attenuation.is_some());
        let spot = sums && lit.iter().any(|l| l.kind_name() == "spot");
        if sums {
            reasons.push(match specular {
                Some(Specular::Phong) => "vectors: R = 2(N·L)N − L per light sample".into(),
                Some(Specular::Blinn) => "vectors: H = (L + V)/|L + V| per light sample".into(),
                None => "vectors: no R or H (no specular term)".into(),
            });
            reasons.push(if distance {
                "distance d: computed (some light has a position)".into()
            } else {
                "distance d: never computed (directional lights only)".into()
            });
            reasons.push(if attenuation {
                "f_att: computed for the lights that set attenuation".into()
            } else {
                "f_att: never computed (no light sets attenuation)".into()
            });
            reasons.push(if spot {
                "spot cone: computed".into()
            } else {
                "spot cone: none".into()
            });
        }
        Plan {
            model,
            emissive,
            ambient: ambient_on,
            diffuse,
            specular,
            distance,
            attenuation,
            spot,
            reasons,
        }
    }
}
