//! The scene file's exact shape and spelling (scene-format.md, version 1), as serde structs.
//!
//! Every field is optional here and wrapped in [`Spanned`] so that validation, which happens
//! in [`super::load`], can name the line of any value it rejects. Unknown fields are refused
//! by serde (`deny_unknown_fields`), with their name and line.

use serde::Deserialize;
use toml::Spanned;

use crate::geometry::{NormalSource, Weighting};
use crate::shading::Model;

use super::{FlatAt, Interpolation, ShadingMode, ToneKind, Viewer};

/// An optional field with its location.
pub type S<T> = Option<Spanned<T>>;

/// The whole file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// `[render]`.
    pub render: S<RenderFile>,
    /// `[camera]`.
    pub camera: S<CameraFile>,
    /// `[ambient]`.
    pub ambient: S<AmbientFile>,
    /// `[[light]]`.
    #[serde(default)]
    pub light: Vec<Spanned<LightFile>>,
    /// `[[object]]`.
    #[serde(default)]
    pub object: Vec<Spanned<ObjectFile>>,
}

/// `[render]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct RenderFile {
    pub width: S<u32>,
    pub height: S<u32>,
    pub model: S<Model>,
    pub shading: S<ShadingMode>,
    pub interpolation: S<Interpolation>,
    pub flat_at: S<FlatAt>,
    pub viewer: S<Viewer>,
    pub tone: S<ToneKind>,
    pub exposure: S<f64>,
    pub background: S<[f64; 3]>,
    pub spp: S<u32>,
    pub shadows: S<bool>,
    pub two_sided: S<bool>,
}

/// `[camera]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct CameraFile {
    pub eye: S<[f64; 3]>,
    pub target: S<[f64; 3]>,
    pub up: S<[f64; 3]>,
    pub fov_y_deg: S<f64>,
    pub near: S<f64>,
    pub far: S<f64>,
}

/// `[ambient]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct AmbientFile {
    pub intensity: S<[f64; 3]>,
}

/// The `kind` of a `[[light]]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[allow(missing_docs)]
pub enum LightKind {
    Point,
    Directional,
    Spot,
    Area,
}

/// `[[light]]`: one flat table for all kinds; which fields a kind takes is checked at load
/// (a field that does not apply to the kind is an error, not silently ignored).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct LightFile {
    pub kind: S<LightKind>,
    pub position: S<[f64; 3]>,
    pub direction: S<[f64; 3]>,
    pub intensity: S<[f64; 3]>,
    pub attenuation: S<[f64; 3]>,
    pub cutoff_deg: S<f64>,
    pub exponent: S<f64>,
    pub u: S<[f64; 3]>,
    pub v: S<[f64; 3]>,
    pub samples: S<[u32; 2]>,
}

/// The `shape` of a procedural `[[object]]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
#[allow(missing_docs)]
pub enum ShapeKind {
    Icosphere,
    UvSphere,
    Torus,
    Plane,
    Cube,
    Cylinder,
}

/// `[[object]]`. `mesh` or `shape`, and the shape's own parameters (an addition to the
/// format: `subdivisions`, `segments`, `rings`, `radius`, `major_radius`, `minor_radius`,
/// `size`, `height`), plus an optional `name`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct ObjectFile {
    pub name: S<String>,
    pub mesh: S<String>,
    /// Added to the format: with a glTF `mesh`, the node (and its descendants) to take.
    pub node: S<String>,
    /// Added to the format: with a glTF `mesh`, the mesh (index into `meshes`) to take.
    pub mesh_index: S<u32>,
    pub shape: S<ShapeKind>,
    pub subdivisions: S<u32>,
    pub segments: S<u32>,
    pub rings: S<u32>,
    pub radius: S<f64>,
    pub major_radius: S<f64>,
    pub minor_radius: S<f64>,
    pub size: S<f64>,
    pub height: S<f64>,
    pub normals: S<NormalSource>,
    pub weighting: S<Weighting>,
    pub crease_deg: S<f64>,
    pub weld: S<bool>,
    pub transform: S<TransformFile>,
    pub material: S<MaterialFile>,
}

/// `[object.transform]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct TransformFile {
    /// Added to the format: the whole affine `M` as four rows (`M·p`, `p` a column), the
    /// last `[0, 0, 0, 1]`; instead of `scale`/`rotate_deg`/`translate` (a glTF node's
    /// matrix, which Euler angles would round).
    pub matrix: S<[[f64; 4]; 4]>,
    pub scale: S<[f64; 3]>,
    pub rotate_deg: S<[f64; 3]>,
    pub translate: S<[f64; 3]>,
}

/// `[object.material]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(missing_docs)]
pub struct MaterialFile {
    pub ke: S<[f64; 3]>,
    pub ka: S<[f64; 3]>,
    pub kd: S<[f64; 3]>,
    pub ks: S<[f64; 3]>,
    pub n: S<f64>,
}
