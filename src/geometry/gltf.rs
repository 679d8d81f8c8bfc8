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
    "EXT_mesh_gpu_instancing",
    "KHR_lights_punctual",
    "KHR_materials_emissive_strength",
    "KHR_materials_ior",
    "KHR_materials_specular",
    "KHR_materials_unlit",
    "KHR_mesh_quantization",
];

/// Extensions that change the geometry and that refshade does not decode: refused by name
/// even when only used (not required), since drawing the file without them would be a
/// wrong image, not a degraded one.
pub const GEOMETRY_EXTENSIONS: &[(&str, &str)] = &[
    ("KHR_draco_mesh_compression", "Draco-compressed geometry"),
    (
        "EXT_meshopt_compression",
        "meshoptimizer-compressed buffers",
    ),
    (
        "KHR_meshopt_compression",
        "meshoptimizer-compressed buffers",
    ),
    (
        "KHR_mesh_quantization_extended",
        "extended quantized attributes",
    ),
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

/// The most elements an accessor without a bufferView (all zeros, §3.6.2.1, perhaps with
/// sparse substitutions) may have: such a count is bounded by nothing in the file, so by
/// this (2²⁴, 400 MB as f64 VEC3; a mesh needing more stores its data).
pub const MAX_ZERO_FILLED: usize = 1 << 24;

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
        let parsed = match gltf::Gltf::from_slice_without_validation(&bytes) {
            Ok(p) => p,
            Err(gltf::Error::Deserialize(j)) => {
                with_optional_fields(&bytes).ok_or_else(|| GltfError {
                    line: Some(j.line()),
                    ..err("", format!("not glTF JSON: {j}"))
                })?
            }
            Err(e) => return Err(err("", format!("not a glTF file: {e}"))),
        };
        let sha256 = read.sha256.clone();
        let mut inputs = crate::inputs::Inputs::default();
        inputs.push(read);
        let gltf::Gltf { document, blob } = parsed;
        let mut warnings = Vec::new();
        // the extensions first: a Draco file is refused by name, not for the accessors its
        // compression leaves without a bufferView
        extensions(&document, path, &mut warnings)?;
        validate(&document, path)?;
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
        // every size from the file is checked against the bytes that hold it before a
        // buffer is made for it, with checked arithmetic (a count of 4·10⁹ is no allocation)
        let mut out = match a.view() {
            Some(view) => {
                let bytes = self.view_bytes(&view)?;
                let stride = match view.stride() {
                    Some(s) if s < elem => {
                        return Err(self.err(
                            format!("/bufferViews/{}/byteStride", view.index()),
                            format!(
                                "{s} bytes, less than the {elem}-byte elements of accessor {}                                  (elements may not overlap)",
                                a.index()
                            ),
                        ));
                    }
                    Some(s) => s,
                    None => elem,
                };
                let start = a.offset();
                let fits = span(start, stride, count, elem).filter(|&need| need <= bytes.len());
                if fits.is_none() {
                    return Err(self.span_error(&ptr, count, elem, stride, start, &view));
                }
                let mut out = vec![0.0; count * n];
                read_elements(bytes, start, stride, n, ct, norm, &mut out);
                out
            }
            None if count <= MAX_ZERO_FILLED => vec![0.0; count * n],
            None => {
                return Err(self.err(
                    format!("{ptr}/count"),
                    format!(
                        "{count} elements without a bufferView (zeros); refshade takes at most                          {MAX_ZERO_FILLED} such elements"
                    ),
                ));
            }
        };
        if let Some(sp) = a.sparse() {
            let k = sp.count();
            let ip = format!("{ptr}/sparse/indices");
            if k > count {
                return Err(self.err(
                    format!("{ptr}/sparse/count"),
                    format!("{k} substitutions in an accessor of {count} elements"),
                ));
            }
            let it = match sp.indices().index_type() {
                gltf::accessor::sparse::IndexType::U8 => DataType::U8,
                gltf::accessor::sparse::IndexType::U16 => DataType::U16,
                gltf::accessor::sparse::IndexType::U32 => DataType::U32,
            };
            let idx = self.read_sparse(
                &ip,
                &sp.indices().view(),
                sp.indices().offset(),
                k,
                1,
                it,
                false,
            )?;
            let vp = format!("{ptr}/sparse/values");
            let vals = self.read_sparse(
                &vp,
                &sp.values().view(),
                sp.values().offset(),
                k,
                n,
                ct,
                norm,
            )?;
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

    /// A sparse accessor's indices or values: `k` tightly packed elements of `n`
    /// components, checked against their view before they are read.
    #[allow(clippy::too_many_arguments)]
    fn read_sparse(
        &self,
        ptr: &str,
        view: &gltf::buffer::View,
        start: usize,
        k: usize,
        n: usize,
        ct: DataType,
        norm: bool,
    ) -> R<Vec<f64>> {
        let bytes = self.view_bytes(view)?;
        let elem = n * ct.size();
        if span(start, elem, k, elem).is_none_or(|need| need > bytes.len()) {
            return Err(self.span_error(ptr, k, elem, elem, start, view));
        }
        let mut out = vec![0.0; k * n];
        read_elements(bytes, start, elem, n, ct, norm, &mut out);
        Ok(out)
    }

    fn span_error(
        &self,
        ptr: &str,
        count: usize,
        elem: usize,
        stride: usize,
        start: usize,
        view: &gltf::buffer::View,
    ) -> GltfError {
        let need = span(start, stride, count, elem)
            .map_or("more than 2⁶⁴".to_string(), |n| n.to_string());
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
    /// Morph targets are applied with `weights` (§3.7.2.2: `p + Σ wᵢ·targetᵢ` for POSITION
    /// and NORMAL; the node's weights, else the mesh's, else zeros).
    pub fn primitive(
        &self,
        m: usize,
        p: usize,
        weights: &[f64],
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
        let mut positions = self.read_vec3(&pa, &format!("{ptr}/attributes/POSITION"))?;
        let mut normals = match prim.get(&gltf::Semantic::Normals) {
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
        self.morph(&prim, &ptr, weights, &mut positions, normals.as_mut())?;
        // as the OBJ reader: a non-finite vertex is an error, not a dropped triangle
        let finite = |v: &[DVec3], what: &str| match v.iter().position(|q| !q.is_finite()) {
            Some(k) => Err(self.err(
                format!("{ptr}/attributes/{what}"),
                format!("element {k} is {}, not finite", v[k]),
            )),
            None => Ok(()),
        };
        finite(&positions, "POSITION")?;
        if let Some(n) = &normals {
            finite(n, "NORMAL")?;
        }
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

    /// Adds each morph target's POSITION and NORMAL displacements times its weight.
    fn morph(
        &self,
        prim: &gltf::Primitive,
        ptr: &str,
        weights: &[f64],
        positions: &mut [DVec3],
        mut normals: Option<&mut Vec<DVec3>>,
    ) -> R<()> {
        let targets: Vec<_> = prim.morph_targets().collect();
        if weights.iter().all(|&w| w == 0.0) || targets.is_empty() {
            return Ok(());
        }
        if weights.len() != targets.len() {
            return Err(self.err(
                format!("{ptr}/targets"),
                format!("{} targets, but {} weights", targets.len(), weights.len()),
            ));
        }
        for (t, (target, &w)) in targets.iter().zip(weights).enumerate() {
            if w == 0.0 {
                continue;
            }
            let add = |a: Option<gltf::Accessor>, what: &str, to: &mut [DVec3]| -> R<()> {
                let Some(a) = a else { return Ok(()) };
                let at = format!("{ptr}/targets/{t}/{what}");
                let d = self.read_vec3(&a, &at)?;
                if d.len() != to.len() {
                    return Err(self.err(
                        at,
                        format!("{} elements for {} vertices", d.len(), to.len()),
                    ));
                }
                for (v, d) in to.iter_mut().zip(d) {
                    *v += w * d;
                }
                Ok(())
            };
            add(target.positions(), "POSITION", positions)?;
            if let Some(n) = normals.as_deref_mut() {
                add(target.normals(), "NORMAL", n)?;
            }
        }
        Ok(())
    }

    /// The morph weights a node draws its mesh with: the node's, else the mesh's.
    pub fn weights(&self, node: usize) -> Vec<f64> {
        let n = self.gltf.nodes().nth(node).expect("a placed node");
        n.weights()
            .or_else(|| n.mesh().and_then(|m| m.weights()))
            .map(|w| w.iter().map(|&x| x as f64).collect())
            .unwrap_or_default()
    }

    /// The nodes of the scene (`scene`, else `scenes[0]`, else every node that is no
    /// node's child), depth-first, a node before its children, children in order; each
    /// with `world = parent · local` (TRS as `T·R·S`, the quaternion normalized, in f64).
    /// The hierarchy must be a forest (§3.5.3: a node has at most one parent, no cycles,
    /// a scene's nodes are roots), so each node is placed at most once.
    pub fn placed_nodes(&self) -> R<Vec<Placed>> {
        let nodes: Vec<gltf::Node> = self.gltf.nodes().collect();
        let parent = self.parents(&nodes)?;
        let roots: Vec<usize> = match self
            .gltf
            .default_scene()
            .or_else(|| self.gltf.scenes().next())
        {
            Some(s) => {
                let roots: Vec<usize> = s.nodes().map(|n| n.index()).collect();
                for (k, &r) in roots.iter().enumerate() {
                    let at = format!("/scenes/{}/nodes/{k}", s.index());
                    if let Some(p) = parent[r] {
                        return Err(self.err(
                            at,
                            format!("node {r} is a child of node {p}: a scene's nodes are roots"),
                        ));
                    }
                    if roots[..k].contains(&r) {
                        return Err(self.err(at, format!("node {r} is listed twice")));
                    }
                }
                roots
            }
            None => (0..nodes.len()).filter(|&i| parent[i].is_none()).collect(),
        };
        let mut out = Vec::new();
        // (node, parent's world): an explicit stack, so a deep chain cannot overflow
        let mut stack: Vec<(usize, DMat4)> =
            roots.iter().rev().map(|&r| (r, DMat4::IDENTITY)).collect();
        while let Some((i, parent)) = stack.pop() {
            let world = parent * local_matrix(nodes[i].transform());
            out.push(Placed { node: i, world });
            for c in nodes[i].children().collect::<Vec<_>>().iter().rev() {
                stack.push((c.index(), world));
            }
        }
        Ok(out)
    }

    /// Each node's parent, checked: one at most (the spec; the validator's
    /// NODE_PARENT_OVERRIDE), and no node its own ancestor.
    fn parents(&self, nodes: &[gltf::Node]) -> R<Vec<Option<usize>>> {
        let mut parent: Vec<Option<usize>> = vec![None; nodes.len()];
        for n in nodes {
            for (k, c) in n.children().enumerate() {
                let c = c.index();
                if let Some(p) = parent[c] {
                    return Err(self.err(
                        format!("/nodes/{}/children/{k}", n.index()),
                        format!(
                            "node {c} is already a child of node {p}: a node has at most one \
                             parent"
                        ),
                    ));
                }
                parent[c] = Some(n.index());
            }
        }
        // a cycle: following parents from a node comes back to a node on the same walk
        let mut state = vec![0u8; nodes.len()]; // 0 unseen, 1 on this walk, 2 done
        for start in 0..nodes.len() {
            let mut walk = Vec::new();
            let mut i = start;
            while state[i] == 0 {
                state[i] = 1;
                walk.push(i);
                match parent[i] {
                    Some(p) => i = p,
                    None => break,
                }
            }
            if state[i] == 1 && parent[i].is_some() && walk.contains(&i) {
                return Err(self.err(
                    format!("/nodes/{i}/children"),
                    "the node hierarchy has a cycle (a node is its own ancestor)",
                ));
            }
            for j in walk {
                state[j] = 2;
            }
        }
        Ok(parent)
    }

    /// The instances EXT_mesh_gpu_instancing gives node `node`'s mesh: each one's
    /// `node_from_instance = T·R·S` from its TRANSLATION, ROTATION and SCALE (each optional;
    /// one count), as a node's own TRS is (so instances drawn are bit-identical to the same
    /// transforms written as child nodes). `None`: no extension on the node.
    pub fn instances(&self, node: usize) -> R<Option<Vec<DMat4>>> {
        let n = self.gltf.nodes().nth(node).expect("a placed node");
        let Some(ext) = n.extension_value("EXT_mesh_gpu_instancing") else {
            return Ok(None);
        };
        let ptr = format!("/nodes/{node}/extensions/EXT_mesh_gpu_instancing");
        let attrs = ext.get("attributes").and_then(|a| a.as_object());
        let Some(attrs) = attrs else {
            return Err(self.err(format!("{ptr}/attributes"), "missing, and required"));
        };
        let mut count = None;
        let mut read = |name: &str, dims: Dimensions| -> R<Option<Vec<f64>>> {
            let Some(v) = attrs.get(name) else {
                return Ok(None);
            };
            let at = format!("{ptr}/attributes/{name}");
            let a = v
                .as_u64()
                .and_then(|i| self.gltf.accessors().nth(i as usize))
                .ok_or_else(|| self.err(&at, format!("{v} is not an accessor of the file")))?;
            if a.dimensions() != dims {
                return Err(self.err(&at, format!("accessor {} must be a {dims:?}", a.index())));
            }
            if *count.get_or_insert(a.count()) != a.count() {
                return Err(self.err(&at, "the attributes' counts differ".to_string()));
            }
            let v = self.read(&a)?;
            if let Some(k) = v.iter().position(|x| !x.is_finite()) {
                return Err(self.err(
                    &at,
                    format!("element {} is not finite", k / dims.multiplicity()),
                ));
            }
            Ok(Some(v))
        };
        let t = read("TRANSLATION", Dimensions::Vec3)?;
        let r = read("ROTATION", Dimensions::Vec4)?;
        let sc = read("SCALE", Dimensions::Vec3)?;
        let count = count.unwrap_or(0);
        let get = |v: &Option<Vec<f64>>, i: usize, k: usize, default: [f64; 4]| -> [f64; 4] {
            v.as_ref().map_or(default, |v| {
                let mut o = default;
                o[..k].copy_from_slice(&v[i * k..(i + 1) * k]);
                o
            })
        };
        Ok(Some(
            (0..count)
                .map(|i| {
                    let [tx, ty, tz, _] = get(&t, i, 3, [0.0; 4]);
                    let q = get(&r, i, 4, [0.0, 0.0, 0.0, 1.0]);
                    let [sx, sy, sz, _] = get(&sc, i, 3, [1.0; 4]);
                    trs([tx, ty, tz], q, [sx, sy, sz])
                })
                .collect(),
        ))
    }
}

impl Document {
    /// The world matrices a placed node draws its mesh at: its own, or one per
    /// EXT_mesh_gpu_instancing instance, `world · node_from_instance`.
    pub fn mesh_worlds(&self, pl: &Placed) -> R<Vec<DMat4>> {
        Ok(match self.instances(pl.node)? {
            Some(v) => v.iter().map(|m| pl.world * *m).collect(),
            None => vec![pl.world],
        })
    }
}

/// `T·R·S` (the quaternion `[x, y, z, w]` normalized; a zero one is the identity).
fn trs(t: [f64; 3], r: [f64; 4], s: [f64; 3]) -> DMat4 {
    let [x, y, z, w] = r;
    let q = DQuat::from_xyzw(x, y, z, w);
    let q = if q.length_squared() > 0.0 {
        q.normalize()
    } else {
        DQuat::IDENTITY
    };
    DMat4::from_scale_rotation_translation(DVec3::from(s), q, DVec3::from(t))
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
        } => trs(
            translation.map(f64::from),
            rotation.map(f64::from),
            scale.map(f64::from),
        ),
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

/// The bytes `count` elements of `elem` bytes, one every `stride` from `start`, reach to:
/// `start + stride·(count − 1) + elem` (0 for none), or `None` past `usize`.
fn span(start: usize, stride: usize, count: usize, elem: usize) -> Option<usize> {
    if count == 0 {
        return Some(0);
    }
    stride
        .checked_mul(count - 1)?
        .checked_add(start)?
        .checked_add(elem)
}

/// Decodes `out.len() / n` elements of `n` components of type `ct`, the first at `start`,
/// one every `stride` bytes; the caller has checked their [`span`] against `bytes`.
fn read_elements(
    bytes: &[u8],
    start: usize,
    stride: usize,
    n: usize,
    ct: DataType,
    normalized: bool,
    out: &mut [f64],
) {
    let cs = ct.size();
    for (i, e) in out.chunks_exact_mut(n.max(1)).enumerate() {
        let at = start + i * stride;
        for (c, x) in e.iter_mut().enumerate() {
            *x = component(&bytes[at + c * cs..at + (c + 1) * cs], ct, normalized);
        }
    }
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

/// The file parsed again with the fields the spec makes optional and the crate does not
/// (a scene's `nodes`: an empty scene) filled in; `None` when there were none to fill (the
/// first parse's error stands).
fn with_optional_fields(bytes: &[u8]) -> Option<gltf::Gltf> {
    let (json, blob) = if bytes.starts_with(b"glTF") {
        let glb = gltf::Glb::from_slice(bytes).ok()?;
        (glb.json.into_owned(), glb.bin.map(|b| b.into_owned()))
    } else {
        (bytes.to_vec(), None)
    };
    let mut v: serde_json::Value = serde_json::from_slice(&json).ok()?;
    let mut filled = false;
    for scene in v.get_mut("scenes")?.as_array_mut()? {
        if let Some(o) = scene.as_object_mut()
            && !o.contains_key("nodes")
        {
            o.insert("nodes".into(), serde_json::Value::Array(Vec::new()));
            filled = true;
        }
    }
    if !filled {
        return None;
    }
    let root: gltf::json::Root = serde_json::from_value(v).ok()?;
    Some(gltf::Gltf {
        document: gltf::Document::from_json_without_validation(root),
        blob,
    })
}

/// The document model's own checks (references in range, required fields, enums), the
/// first failure reported with its JSON pointer. `extensionsRequired` is checked by
/// [`extensions`] against refshade's list, not the crate's.
fn validate(doc: &gltf::Document, path: &Path) -> R<()> {
    use gltf::json::validation::Validate;
    let root = doc.as_json();
    positions_in_range(root, path)?;
    let mut errors = Vec::new();
    root.validate(root, gltf::json::Path::new, &mut |p, e| {
        errors.push((p().as_str().to_string(), e));
    });
    // the crate wants every accessor's bufferView; the spec does not (§3.6.2.1: without one
    // the accessor is zeros, which sparse substitutions may override)
    let zero_filled = |p: &str, e: &gltf::json::validation::Error| {
        matches!(e, gltf::json::validation::Error::Missing)
            && p.starts_with("accessors[")
            && p.ends_with("].bufferView")
    };
    let Some((p, e)) = errors
        .into_iter()
        .find(|(p, e)| !p.starts_with("extensionsRequired") && !zero_filled(p, e))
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

/// Every primitive's `POSITION` names an accessor of the file. Checked before the crate's
/// validation, whose `min`/`max` rule indexes `accessors` with it unchecked (gltf-json
/// 1.4.1 panics on an out-of-range `POSITION`; found by the `gltf` fuzz target).
fn positions_in_range(root: &gltf::json::Root, path: &Path) -> R<()> {
    use gltf::json::validation::Checked;
    let n = root.accessors.len();
    for (m, mesh) in root.meshes.iter().enumerate() {
        for (p, prim) in mesh.primitives.iter().enumerate() {
            let position = prim
                .attributes
                .get(&Checked::Valid(gltf::Semantic::Positions))
                .map(|a| a.value());
            if let Some(i) = position.filter(|&i| i >= n) {
                return Err(GltfError {
                    path: path.to_path_buf(),
                    pointer: format!("/meshes/{m}/primitives/{p}/attributes/POSITION"),
                    line: None,
                    message: format!("{i} is out of range (the file's `accessors`)"),
                });
            }
        }
    }
    Ok(())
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
    if let Some((e, what)) = GEOMETRY_EXTENSIONS
        .iter()
        .find(|(e, _)| json.extensions_used.iter().any(|u| u == e))
    {
        return Err(GltfError {
            path: path.to_path_buf(),
            pointer: "/extensionsUsed".into(),
            line: None,
            message: format!(
                "uses {e} ({what}), which refshade does not decode: drawn without it the \
                 image would be wrong (decompress first, e.g. `gltf-transform copy in.glb \
                 out.glb`)"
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
            // at most byteLength: a URI naming a huge file (or a device) costs no more
            let (bytes, read) =
                crate::inputs::read_at_most(&file, b.length() as u64).map_err(|e| {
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
