//! The pinhole camera of `[camera]`.

use glam::{DMat4, DVec3, DVec4};

/// An OpenGL look-at camera with a vertical field of view.
///
/// View space: the eye at the origin looking along `−z`, `+y` up, `+x` right:
/// `f = normalize(target − eye)`, `r = normalize(f × up)`, `u = r × f`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Camera {
    /// Eye position (world space).
    pub eye: DVec3,
    /// The point looked at (world space).
    pub target: DVec3,
    /// The up hint (world space; not parallel to `target − eye`).
    pub up: DVec3,
    /// Vertical field of view, radians.
    pub fov_y: f64,
    /// Near clip plane distance (rasterizer).
    pub near: f64,
    /// Far clip plane distance (rasterizer).
    pub far: f64,
}

impl Camera {
    /// `view_from_world`, the rigid look-at matrix of gluLookAt: rows `r`, `u`, `−f` and the
    /// translation that takes the eye to the origin.
    pub fn view_from_world(&self) -> DMat4 {
        let f = (self.target - self.eye).normalize();
        let r = f.cross(self.up).normalize();
        let u = r.cross(f);
        DMat4::from_cols(
            DVec4::new(r.x, u.x, -f.x, 0.0),
            DVec4::new(r.y, u.y, -f.y, 0.0),
            DVec4::new(r.z, u.z, -f.z, 0.0),
            DVec4::new(-r.dot(self.eye), -u.dot(self.eye), f.dot(self.eye), 1.0),
        )
    }

    /// `clip_from_view`, the perspective matrix of gluPerspective (depth −1..1 after the
    /// divide): `c = 1/tan(fov/2)`, `x' = c/aspect·x`, `y' = c·y`,
    /// `z' = ((far + near)·z + 2·far·near)/(near − far)`, `w' = −z`.
    pub fn clip_from_view(&self, aspect: f64) -> DMat4 {
        let c = 1.0 / (self.fov_y * 0.5).tan();
        let (n, f) = (self.near, self.far);
        DMat4::from_cols(
            DVec4::new(c / aspect, 0.0, 0.0, 0.0),
            DVec4::new(0.0, c, 0.0, 0.0),
            DVec4::new(0.0, 0.0, (f + n) / (n - f), -1.0),
            DVec4::new(0.0, 0.0, 2.0 * f * n / (n - f), 0.0),
        )
    }

    /// The unit view-space direction through the image point `(px, py)`, in pixels from the
    /// top-left corner (a pixel's centre is at `(x + ½, y + ½)`; row 0 is the top):
    /// `normalize((ndc_x·tan(fov/2)·aspect, ndc_y·tan(fov/2), −1))` with
    /// `ndc_x = 2·px/width − 1`, `ndc_y = 1 − 2·py/height`.
    #[inline]
    pub fn view_ray(&self, px: f64, py: f64, width: u32, height: u32) -> DVec3 {
        self.pixel_grid(width, height).view_ray(px, py)
    }

    /// The per-image constants of [`Camera::view_ray`], computed once.
    pub fn pixel_grid(&self, width: u32, height: u32) -> PixelGrid {
        let t = (self.fov_y * 0.5).tan();
        let aspect = width as f64 / height as f64;
        PixelGrid {
            sx: 2.0 * t * aspect / width as f64,
            ox: t * aspect,
            sy: 2.0 * t / height as f64,
            oy: t,
        }
    }
}

/// Maps image points to view-space ray directions (see [`Camera::view_ray`]).
#[derive(Clone, Copy, Debug)]
pub struct PixelGrid {
    sx: f64,
    ox: f64,
    sy: f64,
    oy: f64,
}

impl PixelGrid {
    /// `normalize((ndc_x·tan(fov/2)·aspect, ndc_y·tan(fov/2), −1))` for image point `(px, py)`.
    #[inline(always)]
    pub fn view_ray(&self, px: f64, py: f64) -> DVec3 {
        DVec3::new(px * self.sx - self.ox, self.oy - py * self.sy, -1.0).normalize()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn look_at_is_the_opengl_convention() {
        let c = Camera {
            eye: DVec3::new(1.0, 2.0, 3.0),
            target: DVec3::new(1.0, 2.0, -5.0),
            up: DVec3::Y,
            fov_y: 1.0,
            near: 0.1,
            far: 10.0,
        };
        let v = c.view_from_world();
        assert!(v.transform_point3(c.eye).length() < 1e-15);
        let t = v.transform_point3(c.target);
        assert!((t - DVec3::new(0.0, 0.0, -8.0)).length() < 1e-12);
        // the centre of the image looks straight down −z
        let d = c.view_ray(50.0, 25.0, 100, 50);
        assert!((d - DVec3::NEG_Z).length() < 1e-15);
    }
}
