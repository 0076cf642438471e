//! Embree 3 (Intel's ray tracing kernels, what Mitsuba 3 and Cycles trace with) behind
//! [`Accel`]: built when the build script finds `libembree3` (Debian's `libembree-dev`), and
//! chosen with `--accel embree` (and by the default, `auto`, for scenes of 1024 triangles or more).
//!
//! - Every mesh is one triangle geometry (vertices and indices copied into Embree's padded
//!   buffers), attached with its shape's index as geometry ID, so a hit names (shape,
//!   triangle) as the other backends do; Embree's (u, v) are the barycentrics of the second
//!   and third vertex, roulette's (b1, b2). Spheres go through roulette's own sphere test:
//!   up to [`DIRECT_SPHERES`] of them are tested after Embree's traversal, more are one user
//!   geometry each, whose callbacks run that test. An SDF grid is one user geometry whose
//!   primitives are its voxels, tested by roulette's voxel test.
//! - The scene is committed with `RTC_SCENE_FLAG_ROBUST` (conservative traversal and
//!   triangle tests: 3 of 6 million rays aimed at shared edges of a closed box pass between
//!   their triangles, 0.2–3% of rays aimed at vertices), or for `--accel embree-fast` without
//!   it (Embree's default, as Mitsuba 3 commits its scenes: 1.09–1.21× faster, and 6% of rays
//!   aimed at shared edges pass through; BENCHMARKS.md, "Embree without its robust mode"), at
//!   medium build quality, whose builder is deterministic: a ray's hit does not depend on the
//!   thread count, nor on the run.
//! - Queries are `rtcIntersect1` and `rtcOccluded1` with t in \[0, tmax\]; roulette offsets
//!   spawned rays' origins by the hit point's error bound (see [`crate::geometry`]), computed
//!   from the barycentrics as with the other backends.

use super::{Accel, Grids};
use crate::geometry::sdfgrid::SdfGrid;
use crate::geometry::shape::{Shape, ShapeGeom};
use crate::geometry::sphere::Sphere;
use crate::geometry::{Hit, Ray};
use crate::math::{Vec2, Vec3};
use anyhow::{bail, Result};
use std::ffi::c_void;
use std::os::raw::{c_char, c_int, c_uint};
use std::sync::atomic::{AtomicIsize, Ordering};

#[allow(non_camel_case_types)]
type RTCDevice = *mut c_void;
#[allow(non_camel_case_types)]
type RTCScene = *mut c_void;
#[allow(non_camel_case_types)]
type RTCGeometry = *mut c_void;

const RTC_GEOMETRY_TYPE_TRIANGLE: c_uint = 0;
const RTC_GEOMETRY_TYPE_USER: c_uint = 120;
const RTC_GEOMETRY_TYPE_INSTANCE: c_uint = 121;
const RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR: c_uint = 0x9234;
const RTC_BUFFER_TYPE_INDEX: c_uint = 0;
const RTC_BUFFER_TYPE_VERTEX: c_uint = 1;
const RTC_FORMAT_UINT3: c_uint = 0x5003;
const RTC_FORMAT_FLOAT3: c_uint = 0x9003;
const RTC_SCENE_FLAG_NONE: c_uint = 0;
const RTC_SCENE_FLAG_ROBUST: c_uint = 1 << 2;
const RTC_BUILD_QUALITY_MEDIUM: c_uint = 1;
const RTC_INVALID_GEOMETRY_ID: c_uint = u32::MAX;

/// The start of every ray's interval. roulette's intervals are open, (0, tmax): a spawned
/// ray whose origin lies exactly on its surface (a coordinate 0 has no rounding error, so
/// the floor y = 0 gets no offset) meets that surface at t = 0, which Embree's closed
/// interval [tnear, tfar] would report; a tiny positive tnear excludes it (not
/// `f32::MIN_POSITIVE`, whose product with a small triangle's determinant underflows to 0).
const TNEAR: f32 = 1e-30;

/// `RTCRay` (Embree 3.13, 16-byte aligned).
#[repr(C, align(16))]
#[derive(Clone, Copy)]
struct RTCRay {
    org: [f32; 3],
    tnear: f32,
    dir: [f32; 3],
    time: f32,
    tfar: f32,
    mask: c_uint,
    id: c_uint,
    flags: c_uint,
}

