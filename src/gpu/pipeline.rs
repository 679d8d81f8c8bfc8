//! The GPU's shaders and pipelines: the WGSL sources, the plan as override constants, and
//! the render targets split into passes that fit the adapter's attachment limits.

use crate::scene::{FlatAt, Interpolation, ShadingMode, Viewer};
use crate::shading::{Plan, Specular};

/// The illumination model in WGSL (the one copy the GPU runs).
pub const ILLUMINATE_WGSL: &str = include_str!("illuminate.wgsl");
/// The vertex and fragment stages.
pub const RASTER_WGSL: &str = include_str!("raster.wgsl");

/// One render target of a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// `I` (rgb) and coverage (a = 1 where a triangle is drawn).
    Beauty,
    /// The scene triangle id (R32Uint).
    TriangleId,
    /// Emissive term (rgb) and the distance from the eye (a).
    EmissiveDepth,
    /// Ambient term (rgb) and the normal's x (a).
    AmbientNx,
    /// Diffuse term (rgb) and the normal's y (a).
    DiffuseNy,
    /// Specular term (rgb) and the normal's z (a).
    SpecularNz,
}

impl Target {
    /// Every target a frame may draw (the beauty image alone, or all of them with AOVs).
    pub const ALL: [Target; 6] = [
        Target::Beauty,
        Target::TriangleId,
        Target::EmissiveDepth,
        Target::AmbientNx,
        Target::DiffuseNy,
        Target::SpecularNz,
    ];

    /// The texture format.
    pub fn format(self) -> wgpu::TextureFormat {
        match self {
            Target::TriangleId => wgpu::TextureFormat::R32Uint,
            _ => wgpu::TextureFormat::Rgba32Float,
        }
    }
    /// Bytes per texel.
    pub fn bytes(self) -> u32 {
        match self {
            Target::TriangleId => 4,
            _ => 16,
        }
    }
    fn field(self) -> (&'static str, &'static str, &'static str) {
        // (name, WGSL type, value from the Shaded `s`)
        match self {
            Target::Beauty => ("beauty", "vec4<f32>", "vec4<f32>(s.total, 1.0)"),
            Target::TriangleId => ("triangle", "u32", "s.triangle"),
            Target::EmissiveDepth => (
                "emissive",
                "vec4<f32>",
                "vec4<f32>(s.terms.emissive, s.depth)",
            ),
            Target::AmbientNx => ("ambient", "vec4<f32>", "vec4<f32>(s.terms.ambient, s.n.x)"),
            Target::DiffuseNy => ("diffuse", "vec4<f32>", "vec4<f32>(s.terms.diffuse, s.n.y)"),
            Target::SpecularNz => (
                "specular",
                "vec4<f32>",
                "vec4<f32>(s.terms.specular, s.n.z)",
            ),
        }
    }
}

/// The frame's targets grouped into passes: each pass redraws the scene (with its own
/// depth test, the same for every pass) and writes at most `max_attachments` targets of at
/// most `max_bytes` bytes per sample (WebGPU's default limits are 8 and 32; a frame with
/// every AOV needs 84).
pub fn passes(targets: &[Target], max_attachments: u32, max_bytes: u32) -> Vec<Vec<Target>> {
    let mut out: Vec<Vec<Target>> = Vec::new();
    let mut bytes = 0;
    for &t in targets {
        let fits = out
            .last()
            .is_some_and(|p| p.len() < max_attachments as usize && bytes + t.bytes() <= max_bytes);
        if !fits {
            out.push(Vec::new());
            bytes = 0;
        }
        out.last_mut().expect("a pass").push(t);
        bytes += t.bytes();
    }
    out
}

/// How the vertices reach the vertex stage.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Draw {
    /// An index buffer: one vertex-shader invocation per vertex (as applications draw a
    /// mesh), triangle ids from `@builtin(primitive_index)` (an optional adapter feature).
    Indexed,
    /// Three invocations per triangle, each reading its triangle's data: flat shading (one
    /// evaluation per triangle on its provoking vertex), and every model where the adapter
    /// has no `primitive_index`.
    #[default]
    NonIndexed,
}

