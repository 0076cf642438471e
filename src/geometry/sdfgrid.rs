//! Mitsuba 3's `sdfgrid`: a signed distance function sampled on a regular grid over the unit
//! cube (object space), whose surface is the zero set of the trilinear interpolant of the
//! samples, placed in the world by an affine `to_world`.
//!
//! - **Primitives** are the voxels the surface passes through (corner values of both signs,
//!   or a zero), each bounded by the tight box of its edges' zero crossings (Hansson-Söderlund
//!   and Akenine-Möller 2023), transformed to the world and padded.
//! - **Intersection** within a voxel: along the ray the interpolant is a cubic in t
//!   (Hansson-Söderlund, Evans and Akenine-Möller, "Ray Tracing of Signed Distance Function
//!   Grids", JCGT 2022). The voxel's slab interval is split at the roots of the cubic's
//!   derivative into monotonic pieces; the first piece whose ends differ in sign brackets the
//!   nearest root, which a bisection-safeguarded Newton iteration finds to 10⁻⁵ in t (Marmitt
//!   et al. 2004). The values at the entry and exit faces are interpolated on the face with
//!   the crossed coordinate set to exactly 0 or 1, so that two voxels sharing a face agree
//!   bit for bit on its sign and a surface close to the face is reported by one of them.
//!   The same model as Mitsuba's, so the same image.
//! - **Normals**: the geometric normal is the interpolant's gradient; shading normals are the
//!   same (`normals="analytic"`) or, by default (`"smooth"`), the blend of the eight
//!   neighbouring voxels' finite-difference gradients around the nearest grid vertex
//!   (Hansson-Söderlund et al. 2022, §5), continuous across voxels.
//!
//! Like Mitsuba's, the shape has no texture coordinates (uv is 0) and cannot emit light.

use crate::accel::Aabb;
use crate::geometry::transform::Transform;
use crate::geometry::Ray;
use crate::math::{gamma, Vec3};

/// The most samples a grid may have (their indices stay within i32 and u32).
pub const MAX_SAMPLES: u64 = 1 << 31;

/// Tolerance of the root finder, in units of the ray parameter t.
pub const ROOT_EPSILON: f32 = 1e-5;
const MAX_ITERATIONS: u32 = 50;

#[derive(Clone, Debug)]
pub struct SdfGrid {
    /// Samples along x, y and z (each at least 2).
    pub res: [u32; 3],
    /// The samples, x fastest, then y, then z.
    pub data: Vec<f32>,
    pub to_world: Transform,
    /// The sample index of the lower corner of each voxel the surface passes through.
    pub voxels: Vec<u32>,
    /// World-space bounds of the surface within each of those voxels.
    pub bounds: Vec<Aabb>,
    /// Smooth (blended) shading normals, else the interpolant's gradient.
    pub smooth: bool,
}

impl SdfGrid {
    /// A grid of `res` samples (x fastest) under `to_world`; an error for a grid smaller than
    /// 2³, a sample that is not finite, or a grid whose interpolant has no zero.
    pub fn new(res: [u32; 3], data: Vec<f32>, to_world: Transform, smooth: bool) -> Result<SdfGrid, String> {
        if res.iter().any(|&n| n < 2) {
            return Err(format!("the grid has {}×{}×{} samples; at least 2 along each axis", res[0], res[1], res[2]));
        }
        let count = res.iter().try_fold(1u64, |a, &n| a.checked_mul(n as u64)).unwrap_or(u64::MAX);
        if count > MAX_SAMPLES {
            return Err(format!("{}×{}×{} samples: more than 2³¹", res[0], res[1], res[2]));
        }
        if count != data.len() as u64 {
            return Err(format!("{} samples for a {}×{}×{} grid", data.len(), res[0], res[1], res[2]));
        }
        if let Some(i) = data.iter().position(|v| !v.is_finite()) {
            return Err(format!("sample {i} is {} (values must be finite)", data[i]));
        }
        let mut g = SdfGrid { res, data, to_world, voxels: Vec::new(), bounds: Vec::new(), smooth };
        let [nx, ny, nz] = res;
        for z in 0..nz - 1 {
            for y in 0..ny - 1 {
                for x in 0..nx - 1 {
                    let base = (z * ny + y) * nx + x;
                    if let Some(b) = g.voxel_bounds(base) {
                        g.voxels.push(base);
                        g.bounds.push(b);
                    }
                }
            }
        }
        if g.voxels.is_empty() {
            return Err("no voxel of the grid contains the surface (no sign change or zero)".into());
        }
        Ok(g)
    }