/// `RTCHit` with one instance level (`RTC_MAX_INSTANCE_LEVEL_COUNT` = 1, as Debian builds it).
#[repr(C, align(16))]
#[derive(Clone, Copy)]
struct RTCHit {
    ng: [f32; 3],
    u: f32,
    v: f32,
    prim_id: c_uint,
    geom_id: c_uint,
    inst_id: [c_uint; 1],
}

#[repr(C)]
#[derive(Clone, Copy)]
struct RTCRayHit {
    ray: RTCRay,
    hit: RTCHit,
}

/// `RTCIntersectContext` (one instance level, no minimum width).
#[repr(C)]
struct RTCIntersectContext {
    flags: c_uint,
    filter: *const c_void,
    inst_id: [c_uint; 1],
}

impl RTCIntersectContext {
    /// What `rtcInitIntersectContext` (an inline function of the header) sets.
    fn new() -> RTCIntersectContext {
        RTCIntersectContext { flags: 0, filter: std::ptr::null(), inst_id: [RTC_INVALID_GEOMETRY_ID] }
    }
}

#[repr(C, align(16))]
struct RTCBounds {
    lower: [f32; 3],
    align0: f32,
    upper: [f32; 3],
    align1: f32,
}

#[repr(C)]
struct RTCBoundsFunctionArguments {
    geometry_user_ptr: *mut c_void,
    prim_id: c_uint,
    time_step: c_uint,
    bounds_o: *mut RTCBounds,
}

#[repr(C)]
struct RTCIntersectFunctionNArguments {
    valid: *mut c_int,
    geometry_user_ptr: *mut c_void,
    prim_id: c_uint,
    context: *mut RTCIntersectContext,
    rayhit: *mut RTCRayHit,
    n: c_uint,
    geom_id: c_uint,
}

#[repr(C)]
struct RTCOccludedFunctionNArguments {
    valid: *mut c_int,
    geometry_user_ptr: *mut c_void,
    prim_id: c_uint,
    context: *mut RTCIntersectContext,
    ray: *mut RTCRay,
    n: c_uint,
    geom_id: c_uint,
}

#[link(name = "embree3")]
extern "C" {
    fn rtcNewDevice(config: *const c_char) -> RTCDevice;
    fn rtcReleaseDevice(device: RTCDevice);
    fn rtcGetDeviceError(device: RTCDevice) -> c_int;
    fn rtcSetDeviceMemoryMonitorFunction(
        device: RTCDevice,
        f: extern "C" fn(*mut c_void, isize, bool) -> bool,
        user: *mut c_void,
    );
    fn rtcNewScene(device: RTCDevice) -> RTCScene;
    fn rtcReleaseScene(scene: RTCScene);
    fn rtcSetSceneFlags(scene: RTCScene, flags: c_uint);
    fn rtcSetSceneBuildQuality(scene: RTCScene, quality: c_uint);
    fn rtcCommitScene(scene: RTCScene);
    fn rtcAttachGeometryByID(scene: RTCScene, geometry: RTCGeometry, id: c_uint);
    fn rtcNewGeometry(device: RTCDevice, kind: c_uint) -> RTCGeometry;
    fn rtcReleaseGeometry(geometry: RTCGeometry);
    fn rtcCommitGeometry(geometry: RTCGeometry);
    fn rtcSetNewGeometryBuffer(
        geometry: RTCGeometry,
        kind: c_uint,
        slot: c_uint,
        format: c_uint,
        stride: usize,
        count: usize,
    ) -> *mut c_void;
    fn rtcSetGeometryUserData(geometry: RTCGeometry, ptr: *mut c_void);
    fn rtcSetGeometryUserPrimitiveCount(geometry: RTCGeometry, count: c_uint);
    fn rtcSetGeometryBoundsFunction(
        geometry: RTCGeometry,
        f: extern "C" fn(*const RTCBoundsFunctionArguments),
        user: *mut c_void,
    );
    fn rtcSetGeometryIntersectFunction(geometry: RTCGeometry, f: extern "C" fn(*const RTCIntersectFunctionNArguments));
    fn rtcSetGeometryOccludedFunction(geometry: RTCGeometry, f: extern "C" fn(*const RTCOccludedFunctionNArguments));
    fn rtcSetGeometryInstancedScene(geometry: RTCGeometry, scene: RTCScene);
    fn rtcSetGeometryTransform(geometry: RTCGeometry, time_step: c_uint, format: c_uint, xfm: *const c_void);
    fn rtcIntersect1(scene: RTCScene, context: *mut RTCIntersectContext, rayhit: *mut RTCRayHit);
    fn rtcOccluded1(scene: RTCScene, context: *mut RTCIntersectContext, ray: *mut RTCRay);
}

