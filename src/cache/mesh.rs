//! Entries of kind [`Kind::Mesh`]: an OBJ object's mesh after `normals::build` (object
//! space), with what the OBJ read gave beside it (its MTL materials, warnings, and the MTL
//! files read or missed, which are checked again on every hit).

use std::path::PathBuf;

use glam::DVec3;

use super::{Config, Key, Kind, Outcome, Slab};
use crate::geometry::Mesh;
use crate::geometry::NormalOptions;
use crate::geometry::obj::MtlMaterial;
use crate::inputs::{InputFile, Inputs};

/// An OBJ object as the scene loader needs it.
pub struct ObjMesh {
    /// The mesh after its normals are built.
    pub mesh: Mesh,
    /// The OBJ read's material slots.
    pub materials: Vec<Option<MtlMaterial>>,
    /// The OBJ read's warnings.
    pub warnings: Vec<String>,
    /// The files read: the OBJ, then each MTL.
    pub inputs: Inputs,
}

/// The JSON part of a mesh entry.
#[derive(serde::Serialize, serde::Deserialize)]
struct Meta {
    /// SHA-256 of the OBJ (the scene's input record; the key holds its BLAKE3).
    obj_sha256: String,
    materials: Vec<Option<MtlMaterial>>,
    warnings: Vec<String>,
    /// The MTL files read (path, SHA-256): a hit reads and hashes them again.
    mtl: Vec<(PathBuf, String)>,
    /// The MTL files named but missing: a hit checks that they still are.
    absent: Vec<PathBuf>,
    vertices: usize,
    triangles: usize,
}

/// BLAKE3 of the file at `path`, hashed in parallel from a memory map; `None` unless it is a
/// regular file that can be read.
///
/// Why BLAKE3 and not the SHA-256 the input records use: it is as collision-resistant and
/// runs on every core (a 233 MB OBJ: 0.21 s to read and SHA-256, far less to BLAKE3); the
/// entry keeps the file's SHA-256 for the record, which equal BLAKE3s vouch for.
pub fn file_digest(path: &std::path::Path) -> Option<[u8; 32]> {
    let file = std::fs::File::open(path).ok()?;
    if !file.metadata().ok()?.is_file() {
        return None;
    }
    // SAFETY: the map is only read, to hash it; a file changed meanwhile gives a digest that
    // the bytes parsed on a miss are checked against (`scene::load`), never a wrong mesh
    let map = unsafe { memmap2::Mmap::map(&file) }.ok()?;
    Some(digest(&map))
}

/// BLAKE3 of bytes (as [`file_digest`] hashes a file).
pub fn digest(bytes: &[u8]) -> [u8; 32] {
    blake3::Hasher::new().update_rayon(bytes).finalize().into()
}

/// The key of the mesh the OBJ at `path` whose bytes have the BLAKE3 `digest` gives with
/// `options`.
///
/// The path is part of it because the result names it (warnings) and resolves `mtllib`
/// against it; the MTL files are not (they are named inside the OBJ): they are checked on
/// every hit instead.
pub fn key(path: &std::path::Path, digest: &[u8; 32], options: &NormalOptions) -> [u8; 32] {
    Key::new(Kind::Mesh)
        .text("obj")
        .text(&path.to_string_lossy())
        .bytes(digest)
        .text(&serde_json::to_string(options).expect("plain fields"))
        .finish()
}

