//! Ray queries against the scene's shapes, behind a small trait so that another backend
//! (Embree, a wide BVH) can be added without touching the integrator. Every backend is built
//! from the shapes by [`build`] and reports hits as (shape, primitive, barycentrics, t); the
//! equality test against brute force (`accel/tests.rs`) runs unchanged for each backend.

pub mod bvh;
#[cfg(embree)]
pub mod embree;
#[cfg(test)]
mod tests;

use crate::geometry::mesh::{intersect_triangle, RayShear};
use crate::geometry::sdfgrid::SdfGrid;
use crate::geometry::shape::{Group, Instance, Shape, ShapeGeom};
use crate::geometry::sphere::Sphere;
use crate::geometry::transform::Transform;
use crate::geometry::{Hit, Ray};
use crate::math::{Vec2, Vec3};
use std::sync::Arc;

/// The geometry the acceleration structure tests rays against.
#[derive(Clone, Copy, Debug)]
pub enum PrimGeom {
    Triangle([Vec3; 3]),
    Sphere(Sphere),
    /// A voxel of an SDF grid (an index into [`SdfGrid::voxels`]).
    SdfVoxel(GridRef, u32),
    /// An instance of a shape group (an index into the backend's instances): traced by the
    /// backend itself, through the group's own structure.
    Instance(u32),
}

/// A shared SDF grid as a primitive refers to it: a pointer into an `Arc` that the backend
/// holding the primitive keeps (see [`Grids`]), so it outlives every query.
#[derive(Clone, Copy, Debug)]
pub struct GridRef(*const SdfGrid);

// SAFETY: the grid is immutable once built and kept alive by the backend's `Grids`.
unsafe impl Send for GridRef {}
unsafe impl Sync for GridRef {}

impl GridRef {
    #[inline]
    fn get(&self) -> &SdfGrid {
        // SAFETY: see the type's documentation.
        unsafe { &*self.0 }
    }
}

/// The SDF grids of a scene's shapes (instanced groups' included), held by a backend whose
/// primitives point at them.
pub struct Grids(#[allow(dead_code)] Vec<Arc<SdfGrid>>);

impl Grids {
    pub fn of(shapes: &[Shape]) -> Grids {
        fn collect<'a>(geoms: impl Iterator<Item = &'a ShapeGeom>, out: &mut Vec<Arc<SdfGrid>>) {
            for g in geoms {
                match g {
                    ShapeGeom::SdfGrid(g) => out.push(g.clone()),
                    // Member 0 stands for its instance's group.
                    ShapeGeom::Instanced(inst, 0) => collect(inst.group.members.iter(), out),
                    _ => {}
                }
            }
        }
        let mut out = Vec::new();
        collect(shapes.iter().map(|s| &s.geom), &mut out);
        Grids(out)
    }
}

/// The instances among the shapes: the index of each one's first member (its members are
/// that shape and the ones after it), its group and placement.
pub fn instances(shapes: &[Shape]) -> Vec<(u32, Arc<Instance>)> {
    shapes
        .iter()
        .enumerate()
        .filter_map(|(i, s)| match &s.geom {
            ShapeGeom::Instanced(inst, 0) => Some((i as u32, inst.clone())),
            _ => None,
        })
        .collect()
}

/// The distinct groups of `instances` (by identity, in order of first use), and for each
/// instance the index of its group among them.
pub fn distinct_groups(instances: &[(u32, Arc<Instance>)]) -> (Vec<Arc<Group>>, Vec<usize>) {
    let mut groups: Vec<Arc<Group>> = Vec::new();
    let index = instances
        .iter()
        .map(|(_, inst)| match groups.iter().position(|g| Arc::ptr_eq(g, &inst.group)) {
            Some(k) => k,
            None => {
                groups.push(inst.group.clone());
                groups.len() - 1
            }
        })
        .collect();
    (groups, index)
}

/// The primitives of a group's members, with ids (member, primitive).
pub(crate) fn group_primitives(group: &Group) -> (Vec<PrimGeom>, Vec<(u32, u32)>) {
    let (mut geoms, mut ids) = (Vec::new(), Vec::new());
    for (k, g) in group.members.iter().enumerate() {
        push_primitives(g, k as u32, &mut geoms, &mut ids);
    }
    (geoms, ids)
}

/// The ray in an instance's space: the same t reaches the same point.
#[inline]
pub fn ray_to_local(to_world: &Transform, ray: &Ray) -> Ray {
    Ray::new(to_world.inv.transform_point3(ray.o), to_world.inv.transform_vector3(ray.d))
}