/// Embree's memory monitor: adds what the device allocates (and subtracts what it frees) to
/// the counter at `user`, so that [`Accel::memory_bytes`] reports Embree's BVH and buffers.
extern "C" fn count_memory(user: *mut c_void, bytes: isize, _post: bool) -> bool {
    // SAFETY: `user` is the boxed counter of the Embree that owns the device (Embree::memory).
    unsafe { (*(user as *const AtomicIsize)).fetch_add(bytes, Ordering::Relaxed) };
    true
}

extern "C" fn sphere_bounds(args: *const RTCBoundsFunctionArguments) {
    // SAFETY: Embree passes valid arguments; the user pointer is a sphere of Embree::spheres,
    // which lives as long as the scene.
    unsafe {
        let a = &*args;
        let s = &*(a.geometry_user_ptr as *const Sphere);
        let r = Vec3::splat(s.radius);
        *a.bounds_o =
            RTCBounds { lower: (s.center - r).into(), align0: 0.0, upper: (s.center + r).into(), align1: 0.0 };
    }
}

/// The ray of an `RTCRay` as roulette's, and its t range.
fn ray_of(r: &RTCRay) -> Ray {
    Ray::new(Vec3::from(r.org), Vec3::from(r.dir))
}

/// A user geometry's intersection callback: `test(data, ray, prim, tfar)` is the nearest t
/// below tfar of primitive `prim` of the geometry whose user data is `data`.
///
/// # Safety
/// `args` must be Embree's, for a geometry whose user pointer points at a live `T`.
unsafe fn user_intersect<T>(
    args: *const RTCIntersectFunctionNArguments,
    test: impl Fn(&T, &Ray, u32, f32) -> Option<f32>,
) {
    // rtcIntersect1 calls with N = 1, whose RTCRayHitN is laid out as an RTCRayHit.
    let a = &*args;
    if a.n != 1 || *a.valid == 0 {
        return;
    }
    let data = &*(a.geometry_user_ptr as *const T);
    let rh = &mut *a.rayhit;
    if let Some(t) = test(data, &ray_of(&rh.ray), a.prim_id, rh.ray.tfar) {
        if t >= rh.ray.tnear {
            rh.ray.tfar = t;
            // roulette computes the normal from the hit itself; Embree's is not read.
            let inst_id = [(*a.context).inst_id[0]];
            rh.hit = RTCHit { ng: [0.0; 3], u: 0.0, v: 0.0, prim_id: a.prim_id, geom_id: a.geom_id, inst_id };
        }
    }
}

/// A user geometry's occlusion callback, as [`user_intersect`] for an `RTCRay`.
///
/// # Safety
/// As for [`user_intersect`].
unsafe fn user_occluded<T>(
    args: *const RTCOccludedFunctionNArguments,
    test: impl Fn(&T, &Ray, u32, f32) -> Option<f32>,
) {
    let a = &*args;
    if a.n != 1 || *a.valid == 0 {
        return;
    }
    let data = &*(a.geometry_user_ptr as *const T);
    let r = &mut *a.ray;
    if test(data, &ray_of(r), a.prim_id, r.tfar).is_some_and(|t| t >= r.tnear) {
        r.tfar = f32::NEG_INFINITY;
    }
}

extern "C" fn sphere_intersect(args: *const RTCIntersectFunctionNArguments) {
    // SAFETY: the user pointer is a sphere of Embree::spheres, alive with the scene.
    unsafe { user_intersect(args, |s: &Sphere, ray, _, tmax| s.intersect(ray, tmax)) }
}

extern "C" fn sphere_occluded(args: *const RTCOccludedFunctionNArguments) {
    // SAFETY: as in sphere_intersect.
    unsafe { user_occluded(args, |s: &Sphere, ray, _, tmax| s.intersect(ray, tmax)) }
}