    /// (nx − 1, ny − 1, nz − 1): object space to voxel units.
    #[inline]
    fn scale(&self) -> Vec3 {
        Vec3::new((self.res[0] - 1) as f32, (self.res[1] - 1) as f32, (self.res[2] - 1) as f32)
    }

    /// The voxel (x, y, z) whose lower corner is sample `base`.
    #[inline]
    fn voxel_of(&self, base: u32) -> Vec3 {
        let [nx, ny, _] = self.res;
        let yz = base / nx;
        Vec3::new((base % nx) as f32, (yz % ny) as f32, (yz / ny) as f32)
    }

    /// The eight corner values of the voxel at `base`, indexed x + 2y + 4z.
    #[inline]
    fn corners(&self, base: u32) -> [f32; 8] {
        let [nx, ny, _] = self.res;
        let mut s = [0f32; 8];
        for (i, v) in s.iter_mut().enumerate() {
            let i = i as u32;
            *v = self.data[(base + (i & 1) + nx * (((i >> 1) & 1) + ny * (i >> 2))) as usize];
        }
        s
    }

    /// The tight world bounds of the surface in the voxel at `base`, if it has any: the box
    /// of its zero corners and of the zero crossings along its twelve edges.
    fn voxel_bounds(&self, base: u32) -> Option<Aabb> {
        let s = self.corners(base);
        if !(s.iter().any(|&v| v >= 0.0) && s.iter().any(|&v| v <= 0.0)) {
            return None;
        }
        let corner = |i: usize| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, (i >> 2) as f32);
        let mut local = Aabb::EMPTY;
        for (i, &v) in s.iter().enumerate() {
            if v == 0.0 {
                local = local.grow(corner(i));
            }
        }
        for i in 0..8 {
            for axis in 0..3 {
                if i & (1 << axis) != 0 {
                    continue;
                }
                let j = i | (1 << axis);
                if s[i] * s[j] <= 0.0 && s[i] != s[j] {
                    let mut p = corner(i);
                    p[axis] = s[i] / (s[i] - s[j]);
                    local = local.grow(p);
                }
            }
        }
        // Object space, then all eight corners to the world (any affine map, rotations too).
        let (voxel, inv_scale) = (self.voxel_of(base), Vec3::ONE / self.scale());
        let mut world = Aabb::EMPTY;
        for i in 0..8 {
            let c = Vec3::new(
                if i & 1 == 0 { local.min.x } else { local.max.x },
                if i & 2 == 0 { local.min.y } else { local.max.y },
                if i & 4 == 0 { local.min.z } else { local.max.z },
            );
            world = world.grow(self.to_world.point((c + voxel) * inv_scale));
        }
        // Padding: rounding here and in the traversal's box tests must not cut off a hit on
        // the box's boundary.
        let voxel_extent = self.to_world.vector(inv_scale).abs().max(
            self.to_world.vector(Vec3::new(inv_scale.x, -inv_scale.y, inv_scale.z)).abs().max(
                self.to_world
                    .vector(Vec3::new(inv_scale.x, inv_scale.y, -inv_scale.z))
                    .abs()
                    .max(self.to_world.vector(Vec3::new(-inv_scale.x, inv_scale.y, inv_scale.z)).abs()),
            ),
        );
        let pad = voxel_extent * 1e-3 + world.min.abs().max(world.max.abs()) * (8.0 * f32::EPSILON);
        Some(Aabb { min: world.min - pad, max: world.max + pad })
    }

    /// The nearest t in (0, tmax) where `ray` meets the surface within voxel `k` (an index
    /// into [`SdfGrid::voxels`]).
    pub fn intersect_voxel(&self, ray: &Ray, k: u32, tmax: f32) -> Option<f32> {
        let base = self.voxels[k as usize];
        let voxel = self.voxel_of(base);
        let s = self.corners(base);
        let scale = self.scale();
        // The ray in voxel units, [0, 1]³ being this voxel; d is scaled, not normalised, so
        // t is the world ray's parameter.
        let o = self.to_world.inv.transform_point3(ray.o) * scale - voxel;
        let d = self.to_world.inv.transform_vector3(ray.d) * scale;
        let mut t_in = [0f32; 3];
        let mut t_out = [0f32; 3];
        let mut positive = [false; 3];
        for a in 0..3 {
            let r = 1.0 / d[a];
            positive[a] = r >= 0.0;
            let (near, far) = if positive[a] { (0.0, 1.0) } else { (1.0, 0.0) };
            // A ray parallel to a slab: ±∞ outside it, NaN exactly in its plane (inside).
            let (mut a0, mut a1) = ((near - o[a]) * r, (far - o[a]) * r);
            if a0.is_nan() {
                a0 = f32::NEG_INFINITY;
            }
            if a1.is_nan() {
                a1 = f32::INFINITY;
            }
            t_in[a] = a0;
            t_out[a] = a1;
        }
        let t_beg = t_in[0].max(t_in[1]).max(t_in[2]).max(0.0);
        let t_end = t_out[0].min(t_out[1]).min(t_out[2]);
        if !(t_beg < t_end && t_beg <= tmax) {
            return None;
        }
        let p_beg = o + d * t_beg;
        let p_end = o + d * t_end;
        // The values where the ray enters and leaves, with the crossed face's coordinate
        // exactly 0 or 1 (where interpolation is exact): neighbours agree on a shared face.
        let mut q_beg = p_beg;
        let mut q_end = p_end;
        for a in 0..3 {
            if t_in[a] == t_beg {
                q_beg[a] = if positive[a] { 0.0 } else { 1.0 };
            }
            if t_out[a] == t_end {
                q_end[a] = if positive[a] { 1.0 } else { 0.0 };
            }
        }
        let f_beg = trilerp(&s, q_beg.clamp(Vec3::ZERO, Vec3::ONE));
        let f_end = trilerp(&s, q_end.clamp(Vec3::ZERO, Vec3::ONE));
        let c = cubic_along(&s, p_beg, d);
        let t = solve_first_root(&c, t_end - t_beg, f_beg, f_end)? + t_beg;
        (t > 0.0 && t < tmax).then_some(t)
    }

    /// The interpolant's value and object-space gradient at object-space point `p`, within
    /// voxel `k` (its coordinates clamped to the voxel).
    fn eval(&self, k: u32, p: Vec3) -> (f32, Vec3) {
        let base = self.voxels[k as usize];
        let s = self.corners(base);
        let scale = self.scale();
        let w = (p * scale - self.voxel_of(base)).clamp(Vec3::ZERO, Vec3::ONE);
        (trilerp(&s, w), trilerp_grad(&s, w) * scale)
    }

    /// At a hit of voxel `k` at t on `ray`: the point, its error bound, the geometric normal
    /// and the shading normal (both unit, world space, pointing to positive distances).
    pub fn surface(&self, k: u32, ray: &Ray, t: f32) -> (Vec3, Vec3, Vec3, Vec3) {
        let p = ray.at(t);
        let local = self.to_world.inv.transform_point3(p);
        let (_, grad) = self.eval(k, local);
        let fallback = -ray.d.normalize_or_zero();
        let ng = self.to_world.normal(grad).normalize_or_zero();
        let ng = if ng == Vec3::ZERO { fallback } else { ng };
        let ns = if self.smooth { self.smooth_normal(local) } else { ng };
        let ns = if ns == Vec3::ZERO || !ns.is_finite() { ng } else { ns };
        // The point is not re-projected: its error is the ray's rounding, the transforms',
        // and the root finder's tolerance along the ray.
        let err = (ray.o.abs() + (ray.d * t).abs()) * gamma(3)
            + self.to_world.point_error(local)
            + ray.d.abs() * ROOT_EPSILON;
        (p, err, ng, ns)
    }

    /// The smooth shading normal at object-space `p` (Hansson-Söderlund et al. 2022, §5): the
    /// trilinear blend, by the position of `p` relative to their centres, of the gradients of
    /// the 2×2×2 voxels around the grid vertex nearest `p`. A voxel's gradient is the
    /// difference of the interpolant across it along each axis, at `p`'s position along the
    /// other two; voxels outside the grid take no weight.
    fn smooth_normal(&self, p: Vec3) -> Vec3 {
        let [nx, ny, nz] = self.res.map(|n| n as i32);
        let scale = self.scale();
        let sp = p * scale;
        // Lower voxel of the 2×2×2 block and the weights between its layers along each axis.
        let v = [sp.x.round() as i32 - 1, sp.y.round() as i32 - 1, sp.z.round() as i32 - 1];
        let mut uvw = [sp.x - v[0] as f32 - 0.5, sp.y - v[1] as f32 - 0.5, sp.z - v[2] as f32 - 0.5];
        let max = [nx - 2, ny - 2, nz - 2];
        let cell: [i32; 3] = std::array::from_fn(|a| (sp[a].floor() as i32).clamp(0, max[a]));
        let w: [f32; 3] = std::array::from_fn(|a| sp[a] - cell[a] as f32);
        let sample = |q: [i32; 3]| {
            let (x, y, z) = (q[0].clamp(0, nx - 1), q[1].clamp(0, ny - 1), q[2].clamp(0, nz - 1));
            self.data[((z as i64 * ny as i64 + y as i64) * nx as i64 + x as i64) as usize]
        };
        // The interpolant on the sample plane q along axis a, at p's other two coordinates.
        let plane = |a: usize, q: i32| {
            let (b, c) = ((a + 1) % 3, (a + 2) % 3);
            let mut f = [0f32; 4];
            for (i, fi) in f.iter_mut().enumerate() {
                let mut idx = [0i32; 3];
                idx[a] = q;
                idx[b] = cell[b] + (i as i32 & 1);
                idx[c] = cell[c] + (i as i32 >> 1);
                *fi = sample(idx);
            }
            bilerp(&f, w[b], w[c])
        };
        // Per axis, the difference across the lower (d0) and the upper (d1) voxel: one of
        // them is p's cell, the other its neighbour on the side of the block's other voxel.
        let mut d0 = Vec3::ZERO;
        let mut d1 = Vec3::ZERO;
        for a in 0..3 {
            let upper = cell[a] != v[a];
            let (g0, g1) = (plane(a, cell[a]), plane(a, cell[a] + 1));
            let dc = g1 - g0;
            let dq = if upper { g0 - plane(a, cell[a] - 1) } else { plane(a, cell[a] + 2) - g1 };
            d0[a] = if upper { dq } else { dc } * scale[a];
            d1[a] = if upper { dc } else { dq } * scale[a];
        }
        let inside = [v[0] >= 0, v[1] >= 0, v[2] >= 0];
        for a in 0..3 {
            if !inside[a] {
                uvw[a] = 1.0;
            }
        }
        let mut n = [Vec3::ZERO; 8];
        for (i, ni) in n.iter_mut().enumerate() {
            let hi = [i & 1 != 0, i & 2 != 0, i & 4 != 0];
            if (0..3).all(|a| hi[a] || inside[a]) {
                let g = Vec3::new(
                    if hi[0] { d1.x } else { d0.x },
                    if hi[1] { d1.y } else { d0.y },
                    if hi[2] { d1.z } else { d0.z },
                );
                *ni = g.normalize_or_zero();
            }
        }
        let lerp = |a: Vec3, b: Vec3, t: f32| a + (b - a) * t;
        let n = lerp(
            lerp(lerp(n[0], n[1], uvw[0]), lerp(n[2], n[3], uvw[0]), uvw[1]),
            lerp(lerp(n[4], n[5], uvw[0]), lerp(n[6], n[7], uvw[0]), uvw[1]),
            uvw[2],
        );
        self.to_world.normal(n).normalize_or_zero()
    }

    /// World bounds of the whole grid.
    pub fn world_bounds(&self) -> Aabb {
        self.bounds.iter().fold(Aabb::EMPTY, |a, b| a.union(b))
    }

    /// Bytes held.
    pub fn memory_bytes(&self) -> usize {
        self.data.len() * 4 + self.voxels.len() * 4 + self.bounds.len() * std::mem::size_of::<Aabb>()
    }
}

