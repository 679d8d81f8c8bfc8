//! Indexed triangle meshes in double precision, and their transforms.

use glam::{DMat3, DMat4, DVec3};

/// An indexed triangle mesh: one normal per vertex, one material index per triangle.
///
/// Vertices are split wherever a corner needs a different normal (creases, faceted shading)
/// or a different material, so "one evaluation per unique vertex" is well defined.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub positions: Vec<DVec3>,
    /// Unit vertex normals (a zero vector only on degenerate triangles, which no path shades).
    pub normals: Vec<DVec3>,
    /// Triangles as vertex indices, counter-clockwise seen from the front.
    pub triangles: Vec<[u32; 3]>,
    /// For each triangle, an index into the owning object's material list.
    pub material_ids: Vec<u32>,
}

impl Mesh {
    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// The three corner positions of triangle `t`.
    #[inline]
    pub fn corners(&self, t: usize) -> [DVec3; 3] {
        let [a, b, c] = self.triangles[t];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    /// The unnormalized geometric normal `(p1 − p0) × (p2 − p0)` of triangle `t`, whose
    /// length is twice the triangle's area.
    #[inline]
    pub fn face_cross(&self, t: usize) -> DVec3 {
        let [a, b, c] = self.corners(t);
        (b - a).cross(c - a)
    }

    /// True when triangle `t` has zero area (collinear or repeated vertices).
    pub fn is_degenerate(&self, t: usize) -> bool {
        let n = self.face_cross(t);
        !(n.length_squared() > 0.0) || !n.is_finite()
    }

    /// Number of degenerate (zero-area) triangles, which no path shades.
    pub fn degenerate_count(&self) -> usize {
        (0..self.triangles.len())
            .filter(|&t| self.is_degenerate(t))
            .count()
    }

    /// The mesh with positions mapped by the affine `m` and normals by the cofactor of its
    /// linear part, renormalized (see [`transform_normal`]).
    pub fn transformed(&self, m: &DMat4) -> Mesh {
        let cof = cofactor(DMat3::from_mat4(*m));
        Mesh {
            positions: self
                .positions
                .iter()
                .map(|p| m.transform_point3(*p))
                .collect(),
            normals: self
                .normals
                .iter()
                .map(|n| transform_normal(&cof, *n))
                .collect(),
            triangles: self.triangles.clone(),
            material_ids: self.material_ids.clone(),
        }
    }
}

/// The cofactor matrix `cof(A) = det(A)·(A⁻¹)ᵀ`, whose columns are `a1×a2, a2×a0, a0×a1`
/// for the columns `a_i` of `A`.
///
/// It maps normals the way `(A⁻¹)ᵀ` does (the seed's rule, from `N'·T' = 0`) up to the
/// positive factor `det A` when `det A > 0`; unlike the inverse it exists for singular `A`
/// and keeps normals consistent with the transformed winding when `det A < 0`
/// (`(Aa)×(Ab) = cof(A)(a×b)`).
pub fn cofactor(a: DMat3) -> DMat3 {
    DMat3::from_cols(
        a.y_axis.cross(a.z_axis),
        a.z_axis.cross(a.x_axis),
        a.x_axis.cross(a.y_axis),
    )
}

/// `normalize(cof · n)`, or the zero vector where that is undefined (a normal the matrix
/// flattens to nothing; the renderers then fall back to the geometric normal).
#[inline]
pub fn transform_normal(cof: &DMat3, n: DVec3) -> DVec3 {
    (*cof * n).try_normalize().unwrap_or(DVec3::ZERO)
}

/// `M = T · Rz · Ry · Rx · S`: scale, then rotate about X, then Y, then Z (angles in
/// degrees), then translate — the format's `[object.transform]`.
pub fn model_matrix(scale: DVec3, rotate_deg: DVec3, translate: DVec3) -> DMat4 {
    DMat4::from_translation(translate)
        * DMat4::from_rotation_z(rotate_deg.z.to_radians())
        * DMat4::from_rotation_y(rotate_deg.y.to_radians())
        * DMat4::from_rotation_x(rotate_deg.x.to_radians())
        * DMat4::from_scale(scale)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cofactor_is_det_times_inverse_transpose() {
        let a = DMat3::from_cols_array(&[2.0, 0.3, -1.0, 0.5, 3.0, 0.2, 0.1, -0.4, 0.7]);
        let want = a.inverse().transpose() * a.determinant();
        let got = cofactor(a);
        for (x, y) in got.to_cols_array().iter().zip(want.to_cols_array()) {
            assert!((x - y).abs() < 1e-14, "{got:?} vs {want:?}");
        }
    }

    #[test]
    fn cofactor_of_a_singular_scale_keeps_the_surviving_normal() {
        let cof = cofactor(DMat3::from_diagonal(DVec3::new(0.0, 1.0, 1.0)));
        assert_eq!(transform_normal(&cof, DVec3::X), DVec3::X);
        assert_eq!(transform_normal(&cof, DVec3::Y), DVec3::ZERO);
    }

    #[test]
    fn model_matrix_applies_x_then_y_then_z() {
        let m = model_matrix(DVec3::ONE, DVec3::new(90.0, 90.0, 0.0), DVec3::ZERO);
        // Rx(90) takes +y to +z, then Ry(90) takes +z to +x.
        let p = m.transform_point3(DVec3::Y);
        assert!((p - DVec3::X).length() < 1e-15, "{p}");
    }
}