extern "C" fn voxel_bounds(args: *const RTCBoundsFunctionArguments) {
    // SAFETY: Embree passes valid arguments; the user pointer is a grid of Embree::_grids.
    unsafe {
        let a = &*args;
        let g = &*(a.geometry_user_ptr as *const SdfGrid);
        let b = g.bounds[a.prim_id as usize];
        *a.bounds_o = RTCBounds { lower: b.min.into(), align0: 0.0, upper: b.max.into(), align1: 0.0 };
    }
}

extern "C" fn voxel_intersect(args: *const RTCIntersectFunctionNArguments) {
    // SAFETY: the user pointer is a grid of Embree::_grids, alive with the scene.
    unsafe { user_intersect(args, |g: &SdfGrid, ray, k, tmax| g.intersect_voxel(ray, k, tmax)) }
}

extern "C" fn voxel_occluded(args: *const RTCOccludedFunctionNArguments) {
    // SAFETY: as in voxel_intersect.
    unsafe { user_occluded(args, |g: &SdfGrid, ray, k, tmax| g.intersect_voxel(ray, k, tmax)) }
}

/// Up to this many spheres are tested directly after Embree's traversal (a callback out of
/// Embree for every sphere a traversal meets costs more: 10% of the white room's time);
/// beyond, each is an Embree user geometry.
pub const DIRECT_SPHERES: usize = 8;

/// An Embree device and committed scene over roulette's shapes.
pub struct Embree {
    device: RTCDevice,
    scene: RTCScene,
    /// The scenes of the instanced shape groups.
    groups: Vec<RTCScene>,
    /// The spheres the user geometries point at: boxed, so that their addresses stay while
    /// the vector grows during the build.
    #[allow(clippy::vec_box)]
    spheres: Vec<Box<Sphere>>,
    /// The SDF grids the voxel geometries point at.
    _grids: Grids,
    /// The spheres tested directly (shape index, sphere), when there are few.
    direct: Vec<(u32, Sphere)>,
    /// Bytes the device holds (its memory monitor's count), and those of the spheres.
    memory: Box<AtomicIsize>,
    bytes: usize,
}

/// A scene with roulette's flags: Embree's robust mode unless `robust` is false, medium build
/// quality.
unsafe fn new_scene(device: RTCDevice, robust: bool) -> RTCScene {
    let scene = rtcNewScene(device);
    rtcSetSceneFlags(scene, if robust { RTC_SCENE_FLAG_ROBUST } else { RTC_SCENE_FLAG_NONE });
    rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_MEDIUM);
    scene
}

/// Attaches a committed geometry under `id` and drops our reference to it.
unsafe fn attach(scene: RTCScene, geometry: RTCGeometry, id: c_uint) {
    rtcCommitGeometry(geometry);
    rtcAttachGeometryByID(scene, geometry, id);
    rtcReleaseGeometry(geometry);
}

// SAFETY: a committed Embree scene is immutable and its queries are thread-safe (Embree's
// documented contract for rtcIntersect1/rtcOccluded1); the spheres are only read.
unsafe impl Send for Embree {}
unsafe impl Sync for Embree {}

