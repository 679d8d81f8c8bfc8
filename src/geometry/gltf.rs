//! glTF 2.0 in: the document (`.gltf` JSON or `.glb`), its buffers (the GLB chunk, `data:`
//! URIs, files beside it), accessors decoded, primitives as triangles and the node
//! hierarchy's world matrices. Every error names the file and the JSON pointer of what is
//! wrong (`/meshes/0/primitives/1/indices: accessor 7 is out of range`).
//!
//! The `gltf` crate parses and validates the document model; the bytes are read here, so
//! that every component type (`KHR_mesh_quantization`'s normalized and plain integers),
//! strides and sparse accessors decode by the specification (§3.6, §3.11) and a bad offset
//! is an error, never a panic.

use std::path::{Path, PathBuf};

use base64::Engine as _;
use glam::{DMat4, DQuat, DVec3};
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Mode;

/// The extensions refshade reads (a file that requires another is refused).
pub const SUPPORTED_EXTENSIONS: &[&str] = &[
    "KHR_lights_punctual",
    "KHR_materials_emissive_strength",
    "KHR_materials_ior",
    "KHR_materials_specular",
    "KHR_materials_unlit",
    "KHR_mesh_quantization",
];

/// A glTF file that cannot be read: the file, the JSON pointer (or the line of a JSON syntax
/// error) and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{}: {}{message}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default(),
        if pointer.is_empty() { String::new() } else { format!("{pointer}: ") })]
pub struct GltfError {
    /// The glTF file.
    pub path: PathBuf,
    /// The JSON pointer (RFC 6901) of the offending value, or empty.
    pub pointer: String,
    /// The line of a JSON syntax error.
    pub line: Option<usize>,
    /// What is wrong.
    pub message: String,
}

type R<T> = Result<T, GltfError>;

/// A read glTF file: the validated document and its buffers' bytes.
pub struct Document {
    /// The file.
    pub path: PathBuf,
    /// The document model.
    pub gltf: gltf::Document,
    buffers: Vec<Vec<u8>>,
    /// SHA-256 of the file's bytes, lower-case hex (the scene's `content_hash`; computed
    /// here because the bytes are in hand only while the file is read).
    pub sha256: String,
    /// Non-fatal problems (extensions used but not read, primitives skipped, …).
    pub warnings: Vec<String>,
    /// The files read: the glTF file, then each external buffer.
    pub inputs: crate::inputs::Inputs,
}

/// One primitive's triangles in the mesh's space.
#[derive(Clone, Debug, PartialEq)]
pub struct Primitive {
    /// `POSITION`.
    pub positions: Vec<DVec3>,
    /// `NORMAL`, where given (indexed like `positions`).
    pub normals: Option<Vec<DVec3>>,
    /// Triangles in the specification's order (§3.7.2.1): lists as given, strips
    /// `(i, i+1+i%2, i+2−i%2)`, fans `(i+1, i+2, 0)`.
    pub triangles: Vec<[u32; 3]>,
}

/// A node of the scene with its world matrix (`parent · local`, in f64).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placed {
    /// The node's index.
    pub node: usize,
    /// `world_from_node`.
    pub world: DMat4,
}

impl Document {
    /// Reads and validates `path` and every buffer it uses.
    pub fn open(path: &Path) -> R<Document> {
        let err = |pointer: &str, message: String| GltfError {
            path: path.to_path_buf(),
            pointer: pointer.to_string(),
            line: None,
            message,
        };
        let (bytes, read) = crate::inputs::read(path)
            .map_err(|e| err("", format!("cannot read the glTF file: {e}")))?;
        let parsed = gltf::Gltf::from_slice_without_validation(&bytes).map_err(|e| match e {
            gltf::Error::Deserialize(j) => GltfError {
                line: Some(j.line()),
                ..err("", format!("not glTF JSON: {j}"))
            },
            e => err("", format!("not a glTF file: {e}")),
        })?;
        let sha256 = read.sha256.clone();
        let mut inputs = crate::inputs::Inputs::default();
        inputs.push(read);
        let gltf::Gltf { document, blob } = parsed;
        let mut warnings = Vec::new();
        validate(&document, path)?;
        extensions(&document, path, &mut warnings)?;
        let dir = path.parent().unwrap_or(Path::new(""));
        let buffers = document
            .buffers()
            .map(|b| buffer(&b, blob.as_deref(), dir, path, &mut inputs))
            .collect::<R<Vec<_>>>()?;
        Ok(Document {
            path: path.to_path_buf(),
            gltf: document,
            buffers,
            sha256,
            warnings,
            inputs,
        })
    }

