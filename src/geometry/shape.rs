//! Render-time shapes: a triangle mesh, an analytic sphere, an SDF grid, or a member of an
//! instanced shape group, with its material and emitter.

use crate::accel::Aabb;
use crate::geometry::mesh::TriangleMesh;
use crate::geometry::sdfgrid::SdfGrid;
use crate::geometry::sphere::Sphere;
use crate::geometry::transform::Transform;
use crate::geometry::{Ray, SurfaceInteraction};
use crate::math::{Frame, Vec2, Vec3};
use std::sync::Arc;

#[derive(Clone, Debug)]
pub enum ShapeGeom {
    Mesh(TriangleMesh),
    Sphere(Sphere),
    /// Mitsuba's `sdfgrid` (shared: the grid's samples are not copied with the shape).
    SdfGrid(Arc<SdfGrid>),
    /// Member `.1` of an instance of a shape group: the member's geometry stays in the
    /// group's space, shared by every instance, and the accelerators trace it there (one
    /// acceleration structure per group, the rays transformed into it per instance).
    Instanced(Arc<Instance>, u32),
}

/// A `shapegroup`: its members' geometry in the group's own space (meshes, spheres, SDF
/// grids; never instances), shared by its instances.
#[derive(Debug)]
pub struct Group {
    pub members: Vec<ShapeGeom>,
    /// Each member's bounds in the group's space (computed once, not per instance).
    pub bounds: Vec<Aabb>,
}

impl Group {
    pub fn new(members: Vec<ShapeGeom>) -> Group {
        let bounds = members.iter().map(|m| m.bounds()).collect();
        Group { members, bounds }
    }
}

/// An `instance` of a group: the group, placed in the world by `to_world`. An instance's
/// members are consecutive shapes of the scene, member 0 first.
#[derive(Debug)]
pub struct Instance {
    pub group: Arc<Group>,
    pub to_world: Transform,
}

impl ShapeGeom {
    /// World-space bounds.
    pub fn bounds(&self) -> Aabb {
        match self {
            ShapeGeom::Mesh(m) => m.positions.iter().fold(Aabb::EMPTY, |b, p| b.grow(*p)),
            ShapeGeom::Sphere(s) => {
                Aabb { min: s.center - Vec3::splat(s.radius), max: s.center + Vec3::splat(s.radius) }
            }
            ShapeGeom::SdfGrid(g) => g.world_bounds(),
            ShapeGeom::Instanced(inst, k) => inst.to_world.bounds(&inst.group.bounds[*k as usize]),
        }
    }

    /// Triangles (an instance's count as often as it is instanced).
    pub fn triangle_count(&self) -> usize {
        match self {
            ShapeGeom::Mesh(m) => m.indices.len(),
            ShapeGeom::Sphere(_) | ShapeGeom::SdfGrid(_) => 0,
            ShapeGeom::Instanced(inst, k) => inst.group.members[*k as usize].triangle_count(),
        }
    }
}

#[derive(Clone, Debug)]
pub struct Shape {
    pub geom: ShapeGeom,
    /// Index into the scene's materials.
    pub material: u32,
    /// Index into the scene's lights when the shape carries an area emitter.
    pub light: Option<u32>,
    /// Mitsuba's flip_normals: inverts the side that is "front" (for BSDFs and emitters).
    pub flip_normals: bool,
    /// Name for messages (the XML id, or "shape #i").
    pub name: String,
    /// For a `rectangle` with orthogonal edges: corner and the two edge vectors, so that
    /// lights can sample it by solid angle.
    pub rect: Option<[Vec3; 3]>,
    /// A sphere's local axes in the world (the rotation of its to_world), for Mitsuba's
    /// parametrisation, which follows them; None: the world axes.
    pub axes: Option<Box<crate::math::Mat3>>,
    /// The absorbing media on its two sides, if it bounds any (Mitsuba's `interior` and
    /// `exterior` media; see [`ShapeMedia`]).
    pub medium: Option<ShapeMedia>,
}

/// The media a shape separates, each an absorbing medium's extinction σt (per unit length;
/// None: no medium, i.e. vacuum). A ray that crosses the shape enters `interior` when it goes
/// against the (oriented) geometric normal and `exterior` otherwise, as Mitsuba's
/// `target_medium` decides; shapes without media leave the ray in its medium.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeMedia {
    pub interior: Option<Vec3>,
    pub exterior: Option<Vec3>,
}

impl Shape {
    /// A world direction in the shape's own axes ([`Shape::axes`]).
    #[inline]
    fn to_local(&self, v: Vec3) -> Vec3 {
        self.axes.as_ref().map_or(v, |r| r.transpose() * v)
    }

    /// A direction in the shape's own axes in the world.
    #[inline]
    fn to_world(&self, v: Vec3) -> Vec3 {
        self.axes.as_ref().map_or(v, |r| **r * v)
    }

    /// Surface area, for area lights (an SDF grid or an instance has none: neither can emit,
    /// as in Mitsuba).
    pub fn area(&self) -> f32 {
        match &self.geom {
            ShapeGeom::Mesh(m) => (0..m.indices.len()).map(|i| m.triangle_area(i)).sum(),
            ShapeGeom::Sphere(s) => s.area(),
            ShapeGeom::SdfGrid(_) | ShapeGeom::Instanced(..) => 0.0,
        }
    }

    /// ∂p/∂u and ∂p/∂v at a hit, as Mitsuba defines them: from a triangle's texture
    /// coordinates (the geometric normal's coordinate system without them); on a sphere
    /// 2πr(−y, x, 0) and πr(z cos φ, z sin φ, −sin θ) at the unit point (x, y, z); an
    /// instance's are its member's, transformed.
    pub fn dp_duv(&self, prim: u32, p: Vec3) -> (Vec3, Vec3) {
        self.dp_duv_of(&self.geom, prim, p)
    }