impl PrimGeom {
    pub fn bounds(&self) -> Aabb {
        match self {
            PrimGeom::Triangle([a, b, c]) => Aabb { min: a.min(*b).min(*c), max: a.max(*b).max(*c) },
            PrimGeom::Sphere(s) => {
                Aabb { min: s.center - Vec3::splat(s.radius), max: s.center + Vec3::splat(s.radius) }
            }
            PrimGeom::SdfVoxel(g, k) => g.get().bounds[*k as usize],
            // Known to the backend that made it (see bvh.rs).
            PrimGeom::Instance(_) => Aabb::EMPTY,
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
            PrimGeom::SdfVoxel(g, k) => g.get().intersect_voxel(ray, *k, tmax).map(|t| (t, Vec2::ZERO)),
            // Traced by the backend that made it.
            PrimGeom::Instance(_) => None,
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
    /// Bytes the structure holds.
    fn memory_bytes(&self) -> usize;
}

/// The backends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AccelKind {
    /// The default: the BVH for scenes of fewer than [`AccelKind::AUTO_BVH_BELOW`]
    /// triangles, Embree's robust mode for larger ones (the BVH for all where Embree was not
    /// built in); both are watertight. Resolved by [`build`], which reports the one chosen.
    Auto,
    /// roulette's binned-SAH BVH (pure Rust).
    Bvh,
    /// Embree 3 in its robust mode (where it was found at build time: see `build.rs`).
    Embree,
    /// Embree 3 without its robust mode (Embree's default, as Mitsuba 3 uses it): faster,
    /// not watertight (see `accel/embree.rs`).
    EmbreeFast,
    /// Tests every primitive: the reference the others are checked against.
    BruteForce,
}

impl AccelKind {
    /// Whether this build has the Embree backend.
    pub const EMBREE: bool = cfg!(embree);

    /// Below this many triangles `auto` traces with the BVH. On the scenes of
    /// `bench/compare_mitsuba.py` (BENCHMARKS.md) the BVH renders 1.10–1.29× faster than
    /// robust Embree on the four of 14–36 triangles, the two are within the machine's noise
    /// on the bumpy sphere of 1k–16k, and Embree is 1.03–1.26× faster on the three of 4 484
    /// to 1 046 564: the threshold lies where neither leads.
    pub const AUTO_BVH_BELOW: usize = 1024;

    /// The default ([`AccelKind::Auto`]); `ROULETTE_ACCEL=auto|bvh|embree|embree-fast` in the
    /// environment overrides it (how the tests run on each backend).
    pub fn default_kind() -> AccelKind {
        match std::env::var("ROULETTE_ACCEL").ok().filter(|v| !v.is_empty()) {
            Some(v) => v.parse().unwrap_or_else(|e| {
                eprintln!("warning: ROULETTE_ACCEL={e}; tracing with the BVH");
                AccelKind::Bvh
            }),
            None => AccelKind::Auto,
        }
    }

