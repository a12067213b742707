//! `shader.toml` (`foam.shader/1`): the shading model, its parameters and the objects'
//! materials. Nothing here touches the simulation: changing it only re-renders.

use crate::reader::{check_format, Doc, Table};
use crate::{defaults as d, InputError};
use std::collections::BTreeMap;
use std::path::Path;

pub const FORMAT: &str = "foam.shader/1";

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShaderModel {
    /// The paper's foam shader (§5, docs/model.md §9).
    Kueck2002,
    /// Debug: per pixel, red/green/blue = the primary ray met a Plateau border / film /
    /// separating film.
    Classify,
    /// Debug: the first shaded event's normal as colour.
    Normals,
    /// The physically based model: a Monte Carlo path tracer over the same reconstructed
    /// films and borders (docs/model.md §10).
    Physical,
}

/// The physically based model's own parameters (`[physical]`).
#[derive(Clone, Debug, PartialEq)]
pub struct PhysicalParams {
    /// Absorption coefficient of the liquid per scene unit of path length, per channel.
    pub absorption: [f64; 3],
    /// Scattering events (film reflections, border scatterings, diffuse bounces) after
    /// which a path stops.
    pub max_depth: u32,
    /// Whether a path that has bounced off an opaque object still takes the light it meets
    /// through a film's mirror reflection (a caustic, found only by chance): `false` drops
    /// it, a bias that removes the floor's specks (docs/model.md §10).
    pub caustics: bool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ShadingParams {
    pub ior: f64,
    pub plateau_width: f64,
    pub plateau_exponent: f64,
    pub diffusion: f64,
    pub plateau_opacity: f64,
    pub plateau_color: [f64; 3],
    pub film_tint: [f64; 3],
    /// Thin-film interference colours (dry foams): the film's reflectance is computed per
    /// colour channel from `film_thickness_nm` instead of the incoherent two-face sum.
    pub interference: bool,
    /// Film thickness for `interference`, nanometres.
    pub film_thickness_nm: f64,
    /// The foam's liquid fraction, which sets the radius its cells are rounded by
    /// (docs/model.md §13, "Liquid"); a per-bubble liquid fraction in the geometry, where
    /// a stage writes one, takes precedence. Not read by the paper's or the physical
    /// model.
    pub liquid_fraction: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub color: [f64; 3],
}

#[derive(Clone, Debug, PartialEq)]
pub struct Shader {
    pub model: ShaderModel,
    pub foam: ShadingParams,
    pub physical: PhysicalParams,
    /// By object name.
    pub materials: BTreeMap<String, Material>,
    file: String,
    material_lines: BTreeMap<String, usize>,
}

impl Shader {
    pub fn from_file(path: &Path) -> Result<Shader, InputError> {
        let text = crate::read_text(path)?;
        Shader::parse(&text, &path.display().to_string())
    }

    pub fn parse(text: &str, file: &str) -> Result<Shader, InputError> {
        Shader::read(&Doc::new(file, text))
    }

    /// Reads a shader from `doc`; a [`Doc::with_key_log`] records the keys asked.
    pub fn read(doc: &Doc<'_>) -> Result<Shader, InputError> {
        let root_span = doc.parse()?;
        let root = Table::root(doc, &root_span);
        check_format(&root, FORMAT)?;
        let model = root
            .opt("model", |v| {
                v.choice(&[
                    ("kueck2002", ShaderModel::Kueck2002),
                    ("classify", ShaderModel::Classify),
                    ("normals", ShaderModel::Normals),
                    ("physical", ShaderModel::Physical),
                ])
            })?
            .unwrap_or(ShaderModel::Kueck2002);
        let mut foam = ShadingParams {
            ior: d::IOR,
            plateau_width: d::PLATEAU_WIDTH,
            plateau_exponent: d::PLATEAU_EXPONENT,
            diffusion: d::DIFFUSION,
            plateau_opacity: d::PLATEAU_OPACITY,
            plateau_color: d::PLATEAU_COLOR,
            film_tint: d::FILM_TINT,
            interference: d::INTERFERENCE,
            film_thickness_nm: d::FILM_THICKNESS_NM,
            liquid_fraction: d::LIQUID_FRACTION,
        };
        if let Some(t) = root.table("foam")? {
            foam.ior = t
                .opt("ior", |v| {
                    let x = v.f64()?;
                    if (1.0..=4.0).contains(&x) {
                        Ok(x)
                    } else {
                        Err(v.error(format!(
                            "expected an index of refraction from 1 to 4, found {x}"
                        )))
                    }
                })?
                .unwrap_or(foam.ior);
            foam.plateau_width = t
                .opt("plateau_width", |v| v.non_negative())?
                .unwrap_or(foam.plateau_width);
            foam.plateau_exponent = t
                .opt("plateau_exponent", |v| v.non_negative())?
                .unwrap_or(foam.plateau_exponent);
            foam.diffusion = t
                .opt("diffusion", |v| v.non_negative())?
                .unwrap_or(foam.diffusion);
            foam.plateau_opacity = t
                .opt("plateau_opacity", |v| v.in_range(0.0, 1.0))?
                .unwrap_or(foam.plateau_opacity);
            foam.plateau_color = t
                .opt("plateau_color", |v| v.rgb())?
                .unwrap_or(foam.plateau_color);
            foam.film_tint = t.opt("film_tint", |v| v.rgb())?.unwrap_or(foam.film_tint);
            foam.interference = t
                .opt("interference", |v| v.bool())?
                .unwrap_or(foam.interference);
            foam.film_thickness_nm = t
                .opt("film_thickness_nm", |v| v.non_negative())?
                .unwrap_or(foam.film_thickness_nm);
            foam.liquid_fraction = t
                .opt("liquid_fraction", |v| {
                    v.in_range(0.0, d::MAX_LIQUID_FRACTION)
                })?
                .unwrap_or(foam.liquid_fraction);
            t.finish()?;
        }
        let mut physical = PhysicalParams {
            absorption: d::ABSORPTION,
            max_depth: d::MAX_DEPTH,
            caustics: d::CAUSTICS,
        };
        if let Some(t) = root.table("physical")? {
            physical.absorption = t
                .opt("absorption", |v| v.rgb())?
                .unwrap_or(physical.absorption);
            physical.max_depth = t
                .opt("max_depth", |v| {
                    let n = v.u32()?;
                    if (1..=1_000_000).contains(&n) {
                        Ok(n)
                    } else {
                        Err(v.error(format!(
                            "expected 1 to 1000000 scattering events, found {n}"
                        )))
                    }
                })?
                .unwrap_or(physical.max_depth);
            physical.caustics = t
                .opt("caustics", |v| v.bool())?
                .unwrap_or(physical.caustics);
            t.finish()?;
        }
        let mut materials = BTreeMap::new();
        let mut material_lines = BTreeMap::new();
        if let Some(m) = root.table("material")? {
            for (name, v) in m.entries() {
                let t = v.table()?;
                let color = t.opt("color", |v| v.rgb())?.unwrap_or(d::MATERIAL_COLOR);
                t.finish()?;
                material_lines.insert(name.clone(), doc.line_of(v.span.start));
                materials.insert(name, Material { color });
            }
        }
        root.finish()?;
        Ok(Shader {
            model,
            foam,
            physical,
            materials,
            file: doc.file.clone(),
            material_lines,
        })
    }