    fn dp_duv_of(&self, geom: &ShapeGeom, prim: u32, p: Vec3) -> (Vec3, Vec3) {
        match geom {
            ShapeGeom::Mesh(m) => m.dp_duv(prim as usize),
            ShapeGeom::Sphere(s) => {
                let l = self.to_local((p - s.center) / s.radius);
                let rxy = (l.x * l.x + l.y * l.y).sqrt();
                let (sin_phi, cos_phi) = if rxy > 0.0 { (l.y / rxy, l.x / rxy) } else { (0.0, 1.0) };
                let tau = 2.0 * std::f32::consts::PI * s.radius;
                let dv = Vec3::new(l.z * cos_phi, l.z * sin_phi, -rxy) * (std::f32::consts::PI * s.radius);
                (self.to_world(Vec3::new(-l.y, l.x, 0.0) * tau), self.to_world(dv))
            }
            // No parametrisation (as in Mitsuba): the normal's coordinate system.
            ShapeGeom::SdfGrid(g) => {
                let ray = Ray::new(p, Vec3::ZERO);
                let (_, _, ng, _) = g.surface(prim, &ray, 0.0);
                let f = Frame::from_normal(ng);
                (f.s, f.t)
            }
            ShapeGeom::Instanced(inst, k) => {
                let xf = &inst.to_world;
                let (du, dv) = self.dp_duv_of(&inst.group.members[*k as usize], prim, xf.inv.transform_point3(p));
                (xf.vector(du), xf.vector(dv))
            }
        }
    }

    /// Full interaction at t along `ray` at a hit of primitive `sub` (triangle index, 0 for
    /// spheres, the voxel for SDF grids). The uv
    /// is computed only `with_uv` (for spheres it costs an atan2 and an acos); otherwise it
    /// is zero. The shading frame's tangent follows Mitsuba's ∂p/∂u only `with_tangent` (the
    /// material is anisotropic or perturbs the frame); otherwise any frame around the
    /// shading normal serves, and the cheapest is taken.
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn interaction(
        &self,
        shape_index: u32,
        sub: u32,
        b: Vec2,
        ray: &Ray,
        t: f32,
        with_uv: bool,
        with_tangent: bool,
    ) -> SurfaceInteraction {
        self.interaction_of(&self.geom, shape_index, sub, b, ray, t, with_uv, with_tangent)
    }

    #[inline]
    #[allow(clippy::too_many_arguments)]
    fn interaction_of(
        &self,
        geom: &ShapeGeom,
        shape_index: u32,
        sub: u32,
        b: Vec2,
        ray: &Ray,
        t: f32,
        with_uv: bool,
        with_tangent: bool,
    ) -> SurfaceInteraction {
        match geom {
            ShapeGeom::Mesh(m) => {
                let (p, p_error, ng, frame) = m.surface(sub as usize, b, self.flip_normals, with_tangent);
                let uv = if with_uv { m.uv_at(sub as usize, b) } else { Vec2::ZERO };
                SurfaceInteraction { p, p_error, ng, frame, uv, t, shape: shape_index, prim: sub }
            }
            ShapeGeom::Sphere(s) => {
                let (p, p_error, n) = s.surface(ray.at(t));
                let uv = if with_uv { Sphere::uv(self.to_local(n)) } else { Vec2::ZERO };
                let n = if self.flip_normals { -n } else { n };
                // Mitsuba's ∂p/∂u of a sphere is azimuthal: (−y, x, 0) about the centre, in
                // the sphere's own axes.
                let frame = if with_tangent {
                    let d = self.to_local(p - s.center);
                    Frame::with_tangent(n, self.to_world(Vec3::new(-d.y, d.x, 0.0)))
                } else {
                    Frame::from_normal(n)
                };
                SurfaceInteraction { p, p_error, ng: n, frame, uv, t, shape: shape_index, prim: 0 }
            }
            ShapeGeom::SdfGrid(g) => {
                let (p, p_error, ng, ns) = g.surface(sub, ray, t);
                let (ng, ns) = if self.flip_normals { (-ng, -ns) } else { (ng, ns) };
                let frame = Frame::from_normal(ns);
                SurfaceInteraction { p, p_error, ng, frame, uv: Vec2::ZERO, t, shape: shape_index, prim: sub }
            }
            ShapeGeom::Instanced(inst, k) => {
                // The member's interaction in the group's space, on the ray as the accelerator
                // traced it there (same t), then placed in the world: points by to_world (with
                // their error bound), normals by its inverse transpose, tangents by to_world,
                // as Mitsuba's instance does.
                let xf = &inst.to_world;
                let local = crate::accel::ray_to_local(xf, ray);
                let member = &inst.group.members[*k as usize];
                let l = self.interaction_of(member, shape_index, sub, b, &local, t, with_uv, with_tangent);
                // The error bound carries the member's own, through to_world, plus what moving a
                // spawned ray's origin back into the group's space rounds off (pbrt-v4 moves the
                // origin for this; roulette widens the bound), so that a ray leaving the surface
                // cannot land behind it in the instance's space.
                let (p, p_error) = xf.point_with_error(l.p, l.p_error);
                let p_error = p_error + xf.carry_error(xf.inverse_point_error(p));
                let ng = xf.normal(l.ng).normalize();
                let ns = xf.normal(l.frame.n).normalize();
                let frame =
                    if with_tangent { Frame::with_tangent(ns, xf.vector(l.frame.s)) } else { Frame::from_normal(ns) };
                SurfaceInteraction { p, p_error, ng, frame, ..l }
            }
        }
    }
}