impl Embree {
    /// Embree over the shapes, in robust mode (`--accel embree`) or not (`embree-fast`).
    pub fn build(shapes: &[Shape], robust: bool) -> Result<Embree> {
        // SAFETY: plain Embree API use; every pointer handed over is valid for the call, the
        // buffers Embree allocates are written within their sizes, and geometries are
        // released once attached (the scene keeps its own references). The spheres and
        // grids user geometries point at live in `Embree` as long as the scenes.
        unsafe {
            let device = rtcNewDevice(std::ptr::null());
            if device.is_null() {
                bail!("Embree: cannot create a device (error {})", rtcGetDeviceError(std::ptr::null_mut()));
            }
            let memory = Box::new(AtomicIsize::new(0));
            rtcSetDeviceMemoryMonitorFunction(device, count_memory, &*memory as *const AtomicIsize as *mut c_void);
            let scene = new_scene(device, robust);
            let n_spheres = shapes.iter().filter(|s| matches!(s.geom, ShapeGeom::Sphere(_))).count();
            let direct: Vec<(u32, Sphere)> = if n_spheres <= DIRECT_SPHERES {
                shapes
                    .iter()
                    .enumerate()
                    .filter_map(|(i, s)| match &s.geom {
                        ShapeGeom::Sphere(sp) => Some((i as u32, *sp)),
                        _ => None,
                    })
                    .collect()
            } else {
                Vec::new()
            };
            let mut e = Embree {
                device,
                scene,
                groups: Vec::new(),
                spheres: Vec::new(),
                _grids: Grids::of(shapes),
                direct,
                memory,
                bytes: 0,
            };
            // From here on, dropping `e` releases what was made.
            for (si, s) in shapes.iter().enumerate() {
                match &s.geom {
                    ShapeGeom::Sphere(_) if !e.direct.is_empty() => continue,
                    ShapeGeom::Instanced(..) => continue,
                    g => {
                        if let Some(geom) = e.geometry(g, &s.name)? {
                            attach(scene, geom, si as c_uint);
                        }
                    }
                }
            }
            // Instances: one scene per shape group (its members attached by member index),
            // one instance geometry per instance, attached under its first member's shape
            // index, so that a hit's shape is instance ID + member ID.
            let inst = super::instances(shapes);
            let (groups, which) = super::distinct_groups(&inst);
            let mut group_scenes = Vec::with_capacity(groups.len());
            for g in &groups {
                let gs = new_scene(device, robust);
                e.groups.push(gs);
                for (k, m) in g.members.iter().enumerate() {
                    if let Some(geom) = e.geometry(m, "a shapegroup member")? {
                        attach(gs, geom, k as c_uint);
                    }
                }
                rtcCommitScene(gs);
                group_scenes.push(gs);
            }
            for ((base, i), k) in inst.iter().zip(which) {
                let g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_INSTANCE);
                rtcSetGeometryInstancedScene(g, group_scenes[k]);
                let m = i.to_world.m;
                let xfm: [f32; 12] = [
                    m.x_axis.x, m.x_axis.y, m.x_axis.z, m.y_axis.x, m.y_axis.y, m.y_axis.z, m.z_axis.x, m.z_axis.y,
                    m.z_axis.z, m.w_axis.x, m.w_axis.y, m.w_axis.z,
                ];
                rtcSetGeometryTransform(g, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, xfm.as_ptr() as *const c_void);
                attach(scene, g, *base);
            }
            rtcCommitScene(scene);
            let err = rtcGetDeviceError(device);
            if err != 0 {
                bail!("Embree: building the scene failed (error {err})");
            }
            e.bytes = e.spheres.len() * std::mem::size_of::<Sphere>() * 2;
            Ok(e)
        }
    }

    /// A geometry (to attach) for a mesh (None when it has no triangles), a sphere or an SDF
    /// grid; not for an instance.
    unsafe fn geometry(&mut self, geom: &ShapeGeom, name: &str) -> Result<Option<RTCGeometry>> {
        let device = self.device;
        let g = match geom {
            ShapeGeom::Mesh(m) => {
                if m.indices.is_empty() {
                    return Ok(None);
                }
                let g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
                let nv = m.positions.len();
                let v = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 12, nv) as *mut f32;
                let i = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, m.indices.len())
                    as *mut u32;
                if v.is_null() || i.is_null() {
                    rtcReleaseGeometry(g);
                    bail!("Embree: cannot allocate the buffers of {name} ({} triangles)", m.indices.len());
                }
                for (k, p) in m.positions.iter().enumerate() {
                    std::ptr::copy_nonoverlapping(p.to_array().as_ptr(), v.add(3 * k), 3);
                }
                for (k, t) in m.indices.iter().enumerate() {
                    std::ptr::copy_nonoverlapping(t.as_ptr(), i.add(3 * k), 3);
                }
                g
            }
            ShapeGeom::Sphere(sp) => {
                let g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_USER);
                // A box keeps the sphere's address while `spheres` grows.
                self.spheres.push(Box::new(*sp));
                let ptr = &**self.spheres.last().expect("just pushed") as *const Sphere as *mut c_void;
                rtcSetGeometryUserPrimitiveCount(g, 1);
                rtcSetGeometryUserData(g, ptr);
                rtcSetGeometryBoundsFunction(g, sphere_bounds, std::ptr::null_mut());
                rtcSetGeometryIntersectFunction(g, sphere_intersect);
                rtcSetGeometryOccludedFunction(g, sphere_occluded);
                g
            }
            ShapeGeom::SdfGrid(grid) => {
                // One user primitive per voxel the surface crosses.
                let g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_USER);
                rtcSetGeometryUserPrimitiveCount(g, grid.voxels.len() as c_uint);
                rtcSetGeometryUserData(g, std::sync::Arc::as_ptr(grid) as *mut c_void);
                rtcSetGeometryBoundsFunction(g, voxel_bounds, std::ptr::null_mut());
                rtcSetGeometryIntersectFunction(g, voxel_intersect);
                rtcSetGeometryOccludedFunction(g, voxel_occluded);
                g
            }
            ShapeGeom::Instanced(..) => bail!("Embree: {name}: an instance inside a shape group"),
        };
        Ok(Some(g))
    }

    #[inline]
    fn ray(ray: &Ray, tmax: f32) -> RTCRay {
        RTCRay {
            org: ray.o.into(),
            tnear: TNEAR,
            dir: ray.d.into(),
            time: 0.0,
            tfar: tmax,
            mask: u32::MAX,
            id: 0,
            flags: 0,
        }
    }
}