/// `a + (b − a)·t`, exact at t = 0 and t = 1 (the face-consistent evaluation relies on it).
#[inline]
fn lerp(a: f32, b: f32, t: f32) -> f32 {
    if t == 1.0 {
        b
    } else {
        a + (b - a) * t
    }
}

/// The bilinear interpolant of `f` (indexed u + 2v) at (u, v).
#[inline]
fn bilerp(f: &[f32; 4], u: f32, v: f32) -> f32 {
    lerp(lerp(f[0], f[1], u), lerp(f[2], f[3], u), v)
}

/// The trilinear interpolant of corner values `s` (indexed x + 2y + 4z) at `p` in [0, 1]³.
#[inline]
pub fn trilerp(s: &[f32; 8], p: Vec3) -> f32 {
    lerp(bilerp(&[s[0], s[1], s[2], s[3]], p.x, p.y), bilerp(&[s[4], s[5], s[6], s[7]], p.x, p.y), p.z)
}

/// The gradient of [`trilerp`]: each partial derivative is the bilinear interpolant of the
/// differences along the four edges parallel to its axis.
#[inline]
fn trilerp_grad(s: &[f32; 8], p: Vec3) -> Vec3 {
    Vec3::new(
        bilerp(&[s[1] - s[0], s[3] - s[2], s[5] - s[4], s[7] - s[6]], p.y, p.z),
        bilerp(&[s[2] - s[0], s[3] - s[1], s[6] - s[4], s[7] - s[5]], p.x, p.z),
        bilerp(&[s[4] - s[0], s[5] - s[1], s[6] - s[2], s[7] - s[3]], p.x, p.y),
    )
}

