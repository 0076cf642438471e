//! Ray queries against the scene's primitives, behind a small trait so that another backend
//! (Embree, a wide BVH) can be added without touching the integrator.

pub mod bvh;

use crate::geometry::mesh::{intersect_triangle, RayShear};
use crate::geometry::sphere::Sphere;
use crate::geometry::{Hit, Ray};
use crate::math::{Vec2, Vec3};

/// The geometry the acceleration structure tests rays against.
#[derive(Clone, Copy, Debug)]
pub enum PrimGeom {
    Triangle([Vec3; 3]),
    Sphere(Sphere),
}

impl PrimGeom {
    pub fn bounds(&self) -> Aabb {
        match self {
            PrimGeom::Triangle([a, b, c]) => Aabb { min: a.min(*b).min(*c), max: a.max(*b).max(*c) },
            PrimGeom::Sphere(s) => {
                Aabb { min: s.center - Vec3::splat(s.radius), max: s.center + Vec3::splat(s.radius) }
            }
        }
    }

    /// (t, uv) of the nearest hit in (0, tmax).
    #[inline]
    pub fn intersect(&self, ray: &Ray, sh: &RayShear, tmax: f32) -> Option<(f32, Vec2)> {
        match self {
            PrimGeom::Triangle([a, b, c]) => {
                intersect_triangle(ray, sh, tmax, *a, *b, *c).map(|(t, b1, b2)| (t, Vec2::new(b1, b2)))
            }
            PrimGeom::Sphere(s) => s.intersect(ray, tmax).map(|t| (t, Vec2::ZERO)),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    pub const EMPTY: Aabb = Aabb { min: Vec3::splat(f32::INFINITY), max: Vec3::splat(f32::NEG_INFINITY) };
    pub fn union(&self, o: &Aabb) -> Aabb {
        Aabb { min: self.min.min(o.min), max: self.max.max(o.max) }
    }
    pub fn grow(&self, p: Vec3) -> Aabb {
        Aabb { min: self.min.min(p), max: self.max.max(p) }
    }
    pub fn centroid(&self) -> Vec3 {
        0.5 * (self.min + self.max)
    }
    pub fn area(&self) -> f32 {
        let d = (self.max - self.min).max(Vec3::ZERO);
        2.0 * (d.x * d.y + d.y * d.z + d.z * d.x)
    }
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x
    }
}

/// What every acceleration structure answers.
pub trait Accel: Send + Sync {
    /// Nearest hit with t in (0, tmax).
    fn intersect(&self, ray: &Ray, tmax: f32) -> Option<Hit>;
    /// Whether anything is hit with t in (0, tmax).
    fn occluded(&self, ray: &Ray, tmax: f32) -> bool;
}

/// The obvious answer: test every primitive. Used to check the BVH.
pub struct BruteForce {
    pub prims: Vec<PrimGeom>,
}

impl Accel for BruteForce {
    fn intersect(&self, ray: &Ray, tmax: f32) -> Option<Hit> {
        let sh = RayShear::new(ray.d);
        let mut best: Option<Hit> = None;
        let mut tmax = tmax;
        for (i, p) in self.prims.iter().enumerate() {
            if let Some((t, uv)) = p.intersect(ray, &sh, tmax) {
                tmax = t;
                best = Some(Hit { t, prim: i as u32, uv });
            }
        }
        best
    }
    fn occluded(&self, ray: &Ray, tmax: f32) -> bool {
        let sh = RayShear::new(ray.d);
        self.prims.iter().any(|p| p.intersect(ray, &sh, tmax).is_some())
    }
}