/// `src` with the lines whose tags do not all hold removed: a line ending in
/// `// only: TAG TAG …` is kept iff every one of its tags is in `tags`.
fn select_lines(src: &str, tags: &[&str]) -> String {
    src.lines()
        .filter(|l| match l.rsplit_once("// only:") {
            Some((_, need)) => need.split_whitespace().all(|t| tags.contains(&t)),
            None => true,
        })
        .map(|l| format!("{l}\n"))
        .collect()
}

/// An indexed pass reads its triangle (and so declares `@builtin(primitive_index)`, which
/// costs lavapipe 13–23% of a frame) only when it writes the triangle id, lights with more
/// than one material, or is two-sided; a non-indexed pass always has it (a flat varying).
pub fn reads_triangle(
    draw: Draw,
    two_sided: bool,
    one_material: bool,
    shading: ShadingMode,
    pass: &[Target],
) -> bool {
    draw == Draw::NonIndexed
        || pass.contains(&Target::TriangleId)
        || two_sided
        || (shading == ShadingMode::Phong && !one_material)
}

/// The tags of raster.wgsl that hold for a pass: the draw, whether it reads its triangle,
/// and the varyings it needs.
fn tags(
    shading: ShadingMode,
    draw: Draw,
    two_sided: bool,
    triangle: bool,
    pass: &[Target],
) -> Vec<&'static str> {
    let has = |t: Target| pass.contains(&t);
    let normal_aov = has(Target::AmbientNx) || has(Target::DiffuseNy) || has(Target::SpecularNz);
    let terms = normal_aov || has(Target::EmissiveDepth);
    let mut v = vec![
        match draw {
            Draw::Indexed => "indexed",
            Draw::NonIndexed => "non-indexed",
        },
        if triangle { "triangle" } else { "no-triangle" },
    ];
    let phong = shading == ShadingMode::Phong;
    let normal = phong || (normal_aov && shading == ShadingMode::Gouraud);
    // (without the triangle, the face normal's fallback comes from the position's derivatives)
    if phong || has(Target::EmissiveDepth) || (normal && !triangle) {
        v.push("p");
    }
    if normal {
        v.push("n");
    }
    if !phong {
        v.push("total");
        if terms {
            v.push("terms");
        }
    }
    if two_sided && shading == ShadingMode::Gouraud {
        v.push("back");
    }
    v
}

/// The WGSL of one pass: the illumination model, the stages for `draw`, and a fragment
/// entry point `fs_pass` that writes the pass's targets (locations 0, 1, … in order).
pub fn source(
    shading: ShadingMode,
    interpolation: Interpolation,
    draw: Draw,
    two_sided: bool,
    one_material: bool,
    pass: &[Target],
) -> String {
    let triangle = reads_triangle(draw, two_sided, one_material, shading, pass);
    let smooth = match interpolation {
        Interpolation::Perspective => "perspective",
        Interpolation::Screen => "linear",
    };
    let terms = match shading {
        ShadingMode::Flat => "flat",
        _ => smooth,
    };
    let stages = select_lines(RASTER_WGSL, &tags(shading, draw, two_sided, triangle, pass))
        .replace("$SMOOTH", smooth)
        .replace("$FLAT_TERMS", terms);
    let mut fields = String::new();
    let mut writes = String::new();
    for (k, t) in pass.iter().enumerate() {
        let (name, ty, value) = t.field();
        fields.push_str(&format!("    @location({k}) {name}: {ty},\n"));
        writes.push_str(&format!("    o.{name} = {value};\n"));
    }
    let (enable, input, triangle, facing) = match (draw, triangle) {
        (Draw::Indexed, true) => (
            "enable primitive_index;\n",
            ", @builtin(primitive_index) primitive: u32",
            "primitive",
            "true",
        ),
        (Draw::Indexed, false) => ("", ", @builtin(front_facing) facing: bool", "0u", "facing"),
        (Draw::NonIndexed, _) => ("", "", "in.triangle", "true"),
    };
    format!(
        "{enable}{ILLUMINATE_WGSL}\n{stages}\n// generated: this pass's targets\nstruct PassOut {{\n{fields}}}\n\n\
         @fragment\nfn fs_pass(in: Varyings{input}) -> PassOut {{\n    let s = shade_fragment(in, {triangle}, {facing});\n    \
         var o: PassOut;\n{writes}    return o;\n}}\n"
    )
}