    fn err(&self, pointer: impl Into<String>, message: impl Into<String>) -> GltfError {
        GltfError {
            path: self.path.clone(),
            pointer: pointer.into(),
            line: None,
            message: message.into(),
        }
    }

    /// The bytes of a buffer view (checked against its buffer).
    fn view_bytes(&self, view: &gltf::buffer::View) -> R<&[u8]> {
        let buf = &self.buffers[view.buffer().index()];
        let (o, l) = (view.offset(), view.length());
        o.checked_add(l)
            .and_then(|end| buf.get(o..end))
            .ok_or_else(|| {
                self.err(
                    format!("/bufferViews/{}", view.index()),
                    format!(
                        "bytes {o}..{} lie outside buffer {} ({} bytes)",
                        o.saturating_add(l),
                        view.buffer().index(),
                        buf.len()
                    ),
                )
            })
    }

    /// An accessor's elements as f64, `multiplicity` components each, row after row:
    /// floats as stored, integers as their value, normalized integers mapped to [0, 1]
    /// (`c / (2ⁿ − 1)`) or [−1, 1] (`max(c / (2ⁿ⁻¹ − 1), −1)`) (§3.11); sparse
    /// substitutions applied; no buffer view: zeros.
    pub fn read(&self, a: &gltf::Accessor) -> R<Vec<f64>> {
        let ptr = format!("/accessors/{}", a.index());
        let n = a.dimensions().multiplicity();
        let (ct, norm) = (a.data_type(), a.normalized());
        let elem = n * ct.size();
        let count = a.count();
        let mut out = vec![0.0; count * n];
        if let Some(view) = a.view() {
            let bytes = self.view_bytes(&view)?;
            let stride = view.stride().unwrap_or(elem);
            let start = a.offset();
            read_elements(bytes, start, stride, n, ct, norm, &mut out)
                .map_err(|need| self.span_error(&ptr, count, elem, stride, start, need, &view))?;
        }
        if let Some(sp) = a.sparse() {
            let k = sp.count();
            let ip = format!("{ptr}/sparse/indices");
            let it = match sp.indices().index_type() {
                gltf::accessor::sparse::IndexType::U8 => DataType::U8,
                gltf::accessor::sparse::IndexType::U16 => DataType::U16,
                gltf::accessor::sparse::IndexType::U32 => DataType::U32,
            };
            let iv = sp.indices().view();
            let mut idx = vec![0.0; k];
            read_elements(
                self.view_bytes(&iv)?,
                sp.indices().offset(),
                it.size(),
                1,
                it,
                false,
                &mut idx,
            )
            .map_err(|need| {
                self.span_error(
                    &ip,
                    k,
                    it.size(),
                    it.size(),
                    sp.indices().offset(),
                    need,
                    &iv,
                )
            })?;
            let vp = format!("{ptr}/sparse/values");
            let vv = sp.values().view();
            let mut vals = vec![0.0; k * n];
            read_elements(
                self.view_bytes(&vv)?,
                sp.values().offset(),
                elem,
                n,
                ct,
                norm,
                &mut vals,
            )
            .map_err(|need| self.span_error(&vp, k, elem, elem, sp.values().offset(), need, &vv))?;
            for (j, &i) in idx.iter().enumerate() {
                let i = i as usize;
                if i >= count {
                    return Err(self.err(
                        ip,
                        format!("element {j} is {i}, not below the count {count}"),
                    ));
                }
                out[i * n..(i + 1) * n].copy_from_slice(&vals[j * n..(j + 1) * n]);
            }
        }
        Ok(out)
    }

    #[allow(clippy::too_many_arguments)]
    fn span_error(
        &self,
        ptr: &str,
        count: usize,
        elem: usize,
        stride: usize,
        start: usize,
        need: usize,
        view: &gltf::buffer::View,
    ) -> GltfError {
        self.err(
            ptr,
            format!(
                "{count} elements of {elem} bytes every {stride} from byte {start} need {need} \
                 bytes; bufferView {} has {}",
                view.index(),
                view.length()
            ),
        )
    }