    /// Every material must name an object of the scene; objects without one get the
    /// default material.
    pub fn check_materials<'a>(
        &self,
        object_names: impl IntoIterator<Item = &'a str> + Clone,
    ) -> Result<(), InputError> {
        for name in self.materials.keys() {
            if !object_names.clone().into_iter().any(|o| o == name) {
                let known: Vec<_> = object_names.clone().into_iter().collect();
                return Err(InputError {
                    kind: crate::InputErrorKind::Invalid,
                    file: self.file.clone(),
                    line: self.material_lines.get(name).copied(),
                    key: format!("material.{name}"),
                    message: format!(
                        "no object is named \"{name}\" in the scene (objects: {})",
                        known.join(", ")
                    ),
                });
            }
        }
        Ok(())
    }

    pub fn material(&self, object: &str) -> Material {
        self.materials.get(object).cloned().unwrap_or(Material {
            color: d::MATERIAL_COLOR,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spec_example_reads_and_materials_are_checked() {
        let s = Shader::parse(
            include_str!("../../../pipelines/examples/example-shader.toml"),
            "sh.toml",
        )
        .unwrap();
        assert_eq!(s.model, ShaderModel::Kueck2002);
        assert_eq!(s.materials.len(), 2);
        assert!(s.check_materials(["slope", "glass", "rock"]).is_ok());
        let e = s.check_materials(["glass"]).unwrap_err();
        assert_eq!(e.key, "material.slope");
        assert!(e.line.is_some());
    }

    #[test]
    fn interference_keys_read_with_defaults() {
        let s = Shader::parse("format = \"foam.shader/1\"\n", "sh.toml").unwrap();
        assert!(!s.foam.interference);
        assert_eq!(s.foam.film_thickness_nm, d::FILM_THICKNESS_NM);
        let s = Shader::parse(
            "format = \"foam.shader/1\"\n[foam]\ninterference = true\nfilm_thickness_nm = 320.0\n",
            "sh.toml",
        )
        .unwrap();
        assert!(s.foam.interference);
        assert_eq!(s.foam.film_thickness_nm, 320.0);
        let e = Shader::parse(
            "format = \"foam.shader/1\"\n[foam]\nfilm_thickness_nm = -1.0\n",
            "sh.toml",
        )
        .unwrap_err();
        assert!(e.key.contains("film_thickness_nm"), "{e}");
    }

    #[test]
    fn the_liquid_fraction_reads_within_the_wet_limit() {
        let s = Shader::parse("format = \"foam.shader/1\"\n", "sh.toml").unwrap();
        assert_eq!(s.foam.liquid_fraction, d::LIQUID_FRACTION);
        let s = Shader::parse(
            "format = \"foam.shader/1\"\n[foam]\nliquid_fraction = 0.12\n",
            "sh.toml",
        )
        .unwrap();
        assert_eq!(s.foam.liquid_fraction, 0.12);
        for bad in ["0.4", "-0.01", "nan"] {
            let e = Shader::parse(
                &format!("format = \"foam.shader/1\"\n[foam]\nliquid_fraction = {bad}\n"),
                "sh.toml",
            )
            .unwrap_err();
            let text = e.to_string();
            assert_eq!(e.key, "foam.liquid_fraction", "{text}");
            assert!(text.contains("sh.toml"), "{text}");
            if bad != "nan" {
                assert!(text.contains("from 0 to 0.36"), "{text}");
            }
        }
    }
}