/// Coefficients (c0, c1, c2, c3) of the trilinear interpolant along o + d·t as a cubic in t.
/// With f = k0 + k1 x + k2 y + k3 xy + z (k4 + k5 x + k6 y + k7 xy), every factor is linear
/// in t except xy, which is quadratic.
fn cubic_along(s: &[f32; 8], o: Vec3, d: Vec3) -> [f32; 4] {
    let k0 = s[0];
    let k1 = s[1] - s[0];
    let k2 = s[2] - s[0];
    let k3 = s[3] - s[2] - k1;
    let k4 = s[4] - s[0];
    let k5 = s[5] - s[4] - k1;
    let k6 = s[6] - s[4] - k2;
    let k7 = s[7] - s[6] - (s[5] - s[4]) - k3;
    // Factors of 1, x, y and xy, each (value at t = 0, slope).
    let (a0, a1) = (k0 + k4 * o.z, k4 * d.z);
    let (b0, b1) = (k1 + k5 * o.z, k5 * d.z);
    let (c0_, c1_) = (k2 + k6 * o.z, k6 * d.z);
    let (e0, e1) = (k3 + k7 * o.z, k7 * d.z);
    // xy = m0 + m1 t + m2 t².
    let (m0, m1, m2) = (o.x * o.y, o.x * d.y + o.y * d.x, d.x * d.y);
    [
        a0 + b0 * o.x + c0_ * o.y + e0 * m0,
        a1 + b0 * d.x + b1 * o.x + c0_ * d.y + c1_ * o.y + e0 * m1 + e1 * m0,
        b1 * d.x + c1_ * d.y + e0 * m2 + e1 * m1,
        e1 * m2,
    ]
}