impl Drop for Embree {
    fn drop(&mut self) {
        // SAFETY: the scenes and device were made by build and are released once, the top
        // scene (which holds the instances) before the groups' scenes.
        unsafe {
            rtcReleaseScene(self.scene);
            for g in &self.groups {
                rtcReleaseScene(*g);
            }
            rtcReleaseDevice(self.device);
        }
    }
}

impl Accel for Embree {
    #[inline]
    fn intersect(&self, ray: &Ray, tmax: f32) -> Option<Hit> {
        // Embree asserts (aborts, in Debian's build) on a ray with a non-finite origin or
        // direction (`super::valid_ray`).
        if !super::valid_ray(ray, tmax) {
            return None;
        }
        let mut rh = RTCRayHit {
            ray: Self::ray(ray, tmax),
            hit: RTCHit {
                ng: [0.0; 3],
                u: 0.0,
                v: 0.0,
                prim_id: RTC_INVALID_GEOMETRY_ID,
                geom_id: RTC_INVALID_GEOMETRY_ID,
                inst_id: [RTC_INVALID_GEOMETRY_ID],
            },
        };
        let mut ctx = RTCIntersectContext::new();
        // SAFETY: a committed scene, a valid context and an aligned ray/hit.
        unsafe { rtcIntersect1(self.scene, &mut ctx, &mut rh) };
        let mut best = if rh.hit.geom_id == RTC_INVALID_GEOMETRY_ID || rh.ray.tfar.is_nan() || rh.ray.tfar <= 0.0 {
            None
        } else {
            // In an instance, the shape is the instance's first member's plus the member's.
            let inst = rh.hit.inst_id[0];
            let shape = if inst == RTC_INVALID_GEOMETRY_ID { rh.hit.geom_id } else { inst + rh.hit.geom_id };
            Some(Hit { t: rh.ray.tfar, shape, prim: rh.hit.prim_id, uv: Vec2::new(rh.hit.u, rh.hit.v) })
        };
        for (shape, s) in &self.direct {
            if let Some(t) = s.intersect(ray, best.map_or(tmax, |h| h.t)) {
                best = Some(Hit { t, shape: *shape, prim: 0, uv: Vec2::ZERO });
            }
        }
        best
    }

    #[inline]
    fn occluded(&self, ray: &Ray, tmax: f32) -> bool {
        if self.direct.iter().any(|(_, s)| s.intersect(ray, tmax).is_some()) {
            return true;
        }
        if !super::valid_ray(ray, tmax) {
            // No light arrives along a ray that is not one.
            return true;
        }
        let mut r = Self::ray(ray, tmax);
        let mut ctx = RTCIntersectContext::new();
        // SAFETY: as in intersect.
        unsafe { rtcOccluded1(self.scene, &mut ctx, &mut r) };
        r.tfar == f32::NEG_INFINITY
    }

    fn memory_bytes(&self) -> usize {
        self.memory.load(Ordering::Relaxed).max(0) as usize + self.bytes
    }
}
