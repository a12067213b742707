//! `[liquid]`, the foam liquid's properties that the films' drainage law and foam
//! drainage share, and `[drainage]`, the liquid flowing through the Plateau borders
//! (docs/model.md §11).

use crate::reader::Table;
use crate::{defaults as d, InputError};
use foam_core::Vec3;

/// `[liquid]`: the liquid between the bubbles, in SI units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Liquid {
    /// η, Pa·s.
    pub viscosity_pa_s: f64,
    /// γ of one liquid–air surface, N/m (the bubbles' own `[aging] surface_tension` is
    /// in scene units and moves the gas, not the liquid).
    pub surface_tension_n_m: f64,
    /// ρ, kg/m³.
    pub density_kg_m3: f64,
    /// One scene length unit, in metres.
    pub length_unit_m: f64,
    /// The gravity the liquid feels, m/s² (`[foam] gravity` is what moves the bubbles).
    pub gravity_m_s2: Vec3,
}

impl Liquid {
    /// The direction the liquid rises against gravity (+y without gravity).
    pub fn up(&self) -> Vec3 {
        let n = self.gravity_m_s2.norm();
        if n > 0.0 {
            -self.gravity_m_s2 / n
        } else {
            Vec3::y()
        }
    }

    /// |g|, m/s².
    pub fn gravity(&self) -> f64 {
        self.gravity_m_s2.norm()
    }
}

/// How the liquid flows (`[drainage] model`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DrainageModel {
    /// The liquid stays where it is (no liquid fraction is kept).
    None,
    /// Rigid interfaces: Poiseuille flow along the borders, flux ∝ ε².
    Channel,
    /// Mobile interfaces: dissipation in the nodes, flux ∝ ε^(3/2).
    Node,
}

/// What lies under the foam (`[drainage] bottom`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DrainageBottom {
    /// The foam stands on its own liquid, wet at the bottom (liquid fraction
    /// [`d::MAX_LIQUID_FRACTION`]); liquid drains into it.
    Pool,
    /// A closed floor: no liquid leaves.
    Wall,
}

/// `[drainage]`: the foam drainage equation on the foam's height (docs/model.md §11).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drainage {
    pub model: DrainageModel,
    /// The liquid fraction of the whole foam at the first frame.
    pub initial_liquid_fraction: f64,
    pub bottom: DrainageBottom,
    /// Liquid poured on the top, m³ per m² of foam surface per second (m/s).
    pub inflow_m_s: f64,
    /// The borders' dimensionless flow resistance: `f` of the channel model (Poiseuille
    /// flow, about 50 for rigid walls), `f_n` of the node model.
    pub resistance: f64,
    /// Cells of the drainage column over the foam's height.
    pub cells: u32,
}

impl Drainage {
    pub fn is_on(&self) -> bool {
        self.model != DrainageModel::None
    }
}

/// The `[films]` keys that say what `[liquid]` says, by their `[liquid]` names.
const FILM_SYNONYMS: [(&str, &str); 3] = [
    ("viscosity_pa_s", "viscosity_pa_s"),
    ("liquid_density_kg_m3", "density_kg_m3"),
    ("length_unit_m", "length_unit_m"),
];

/// Reads `[liquid]`, taking the `[films]` keys that say the same where `[liquid]` is
/// silent, and refusing a scene that gives one quantity two values.
pub(crate) fn read_liquid(
    root: &Table<'_, '_>,
    films: Option<&Table<'_, '_>>,
) -> Result<Liquid, InputError> {
    let film_value = |key: &str| -> Result<Option<f64>, InputError> {
        let Some(f) = films else { return Ok(None) };
        match key {
            "viscosity_pa_s" | "length_unit_m" => f.opt(key, |v| v.positive()),
            _ => f.opt(key, |v| v.non_negative()),
        }
    };
    let from_films: Vec<Option<f64>> = FILM_SYNONYMS
        .iter()
        .map(|(k, _)| film_value(k))
        .collect::<Result<_, _>>()?;
    let mut l = Liquid {
        viscosity_pa_s: from_films[0].unwrap_or(d::VISCOSITY_PA_S),
        surface_tension_n_m: d::SURFACE_TENSION_N_M,
        density_kg_m3: from_films[1].unwrap_or(d::LIQUID_DENSITY_KG_M3),
        length_unit_m: from_films[2].unwrap_or(d::LENGTH_UNIT_M),
        gravity_m_s2: Vec3::from(d::LIQUID_GRAVITY_M_S2),
    };
    let Some(t) = root.table("liquid")? else {
        return Ok(l);
    };
    let own = [
        t.opt("viscosity_pa_s", |v| v.positive())?,
        t.opt("density_kg_m3", |v| v.non_negative())?,
        t.opt("length_unit_m", |v| v.positive())?,
    ];
    for (((film_key, key), mine), theirs) in FILM_SYNONYMS.iter().zip(own).zip(&from_films) {
        if let (Some(a), Some(b)) = (mine, theirs) {
            if a != *b {
                return Err(t.error_at(
                    key,
                    format!("{a} here but films.{film_key} = {b}: the liquid has one value; give it in [liquid] only"),
                ));
            }
        }
    }
    l.viscosity_pa_s = own[0].unwrap_or(l.viscosity_pa_s);
    l.density_kg_m3 = own[1].unwrap_or(l.density_kg_m3);
    l.length_unit_m = own[2].unwrap_or(l.length_unit_m);
    l.surface_tension_n_m = t
        .opt("surface_tension_n_m", |v| v.positive())?
        .unwrap_or(l.surface_tension_n_m);
    l.gravity_m_s2 = t
        .opt("gravity_m_s2", |v| v.vec3())?
        .unwrap_or(l.gravity_m_s2);
    t.finish()?;
    Ok(l)
}

