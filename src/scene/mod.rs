//! Scenes: the validated, typed content of a scene file (scene-format.md).
//!
//! [`file`] mirrors the TOML; [`load`] turns it into a [`Scene`], applying every default and
//! rejecting every invalid value with the file, line and field. After loading nothing is
//! validated again.

pub mod bare;
pub mod camera;
pub mod file;
pub mod gltf;
pub mod load;
pub mod overrides;

pub use camera::Camera;
pub use load::SceneError;

use std::path::PathBuf;

use glam::DMat4;

use crate::geometry::{Mesh, NormalOptions, Shape};
use crate::math::Rgb;
use crate::shading::{Light, Material, Model};

/// The rasterizer's shading model (`render.shading`).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum ShadingMode {
    /// One evaluation per triangle.
    Flat,
    /// One evaluation per vertex, colours interpolated.
    Gouraud,
    /// Normals interpolated, one evaluation per fragment.
    Phong,
}

/// How the rasterizer interpolates (`render.interpolation`).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum Interpolation {
    /// 1/w-correct, as GPUs do.
    Perspective,
    /// Linear in screen space: the seed's scanline formula.
    Screen,
}

/// Where flat shading evaluates the model (`render.flat_at`).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum FlatAt {
    /// The triangle's centroid.
    Centroid,
    /// The triangle's first vertex.
    FirstVertex,
}

/// Where `V` points (`render.viewer`).
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum Viewer {
    /// `V` points from the surface point to the eye.
    Local,
    /// `V = (0, 0, 1)` in view space for every point (a viewer at infinity).
    Infinite,
}

/// One of a keyword enum's values by its scene-format word (`"gouraud"`, `"screen"`, ...),
/// or a message naming the `field`, the word given and the words allowed — the same words
/// the scene file and the command line take (both go through `clap::ValueEnum`).
pub fn keyword<T: clap::ValueEnum>(field: &str, word: &str) -> Result<T, String> {
    T::from_str(word, false).map_err(|_| {
        let allowed: Vec<String> = T::value_variants()
            .iter()
            .filter_map(|v| v.to_possible_value())
            .map(|v| format!("{:?}", v.get_name()))
            .collect();
        format!("{field} {word:?}: one of {}", allowed.join(", "))
    })
}

/// The spelling of `render.tone`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
#[allow(missing_docs)]
pub enum ToneKind {
    Clamp,
    Normalize,
    Exposure,
}

/// How the 8-bit image is made from `I` (float outputs hold `I` itself).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "kebab-case", tag = "tone")]
pub enum Tone {
    /// `clamp(I, 0, 1)`.
    Clamp,
    /// `I / max`, `max` the largest channel value in the image (black stays black).
    Normalize,
    /// `clamp(I · exposure, 0, 1)`.
    Exposure {
        /// The factor.
        exposure: f64,
    },
}

/// `[render]`, validated.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct RenderSettings {
    /// Image width, pixels (1..=16384).
    pub width: u32,
    /// Image height, pixels (1..=16384).
    pub height: u32,
    /// The terms evaluated.
    pub model: Model,
    /// The rasterizer's shading model.
    pub shading: ShadingMode,
    /// The rasterizer's interpolation.
    pub interpolation: Interpolation,
    /// Where flat shading evaluates.
    pub flat_at: FlatAt,
    /// Where `V` points.
    pub viewer: Viewer,
    /// 8-bit tone mapping.
    pub tone: Tone,
    /// The colour where nothing is hit.
    pub background: [f64; 3],
    /// Ray casting: `spp × spp` samples per pixel at the cell centres.
    pub spp: u32,
    /// Ray casting: shadow rays towards every light sample.
    pub shadows: bool,
    /// `true`: a surface seen from behind is shaded with `−N`.
    pub two_sided: bool,
}

/// Where an object's triangles come from.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ObjectSource {
    /// A procedural shape.
    Shape(Shape),
    /// An OBJ file (the resolved path).
    File(PathBuf),
    /// A glTF file's mesh primitive.
    Gltf {
        /// The glTF file.
        path: PathBuf,
        /// The index into its `meshes`.
        mesh: usize,
        /// The index into that mesh's `primitives`.
        primitive: usize,
    },
}

/// One `[[object]]`: its triangles in object space, transform and materials.
#[derive(Clone, Debug)]
pub struct Object {
    /// `name`, or the mesh file's stem, or the shape's name.
    pub name: String,
    /// Where the triangles come from.
    pub source: ObjectSource,
    /// The normal settings used to build `mesh`.
    pub normal_options: NormalOptions,
    /// `M = T·R·S`: `world_from_object`.
    pub world_from_object: DMat4,
    /// The final triangles in object space, with their vertex normals.
    pub mesh: Mesh,
    /// The materials `mesh.material_ids` index into (MTL values, then the scene's
    /// overrides field by field, then the format's defaults).
    pub materials: Vec<Material<f64>>,
    /// SHA-256 of what determines `mesh` (its files' bytes or its shape, and its normal
    /// options; see [`crate::cache`]): the frame cache's key is made of these. `None` for a
    /// mesh given in memory, whose frame is never cached.
    pub geometry_key: Option<[u8; 32]>,
}

