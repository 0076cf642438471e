//! Triangle meshes in world space and the watertight ray–triangle test of
//! Woop, Benthin and Wald (JCGT 2013), as used by pbrt-v4: the ray is sheared so that it
//! runs along +z, edge functions are evaluated in 2D, and an edge function of exactly zero
//! is recomputed in double precision, so that no ray slips between two adjacent triangles.

use crate::geometry::Ray;
use crate::math::{gamma, Frame, Vec2, Vec3};

#[derive(Clone, Debug, Default)]
pub struct TriangleMesh {
    pub positions: Vec<Vec3>,
    /// Per-vertex shading normals (world space, unit), or empty for face normals.
    pub normals: Vec<Vec3>,
    pub indices: Vec<[u32; 3]>,
    /// Per-vertex texture coordinates, or empty (then a hit's uv is its barycentrics (b1, b2),
    /// as in Mitsuba).
    pub uvs: Vec<Vec2>,
}

impl TriangleMesh {
    /// Texture coordinates at barycentrics (b1, b2) of triangle `i`.
    #[inline]
    pub fn uv_at(&self, i: usize, b: Vec2) -> Vec2 {
        if self.uvs.is_empty() {
            return b;
        }
        let [ia, ib, ic] = self.indices[i];
        let b0 = 1.0 - b.x - b.y;
        self.uvs[ia as usize] * b0 + self.uvs[ib as usize] * b.x + self.uvs[ic as usize] * b.y
    }

    pub fn triangle(&self, i: usize) -> [Vec3; 3] {
        let [a, b, c] = self.indices[i];
        [self.positions[a as usize], self.positions[b as usize], self.positions[c as usize]]
    }

    pub fn triangle_area(&self, i: usize) -> f32 {
        let [a, b, c] = self.triangle(i);
        0.5 * (b - a).cross(c - a).length()
    }

    /// Geometric normal of a triangle from its winding (counter-clockwise = front).
    pub fn face_normal(&self, i: usize) -> Vec3 {
        let [a, b, c] = self.triangle(i);
        (b - a).cross(c - a).normalize()
    }

    /// Point, error bound, geometric normal and shading normal at barycentrics (b1, b2).
    #[inline]
    pub fn surface(&self, i: usize, uv: Vec2, flip: bool, with_tangent: bool) -> (Vec3, Vec3, Vec3, Frame) {
        let (p, e, ng, ns) = self.surface_normals(i, uv, flip);
        let frame = if with_tangent { Frame::with_tangent(ns, self.dp_du(i)) } else { Frame::from_normal(ns) };
        (p, e, ng, frame)
    }

    /// ∂p/∂u and ∂p/∂v of triangle `i` from its texture coordinates; without them (or with
    /// degenerate ones) the geometric normal's coordinate system, as Mitsuba does.
    pub fn dp_duv(&self, i: usize) -> (Vec3, Vec3) {
        let [a, b, c] = self.triangle(i);
        let (dp0, dp1) = (b - a, c - a);
        if !self.uvs.is_empty() {
            let [ia, ib, ic] = self.indices[i];
            let t0 = self.uvs[ia as usize];
            let (duv0, duv1) = (self.uvs[ib as usize] - t0, self.uvs[ic as usize] - t0);
            let det = duv0.x * duv1.y - duv0.y * duv1.x;
            if det != 0.0 {
                return ((dp0 * duv1.y - dp1 * duv0.y) / det, (dp1 * duv0.x - dp0 * duv1.x) / det);
            }
        }
        let f = Frame::from_normal(dp0.cross(dp1).normalize());
        (f.s, f.t)
    }

    /// ∂p/∂u of triangle `i` (the first half of [`dp_duv`](Self::dp_duv)).
    #[inline]
    pub fn dp_du(&self, i: usize) -> Vec3 {
        self.dp_duv(i).0
    }

