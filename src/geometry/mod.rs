//! Rays, surface interactions and robust ray spawning.
//!
//! Spawned rays are offset from the surface by the floating-point error bound of the hit
//! point (pbrt-v4, "Robust spawned ray origins"), never by a fixed epsilon: the bound is
//! projected on the geometric normal and the origin is rounded away from the surface.

pub mod mesh;
pub mod sdfgrid;
pub mod shape;
pub mod sphere;
pub mod transform;

use crate::math::{next_float_down, next_float_up, Frame, Vec2, Vec3};

#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub o: Vec3,
    pub d: Vec3,
}

impl Ray {
    pub fn new(o: Vec3, d: Vec3) -> Ray {
        Ray { o, d }
    }
    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.o + self.d * t
    }
}

/// Where a ray hit a primitive: enough to rebuild the full interaction later.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    pub t: f32,
    /// The shape hit, and the primitive within it (triangle index; 0 for a sphere).
    pub shape: u32,
    pub prim: u32,
    /// Barycentrics (b1, b2) for triangles; unused for spheres.
    pub uv: Vec2,
}

/// A point on a surface, with everything shading needs.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceInteraction {
    pub p: Vec3,
    /// Conservative bound on the absolute error of each coordinate of `p`.
    pub p_error: Vec3,
    /// Geometric normal, oriented as the shape defines it (outward, or flipped by flip_normals).
    pub ng: Vec3,
    /// Shading frame (z = shading normal, same hemisphere as ng; x, y the tangents).
    pub frame: Frame,
    /// Surface parametrisation at the hit (texture coordinates).
    pub uv: Vec2,
    pub t: f32,
    pub shape: u32,
    /// The primitive hit within the shape (a mesh's triangle; 0 for a sphere).
    pub prim: u32,
}

/// Offsets `p` along the normal by the error bound, to the side of `w`, rounding outward.
#[inline(always)]
pub fn offset_ray_origin(p: Vec3, p_error: Vec3, n: Vec3, w: Vec3) -> Vec3 {
    let d = n.abs().dot(p_error);
    let mut offset = n * d;
    if w.dot(n) < 0.0 {
        offset = -offset;
    }
    let mut po = p + offset;
    for i in 0..3 {
        if offset[i] > 0.0 {
            po[i] = next_float_up(po[i]);
        } else if offset[i] < 0.0 {
            po[i] = next_float_down(po[i]);
        }
    }
    po
}

impl SurfaceInteraction {
    /// A ray leaving the surface in direction `d`.
    #[inline]
    pub fn spawn_ray(&self, d: Vec3) -> Ray {
        Ray::new(offset_ray_origin(self.p, self.p_error, self.ng, d), d)
    }
}

/// 1 − ε for shadow rays: the segment stops just short of its target, whose own origin error
/// is already accounted for by offsetting the target.
pub const SHADOW_EPSILON: f32 = 1e-4;

/// A shadow ray from an offset origin to an (offset) target point; tmax in units of `d`.
pub fn spawn_ray_to(p_from: Vec3, err_from: Vec3, n_from: Vec3, p_to: Vec3, err_to: Vec3, n_to: Vec3) -> (Ray, f32) {
    let o = offset_ray_origin(p_from, err_from, n_from, p_to - p_from);
    let target = if n_to == Vec3::ZERO { p_to } else { offset_ray_origin(p_to, err_to, n_to, o - p_to) };
    let d = target - o;
    (Ray::new(o, d), 1.0 - SHADOW_EPSILON)
}
