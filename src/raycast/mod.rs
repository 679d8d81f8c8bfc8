//! The reference: the seed's "simplest method". For every pixel, cast a ray through the BVH
//! to the visible surface, take its normal there, evaluate the illumination model in `f64`.

pub mod accel;
pub mod render;
pub mod triangle;

pub use crate::image::Aovs;
pub use accel::{Accel, Hit};
pub use render::{
    Counts, Precision, RayCastOptions, Reference, RenderOutput, Sample, Space, render,
};