/// Real roots of a t² + b t + c, ascending (a linear equation when a = 0).
fn solve_quadratic(a: f32, b: f32, c: f32) -> Option<(f32, f32)> {
    if a == 0.0 {
        if b == 0.0 {
            return None;
        }
        let r = -c / b;
        return Some((r, r));
    }
    let disc = b as f64 * b as f64 - 4.0 * a as f64 * c as f64;
    if disc < 0.0 {
        return None;
    }
    let root = disc.sqrt();
    let q = if b < 0.0 { -0.5 * (b as f64 - root) } else { -0.5 * (b as f64 + root) };
    let r0 = (q / a as f64) as f32;
    let r1 = if q != 0.0 { (c as f64 / q) as f32 } else { r0 };
    Some((r0.min(r1), r0.max(r1)))
}

/// The first root in [0, len] of the cubic `c` whose values at the interval's ends are
/// `f_beg` and `f_end`: the interval is narrowed at the derivative's roots to the first
/// monotonic piece with a sign change, then Newton's method, safeguarded by bisection,
/// converges to [`ROOT_EPSILON`].
fn solve_first_root(c: &[f32; 4], len: f32, f_beg: f32, f_end: f32) -> Option<f32> {
    let f = |t: f32| ((c[3] * t + c[2]) * t + c[1]) * t + c[0];
    let df = |t: f32| (3.0 * c[3] * t + 2.0 * c[2]) * t + c[1];
    let (mut t0, mut t1, mut f0, mut f1) = (0.0f32, len, f_beg, f_end);
    if let Some((r0, r1)) = solve_quadratic(3.0 * c[3], 2.0 * c[2], c[1]) {
        for r in [r0, r1] {
            if t0 <= r && r <= t1 {
                let fr = f(r);
                if f0 * fr <= 0.0 {
                    (t1, f1) = (r, fr);
                } else {
                    (t0, f0) = (r, fr);
                }
            }
        }
    }
    if f0 * f1 > 0.0 || f0.is_nan() || f1.is_nan() {
        return None;
    }
    // Secant start, the midpoint if the ends are both zero or rounding leaves the bracket.
    let mut t = t0 + (t1 - t0) * (-f0 / (f1 - f0));
    if !(t >= t0 && t <= t1) {
        t = 0.5 * (t0 + t1);
    }
    for _ in 0..MAX_ITERATIONS {
        let ft = f(t);
        if ft * f0 <= 0.0 {
            t1 = t;
        } else {
            t0 = t;
        }
        let next = if ft == 0.0 {
            t
        } else {
            let n = t - ft / df(t);
            if n > t0 && n < t1 {
                n
            } else {
                0.5 * (t0 + t1)
            }
        };
        // NaN ends the iteration too (is_nan, then the comparison).
        let step = (next - t).abs();
        let done = step.is_nan() || step < ROOT_EPSILON;
        t = next;
        if done {
            break;
        }
    }
    t.is_finite().then_some(t)
}

