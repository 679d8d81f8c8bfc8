//! One integration-test binary (ripgrep style): each module is one concern.

mod common;

/// A bare mesh as a scene: framing, the recorded scene, errors.
mod bare_mesh;
/// The cache of prepared meshes and frames: hits, misses, damage, limits.
mod cache;
/// The binary: exit codes, messages, output files.
mod cli;
/// The closed-form scenes of the reference renderer.
mod closed_form;
/// The comparison measures on real renders.
mod compare;
/// Every shell block of the docs, run as written or accounted for.
mod doc_commands;
/// `refshade experiments`: every claim's machinery on tiny images, the page and JSON.
mod experiments;
/// Numerical stability at the extremes, through every path.
mod extremes;
/// glTF 2.0 scenes: containers, accessors, hierarchy, cameras, lights, materials, errors.
mod gltf;
/// glTF as real tools and attackers write it: instancing, morphs, the forest, sizes.
mod gltf_hostile;
/// Any accepted glTF renders as its converted TOML (proptest).
mod gltf_property;
/// `refshade references` and `verify`: the golden-image workflow end to end.
mod golden;
/// The golden-image workflow's trust: inputs, names, patterns, shards, the default gate.
mod golden_trust;
/// The GPU path: WGSL against Rust, the frame against the reference and `raster`.
mod gpu;
/// Image headers that claim more than their files hold.
mod hostile_images;
/// Normals under transforms.
mod normals;
/// The parallel OBJ reader against tobj: real, generated and fuzzed files.
mod obj_reader;
/// Outputs: devices, FIFOs, links, stdout, extensions, signals during the write.
mod outputs;
/// Other renderers' images: formats, encodings, alpha, the measures without their AOVs.
mod outside;
/// The PLY reader against an independent one; hostile files; PLY renders as OBJ.
mod ply;
/// A portable build renders the same bits as the native one.
mod portable;
/// Property tests of the illumination model.
mod properties;
/// The rasterizer: coverage, agreement with the reference, interpolation, clipping.
mod raster;
/// Ray casting: BVH vs brute force, watertightness, determinism.
mod raycast;
/// `refshade report` and its page in a headless browser.
mod report;
/// Scene files: every scene in scenes/ renders; bad files fail with field and line.
mod scene_file;
/// docs/scene-format.md held to the loader; no doc link leaves the repository.
mod scene_format_doc;
/// The docs' Slurm recipe on a single-node Slurm cluster the test starts.
mod slurm;
/// `refshade sweep`: the CSV, interruption, the trade's shape, the counts.
mod sweep;
/// `--truth analytic`: the true surfaces.
mod truth;
/// The offline viewer in headless Chromium, driven through the DevTools protocol.
#[cfg(unix)]
mod viewer;