/// The entry's mesh, if there is a valid one whose MTL files are as they were. `Err`: an
/// entry that cannot be used, and why (the caller rebuilds it).
pub fn load(
    config: &Config,
    key: &[u8; 32],
    path: &std::path::Path,
) -> Result<Option<ObjMesh>, String> {
    let Some(m) = super::lookup(config, Kind::Mesh, key)? else {
        return Ok(None);
    };
    let meta: Meta = serde_json::from_slice(&m.json).map_err(|e| format!("its JSON part: {e}"))?;
    let mut inputs = Inputs::default();
    inputs.push(InputFile {
        path: path.to_path_buf(),
        sha256: meta.obj_sha256.clone(),
    });
    for (path, sha) in &meta.mtl {
        match crate::inputs::read(path) {
            Ok((_, file)) if &file.sha256 == sha => inputs.push(file),
            _ => return Err(format!("the MTL {} changed", path.display())),
        }
    }
    if let Some(p) = meta.absent.iter().find(|p| p.exists()) {
        return Err(format!("the MTL {} is there now", p.display()));
    }
    let [p, n, t, ids] = m.sections[..] else {
        return Err(format!("{} sections, not 4", m.sections.len()));
    };
    let (v, tris) = (meta.vertices, meta.triangles);
    let bad = || "a section's length is not the JSON part's count".to_string();
    let mesh = Mesh {
        positions: Slab::<DVec3>::mapped(&m.map, p.0, v)
            .filter(|_| p.1 == v * 24)
            .ok_or_else(bad)?
            .to_vec(),
        normals: Slab::<DVec3>::mapped(&m.map, n.0, v)
            .filter(|_| n.1 == v * 24)
            .ok_or_else(bad)?
            .to_vec(),
        triangles: Slab::<[u32; 3]>::mapped(&m.map, t.0, tris)
            .filter(|_| t.1 == tris * 12)
            .ok_or_else(bad)?
            .to_vec(),
        material_ids: Slab::<u32>::mapped(&m.map, ids.0, tris)
            .filter(|_| ids.1 == tris * 4)
            .ok_or_else(bad)?
            .to_vec(),
    };
    // the checksums vouch for the bytes; this keeps a foreign but well-formed entry from
    // indexing out of bounds later
    let slots = meta.materials.len() as u32;
    if !super::all_below(bytemuck::cast_slice(&mesh.triangles), v)
        || !super::all_below(&mesh.material_ids, slots as usize)
    {
        return Err("an index out of range".into());
    }
    Ok(Some(ObjMesh {
        mesh,
        materials: meta.materials,
        warnings: meta.warnings,
        inputs,
    }))
}

/// A mesh-cache miss: what the entry will hold beside the mesh, which is written once its
/// normals are built ([`Pending::store`]).
pub struct Pending {
    /// The cache.
    pub config: Config,
    /// The entry's key ([`key`]).
    pub key: [u8; 32],
    /// The OBJ read's material slots.
    pub materials: Vec<Option<MtlMaterial>>,
    /// The OBJ read's warnings.
    pub warnings: Vec<String>,
    /// The files read: the OBJ, then each MTL.
    pub inputs: Inputs,
    /// The MTL files the OBJ named that were missing.
    pub absent: Vec<PathBuf>,
    /// Why an entry that was there could not be used, if one was.
    pub rebuilt: Option<String>,
}

impl Pending {
    /// Writes the entry for `mesh` when it is big enough ([`Config::min_triangles`]), and
    /// records what happened.
    pub fn store(self, mesh: &Mesh) {
        let path = self.config.entry_path(Kind::Mesh, &self.key);
        if mesh.triangles.len() < self.config.min_triangles {
            super::record(Kind::Mesh, path, Outcome::Small);
            return;
        }
        let Some(obj) = self.inputs.files().first() else {
            return;
        };
        let meta = Meta {
            obj_sha256: obj.sha256.clone(),
            materials: self.materials,
            warnings: self.warnings,
            // the OBJ is the first input; the others are its MTL files
            mtl: self
                .inputs
                .files()
                .iter()
                .skip(1)
                .map(|f| (f.path.clone(), f.sha256.clone()))
                .collect(),
            absent: self.absent,
            vertices: mesh.positions.len(),
            triangles: mesh.triangles.len(),
        };
        let json = serde_json::to_vec(&meta).expect("plain fields");
        super::store(
            &self.config,
            Kind::Mesh,
            &self.key,
            &json,
            &[
                bytemuck::cast_slice(&mesh.positions),
                bytemuck::cast_slice(&mesh.normals),
                bytemuck::cast_slice(&mesh.triangles),
                bytemuck::cast_slice(&mesh.material_ids),
            ],
            self.rebuilt,
        );
    }
}