    /// The backend `self` stands for on a scene of `triangles` triangles: `auto` resolved,
    /// every other kind itself.
    pub fn resolve(self, triangles: usize) -> AccelKind {
        match self {
            AccelKind::Auto if Self::EMBREE && triangles >= Self::AUTO_BVH_BELOW => AccelKind::Embree,
            AccelKind::Auto => AccelKind::Bvh,
            k => k,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            AccelKind::Auto => "auto",
            AccelKind::Bvh => "bvh",
            AccelKind::Embree => "embree",
            AccelKind::EmbreeFast => "embree-fast",
            AccelKind::BruteForce => "brute-force",
        }
    }
}

impl std::str::FromStr for AccelKind {
    type Err = String;
    fn from_str(s: &str) -> Result<AccelKind, String> {
        match s {
            "auto" => Ok(AccelKind::Auto),
            "bvh" => Ok(AccelKind::Bvh),
            "embree" if Self::EMBREE => Ok(AccelKind::Embree),
            "embree-fast" if Self::EMBREE => Ok(AccelKind::EmbreeFast),
            "embree" | "embree-fast" => Err(format!(
                "{s}: this roulette was built without Embree (install libembree-dev and rebuild; see the README's Set-up)"
            )),
            "brute-force" => Ok(AccelKind::BruteForce),
            _ => Err(format!("{s}: expected auto, bvh, embree or embree-fast")),
        }
    }
}

/// Whether a ray is one: a finite origin and direction (below Embree's 1.8e18, as its
/// `RayK::valid` asks) and a t range that is not NaN. Every backend finds no hit along a ray
/// that is not one, and no light arrives along it (occluded), instead of Embree's assertion
/// aborting the process. Only a bug makes such a ray (a NaN direction: the sample is then
/// NaN too, and counted and dropped by the integrator); this keeps one from ending the render.
#[inline]
pub fn valid_ray(ray: &Ray, tmax: f32) -> bool {
    // (cmple is false for NaN.)
    let large = Vec3::splat(1.844e18);
    ray.o.abs().cmple(large).all() && ray.d.abs().cmple(large).all() && !tmax.is_nan()
}

/// Builds the chosen backend over the shapes, and says which it is: `auto` resolved by the
/// shapes' triangle count, the BVH where Embree is not built in or fails (with the reason).
pub fn build(kind: AccelKind, shapes: &[Shape]) -> (Box<dyn Accel>, AccelKind, Option<String>) {
    let kind = kind.resolve(shapes.iter().map(|s| s.geom.triangle_count()).sum());
    match kind {
        AccelKind::Auto | AccelKind::Bvh => (Box::new(bvh::Bvh::build(shapes)), AccelKind::Bvh, None),
        #[cfg(embree)]
        AccelKind::Embree | AccelKind::EmbreeFast => match embree::Embree::build(shapes, kind == AccelKind::Embree) {
            Ok(e) => (Box::new(e), kind, None),
            Err(e) => (
                Box::new(bvh::Bvh::build(shapes)),
                AccelKind::Bvh,
                Some(format!("{}; tracing with the BVH instead", crate::error_text(&e))),
            ),
        },
        #[cfg(not(embree))]
        AccelKind::Embree | AccelKind::EmbreeFast => (
            Box::new(bvh::Bvh::build(shapes)),
            AccelKind::Bvh,
            Some("built without Embree; tracing with the BVH".into()),
        ),
        AccelKind::BruteForce => (Box::new(BruteForce::build(shapes)), kind, None),
    }
}

/// Every primitive of the shapes (a triangle of a mesh, a sphere, a voxel of an SDF grid)
/// with its (shape, primitive) id: the one place where shapes are flattened for the
/// backends. A backend that keeps the primitives must keep the shapes' [`Grids`] too.
pub(crate) fn primitives(shapes: &[Shape]) -> (Vec<PrimGeom>, Vec<(u32, u32)>) {
    let mut geoms = Vec::new();
    let mut ids = Vec::new();
    for (si, s) in shapes.iter().enumerate() {
        push_primitives(&s.geom, si as u32, &mut geoms, &mut ids);
    }
    (geoms, ids)
}

/// Appends the primitives of `geom` with ids (`id`, primitive). Instances have none here:
/// each backend traces them through their group ([`instances`], [`group_primitives`]).
fn push_primitives(geom: &ShapeGeom, id: u32, geoms: &mut Vec<PrimGeom>, ids: &mut Vec<(u32, u32)>) {
    match geom {
        ShapeGeom::Mesh(m) => {
            for t in 0..m.indices.len() {
                geoms.push(PrimGeom::Triangle(m.triangle(t)));
                ids.push((id, t as u32));
            }
        }
        ShapeGeom::Sphere(sp) => {
            geoms.push(PrimGeom::Sphere(*sp));
            ids.push((id, 0));
        }
        ShapeGeom::SdfGrid(g) => {
            let r = GridRef(Arc::as_ptr(g));
            for k in 0..g.voxels.len() as u32 {
                geoms.push(PrimGeom::SdfVoxel(r, k));
                ids.push((id, k));
            }
        }
        ShapeGeom::Instanced(..) => {}
    }
}

/// A group's primitives and their (member, primitive) ids.
type GroupPrims = (Vec<PrimGeom>, Vec<(u32, u32)>);

/// The obvious answer: test every primitive (an instance's in its group's space). Used to
/// check the other backends.
pub struct BruteForce {
    prims: Vec<PrimGeom>,
    ids: Vec<(u32, u32)>,
    /// Per instance: its first member's shape index, placement, and group's primitives.
    instances: Vec<(u32, Transform, Arc<GroupPrims>)>,
    _grids: Grids,
}

impl BruteForce {
    pub fn build(shapes: &[Shape]) -> BruteForce {
        let (prims, ids) = primitives(shapes);
        let inst = self::instances(shapes);
        let (groups, which) = distinct_groups(&inst);
        let group_prims: Vec<_> = groups.iter().map(|g| Arc::new(group_primitives(g))).collect();
        let instances =
            inst.iter().zip(which).map(|((base, i), k)| (*base, i.to_world, group_prims[k].clone())).collect();
        BruteForce { prims, ids, instances, _grids: Grids::of(shapes) }
    }

    fn nearest(prims: &[PrimGeom], ids: &[(u32, u32)], ray: &Ray, tmax: f32) -> Option<Hit> {
        let sh = RayShear::new(ray.d);
        let mut best: Option<Hit> = None;
        let mut tmax = tmax;
        for (p, &(shape, prim)) in prims.iter().zip(ids) {
            if let Some((t, uv)) = p.intersect(ray, &sh, tmax) {
                tmax = t;
                best = Some(Hit { t, shape, prim, uv });
            }
        }
        best
    }
}

impl Accel for BruteForce {
    fn intersect(&self, ray: &Ray, tmax: f32) -> Option<Hit> {
        let mut best = Self::nearest(&self.prims, &self.ids, ray, tmax);
        for (base, xf, g) in &self.instances {
            let local = ray_to_local(xf, ray);
            if let Some(h) = Self::nearest(&g.0, &g.1, &local, best.map_or(tmax, |b| b.t)) {
                best = Some(Hit { shape: base + h.shape, ..h });
            }
        }
        best
    }
    fn occluded(&self, ray: &Ray, tmax: f32) -> bool {
        let sh = RayShear::new(ray.d);
        self.prims.iter().any(|p| p.intersect(ray, &sh, tmax).is_some())
            || self.instances.iter().any(|(_, xf, g)| {
                let local = ray_to_local(xf, ray);
                let sh = RayShear::new(local.d);
                g.0.iter().any(|p| p.intersect(&local, &sh, tmax).is_some())
            })
    }
    fn memory_bytes(&self) -> usize {
        self.prims.len() * std::mem::size_of::<PrimGeom>() + self.ids.len() * 8
    }
}