    /// An accessor read as `DVec3`s (it must be a VEC3).
    fn read_vec3(&self, a: &gltf::Accessor, ptr: &str) -> R<Vec<DVec3>> {
        if a.dimensions() != Dimensions::Vec3 {
            return Err(self.err(ptr, format!("accessor {} must be a VEC3", a.index())));
        }
        let v = self.read(a)?;
        Ok(v.chunks_exact(3)
            .map(|c| DVec3::new(c[0], c[1], c[2]))
            .collect())
    }

    /// Primitive `p` of mesh `m` as triangles, or `None` (with a warning) for points, lines
    /// and a primitive without positions.
    pub fn primitive(
        &self,
        m: usize,
        p: usize,
        warnings: &mut Vec<String>,
    ) -> R<Option<Primitive>> {
        let ptr = format!("/meshes/{m}/primitives/{p}");
        let mesh = self.gltf.meshes().nth(m).expect("validated index");
        let prim = mesh.primitives().nth(p).expect("validated index");
        let mode = prim.mode();
        if !matches!(
            mode,
            Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
        ) {
            warnings.push(format!(
                "{}: {ptr}: mode {mode:?} is not triangles; skipped",
                self.path.display()
            ));
            return Ok(None);
        }
        let Some(pa) = prim.get(&gltf::Semantic::Positions) else {
            warnings.push(format!(
                "{}: {ptr}: no POSITION; skipped",
                self.path.display()
            ));
            return Ok(None);
        };
        let positions = self.read_vec3(&pa, &format!("{ptr}/attributes/POSITION"))?;
        let normals = match prim.get(&gltf::Semantic::Normals) {
            Some(na) => {
                let np = format!("{ptr}/attributes/NORMAL");
                let n = self.read_vec3(&na, &np)?;
                if n.len() != positions.len() {
                    return Err(self.err(
                        np,
                        format!("{} normals for {} positions", n.len(), positions.len()),
                    ));
                }
                Some(n)
            }
            None => None,
        };
        let indices: Vec<u32> = match prim.indices() {
            Some(ia) => {
                let ip = format!("{ptr}/indices");
                let ok = ia.dimensions() == Dimensions::Scalar
                    && matches!(ia.data_type(), DataType::U8 | DataType::U16 | DataType::U32)
                    && !ia.normalized();
                if !ok {
                    return Err(self.err(
                        ip,
                        format!("accessor {} must be SCALAR unsigned integers", ia.index()),
                    ));
                }
                let v = self.read(&ia)?;
                if let Some((k, &i)) = v
                    .iter()
                    .enumerate()
                    .find(|(_, i)| **i as usize >= positions.len())
                {
                    return Err(self.err(
                        ip,
                        format!(
                            "element {k} is vertex {i}; the primitive has {} vertices",
                            positions.len()
                        ),
                    ));
                }
                v.into_iter().map(|i| i as u32).collect()
            }
            None => (0..positions.len() as u32).collect(),
        };
        let (triangles, left) = triangles(mode, &indices);
        if left > 0 {
            warnings.push(format!(
                "{}: {ptr}: {left} index(es) after the last whole triangle ignored",
                self.path.display()
            ));
        }
        Ok(Some(Primitive {
            positions,
            normals,
            triangles,
        }))
    }

    /// The nodes of the scene (`scene`, else `scenes[0]`, else every node that is no
    /// node's child), depth-first, a node before its children, children in order; each
    /// with `world = parent · local` (TRS as `T·R·S`, the quaternion normalized, in f64).
    pub fn placed_nodes(&self) -> R<Vec<Placed>> {
        let roots: Vec<usize> = match self
            .gltf
            .default_scene()
            .or_else(|| self.gltf.scenes().next())
        {
            Some(s) => s.nodes().map(|n| n.index()).collect(),
            None => {
                let mut child = vec![false; self.gltf.nodes().len()];
                for n in self.gltf.nodes() {
                    for c in n.children() {
                        child[c.index()] = true;
                    }
                }
                (0..child.len()).filter(|&i| !child[i]).collect()
            }
        };
        let nodes: Vec<gltf::Node> = self.gltf.nodes().collect();
        let mut out = Vec::new();
        // (node, parent's world, depth): an explicit stack, so a deep chain cannot overflow
        let mut stack: Vec<(usize, DMat4, usize)> = roots
            .iter()
            .rev()
            .map(|&r| (r, DMat4::IDENTITY, 0))
            .collect();
        while let Some((i, parent, depth)) = stack.pop() {
            if depth > nodes.len() {
                return Err(self.err(
                    format!("/nodes/{i}/children"),
                    "the node hierarchy has a cycle (a node is its own ancestor)",
                ));
            }
            let world = parent * local_matrix(nodes[i].transform());
            out.push(Placed { node: i, world });
            for c in nodes[i].children().collect::<Vec<_>>().iter().rev() {
                stack.push((c.index(), world, depth + 1));
            }
        }
        Ok(out)
    }
}