/// The override constants of illuminate.wgsl for a plan and `lights` light records: every
/// term the plan switches off is compiled out.
pub fn plan_constants(plan: &Plan, lights: usize) -> Vec<(&'static str, f64)> {
    let b = |x: bool| if x { 1.0 } else { 0.0 };
    vec![
        ("EMISSIVE", b(plan.emissive)),
        ("AMBIENT", b(plan.ambient)),
        ("DIFFUSE", b(plan.diffuse)),
        (
            "SPECULAR",
            match plan.specular {
                None => 0.0,
                Some(Specular::Phong) => 1.0,
                Some(Specular::Blinn) => 2.0,
            },
        ),
        ("POSITIONAL", b(plan.distance)),
        ("ATTENUATION", b(plan.attenuation)),
        ("SPOT", b(plan.spot)),
        ("LIGHT_COUNT", lights as f64),
    ]
}

/// The frame's settings as the override constants of raster.wgsl, for one pass.
pub struct FrameConstants {
    /// Flat, Gouraud or Phong.
    pub shading: ShadingMode,
    /// `render.flat_at`.
    pub flat_at: FlatAt,
    /// `render.two_sided`.
    pub two_sided: bool,
    /// `render.viewer`.
    pub viewer: Viewer,
    /// The scene has a single material.
    pub one_material: bool,
}