    /// As [`surface`](Self::surface), with the shading normal alone instead of a frame.
    #[inline]
    pub fn surface_normals(&self, i: usize, uv: Vec2, flip: bool) -> (Vec3, Vec3, Vec3, Vec3) {
        let [a, b, c] = self.triangle(i);
        let (b1, b2) = (uv.x, uv.y);
        let b0 = 1.0 - b1 - b2;
        let p = a * b0 + b * b1 + c * b2;
        let p_error = ((a * b0).abs() + (b * b1).abs() + (c * b2).abs()) * gamma(7);
        let mut ng = (b - a).cross(c - a).normalize();
        if flip {
            ng = -ng;
        }
        let ns = if self.normals.is_empty() {
            ng
        } else {
            let [ia, ib, ic] = self.indices[i];
            let n = self.normals[ia as usize] * b0 + self.normals[ib as usize] * b1 + self.normals[ic as usize] * b2;
            let n = if flip { -n } else { n };
            let len = n.length();
            if len > 0.0 && len.is_finite() {
                n / len
            } else {
                ng
            }
        };
        (p, p_error, ng, ns)
    }

    /// Vertex normals for a mesh file that has none, weighted as Mitsuba 3 weights them.
    pub fn compute_vertex_normals(&mut self) {
        // Mitsuba 3's weighting (Thürmer & Wüthrich 1998): each face's unit normal times
        // the face's angle at the vertex; faces of zero area add nothing, and a vertex left
        // without a normal gets (1, 0, 0), as in Mitsuba.
        let mut n = vec![Vec3::ZERO; self.positions.len()];
        for t in &self.indices {
            let v = t.map(|i| self.positions[i as usize]);
            let fnrm = (v[1] - v[0]).cross(v[2] - v[0]);
            let l2 = fnrm.length_squared();
            if l2.is_nan() || l2 <= 0.0 {
                continue;
            }
            let fnrm = fnrm / l2.sqrt();
            for k in 0..3 {
                let d0 = (v[(k + 1) % 3] - v[k]).normalize_or_zero();
                let d1 = (v[(k + 2) % 3] - v[k]).normalize_or_zero();
                let angle = d0.dot(d1).clamp(-1.0, 1.0).acos();
                n[t[k] as usize] += fnrm * angle;
            }
        }
        self.normals = n
            .into_iter()
            .map(|v| {
                let l = v.length();
                if l > 0.0 {
                    v / l
                } else {
                    Vec3::X
                }
            })
            .collect();
    }
}

/// Per-ray constants of the watertight test: the permutation making z the dominant axis
/// and the shear that maps the ray direction onto +z.
#[derive(Clone, Copy, Debug)]
pub struct RayShear {
    kx: usize,
    ky: usize,
    kz: usize,
    sx: f32,
    sy: f32,
    sz: f32,
}

impl RayShear {
    pub fn new(d: Vec3) -> RayShear {
        let a = d.abs();
        let kz = if a.x > a.y && a.x > a.z {
            0
        } else if a.y > a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let dz = d[kz];
        RayShear { kx, ky, kz, sx: -d[kx] / dz, sy: -d[ky] / dz, sz: 1.0 / dz }
    }
}