impl Object {
    /// The mesh in the frame `frame_from_world · world_from_object` (positions by the affine
    /// map, normals by its cofactor matrix, renormalized).
    pub fn mesh_in(&self, frame_from_world: &DMat4) -> Mesh {
        self.mesh
            .transformed(&(*frame_from_world * self.world_from_object))
    }
}

/// A loaded, validated scene.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The file it came from (`None` for the built-in default scene).
    pub path: Option<PathBuf>,
    /// How to name the scene in messages and reports.
    pub display_name: String,
    /// SHA-256 of the scene file's bytes, hex.
    pub content_hash: String,
    /// Every file the load read (the scene file, meshes, `mtllib` targets, glTF buffers),
    /// as the loaders recorded them.
    pub inputs: crate::inputs::Inputs,
    /// `[render]`.
    pub render: RenderSettings,
    /// `[camera]`.
    pub camera: Camera,
    /// `I_a`.
    pub ambient: Rgb<f64>,
    /// The lights, world space.
    pub lights: Vec<Light<f64>>,
    /// The objects in file order (triangle ids count through them in this order).
    pub objects: Vec<Object>,
    /// Non-fatal problems found while loading.
    pub warnings: Vec<String>,
    /// For a scene refshade made (a bare mesh, [`bare`]): its text as a scene file, which
    /// renders the same image.
    pub generated: Option<String>,
    /// The aspect (width / height) the scene's camera was made for, where it states one (a
    /// glTF camera's `aspectRatio`): a frame of another aspect gets a warning.
    pub camera_aspect: Option<f64>,
}

/// The built-in default scene (`refshade render` with no arguments).
pub const DEFAULT_SCENE: &str = include_str!("../../scenes/default.toml");

impl Scene {
    /// Drops every object's triangles and vertices (`objects[i].mesh` becomes empty),
    /// keeping everything else. For a one-shot render whose renderer holds its own copy in
    /// the order it needs (the reference's BVH leaf order): the triangles are then held once.
    pub fn release_meshes(&mut self) {
        drop(self.take_meshes());
    }

    /// Takes every object's mesh out of the scene (each object's becomes empty, as
    /// [`Scene::release_meshes`] leaves it), in object order.
    pub fn take_meshes(&mut self) -> Vec<Mesh> {
        self.objects
            .iter_mut()
            .map(|o| std::mem::take(&mut o.mesh))
            .collect()
    }

    /// The scene a path names, by its extension: a glTF file (`.gltf`, `.glb`, seen
    /// through `camera`: [`gltf`]), a bare OBJ mesh ([`bare`]), else a scene file.
    pub fn open(path: &std::path::Path, camera: &gltf::CameraChoice) -> Result<Scene, SceneError> {
        Scene::open_with(Some(path), camera, &[])
    }

    /// [`Scene::open`] (no path: the built-in default scene) with `--set` overrides made to
    /// the scene's text before it is loaded ([`overrides`]); the changed text is the scene's
    /// [`Scene::generated`] text.
    pub fn open_with(
        path: Option<&std::path::Path>,
        camera: &gltf::CameraChoice,
        overrides: &[overrides::Override],
    ) -> Result<Scene, SceneError> {
        match path {
            Some(p) if gltf::is_gltf(p) => Scene::from_gltf_with(p, camera, overrides),
            Some(p) if bare::is_bare_mesh(p) => Scene::from_bare_mesh_with(p, overrides),
            Some(p) => Scene::load_with(p, overrides),
            None if overrides.is_empty() => Ok(Scene::default_scene()),
            None => {
                let name = load::name_with_overrides("<built-in default scene>", overrides);
                let text =
                    overrides::apply(DEFAULT_SCENE, overrides).map_err(|message| SceneError {
                        file: name.clone(),
                        line: None,
                        field: None,
                        message,
                    })?;
                let mut scene = Scene::parse(&text, &name, std::path::Path::new("."))?;
                scene.generated = Some(text);
                Ok(scene)
            }
        }
    }

    /// Total number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.objects.iter().map(|o| o.mesh.triangle_count()).sum()
    }

    /// Every material of every object, in order (for the shading plan).
    pub fn all_materials(&self) -> Vec<Material<f64>> {
        self.objects
            .iter()
            .flat_map(|o| o.materials.iter().copied())
            .collect()
    }

    /// The shading plan of this scene (which terms are evaluated, and why).
    pub fn plan(&self) -> crate::shading::Plan {
        crate::shading::Plan::new(
            self.render.model,
            &self.all_materials(),
            self.ambient,
            &self.lights,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keyword_takes_the_format_words_and_names_the_field_otherwise() {
        assert_eq!(
            keyword::<ShadingMode>("shading", "gouraud"),
            Ok(ShadingMode::Gouraud)
        );
        assert_eq!(
            keyword::<FlatAt>("flat_at", "first-vertex"),
            Ok(FlatAt::FirstVertex)
        );
        assert_eq!(
            keyword::<Interpolation>("interpolation", "linear"),
            Err(r#"interpolation "linear": one of "perspective", "screen""#.to_string())
        );
        // Case matters, as in the scene file.
        assert!(keyword::<ShadingMode>("shading", "Phong").is_err());
    }
}