impl FrameConstants {
    /// The constants for a pass writing `pass`.
    pub fn constants(&self, pass: &[Target]) -> Vec<(&'static str, f64)> {
        let b = |x: bool| if x { 1.0 } else { 0.0 };
        let has = |t: Target| pass.contains(&t);
        vec![
            (
                "SHADING",
                match self.shading {
                    ShadingMode::Flat => 0.0,
                    ShadingMode::Gouraud => 1.0,
                    ShadingMode::Phong => 2.0,
                },
            ),
            ("FLAT_FIRST", b(self.flat_at == FlatAt::FirstVertex)),
            ("TWO_SIDED", b(self.two_sided)),
            ("VIEWER_LOCAL", b(self.viewer == Viewer::Local)),
            ("ONE_MATERIAL", b(self.one_material)),
            (
                "WANT_TERMS",
                b(pass.iter().any(|t| {
                    matches!(
                        t,
                        Target::EmissiveDepth
                            | Target::AmbientNx
                            | Target::DiffuseNy
                            | Target::SpecularNz
                    )
                })),
            ),
            (
                "WANT_NORMAL",
                b(has(Target::AmbientNx) || has(Target::DiffuseNy) || has(Target::SpecularNz)),
            ),
            ("WANT_DEPTH", b(has(Target::EmissiveDepth))),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_kept_by_their_tags() {
        let src = "a\nb // only: indexed\nc // only: non-indexed\nd // only: indexed p\ne\n";
        assert_eq!(
            select_lines(src, &["indexed"]),
            "a\nb // only: indexed\ne\n"
        );
        assert_eq!(
            select_lines(src, &["non-indexed", "p"]),
            "a\nc // only: non-indexed\ne\n"
        );
        assert_eq!(
            select_lines(src, &["indexed", "p"]),
            "a\nb // only: indexed\nd // only: indexed p\ne\n"
        );
    }

    #[test]
    fn a_pass_declares_only_the_varyings_it_reads() {
        use Target::*;
        let beauty = [Beauty];
        let g = tags(ShadingMode::Gouraud, Draw::Indexed, false, false, &beauty);
        assert_eq!(g, vec!["indexed", "no-triangle", "total"]);
        let p = tags(ShadingMode::Phong, Draw::Indexed, false, false, &beauty);
        assert_eq!(p, vec!["indexed", "no-triangle", "p", "n"]);
        let f = tags(
            ShadingMode::Flat,
            Draw::NonIndexed,
            true,
            true,
            &[Beauty, TriangleId, EmissiveDepth, AmbientNx],
        );
        assert_eq!(f, vec!["non-indexed", "triangle", "p", "total", "terms"]);
        let g2 = tags(
            ShadingMode::Gouraud,
            Draw::Indexed,
            true,
            true,
            &[DiffuseNy],
        );
        assert_eq!(
            g2,
            vec!["indexed", "triangle", "n", "total", "terms", "back"]
        );
        // a normal AOV without the triangle takes the position for its fallback
        let g3 = tags(
            ShadingMode::Gouraud,
            Draw::Indexed,
            false,
            false,
            &[DiffuseNy],
        );
        assert_eq!(
            g3,
            vec!["indexed", "no-triangle", "p", "n", "total", "terms"]
        );
        // the Gouraud beauty pass reads one interpolated colour and no primitive index
        let src = source(
            ShadingMode::Gouraud,
            Interpolation::Perspective,
            Draw::Indexed,
            false,
            true,
            &beauty,
        );
        let varyings = src
            .lines()
            .filter(|l| l.contains("@location") && l.contains("@interpolate"))
            .count();
        assert_eq!(varyings, 1, "{src}");
        let entry = src.lines().find(|l| l.starts_with("fn fs_pass")).unwrap();
        assert!(
            !entry.contains("primitive_index") && !src.starts_with("enable"),
            "{entry}"
        );
        // which passes read their triangle
        assert!(reads_triangle(
            Draw::Indexed,
            false,
            true,
            ShadingMode::Phong,
            &[Beauty, TriangleId]
        ));
        assert!(!reads_triangle(
            Draw::Indexed,
            false,
            true,
            ShadingMode::Phong,
            &beauty
        ));
        assert!(reads_triangle(
            Draw::Indexed,
            false,
            false,
            ShadingMode::Phong,
            &beauty
        ));
        assert!(!reads_triangle(
            Draw::Indexed,
            false,
            false,
            ShadingMode::Gouraud,
            &beauty
        ));
        assert!(reads_triangle(
            Draw::Indexed,
            true,
            true,
            ShadingMode::Gouraud,
            &beauty
        ));
    }

    #[test]
    fn passes_respect_the_limits() {
        use Target::*;
        let all = [
            Beauty,
            TriangleId,
            EmissiveDepth,
            AmbientNx,
            DiffuseNy,
            SpecularNz,
        ];
        // WebGPU's defaults: 8 attachments, 32 bytes per sample
        assert_eq!(
            passes(&all, 8, 32),
            vec![
                vec![Beauty, TriangleId],
                vec![EmissiveDepth, AmbientNx],
                vec![DiffuseNy, SpecularNz]
            ]
        );
        assert_eq!(passes(&all, 8, 128), vec![all.to_vec()]);
        assert_eq!(passes(&all, 4, 128).len(), 2);
        assert_eq!(passes(&[Beauty], 8, 32), vec![vec![Beauty]]);
        for (n, b) in [(1, 16), (2, 20), (3, 36), (8, 32), (8, 84)] {
            for p in passes(&all, n, b) {
                assert!(p.len() <= n as usize);
                assert!(p.iter().map(|t| t.bytes()).sum::<u32>() <= b);
            }
        }
    }
}
