//! `refshade.Scene`: a scene from a file (the format, a bare OBJ, glTF), from text, or
//! from a dict with NumPy meshes.

use std::path::PathBuf;

use pyo3::exceptions::PyFileNotFoundError;
use pyo3::prelude::*;

use refshade::scene::Scene;
use refshade::scene::gltf::CameraChoice;

use crate::{SceneError, scene_error, value_error};

/// A loaded, validated scene (the scene format, a bare OBJ, or a glTF file).
#[pyclass(name = "Scene", module = "refshade", frozen)]
pub(crate) struct PyScene {
    /// Shared with a call running in the background (see [`interruptible`]).
    pub(crate) inner: std::sync::Arc<Scene>,
    /// The scene file's text, where there is one (a file, text, a dict, a conversion).
    text: Option<String>,
    /// Meshes from arrays, by the `mesh` key the text gives them.
    arrays: Vec<(String, refshade::geometry::SourceMesh)>,
}

/// The prefix of the `mesh` keys that name meshes from arrays.
const ARRAY_KEY: &str = "<array ";

/// A mesh from NumPy arrays: vertices N×3 (finite), faces M×3 (indices below N), normals N×3.
fn array_mesh(
    field: &str,
    vertices: numpy::PyReadonlyArray2<f64>,
    faces: numpy::PyReadonlyArray2<i64>,
    normals: Option<numpy::PyReadonlyArray2<f64>>,
) -> PyResult<refshade::geometry::SourceMesh> {
    use refshade::geometry::SourceMesh;
    let bad = |m: String| SceneError::new_err(format!("<dict>: {field}: {m}"));
    let rows3 = |a: &numpy::ndarray::ArrayView2<f64>, what: &str| -> PyResult<Vec<glam::DVec3>> {
        if a.ncols() != 3 {
            return Err(bad(format!("{what} must be N×3, not N×{}", a.ncols())));
        }
        let v: Vec<glam::DVec3> = a
            .rows()
            .into_iter()
            .map(|r| glam::DVec3::new(r[0], r[1], r[2]))
            .collect();
        if let Some(i) = v.iter().position(|p| !p.is_finite()) {
            return Err(bad(format!("{what} row {i} is not finite: {}", v[i])));
        }
        Ok(v)
    };
    let positions = rows3(&vertices.as_array(), "vertices")?;
    let f = faces.as_array();
    if f.ncols() != 3 {
        return Err(bad(format!("faces must be M×3, not M×{}", f.ncols())));
    }
    let n = positions.len() as i64;
    let mut triangles = Vec::with_capacity(f.nrows());
    for (k, r) in f.rows().into_iter().enumerate() {
        if let Some(i) = r.iter().find(|&&i| i < 0 || i >= n) {
            return Err(bad(format!(
                "face {k} has vertex {i}; there are {n} vertices"
            )));
        }
        triangles.push([r[0] as u32, r[1] as u32, r[2] as u32]);
    }
    let normals = match normals {
        Some(a) => {
            let v = rows3(&a.as_array(), "normals")?;
            if v.len() != positions.len() {
                return Err(bad(format!(
                    "{} normals for {} vertices",
                    v.len(),
                    positions.len()
                )));
            }
            Some(v)
        }
        None => None,
    };
    Ok(SourceMesh {
        material_ids: vec![0; triangles.len()],
        positions,
        normals,
        triangles,
        normal_triangles: None,
    })
}

/// Parses scene text with the array meshes in memory.
fn parse_with_arrays(
    text: &str,
    name: &str,
    dir: &std::path::Path,
    arrays: &[(String, refshade::geometry::SourceMesh)],
) -> Result<Scene, refshade::scene::SceneError> {
    use refshade::scene::load::{MemoryMesh, MeshMap};
    let mut map = MeshMap::new();
    for (key, mesh) in arrays {
        map.insert(
            key.clone(),
            MemoryMesh {
                mesh: mesh.clone(),
                source: refshade::scene::ObjectSource::File(PathBuf::from(key)),
                materials: vec![None],
                key: None,
            },
        );
    }
    Scene::parse_with_meshes(text, name, dir, &map)
}

#[pymethods]
impl PyScene {
    /// Loads a scene file, an OBJ (a bare mesh) or a glTF file (`camera`: its index, its or
    /// its node's name, or "frame").
    #[staticmethod]
    #[pyo3(signature = (path, camera=None))]
    fn load(py: Python<'_>, path: PathBuf, camera: Option<String>) -> PyResult<PyScene> {
        if !path.exists() {
            return Err(PyFileNotFoundError::new_err(format!(
                "{}: no such file",
                path.display()
            )));
        }
        let choice = camera
            .as_deref()
            .map(CameraChoice::parse)
            .unwrap_or_default();
        let inner = py
            .detach(|| Scene::open(&path, &choice))
            .map_err(scene_error)?;
        let text = match &inner.generated {
            Some(t) => Some(t.clone()),
            None => std::fs::read_to_string(&path).ok(),
        };
        Ok(PyScene {
            inner: inner.into(),
            text,
            arrays: Vec::new(),
        })
    }