/// Reads Mitsuba's binary volume format (`VolumeGrid`: 'VOL', version 3, int32 encoding 1
/// = float32, int32 x, y, z resolution, int32 channels, six float32 bounds, the values with
/// x fastest) as a single-channel grid: (resolution, values).
pub fn read_vol(bytes: &[u8]) -> Result<([u32; 3], Vec<f32>), String> {
    if bytes.len() < 48 || &bytes[..3] != b"VOL" {
        return Err("not a Mitsuba volume file (no 'VOL' header)".into());
    }
    if bytes[3] != 3 {
        return Err(format!("volume file version {} (expected 3)", bytes[3]));
    }
    let int = |at: usize| i32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
    let encoding = int(4);
    if encoding != 1 {
        return Err(format!("volume encoding {encoding} (only 1, float32, is supported)"));
    }
    let (x, y, z, channels) = (int(8), int(12), int(16), int(20));
    if x < 1 || y < 1 || z < 1 {
        return Err(format!("volume resolution {x}×{y}×{z}"));
    }
    if channels != 1 {
        return Err(format!("the volume has {channels} channels; an SDF grid needs 1"));
    }
    // At most 2³¹ samples (the product is checked: three sizes near 2³¹ overflow u64).
    let n = (x as u64).checked_mul(y as u64).and_then(|v| v.checked_mul(z as u64)).unwrap_or(u64::MAX);
    if n > MAX_SAMPLES {
        return Err(format!("volume resolution {x}×{y}×{z}: more than 2³¹ samples"));
    }
    let need = 48 + 4 * n;
    if (bytes.len() as u64) < need {
        return Err(format!("the volume is truncated: {} bytes for {x}×{y}×{z} values (need {need})", bytes.len()));
    }
    let data = bytes[48..need as usize].chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
    Ok(([x as u32, y as u32, z as u32], data))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Mat4;

    /// A sphere of radius r about the unit cube's centre, sampled at n³.
    fn sphere_grid(n: u32, r: f32, to_world: Mat4, smooth: bool) -> SdfGrid {
        let mut data = Vec::new();
        for z in 0..n {
            for y in 0..n {
                for x in 0..n {
                    let p = Vec3::new(x as f32, y as f32, z as f32) / (n - 1) as f32 - Vec3::splat(0.5);
                    data.push(p.length() - r);
                }
            }
        }
        SdfGrid::new([n; 3], data, Transform::new(to_world), smooth).unwrap()
    }

    fn nearest(g: &SdfGrid, ray: &Ray) -> Option<(f32, u32)> {
        let mut best: Option<(f32, u32)> = None;
        for k in 0..g.voxels.len() as u32 {
            if let Some(t) = g.intersect_voxel(ray, k, best.map_or(f32::INFINITY, |b| b.0)) {
                best = Some((t, k));
            }
        }
        best
    }

    #[test]
    fn cubic_matches_the_interpolant_along_the_ray() {
        let s = [0.3, -0.2, 0.7, 0.1, -0.4, 0.5, 0.2, -0.6];
        let (o, d) = (Vec3::new(0.1, 0.8, 0.3), Vec3::new(0.5, -0.6, 0.4));
        let c = cubic_along(&s, o, d);
        for i in 0..=10 {
            let t = i as f32 / 10.0;
            let poly = ((c[3] * t + c[2]) * t + c[1]) * t + c[0];
            assert!((poly - trilerp(&s, o + d * t)).abs() < 1e-5, "t = {t}");
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let s = [0.3, -0.2, 0.7, 0.1, -0.4, 0.5, 0.2, -0.6];
        let p = Vec3::new(0.3, 0.6, 0.45);
        let g = trilerp_grad(&s, p);
        let h = 1e-3;
        for a in 0..3 {
            let mut e = Vec3::ZERO;
            e[a] = h;
            let fd = (trilerp(&s, p + e) - trilerp(&s, p - e)) / (2.0 * h);
            assert!((fd - g[a]).abs() < 1e-3, "axis {a}: {fd} vs {}", g[a]);
        }
    }

    /// Rays at a sampled sphere hit the interpolated surface close to the true sphere (the
    /// trilinear interpolant of a distance field is within a fraction of a voxel of it), with
    /// normals close to the radial direction, through a rotating, scaling to_world.
    #[test]
    fn sphere_grid_hits_the_sphere() {
        let m = Mat4::from_translation(Vec3::new(1.0, -2.0, 0.5))
            * Mat4::from_rotation_y(0.7)
            * Mat4::from_scale(Vec3::splat(2.0));
        for smooth in [false, true] {
            let g = sphere_grid(32, 0.3, m, smooth);
            let centre = m.transform_point3(Vec3::splat(0.5));
            let mut rng = crate::sampler::Sampler::new(5, 0, 0);
            let (mut hits, mut worst_ng, mut worst_ns) = (0, 1.0f32, 1.0f32);
            for _ in 0..400 {
                let dir = crate::math::square_to_uniform_sphere(rng.next_2d());
                let o = centre + dir * 3.0;
                // Aim at a point within 0.5 of the centre: most rays hit (radius 0.6 in the world).
                let aim = centre + crate::math::square_to_uniform_sphere(rng.next_2d()) * 0.5 * rng.next_1d();
                let ray = Ray::new(o, (aim - o).normalize());
                let exact = crate::geometry::sphere::Sphere { center: centre, radius: 0.6 }.intersect(&ray, 1e9);
                let got = nearest(&g, &ray);
                match (exact, got) {
                    (Some(_), Some((t, k))) => {
                        hits += 1;
                        let (p, _, ng, ns) = g.surface(k, &ray, t);
                        // Trilinear interpolation of the distance errs by at most
                        // (h²/8)·Σ|∂²f/∂xᵢ²| ≤ 3h²/(8r) = 0.0026 (voxel h = 2/31, r = 0.6).
                        let off = ((p - centre).length() - 0.6).abs();
                        assert!(off < 0.0026, "hit {off} off the sphere");
                        let radial = (p - centre).normalize();
                        worst_ng = worst_ng.min(ng.dot(radial));
                        worst_ns = worst_ns.min(ns.dot(radial));
                    }
                    (None, None) => {}
                    // Grazing rays may differ, within the interpolation error.
                    (e, g) => {
                        let dist = (centre - ray.o).cross(ray.d).length();
                        assert!((dist - 0.6).abs() < 0.0026, "{e:?} vs {g:?} at distance {dist}");
                    }
                }
            }
            println!("smooth {smooth}: worst cos ng {worst_ng}, ns {worst_ns}");
            assert!(hits > 150, "{hits} hits");
            // The interpolant's gradient errs by O(h/r) = 0.11 rad at most (cos > 0.994;
            // 3.8° seen); the smooth blend of differences is far closer (0.13° seen): 0.8°
            // allows for other rays while a wrong neighbour or weight costs degrees.
            assert!(worst_ng > 0.994, "analytic normal off by {}°", worst_ng.acos().to_degrees());
            if smooth {
                assert!(worst_ns > 0.9999, "smooth normal off by {}°", worst_ns.acos().to_degrees());
            }
        }
    }

    /// A ray leaving the surface (offset by its error bound along the normal) does not hit
    /// it again nearby, and a ray from inside hits it on the way out.
    #[test]
    fn spawned_rays_do_not_self_intersect() {
        let g = sphere_grid(16, 0.3, Mat4::IDENTITY, true);
        let ray = Ray::new(Vec3::new(0.5, 0.5, -1.0), Vec3::new(0.01, 0.02, 1.0).normalize());
        let (t, k) = nearest(&g, &ray).unwrap();
        let (p, err, ng, _) = g.surface(k, &ray, t);
        let out = crate::geometry::offset_ray_origin(p, err, ng, -ray.d);
        assert!(nearest(&g, &Ray::new(out, -ray.d)).is_none());
        let inside = crate::geometry::offset_ray_origin(p, err, ng, ray.d);
        let (t2, _) = nearest(&g, &Ray::new(inside, ray.d)).unwrap();
        assert!((t2 - 0.6).abs() < 0.01, "{t2}");
    }

    /// The smooth normal is continuous where the analytic one jumps: across a voxel face.
    #[test]
    fn smooth_normals_are_continuous_across_voxels() {
        let g = sphere_grid(8, 0.3, Mat4::IDENTITY, true);
        // A point on the surface, on a voxel face (x = 3/7), approached from both sides.
        let face = 3.0 / 7.0;
        let e = 1e-4;
        let a = g.smooth_normal(Vec3::new(face - e, 0.52, 0.78));
        let b = g.smooth_normal(Vec3::new(face + e, 0.52, 0.78));
        assert!((a - b).length() < 1e-3, "{a} vs {b}");
    }

    #[test]
    fn rejects_bad_grids() {
        assert!(SdfGrid::new([1, 2, 2], vec![0.0; 4], Transform::default(), true).is_err());
        assert!(SdfGrid::new([2, 2, 2], vec![1.0; 8], Transform::default(), true).is_err());
        let mut v = vec![1.0; 8];
        v[3] = f32::NAN;
        assert!(SdfGrid::new([2, 2, 2], v, Transform::default(), true).is_err());
        assert!(read_vol(b"VOL\x03").is_err());
        // Headers that claim more than they hold, or an absurd (overflowing) size.
        for res in [[2i32, 2, 2], [1 << 22, 1 << 21, 1 << 21], [i32::MAX, i32::MAX, i32::MAX], [1 << 16, 1 << 16, 2]] {
            let mut v = b"VOL\x03".to_vec();
            for k in [1, res[0], res[1], res[2], 1] {
                v.extend(k.to_le_bytes());
            }
            v.extend([0u8; 24]);
            assert!(read_vol(&v).is_err(), "{res:?}");
        }
        let big = 1u32 << 11;
        assert!(SdfGrid::new([big, big, big], vec![0.0; 8], Transform::default(), true).is_err());
    }
}