/// Watertight intersection; returns (t, b1, b2) with t in (0, tmax).
#[inline]
pub fn intersect_triangle(
    ray: &Ray,
    sh: &RayShear,
    tmax: f32,
    p0: Vec3,
    p1: Vec3,
    p2: Vec3,
) -> Option<(f32, f32, f32)> {
    // Arrays, not Vec3: indexing a glam vector by a runtime axis is a match, an array a load.
    let a: [f32; 3] = (p0 - ray.o).into();
    let b: [f32; 3] = (p1 - ray.o).into();
    let c: [f32; 3] = (p2 - ray.o).into();
    let (ax, ay, az) = (a[sh.kx], a[sh.ky], a[sh.kz]);
    let (bx, by, bz) = (b[sh.kx], b[sh.ky], b[sh.kz]);
    let (cx, cy, cz) = (c[sh.kx], c[sh.ky], c[sh.kz]);
    let ax = ax + sh.sx * az;
    let ay = ay + sh.sy * az;
    let bx = bx + sh.sx * bz;
    let by = by + sh.sy * bz;
    let cx = cx + sh.sx * cz;
    let cy = cy + sh.sy * cz;
    let mut u = cx * by - cy * bx;
    let mut v = ax * cy - ay * cx;
    let mut w = bx * ay - by * ax;
    if u == 0.0 || v == 0.0 || w == 0.0 {
        u = (cx as f64 * by as f64 - cy as f64 * bx as f64) as f32;
        v = (ax as f64 * cy as f64 - ay as f64 * cx as f64) as f32;
        w = (bx as f64 * ay as f64 - by as f64 * ax as f64) as f32;
    }
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 {
        return None;
    }
    let az = sh.sz * az;
    let bz = sh.sz * bz;
    let cz = sh.sz * cz;
    let t_scaled = u * az + v * bz + w * cz;
    if (det < 0.0 && (t_scaled >= 0.0 || t_scaled < tmax * det))
        || (det > 0.0 && (t_scaled <= 0.0 || t_scaled > tmax * det))
    {
        return None;
    }
    let inv_det = 1.0 / det;
    let t = t_scaled * inv_det;
    // Conservative check that t is positive beyond the error of its computation (pbrt-v4).
    let max_zt = az.abs().max(bz.abs()).max(cz.abs());
    let delta_z = gamma(3) * max_zt;
    let max_xt = ax.abs().max(bx.abs()).max(cx.abs());
    let max_yt = ay.abs().max(by.abs()).max(cy.abs());
    let delta_x = gamma(5) * (max_xt + max_zt);
    let delta_y = gamma(5) * (max_yt + max_zt);
    let delta_e = 2.0 * (gamma(2) * max_xt * max_yt + delta_y * max_xt + delta_x * max_yt);
    let max_e = u.abs().max(v.abs()).max(w.abs());
    let delta_t = 3.0 * (gamma(3) * max_e * max_zt + delta_e * max_zt + delta_z * max_e) * inv_det.abs();
    if t <= delta_t {
        return None;
    }
    // u weighs p0, v weighs p1, w weighs p2.
    Some((t, v * inv_det, w * inv_det))
}

/// Four triangles side by side for [`intersect_triangles4`]: `v[vertex][axis][lane]`.
pub type Triangles4 = [[[f32; 4]; 3]; 3];

/// [`intersect_triangle`] on the first `n` (≤ 4) triangles of `v` at once, all against the
/// same `tmax`: the nearest hit as (lane, t, b1, b2), the lowest lane where two are equally
/// near. Each lane's outcome has the scalar test's bits: the same operations in the same
/// order, four at a time with SSE (a lane whose edge functions round to zero takes the
/// scalar test itself, for its f64 recomputation). Only a NaN inside the computation (from
/// products that overflow f32, far beyond any scene's coordinates: loaded vertices are
/// checked finite) could tell them apart, as SSE's max and `f32::max` treat NaN differently.
#[inline]
pub fn intersect_triangles4(
    ray: &Ray,
    sh: &RayShear,
    tmax: f32,
    v: &Triangles4,
    n: usize,
) -> Option<(usize, f32, f32, f32)> {
    #[cfg(target_arch = "x86_64")]
    {
        intersect_triangles4_sse(ray, sh, tmax, v, n)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        intersect_triangles4_scalar(ray, sh, tmax, v, n)
    }
}

fn lane_triangle(v: &Triangles4, k: usize) -> [Vec3; 3] {
    [0, 1, 2].map(|i| Vec3::new(v[i][0][k], v[i][1][k], v[i][2][k]))
}

/// The scalar test of lane `k`'s triangle.
#[inline]
fn lane_test(ray: &Ray, sh: &RayShear, tmax: f32, v: &Triangles4, k: usize) -> Option<(f32, f32, f32)> {
    let [p0, p1, p2] = lane_triangle(v, k);
    intersect_triangle(ray, sh, tmax, p0, p1, p2)
}

/// The nearest of the first `n` lanes' hits (the lowest lane of equally near ones).
#[inline]
fn nearest_lane(n: usize, hit: impl Fn(usize) -> Option<(f32, f32, f32)>) -> Option<(usize, f32, f32, f32)> {
    let mut best: Option<(usize, f32, f32, f32)> = None;
    for k in 0..n.min(4) {
        if let Some((t, b1, b2)) = hit(k) {
            if best.is_none_or(|b| t < b.1) {
                best = Some((k, t, b1, b2));
            }
        }
    }
    best
}

