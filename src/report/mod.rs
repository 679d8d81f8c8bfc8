//! Reports: the heatmaps of a comparison, and `refshade report` (every shading model of a
//! scene against its reference, as HTML, JSON and Markdown).

pub mod heatmaps;