/// `world_from_parent`'s factor for a node: its matrix, or `T·R·S` (quaternion normalized).
pub fn local_matrix(t: gltf::scene::Transform) -> DMat4 {
    match t {
        gltf::scene::Transform::Matrix { matrix } => {
            DMat4::from_cols_array_2d(&matrix.map(|c| c.map(f64::from)))
        }
        gltf::scene::Transform::Decomposed {
            translation,
            rotation,
            scale,
        } => {
            let [x, y, z, w] = rotation.map(f64::from);
            let q = DQuat::from_xyzw(x, y, z, w);
            let q = if q.length_squared() > 0.0 {
                q.normalize()
            } else {
                DQuat::IDENTITY
            };
            DMat4::from_scale_rotation_translation(
                DVec3::from(scale.map(f64::from)),
                q,
                DVec3::from(translation.map(f64::from)),
            )
        }
    }
}

/// Triangles from a primitive's vertex list (§3.7.2.1), and how many indices were left
/// after the last whole triangle of a list.
pub fn triangles(mode: Mode, ix: &[u32]) -> (Vec<[u32; 3]>, usize) {
    match mode {
        Mode::TriangleStrip => {
            let t = (0..ix.len().saturating_sub(2))
                .map(|i| [ix[i], ix[i + 1 + i % 2], ix[i + 2 - i % 2]])
                .collect();
            (t, 0)
        }
        Mode::TriangleFan => {
            let t = (0..ix.len().saturating_sub(2))
                .map(|i| [ix[i + 1], ix[i + 2], ix[0]])
                .collect();
            (t, 0)
        }
        _ => (
            ix.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
            ix.len() % 3,
        ),
    }
}

/// Decodes `out.len() / n` elements of `n` components of type `ct`, the first at `start`,
/// one every `stride` bytes. `Err(bytes needed)` where `bytes` is too short.
fn read_elements(
    bytes: &[u8],
    start: usize,
    stride: usize,
    n: usize,
    ct: DataType,
    normalized: bool,
    out: &mut [f64],
) -> Result<(), usize> {
    let count = out.len() / n.max(1);
    if count == 0 {
        return Ok(());
    }
    let need = start + stride * (count - 1) + n * ct.size();
    if need > bytes.len() {
        return Err(need);
    }
    let cs = ct.size();
    for (i, e) in out.chunks_exact_mut(n).enumerate() {
        let at = start + i * stride;
        for (c, x) in e.iter_mut().enumerate() {
            *x = component(&bytes[at + c * cs..at + (c + 1) * cs], ct, normalized);
        }
    }
    Ok(())
}

/// One little-endian component, normalized by §3.11 where asked.
fn component(b: &[u8], ct: DataType, normalized: bool) -> f64 {
    match ct {
        DataType::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        DataType::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        DataType::I8 => {
            let v = b[0] as i8 as f64;
            if normalized { (v / 127.0).max(-1.0) } else { v }
        }
        DataType::U8 => {
            let v = b[0] as f64;
            if normalized { v / 255.0 } else { v }
        }
        DataType::I16 => {
            let v = i16::from_le_bytes([b[0], b[1]]) as f64;
            if normalized {
                (v / 32767.0).max(-1.0)
            } else {
                v
            }
        }
        DataType::U16 => {
            let v = u16::from_le_bytes([b[0], b[1]]) as f64;
            if normalized { v / 65535.0 } else { v }
        }
    }
}