/// Reads `[drainage]`; `liquid` is the scene's, which the model needs in full.
pub(crate) fn read_drainage(root: &Table<'_, '_>, liquid: &Liquid) -> Result<Drainage, InputError> {
    let mut dr = Drainage {
        model: DrainageModel::None,
        initial_liquid_fraction: d::INITIAL_LIQUID_FRACTION,
        bottom: DrainageBottom::Pool,
        inflow_m_s: 0.0,
        resistance: d::CHANNEL_RESISTANCE,
        cells: d::DRAINAGE_CELLS,
    };
    let Some(t) = root.table("drainage")? else {
        return Ok(dr);
    };
    dr.model = t
        .opt("model", |v| {
            v.choice(&[
                ("none", DrainageModel::None),
                ("channel", DrainageModel::Channel),
                ("node", DrainageModel::Node),
            ])
        })?
        .unwrap_or(dr.model);
    if dr.model == DrainageModel::Node {
        dr.resistance = d::NODE_RESISTANCE;
    }
    dr.initial_liquid_fraction = t
        .opt("initial_liquid_fraction", |v| {
            let x = v.f64()?;
            if x > 0.0 && x <= d::MAX_LIQUID_FRACTION {
                Ok(x)
            } else {
                Err(v.error(format!(
                    "expected a liquid fraction > 0 and at most the wet limit {}, found {x}",
                    d::MAX_LIQUID_FRACTION
                )))
            }
        })?
        .unwrap_or(dr.initial_liquid_fraction);
    dr.bottom = t
        .opt("bottom", |v| {
            v.choice(&[
                ("pool", DrainageBottom::Pool),
                ("wall", DrainageBottom::Wall),
            ])
        })?
        .unwrap_or(dr.bottom);
    dr.inflow_m_s = t
        .opt("inflow_m_s", |v| v.non_negative())?
        .unwrap_or(dr.inflow_m_s);
    dr.resistance = t
        .opt("resistance", |v| v.positive())?
        .unwrap_or(dr.resistance);
    dr.cells = t
        .opt("cells", |v| {
            let n = v.u32()?;
            if (2..=d::MAX_DRAINAGE_CELLS).contains(&n) {
                Ok(n)
            } else {
                Err(v.error(format!(
                    "expected 2 to {} cells, found {n}",
                    d::MAX_DRAINAGE_CELLS
                )))
            }
        })?
        .unwrap_or(dr.cells);
    if dr.is_on() {
        let why = if liquid.density_kg_m3 <= 0.0 {
            Some("a liquid density > 0")
        } else if liquid.gravity() <= 0.0 {
            Some("gravity on the liquid (liquid.gravity_m_s2 is zero)")
        } else {
            None
        };
        if let Some(what) = why {
            return Err(t.error_at("model", format!("drainage needs {what}")));
        }
    }
    t.finish()?;
    Ok(dr)
}

#[cfg(test)]
mod tests {
    use crate::Scene;

    fn parse(body: &str) -> Result<Scene, String> {
        Scene::parse(
            &format!("format = \"foam.scene/1\"\n{body}"),
            "s.toml",
            None,
        )
        .map_err(|e| e.to_string())
    }

    #[test]
    fn films_keys_say_what_liquid_says_and_two_values_are_refused() {
        let s = parse("[films]\nmodel = \"drainage\"\nviscosity_pa_s = 0.002\nlength_unit_m = 0.1")
            .unwrap();
        assert_eq!(
            (s.liquid.viscosity_pa_s, s.liquid.length_unit_m),
            (0.002, 0.1)
        );
        let same = parse("[films]\nviscosity_pa_s = 0.002\n[liquid]\nviscosity_pa_s = 0.002");
        assert_eq!(same.unwrap().liquid.viscosity_pa_s, 0.002);
        let e = parse("[films]\nliquid_density_kg_m3 = 1000\n[liquid]\ndensity_kg_m3 = 1100")
            .unwrap_err();
        assert!(
            e.contains("liquid.density_kg_m3") && e.contains("films.liquid_density_kg_m3 = 1000"),
            "{e}"
        );
    }

    #[test]
    fn drainage_refuses_what_it_cannot_drain() {
        let e = parse("[films]\nmodel = \"drainage\"\ncapillary_pressure_pa = 10\n[drainage]\nmodel = \"channel\"")
            .unwrap_err();
        assert!(e.contains("films.capillary_pressure_pa"), "{e}");
        let e =
            parse("[liquid]\ngravity_m_s2 = [0, 0, 0]\n[drainage]\nmodel = \"node\"").unwrap_err();
        assert!(e.contains("drainage.model") && e.contains("gravity"), "{e}");
        let e =
            parse("[drainage]\nmodel = \"channel\"\ninitial_liquid_fraction = 0.5").unwrap_err();
        assert!(
            e.contains("initial_liquid_fraction") && e.contains("0.36"),
            "{e}"
        );
        let e = parse("[drainage]\ncells = 1").unwrap_err();
        assert!(e.contains("drainage.cells"), "{e}");
        // Without a model the column is off, and the defaults hold.
        let s = parse("[drainage]\nbottom = \"wall\"").unwrap();
        assert!(!s.drainage.is_on());
    }
}
