//! Triangle meshes: procedural shapes, OBJ files, vertex normals, transforms.

pub mod gltf;
pub mod mesh;
pub mod normals;
pub mod obj;
pub mod shapes;

pub use mesh::{Mesh, cofactor, model_matrix, transform_normal};
pub use normals::{NormalOptions, NormalSource, Weighting};
pub use shapes::Shape;

use glam::DVec3;

/// A mesh as read or generated, before the vertex normals are decided.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SourceMesh {
    /// Vertex positions (object space).
    pub positions: Vec<DVec3>,
    /// The source's own normals (OBJ `vn`, or a shape's exact normals), if any.
    pub normals: Option<Vec<DVec3>>,
    /// Triangles (fan-split polygons) as indices into `positions`, in face order.
    pub triangles: Vec<[u32; 3]>,
    /// The same triangles as indices into `normals` (OBJ faces index positions and normals
    /// separately); `None`: `normals` is indexed like `positions`.
    pub normal_triangles: Option<Vec<[u32; 3]>>,
    /// Per triangle, an index into the object's material list.
    pub material_ids: Vec<u32>,
}