/// The document model's own checks (references in range, required fields, enums), the
/// first failure reported with its JSON pointer. `extensionsRequired` is checked by
/// [`extensions`] against refshade's list, not the crate's.
fn validate(doc: &gltf::Document, path: &Path) -> R<()> {
    use gltf::json::validation::Validate;
    let root = doc.as_json();
    let mut errors = Vec::new();
    root.validate(root, gltf::json::Path::new, &mut |p, e| {
        errors.push((p().as_str().to_string(), e));
    });
    let Some((p, e)) = errors
        .into_iter()
        .find(|(p, _)| !p.starts_with("extensionsRequired"))
    else {
        return Ok(());
    };
    let pointer = json_pointer(&p);
    use gltf::json::validation::Error as E;
    let what = match e {
        E::IndexOutOfBounds => {
            let value = pointer_value(root, &pointer);
            match pointer_array(&pointer) {
                Some(array) => format!("{value} is out of range (the file's `{array}`)"),
                None => format!("{value} is out of range"),
            }
        }
        E::Invalid => "an invalid value".to_string(),
        E::Missing => "missing, and required".to_string(),
        E::Unsupported => "not supported".to_string(),
        E::Oversize => "larger than the format allows".to_string(),
    };
    Err(GltfError {
        path: path.to_path_buf(),
        pointer,
        line: None,
        message: what,
    })
}

/// `meshes[0].primitives[1].indices` → `/meshes/0/primitives/1/indices`.
pub fn json_pointer(path: &str) -> String {
    let path = path.split(" = ").next().unwrap_or(path);
    let mut out = String::new();
    for part in path.split('.') {
        let mut s = part.split('[');
        out.push('/');
        out.push_str(s.next().unwrap_or(""));
        for i in s {
            out.push('/');
            out.push_str(i.trim_end_matches(']').trim_matches('"'));
        }
    }
    out
}

/// The value a pointer names, as JSON text (or `?`).
fn pointer_value(root: &gltf::json::Root, pointer: &str) -> String {
    serde_json::to_value(root)
        .ok()
        .and_then(|v| v.pointer(pointer).map(|x| x.to_string()))
        .unwrap_or_else(|| "?".into())
}

/// The top-level array an index field refers into.
fn pointer_array(pointer: &str) -> Option<&'static str> {
    let segs: Vec<&str> = pointer.split('/').collect();
    let last = segs.iter().rev().find(|s| s.parse::<usize>().is_err())?;
    Some(match *last {
        "indices" | "attributes" | "inverseBindMatrices" | "input" | "output" => "accessors",
        "bufferView" => "bufferViews",
        "buffer" => "buffers",
        "material" => "materials",
        "mesh" => "meshes",
        "camera" => "cameras",
        "skin" => "skins",
        "children" | "nodes" | "node" | "joints" | "skeleton" => "nodes",
        "scene" => "scenes",
        "source" => "images",
        "sampler" => "samplers",
        "index" => "textures",
        "light" => "KHR_lights_punctual lights",
        _ if segs.contains(&"attributes") => "accessors",
        _ => return None,
    })
}

/// `extensionsRequired` outside [`SUPPORTED_EXTENSIONS`] is an error naming them; other
/// used extensions refshade does not read are a warning.
fn extensions(doc: &gltf::Document, path: &Path, warnings: &mut Vec<String>) -> R<()> {
    let json = doc.as_json();
    let unread = |v: &[String]| -> Vec<String> {
        v.iter()
            .filter(|e| !SUPPORTED_EXTENSIONS.contains(&e.as_str()))
            .cloned()
            .collect()
    };
    let missing = unread(&json.extensions_required);
    if !missing.is_empty() {
        return Err(GltfError {
            path: path.to_path_buf(),
            pointer: "/extensionsRequired".into(),
            line: None,
            message: format!(
                "requires {}, which refshade does not read (it reads {})",
                missing.join(", "),
                SUPPORTED_EXTENSIONS.join(", ")
            ),
        });
    }
    let ignored = unread(&json.extensions_used);
    if !ignored.is_empty() {
        warnings.push(format!(
            "{}: extensions ignored (not read by refshade): {}",
            path.display(),
            ignored.join(", ")
        ));
    }
    Ok(())
}

