//! Mitsuba's `perspective` sensor: a pinhole with the field of view along a chosen axis,
//! rays starting on the near clipping plane and ending at the far one.
//!
//! Camera space looks along +z with +y up and +x to the left; image x grows to the right,
//! so film position (u, v) ∈ \[0,1\]² maps to camera direction ((1−2u)·tan_x, (1−2v)·tan_y, 1).

use crate::geometry::Ray;
use crate::math::{Mat4, Vec2, Vec3};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FovAxis {
    X,
    Y,
    Smaller,
    Larger,
    Diagonal,
}

#[derive(Clone, Debug)]
pub struct Camera {
    pub to_world: Mat4,
    pub tan_half: Vec2,
    pub near_clip: f32,
    pub far_clip: f32,
    pub width: u32,
    pub height: u32,
}

impl Camera {
    /// `fov` in degrees along `axis`.
    pub fn new(
        to_world: Mat4,
        fov: f32,
        axis: FovAxis,
        near_clip: f32,
        far_clip: f32,
        width: u32,
        height: u32,
    ) -> Camera {
        let (w, h) = (width as f32, height as f32);
        let t = (fov.to_radians() * 0.5).tan();
        let tan_half = match axis {
            FovAxis::X => Vec2::new(t, t * h / w),
            FovAxis::Y => Vec2::new(t * w / h, t),
            FovAxis::Smaller if w <= h => Vec2::new(t, t * h / w),
            FovAxis::Smaller => Vec2::new(t * w / h, t),
            FovAxis::Larger if w >= h => Vec2::new(t, t * h / w),
            FovAxis::Larger => Vec2::new(t * w / h, t),
            FovAxis::Diagonal => {
                let d = (w * w + h * h).sqrt();
                Vec2::new(t * w / d, t * h / d)
            }
        };
        Camera { to_world, tan_half, near_clip, far_clip, width, height }
    }

    /// A primary ray through film position `pos` (in pixels, (0,0) = top left); returns the
    /// ray (origin on the near plane, unit direction) and its maximum distance.
    #[inline]
    pub fn generate_ray(&self, pos: Vec2) -> (Ray, f32) {
        let u = pos.x / self.width as f32;
        let v = pos.y / self.height as f32;
        let d = Vec3::new((1.0 - 2.0 * u) * self.tan_half.x, (1.0 - 2.0 * v) * self.tan_half.y, 1.0).normalize();
        let inv_z = 1.0 / d.z;
        let o_cam = d * (self.near_clip * inv_z);
        let o = self.to_world.transform_point3(o_cam);
        let dw = self.to_world.transform_vector3(d);
        let len = dw.length();
        let tmax = (self.far_clip - self.near_clip) * inv_z * len;
        (Ray::new(o, dw / len), tmax)
    }
}