/// [`intersect_triangles4`] one lane at a time: the other targets' build, and the SSE
/// version's oracle.
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
fn intersect_triangles4_scalar(
    ray: &Ray,
    sh: &RayShear,
    tmax: f32,
    v: &Triangles4,
    n: usize,
) -> Option<(usize, f32, f32, f32)> {
    nearest_lane(n, |k| lane_test(ray, sh, tmax, v, k))
}

#[cfg(target_arch = "x86_64")]
#[inline]
fn intersect_triangles4_sse(
    ray: &Ray,
    sh: &RayShear,
    tmax: f32,
    v: &Triangles4,
    n: usize,
) -> Option<(usize, f32, f32, f32)> {
    use std::arch::x86_64::*;
    let o: [f32; 3] = ray.o.into();
    let (mut t, mut b1, mut b2) = ([0f32; 4], [0f32; 4], [0f32; 4]);
    let (hits, zero) = {
        // SAFETY: SSE is part of every x86_64 target; the loads and stores are unaligned
        // ones of four f32 each.
        unsafe {
            let ld = |p: &[f32; 4]| _mm_loadu_ps(p.as_ptr());
            let (kx, ky, kz) = (sh.kx, sh.ky, sh.kz);
            let (ox, oy, oz) = (_mm_set1_ps(o[kx]), _mm_set1_ps(o[ky]), _mm_set1_ps(o[kz]));
            let (sx, sy, sz) = (_mm_set1_ps(sh.sx), _mm_set1_ps(sh.sy), _mm_set1_ps(sh.sz));
            // Vertex i relative to the origin, permuted and sheared.
            let vert = |i: usize| {
                let x = _mm_sub_ps(ld(&v[i][kx]), ox);
                let y = _mm_sub_ps(ld(&v[i][ky]), oy);
                let z = _mm_sub_ps(ld(&v[i][kz]), oz);
                (_mm_add_ps(x, _mm_mul_ps(sx, z)), _mm_add_ps(y, _mm_mul_ps(sy, z)), z)
            };
            let (ax, ay, az) = vert(0);
            let (bx, by, bz) = vert(1);
            let (cx, cy, cz) = vert(2);
            let u = _mm_sub_ps(_mm_mul_ps(cx, by), _mm_mul_ps(cy, bx));
            let vv = _mm_sub_ps(_mm_mul_ps(ax, cy), _mm_mul_ps(ay, cx));
            let w = _mm_sub_ps(_mm_mul_ps(bx, ay), _mm_mul_ps(by, ax));
            let z0 = _mm_setzero_ps();
            let zero =
                _mm_movemask_ps(_mm_or_ps(_mm_or_ps(_mm_cmpeq_ps(u, z0), _mm_cmpeq_ps(vv, z0)), _mm_cmpeq_ps(w, z0)));
            let neg = _mm_or_ps(_mm_or_ps(_mm_cmplt_ps(u, z0), _mm_cmplt_ps(vv, z0)), _mm_cmplt_ps(w, z0));
            let pos = _mm_or_ps(_mm_or_ps(_mm_cmpgt_ps(u, z0), _mm_cmpgt_ps(vv, z0)), _mm_cmpgt_ps(w, z0));
            let mut reject = _mm_and_ps(neg, pos);
            let det = _mm_add_ps(_mm_add_ps(u, vv), w);
            reject = _mm_or_ps(reject, _mm_cmpeq_ps(det, z0));
            let (az, bz, cz) = (_mm_mul_ps(sz, az), _mm_mul_ps(sz, bz), _mm_mul_ps(sz, cz));
            let ts = _mm_add_ps(_mm_add_ps(_mm_mul_ps(u, az), _mm_mul_ps(vv, bz)), _mm_mul_ps(w, cz));
            let tmd = _mm_mul_ps(_mm_set1_ps(tmax), det);
            let below = _mm_and_ps(_mm_cmplt_ps(det, z0), _mm_or_ps(_mm_cmpge_ps(ts, z0), _mm_cmplt_ps(ts, tmd)));
            let above = _mm_and_ps(_mm_cmpgt_ps(det, z0), _mm_or_ps(_mm_cmple_ps(ts, z0), _mm_cmpgt_ps(ts, tmd)));
            reject = _mm_or_ps(reject, _mm_or_ps(below, above));
            let inv_det = _mm_div_ps(_mm_set1_ps(1.0), det);
            let tt = _mm_mul_ps(ts, inv_det);
            // |x|: the sign bit cleared.
            let abs = |x: __m128| _mm_andnot_ps(_mm_set1_ps(-0.0), x);
            let max3 = |a: __m128, b: __m128, c: __m128| _mm_max_ps(_mm_max_ps(abs(a), abs(b)), abs(c));
            let max_zt = max3(az, bz, cz);
            let delta_z = _mm_mul_ps(_mm_set1_ps(gamma(3)), max_zt);
            let max_xt = max3(ax, bx, cx);
            let max_yt = max3(ay, by, cy);
            let g5 = _mm_set1_ps(gamma(5));
            let delta_x = _mm_mul_ps(g5, _mm_add_ps(max_xt, max_zt));
            let delta_y = _mm_mul_ps(g5, _mm_add_ps(max_yt, max_zt));
            let delta_e = _mm_mul_ps(
                _mm_set1_ps(2.0),
                _mm_add_ps(
                    _mm_add_ps(
                        _mm_mul_ps(_mm_mul_ps(_mm_set1_ps(gamma(2)), max_xt), max_yt),
                        _mm_mul_ps(delta_y, max_xt),
                    ),
                    _mm_mul_ps(delta_x, max_yt),
                ),
            );
            let max_e = max3(u, vv, w);
            let sum = _mm_add_ps(
                _mm_add_ps(_mm_mul_ps(_mm_mul_ps(_mm_set1_ps(gamma(3)), max_e), max_zt), _mm_mul_ps(delta_e, max_zt)),
                _mm_mul_ps(delta_z, max_e),
            );
            let delta_t = _mm_mul_ps(_mm_mul_ps(_mm_set1_ps(3.0), sum), abs(inv_det));
            reject = _mm_or_ps(reject, _mm_cmple_ps(tt, delta_t));
            let hits = !_mm_movemask_ps(reject) & 0xf;
            _mm_storeu_ps(t.as_mut_ptr(), tt);
            _mm_storeu_ps(b1.as_mut_ptr(), _mm_mul_ps(vv, inv_det));
            _mm_storeu_ps(b2.as_mut_ptr(), _mm_mul_ps(w, inv_det));
            (hits as u32, zero as u32)
        }
    };
    nearest_lane(n, |k| {
        if zero >> k & 1 != 0 {
            lane_test(ray, sh, tmax, v, k)
        } else if hits >> k & 1 != 0 {
            Some((t[k], b1[k], b2[k]))
        } else {
            None
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_inside_misses_outside() {
        let (p0, p1, p2) = (Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 1.0, 0.0));
        let ray = Ray::new(Vec3::new(0.25, 0.25, 1.0), Vec3::new(0.0, 0.0, -1.0));
        let sh = RayShear::new(ray.d);
        let (t, b1, b2) = intersect_triangle(&ray, &sh, f32::INFINITY, p0, p1, p2).unwrap();
        assert!((t - 1.0).abs() < 1e-6 && (b1 - 0.25).abs() < 1e-6 && (b2 - 0.25).abs() < 1e-6);
        let ray = Ray::new(Vec3::new(0.75, 0.75, 1.0), Vec3::new(0.0, 0.0, -1.0));
        assert!(intersect_triangle(&ray, &RayShear::new(ray.d), f32::INFINITY, p0, p1, p2).is_none());
    }

    /// The SSE test of four triangles gives, lane by lane, the scalar test's outcome to the
    /// bit, and so the same nearest hit: on random triangles, flat and degenerate ones
    /// (collinear vertices, a repeated vertex), rays aimed at vertices and edges (edge
    /// functions that round to zero take the scalar path), axis-parallel rays and finite
    /// tmax.
    #[cfg(target_arch = "x86_64")]
    #[test]
    #[allow(clippy::needless_range_loop)] // lanes index the SoA arrays in their third place
    fn four_triangles_at_once_are_four_scalar_tests() {
        let mut s = crate::sampler::Sampler::new(17, 0, 0);
        let mut u = || s.next_1d() * 2.0 - 1.0;
        let (mut hits, mut zeros) = (0, 0);
        for i in 0..40_000 {
            let mut v: Triangles4 = [[[0.0; 4]; 3]; 3];
            for k in 0..4 {
                let mut p = [0, 1, 2].map(|_| Vec3::new(u(), u(), u() * 0.2 - 1.0));
                match (i + k) % 6 {
                    0 => p[2] = p[0] + (p[1] - p[0]) * 0.5,                        // collinear
                    1 => p[2] = p[1],                                              // a repeated vertex
                    2 => p = p.map(|q| Vec3::new(q.x.round(), q.y.round(), -1.0)), // on a grid, flat
                    _ => {}
                }
                for (j, q) in p.iter().enumerate() {
                    for a in 0..3 {
                        v[j][a][k] = q[a];
                    }
                }
            }
            let o = Vec3::new(u() * 0.5, u() * 0.5, 1.0);
            let target = match i % 4 {
                // At a vertex or an edge's midpoint of one of the triangles.
                0 => lane_triangle(&v, i % 4)[i % 3],
                1 => {
                    let t = lane_triangle(&v, (i / 4) % 4);
                    (t[0] + t[1]) * 0.5
                }
                _ => Vec3::new(u(), u(), -1.0),
            };
            let mut d = target - o;
            if i % 11 == 0 {
                d = Vec3::new(0.0, 0.0, -1.0);
            }
            let ray = Ray::new(o, d);
            let sh = RayShear::new(ray.d);
            let tmax = if i % 3 == 0 { 1.5 } else { f32::INFINITY };
            for n in [4, 3, 1] {
                let a = intersect_triangles4_sse(&ray, &sh, tmax, &v, n);
                let b = intersect_triangles4_scalar(&ray, &sh, tmax, &v, n);
                let bits = |h: Option<(usize, f32, f32, f32)>| {
                    h.map(|(k, t, b1, b2)| (k, t.to_bits(), b1.to_bits(), b2.to_bits()))
                };
                assert_eq!(bits(a), bits(b), "case {i}, {n} triangles");
                hits += a.is_some() as u32;
            }
            zeros += (0..4).any(|k| {
                let [p0, p1, p2] = lane_triangle(&v, k);
                let e = |p: Vec3, q: Vec3| (p - o).cross(q - o).dot(d);
                e(p1, p2) == 0.0 || e(p2, p0) == 0.0 || e(p0, p1) == 0.0
            }) as u32;
        }
        // Both outcomes are exercised, and many cases put the ray exactly through an edge or
        // a vertex of a triangle (edge functions of exactly zero in world space; about two
        // thirds of the calls take the scalar path for a lane, counted once by hand).
        assert!(hits > 10_000 && hits < 110_000, "{hits} hits");
        assert!(zeros > 1000, "{zeros} cases on an edge");
    }

    #[test]
    fn shared_edge_is_watertight() {
        // Rays aimed exactly at the shared diagonal of a quad hit exactly one of the halves or both,
        // never neither.
        let q = [
            Vec3::new(-1.0, -1.0, 0.0),
            Vec3::new(1.0, -1.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(-1.0, 1.0, 0.0),
        ];
        let mut s = crate::sampler::Sampler::new(3, 0, 0);
        for _ in 0..20_000 {
            let x = s.next_1d() * 2.0 - 1.0;
            let o = Vec3::new(s.next_1d() * 4.0 - 2.0, s.next_1d() * 4.0 - 2.0, 1.0 + s.next_1d());
            let target = Vec3::new(x, x, 0.0);
            let ray = Ray::new(o, target - o);
            let sh = RayShear::new(ray.d);
            let h1 = intersect_triangle(&ray, &sh, f32::INFINITY, q[0], q[1], q[2]);
            let h2 = intersect_triangle(&ray, &sh, f32::INFINITY, q[0], q[2], q[3]);
            assert!(h1.is_some() || h2.is_some(), "ray through the diagonal leaked");
        }
    }
}
