//! The reference: the seed's "simplest method". For every pixel, cast a ray through the BVH
//! to the visible surface, take its normal there, evaluate the illumination model in `f64`.

pub mod accel;
pub mod analytic;
mod frame;
pub mod render;
pub mod triangle;

pub use crate::image::Aovs;
pub use accel::{Accel, Hit};
pub use render::{
    ANALYTIC_TRIANGLE, Counts, Precision, RayCastOptions, Reference, RenderOutput, Sample, Space,
    Truth, render, render_truth, render_truth_releasing_meshes,
};
