//! Triangle meshes: procedural shapes, OBJ and PLY files, vertex normals, transforms.

pub mod gltf;
pub mod mesh;
pub mod normals;
pub mod obj;
pub mod ply;
pub mod shapes;

/// A mesh file read by its extension: PLY (`.ply`), else OBJ.
pub fn load_mesh_file(path: &std::path::Path) -> Result<obj::ObjData, obj::ObjError> {
    if ply::is_ply(path) {
        ply::load(path)
    } else {
        obj::load(path)
    }
}

/// A mesh file's bytes read by its path's extension (as [`load_mesh_file`]).
pub fn parse_mesh_file(
    bytes: &[u8],
    path: &std::path::Path,
) -> Result<obj::ObjData, obj::ObjError> {
    if ply::is_ply(path) {
        ply::parse(bytes, path)
    } else {
        obj::parse(bytes, path)
    }
}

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