    /// A scene from the scene format's tables as JSON text (the Python side's `from_dict`),
    /// objects with `vertices`/`faces`/`normals` arrays given by position in `meshes`.
    #[staticmethod]
    #[pyo3(signature = (json, meshes, directory=PathBuf::from(".")))]
    #[allow(clippy::type_complexity)]
    fn _from_json(
        json: &str,
        meshes: Vec<(
            String,
            numpy::PyReadonlyArray2<f64>,
            numpy::PyReadonlyArray2<i64>,
            Option<numpy::PyReadonlyArray2<f64>>,
        )>,
        directory: PathBuf,
    ) -> PyResult<PyScene> {
        let value: serde_json::Value = serde_json::from_str(json).map_err(value_error)?;
        let table = toml::Value::try_from(value)
            .map_err(|e| SceneError::new_err(format!("<dict>: {e}")))?;
        let text =
            toml::to_string(&table).map_err(|e| SceneError::new_err(format!("<dict>: {e}")))?;
        let mut arrays = Vec::new();
        for (i, (field, v, f, n)) in meshes.into_iter().enumerate() {
            arrays.push((format!("{ARRAY_KEY}{i}>"), array_mesh(&field, v, f, n)?));
        }
        // a dict has no lines: the error names the field's path alone
        let inner = parse_with_arrays(&text, "<dict>", &directory, &arrays).map_err(|mut e| {
            e.line = None;
            scene_error(e)
        })?;
        Ok(PyScene {
            inner: inner.into(),
            text: Some(text),
            arrays,
        })
    }

    /// The scene as a scene file's text. With meshes from arrays, `path` is needed: they
    /// are written as OBJ files in `STEM-meshes/` beside it, and the text written to `path`
    /// names them (rendering that file from the CLI gives the same image).
    #[pyo3(signature = (path=None))]
    fn to_toml(&self, py: Python<'_>, path: Option<PathBuf>) -> PyResult<String> {
        let Some(text) = &self.text else {
            return Err(value_error("this scene has no text form"));
        };
        let Some(path) = path else {
            if !self.arrays.is_empty() {
                return Err(value_error(
                    "the scene has meshes from arrays: give a path, and they are written as \
                     OBJ files beside it",
                ));
            }
            return Ok(text.clone());
        };
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scene".into());
        let dir = path
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from("."));
        let mut out_text = text.clone();
        let mut out = refshade::image::io::OutputSet::new(Vec::new());
        let os =
            |e: refshade::image::io::FileError| pyo3::exceptions::PyOSError::new_err(e.to_string());
        for (i, (key, mesh)) in self.arrays.iter().enumerate() {
            let rel = format!("{stem}-meshes/array{i}.obj");
            out_text = out_text.replace(&format!("\"{key}\""), &format!("{:?}", rel));
            std::fs::create_dir_all(dir.join(format!("{stem}-meshes")))?;
            let obj = refshade::geometry::obj::write_source(mesh, "refshade: a mesh from arrays");
            out.add(&dir.join(rel), obj.into_bytes()).map_err(os)?;
        }
        out.add(&path, out_text.clone().into_bytes()).map_err(os)?;
        py.detach(|| out.commit()).map_err(os)?;
        Ok(out_text)
    }

    /// A scene from the text of a scene file (`name` in messages; mesh paths relative to
    /// `directory`).
    #[staticmethod]
    #[pyo3(signature = (text, directory=PathBuf::from("."), name="<toml>".to_string()))]
    fn from_toml(text: &str, directory: PathBuf, name: String) -> PyResult<PyScene> {
        let inner = Scene::parse(text, &name, &directory).map_err(scene_error)?;
        Ok(PyScene {
            inner: inner.into(),
            text: Some(text.to_string()),
            arrays: Vec::new(),
        })
    }

    /// The scene file's text, where refshade made the scene (a bare mesh, a glTF file).
    #[getter]
    fn generated_toml(&self) -> Option<String> {
        self.inner.generated.clone()
    }

    /// Non-fatal problems found while loading.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.inner.warnings.clone()
    }

    /// `[render]`'s width and height.
    #[getter]
    fn size(&self) -> (u32, u32) {
        (self.inner.render.width, self.inner.render.height)
    }

    /// The total number of triangles.
    #[getter]
    fn triangle_count(&self) -> usize {
        self.inner.triangle_count()
    }

    /// The objects' names, in file order.
    #[getter]
    fn object_names(&self) -> Vec<String> {
        self.inner.objects.iter().map(|o| o.name.clone()).collect()
    }

    /// The SHA-256 of the scene's file (or text).
    #[getter]
    fn content_hash(&self) -> String {
        self.inner.content_hash.clone()
    }

    fn __repr__(&self) -> String {
        format!(
            "Scene({:?}, {} objects, {} triangles, {} lights)",
            self.inner.display_name,
            self.inner.objects.len(),
            self.inner.triangle_count(),
            self.inner.lights.len()
        )
    }
}