/// A buffer's bytes: the GLB chunk, a `data:` URI or a file beside the glTF (percent-
/// decoded), at least `byteLength` long.
fn buffer(
    b: &gltf::Buffer,
    blob: Option<&[u8]>,
    dir: &Path,
    path: &Path,
    inputs: &mut crate::inputs::Inputs,
) -> R<Vec<u8>> {
    let ptr = format!("/buffers/{}", b.index());
    let err = |p: String, message: String| GltfError {
        path: path.to_path_buf(),
        pointer: p,
        line: None,
        message,
    };
    let data = match b.source() {
        gltf::buffer::Source::Bin => match blob {
            Some(d) if b.index() == 0 => d.to_vec(),
            _ => {
                return Err(err(
                    ptr,
                    "no uri, and not the first buffer of a .glb with a BIN chunk".into(),
                ));
            }
        },
        gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
            let payload = uri.split_once(";base64,").map(|(_, p)| p).ok_or_else(|| {
                err(
                    format!("{ptr}/uri"),
                    "a data: URI that is not base64".into(),
                )
            })?;
            base64::engine::general_purpose::STANDARD
                .decode(payload)
                .map_err(|e| err(format!("{ptr}/uri"), format!("bad base64: {e}")))?
        }
        gltf::buffer::Source::Uri(uri) => {
            let file = dir.join(percent_decode(uri));
            let (bytes, read) = crate::inputs::read(&file).map_err(|e| {
                err(
                    format!("{ptr}/uri"),
                    format!("cannot read {}: {e}", file.display()),
                )
            })?;
            inputs.push(read);
            bytes
        }
    };
    if data.len() < b.length() {
        return Err(err(
            format!("{ptr}/byteLength"),
            format!("{} bytes, but the data has {}", b.length(), data.len()),
        ));
    }
    Ok(data)
}

/// `%XX` escapes of a relative URI decoded (glTF URIs are RFC 3986).
fn percent_decode(uri: &str) -> String {
    let b = uri.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = |c: u8| (c as char).to_digit(16);
        if b[i] == b'%'
            && i + 2 < b.len()
            && let (Some(h), Some(l)) = (hex(b[i + 1]), hex(b[i + 2]))
        {
            out.push((h * 16 + l) as u8);
            i += 3;
            continue;
        }
        out.push(b[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strips_and_fans_follow_the_specification() {
        let ix = [0, 1, 2, 3, 4];
        assert_eq!(
            triangles(Mode::TriangleStrip, &ix).0,
            vec![[0, 1, 2], [1, 3, 2], [2, 3, 4]]
        );
        assert_eq!(
            triangles(Mode::TriangleFan, &ix).0,
            vec![[1, 2, 0], [2, 3, 0], [3, 4, 0]]
        );
        assert_eq!(triangles(Mode::Triangles, &ix), (vec![[0, 1, 2]], 2));
    }

    /// §3.11's table: the extremes of each normalized type, and −128 clamped to −1.
    #[test]
    fn normalized_integers_map_as_the_specification_says() {
        assert_eq!(component(&[255], DataType::U8, true), 1.0);
        assert_eq!(component(&[0x80], DataType::I8, true), -1.0);
        assert_eq!(component(&[0x81], DataType::I8, true), -1.0);
        assert_eq!(component(&[127], DataType::I8, true), 1.0);
        assert_eq!(component(&[0xff, 0x7f], DataType::I16, true), 1.0);
        assert_eq!(component(&[0x00, 0x80], DataType::I16, true), -1.0);
        assert_eq!(component(&[0xff, 0xff], DataType::U16, true), 1.0);
        assert_eq!(component(&[0xff, 0xff], DataType::U16, false), 65535.0);
        assert_eq!(component(&[0xfe], DataType::I8, false), -2.0);
    }

    #[test]
    fn pointers_from_the_crates_paths() {
        assert_eq!(
            json_pointer("meshes[0].primitives[1].indices"),
            "/meshes/0/primitives/1/indices"
        );
        assert_eq!(
            json_pointer("meshes[2].primitives[0].attributes[\"POSITION\"]"),
            "/meshes/2/primitives/0/attributes/POSITION"
        );
        assert_eq!(
            pointer_array("/meshes/0/primitives/1/indices"),
            Some("accessors")
        );
        assert_eq!(pointer_array("/nodes/3/children/0"), Some("nodes"));
    }

    #[test]
    fn percent_escapes_decode() {
        assert_eq!(percent_decode("a%20b.bin"), "a b.bin");
        assert_eq!(percent_decode("100%"), "100%");
    }
}
