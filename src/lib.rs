//! # refshade
//!
//! Reference images for the classic local illumination models, and the measure of what
//! interpolated shading costs in accuracy and saves in time.
//!
//! The illumination equation (scene-format.md, evaluated per colour channel in view space):
//!
//! ```text
//! I = ke + I_a·ka + Σ_i f_att,i · spot_i · I_p,i · [ kd·max(0, N·L_i) + ks·spec_i ]
//! ```
//!
//! is implemented once, in [`shading`]. The reference ([`raycast`]) finds the visible surface
//! of every pixel by casting a ray through a BVH and evaluates it there in `f64`; the
//! rasterizer ([`raster`]) draws the same triangles with flat, Gouraud or Phong shading in
//! `f32`, calling the same code.
//!
//! Module map: [`scene`] (file → validated scene), [`geometry`] (meshes, shapes, normals),
//! [`shading`] (the equation), [`raycast`] (the reference), [`raster`] (the interpolated
//! models), [`gpu`] (the same models through a real GPU pipeline, wgpu), [`image`] (buffers
//! and files),
//! [`summary`] (the JSON record of a run), [`viewer`] (the offline HTML viewer of a
//! comparison), [`cli`] (the command line).

#![warn(missing_docs)]

pub mod alloc;
pub mod cache;
pub mod cli;
pub mod experiments;
pub mod geometry;
pub mod golden;
pub mod gpu;
pub mod image;
pub mod inputs;
pub mod math;
pub mod metrics;
pub mod progress;
pub mod raster;
pub mod raycast;
pub mod report;
pub mod scene;
pub mod shading;
pub mod simd;
pub mod summary;
pub mod sweep;
pub mod viewer;
