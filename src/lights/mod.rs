//! Light sources: area emitters on shapes, a uniform environment (`constant`), an image
//! environment (`envmap`), point lights and directional lights.
//!
//! `sample` returns radiance arriving at a reference point with the solid-angle pdf of the
//! chosen direction (not including the probability of choosing this light); `pdf` gives the
//! same density for a direction found by BSDF sampling, for multiple importance sampling.
//!
//! Spheres seen from outside are sampled uniformly in the cone they subtend (pbrt-v4 §6.2.4);
//! from inside or from their own surface, uniformly by area. Both `sample` and `pdf` decide
//! inside/outside with the same predicate ([`sphere_sees_cone`]): a disagreement there is what
//! biases Mitsuba 3.9's sphere furnace.
//! Rectangles are sampled uniformly in the solid angle they subtend (spherical rectangles,
//! [`sphquad`]) with `--rect-solid-angle`, else uniformly by area, as a parallelogram ([`Quad`],
//! as is any two-triangle mesh that is one); other triangle meshes by area (triangle chosen
//! ∝ area, then uniformly on it).

// A new variant must be handled everywhere: no catch-all arms over enums here.
#![deny(clippy::wildcard_enum_match_arm)]

use crate::geometry::shape::{Shape, ShapeGeom};
use crate::geometry::sphere::Sphere;
use crate::geometry::Ray;
use crate::math::{square_to_triangle, square_to_uniform_sphere, Color, Distribution1D, Frame, Vec2, Vec3, INV_4PI};
use std::f32::consts::PI;

#[derive(Clone, Debug)]
pub enum Light {
    Area {
        shape: u32,
        radiance: Color,
        triangles: Option<Distribution1D>,
        area: f32,
        /// For a mesh that is one parallelogram (a `rectangle`, or a quad of an OBJ file):
        /// sampled directly, uniformly on it, instead of a triangle and a point on it.
        quad: Option<Quad>,
    },
    Constant {
        radiance: Color,
    },
    Point {
        position: Vec3,
        intensity: Color,
    },
    /// Mitsuba's `directional`: parallel light travelling along `direction` (unit) with
    /// `irradiance` on a surface facing it; a delta light at infinity.
    Directional {
        direction: Vec3,
        irradiance: Color,
    },
    /// Mitsuba's `envmap` ([`envmap`]).
    EnvMap(std::sync::Arc<envmap::EnvMap>),
    /// Mitsuba's `spot` ([`Spot`]).
    Spot(Spot),
}

/// Mitsuba's `spot`: a point light at `to_world`'s origin shining along its +z, with
/// `intensity` inside `beam_width` falling off linearly in angle to zero at `cutoff_angle`
/// (Mitsuba 3's falloff curve; defaults 20° and ¾ of the cutoff).
#[derive(Clone, Debug)]
pub struct Spot {
    pub position: Vec3,
    /// World to the light's local frame (the inverse of to_world's linear part).
    pub to_local: crate::math::Mat3,
    pub intensity: Color,
    pub cutoff: f32,
    pub beam_width: f32,
    /// Mitsuba's projected `texture`, looked up at uv = ½ + ½·(x, y)/(z·tan cutoff) of the
    /// local direction (the cutoff cone's square spans the texture).
    pub texture: Option<crate::texture::Texture>,
}

impl Spot {
    /// What the light sends toward world direction `d` (from the light): intensity, falloff
    /// and texture.
    #[inline]
    pub fn radiant_intensity(&self, d: Vec3) -> Color {
        let f = self.falloff(d);
        if f == 0.0 {
            return Color::ZERO;
        }
        let i = self.intensity * f;
        match &self.texture {
            None => i,
            Some(t) => {
                let l = self.to_local * d;
                let k = 0.5 / (l.z * self.cutoff.tan());
                i * t.eval(crate::math::Vec2::new(0.5 + l.x * k, 0.5 + l.y * k))
            }
        }
    }

    /// The falloff (0 to 1) toward world direction `d` from the light.
    #[inline]
    pub fn falloff(&self, d: Vec3) -> f32 {
        let l = (self.to_local * d).normalize_or_zero();
        let cos = l.z;
        if cos <= self.cutoff.cos() {
            return 0.0;
        }
        if cos >= self.beam_width.cos() {
            return 1.0;
        }
        ((self.cutoff - cos.clamp(-1.0, 1.0).acos()) / (self.cutoff - self.beam_width)).clamp(0.0, 1.0)
    }

    /// Emitted power ∫ I·falloff dω (midpoint rule over the transition ring), times a
    /// projected texture's mean (an estimate: it only sets how often the light is chosen).
    pub fn power(&self) -> f32 {
        let mean = crate::math::channel_mean(self.intensity);
        let core = 2.0 * PI * (1.0 - self.beam_width.cos());
        let n = 256;
        let ring: f32 = (0..n)
            .map(|i| {
                let w = (self.cutoff - self.beam_width) / n as f32;
                let t = self.beam_width + (i as f32 + 0.5) * w;
                let f = (self.cutoff - t) / (self.cutoff - self.beam_width);
                2.0 * PI * t.sin() * f * w
            })
            .sum();
        let tex = self.texture.as_ref().map_or(1.0, |t| t.mean());
        mean * (core + ring) * tex
    }
}

/// The point that light is sampled for (pbrt's `LightSampleContext`).
#[derive(Clone, Copy, Debug)]
pub struct LightCtx {
    pub p: Vec3,
}

impl LightCtx {
    pub fn at(p: Vec3) -> LightCtx {
        LightCtx { p }
    }
}

/// A two-triangle mesh that is a parallelogram: `c + u·ex + v·ey` for (u, v) ∈ \[0, 1\]², with
/// its triangles' (unflipped) face normal, and `slack`, how far its fourth corner lies from
/// the mesh's (added to the error bound of the points sampled on it).
#[derive(Clone, Copy, Debug)]
pub struct Quad {
    pub c: Vec3,
    pub ex: Vec3,
    pub ey: Vec3,
    pub n: Vec3,
    pub slack: f32,
}

impl Quad {
    /// The parallelogram a mesh of two triangles without shading normals is, if it is one:
    /// the triangles share an edge, the other two vertices bisect it with that edge as the
    /// other diagonal (to 1e-5 of the quad's size), and both face the same way. Sampling it
    /// uniformly is the density of sampling a triangle by area and then a point on it.
    pub fn of_mesh(m: &crate::geometry::mesh::TriangleMesh) -> Option<Quad> {
        if m.indices.len() != 2 || !m.normals.is_empty() {
            return None;
        }
        let (t0, t1) = (m.indices[0], m.indices[1]);
        let shared: Vec<u32> = t0.iter().copied().filter(|i| t1.contains(i)).collect();
        if shared.len() != 2 {
            return None;
        }
        let o0 = *t0.iter().find(|i| !shared.contains(i))?;
        let o1 = *t1.iter().find(|i| !shared.contains(i))?;
        let pos = |i: u32| m.positions.get(i as usize).copied();
        let (a, b, s0, s1) = (pos(o0)?, pos(o1)?, pos(shared[0])?, pos(shared[1])?);
        let (ex, ey) = (s0 - a, s1 - a);
        let size = ex.length() + ey.length();
        let slack = (a + ex + ey - b).abs().max_element();
        let (n0, n1) = (m.face_normal(0), m.face_normal(1));
        let ok = size > 0.0 && size.is_finite() && slack <= 1e-5 * size && n0.is_finite() && n0.dot(n1) > 0.9999;
        ok.then_some(Quad { c: a, ex, ey, n: n0, slack })
    }
}

impl Light {
    /// The area light of shape `index` (`shape`), emitting `radiance`: a mesh gets its triangle
    /// table, and its parallelogram if it is one.
    pub fn area(index: u32, shape: &Shape, radiance: Color) -> Light {
        let (triangles, quad) = match &shape.geom {
            ShapeGeom::Mesh(m) => (
                Distribution1D::new(&(0..m.indices.len()).map(|i| m.triangle_area(i)).collect::<Vec<_>>()),
                Quad::of_mesh(m),
            ),
            ShapeGeom::Sphere(_) | ShapeGeom::SdfGrid(_) | ShapeGeom::Instanced(..) => (None, None),
        };
        Light::Area { shape: index, radiance, triangles, area: shape.area(), quad }
    }
}

/// A sampled light direction as seen from a reference point.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Unit direction from the reference point toward the light.
    pub wi: Vec3,
    /// Radiance (or, for a point light, intensity / distance²) arriving along -wi.
    pub li: Color,
    /// Solid-angle pdf; for delta lights 1.
    pub pdf: f32,
    pub delta: bool,
    /// The light point (unused when `infinite`), its error bound and geometric normal.
    pub p: Vec3,
    pub p_error: Vec3,
    pub n: Vec3,
    pub infinite: bool,
}

/// True when the reference point is far enough outside the sphere for cone sampling.
/// Points on the surface (within a relative 1e-4) count as inside: area sampling is valid
/// everywhere, and this same test is used by both `sample` and `pdf`.
#[inline]
pub fn sphere_sees_cone(s: &Sphere, p: Vec3) -> bool {
    let d2 = (p - s.center).as_dvec3().length_squared();
    let r2 = (s.radius as f64) * (s.radius as f64);
    d2 > r2 * (1.0 + 1e-4)
}

impl Light {
    /// Rough emitted power, used to choose lights in proportion to it.
    pub fn power(&self, scene_radius: f32) -> f32 {
        let mean = crate::math::channel_mean;
        match self {
            Light::Area { radiance, area, .. } => PI * area * mean(*radiance),
            Light::Constant { radiance } => 4.0 * PI * PI * scene_radius * scene_radius * mean(*radiance),
            Light::Point { intensity, .. } => 4.0 * PI * mean(*intensity),
            Light::Spot(s) => s.power(),
            Light::Directional { irradiance, .. } => PI * scene_radius * scene_radius * mean(*irradiance),
            Light::EnvMap(e) => 4.0 * PI * PI * scene_radius * scene_radius * e.mean_radiance(),
        }
    }

    /// Lights at infinity, which rays that leave the scene see ([`Light::le`]).
    pub fn is_infinite(&self) -> bool {
        match self {
            Light::Constant { .. } | Light::EnvMap(_) => true,
            Light::Area { .. } | Light::Point { .. } | Light::Spot(_) | Light::Directional { .. } => false,
        }
    }

    /// Radiance leaving an area light at a point with shading normal `n` toward `wo`.
    #[inline]
    pub fn emitted(&self, n: Vec3, wo: Vec3) -> Color {
        match self {
            Light::Area { radiance, .. } if n.dot(wo) > 0.0 => *radiance,
            Light::Area { .. }
            | Light::Constant { .. }
            | Light::Point { .. }
            | Light::Spot(_)
            | Light::Directional { .. }
            | Light::EnvMap(_) => Color::ZERO,
        }
    }

    /// Radiance an infinite light sends along a ray that escapes the scene (zero for the rest).
    #[inline]
    pub fn le(&self, ray: &Ray) -> Color {
        match self {
            Light::Constant { radiance } => *radiance,
            Light::EnvMap(e) => e.eval(ray.d),
            Light::Area { .. } | Light::Point { .. } | Light::Spot(_) | Light::Directional { .. } => Color::ZERO,
        }
    }

    /// Samples a direction toward the light from `ctx` (the pdf excludes the choice of light).
    pub fn sample_li(&self, shapes: &[Shape], ctx: &LightCtx, u: Vec2) -> Option<LightSample> {
        let p_ref = ctx.p;
        match self {
            Light::EnvMap(e) => {
                let (wi, li, pdf) = e.sample(u)?;
                Some(LightSample {
                    wi,
                    li,
                    pdf,
                    delta: false,
                    p: Vec3::ZERO,
                    p_error: Vec3::ZERO,
                    n: Vec3::ZERO,
                    infinite: true,
                })
            }
            Light::Directional { direction, irradiance } => Some(LightSample {
                wi: -*direction,
                li: *irradiance,
                pdf: 1.0,
                delta: true,
                p: Vec3::ZERO,
                p_error: Vec3::ZERO,
                n: Vec3::ZERO,
                infinite: true,
            }),
            Light::Spot(s) => {
                let d = s.position - p_ref;
                let d2 = d.length_squared();
                let i = s.radiant_intensity(-d);
                if d2 == 0.0 || i == Color::ZERO {
                    return None;
                }
                Some(LightSample {
                    wi: d / d2.sqrt(),
                    li: i / d2,
                    pdf: 1.0,
                    delta: true,
                    p: s.position,
                    p_error: Vec3::ZERO,
                    n: Vec3::ZERO,
                    infinite: false,
                })
            }
            Light::Point { position, intensity } => {
                let d = *position - p_ref;
                let d2 = d.length_squared();
                if d2 == 0.0 {
                    return None;
                }
                Some(LightSample {
                    wi: d / d2.sqrt(),
                    li: *intensity / d2,
                    pdf: 1.0,
                    delta: true,
                    p: *position,
                    p_error: Vec3::ZERO,
                    n: Vec3::ZERO,
                    infinite: false,
                })
            }
            Light::Constant { radiance } => Some(LightSample {
                wi: square_to_uniform_sphere(u),
                li: *radiance,
                pdf: INV_4PI,
                delta: false,
                p: Vec3::ZERO,
                p_error: Vec3::ZERO,
                n: Vec3::ZERO,
                infinite: true,
            }),
            Light::Area { shape, radiance, triangles, area, quad } => {
                let shape = &shapes[*shape as usize];
                match &shape.geom {
                    ShapeGeom::Sphere(s) if sphere_sees_cone(s, p_ref) => {
                        sample_sphere_cone(s, shape.flip_normals, *radiance, p_ref, u)
                    }
                    ShapeGeom::Sphere(s) => {
                        let n = square_to_uniform_sphere(u);
                        let (p, err, n) = s.surface(s.center + n * s.radius);
                        let ns = if shape.flip_normals { -n } else { n };
                        finish_area_sample(p, err, n, ns, *radiance, 1.0 / area, p_ref)
                    }
                    ShapeGeom::Mesh(m) => {
                        // By solid angle where the rectangle is known as one (and seen), else
                        // by area: the parallelogram directly, or a triangle and a point on it.
                        let Some(q) = rect_quad(shape, p_ref) else {
                            return match quad {
                                Some(q) => sample_quad(q, shape.flip_normals, *radiance, *area, p_ref, u),
                                None => sample_mesh_area(
                                    m,
                                    shape.flip_normals,
                                    triangles.as_ref()?,
                                    *radiance,
                                    *area,
                                    p_ref,
                                    u,
                                ),
                            };
                        };
                        let p = q.sample(u.x as f64, u.y as f64).as_vec3();
                        let mut ng = m.face_normal(0);
                        if shape.flip_normals {
                            ng = -ng;
                        }
                        let err = p.abs() * crate::math::gamma(7);
                        let d = p - p_ref;
                        let dist = d.length();
                        if dist == 0.0 {
                            return None;
                        }
                        let wi = d / dist;
                        let li = if ng.dot(-wi) > 0.0 { *radiance } else { Color::ZERO };
                        Some(LightSample {
                            wi,
                            li,
                            pdf: (1.0 / q.s) as f32,
                            delta: false,
                            p,
                            p_error: err,
                            n: ng,
                            infinite: false,
                        })
                    }
                    // The scene refuses an emitting SDF grid or instance, as Mitsuba does.
                    ShapeGeom::SdfGrid(_) | ShapeGeom::Instanced(..) => None,
                }
            }
        }
    }

    /// Solid-angle pdf with which [`Light::sample_li`] picks direction `wi` from `ctx`; for
    /// an area light, `at` is the point where `wi` meets it and its geometric normal.
    pub fn pdf_li(&self, shapes: &[Shape], ctx: &LightCtx, wi: Vec3, at: Option<(Vec3, Vec3)>) -> f32 {
        let p_ref = ctx.p;
        match self {
            Light::Point { .. } | Light::Spot(_) | Light::Directional { .. } => 0.0,
            Light::EnvMap(e) => e.pdf(wi),
            Light::Constant { .. } => INV_4PI,
            Light::Area { shape, area, .. } => {
                let Some((p_l, n_l)) = at else { return 0.0 };
                let shape = &shapes[*shape as usize];
                if let ShapeGeom::Sphere(s) = &shape.geom {
                    if sphere_sees_cone(s, p_ref) {
                        return 1.0 / (2.0 * PI * one_minus_cos_max(s, p_ref));
                    }
                }
                if let Some(q) = rect_quad(shape, p_ref) {
                    return (1.0 / q.s) as f32;
                }
                let d = p_l - p_ref;
                let d2 = d.length_squared();
                let cos = (n_l.dot(d) / d2.sqrt()).abs();
                if cos == 0.0 || d2 == 0.0 {
                    return 0.0;
                }
                d2 / (cos * area)
            }
        }
    }
}

fn sample_mesh_area(
    m: &crate::geometry::mesh::TriangleMesh,
    flip: bool,
    triangles: &Distribution1D,
    radiance: Color,
    area: f32,
    p_ref: Vec3,
    u: Vec2,
) -> Option<LightSample> {
    let (tri, ur) = triangles.sample(u.x);
    let (b1, b2) = square_to_triangle(Vec2::new(ur, u.y));
    let (p, err, ng, ns) = m.surface_normals(tri, Vec2::new(b1, b2), flip);
    finish_area_sample(p, err, ng, ns, radiance, 1.0 / area, p_ref)
}

fn sample_quad(q: &Quad, flip: bool, radiance: Color, area: f32, p_ref: Vec3, u: Vec2) -> Option<LightSample> {
    let (du, dv) = (q.ex * u.x, q.ey * u.y);
    let p = q.c + du + dv;
    let err = (q.c.abs() + du.abs() + dv.abs()) * crate::math::gamma(5) + Vec3::splat(q.slack);
    let ng = if flip { -q.n } else { q.n };
    finish_area_sample(p, err, ng, ng, radiance, 1.0 / area, p_ref)
}

/// The spherical rectangle of a `rectangle` light seen from `p_ref` (None: sample by area).
/// `sample` and `pdf` both decide through this one function.
#[inline]
fn rect_quad(shape: &Shape, p_ref: Vec3) -> Option<sphquad::SphQuad> {
    let [c, ex, ey] = shape.rect?;
    sphquad::SphQuad::new(c.as_dvec3(), ex.as_dvec3(), ey.as_dvec3(), p_ref.as_dvec3())
}

fn finish_area_sample(
    p: Vec3,
    p_error: Vec3,
    ng: Vec3,
    ns: Vec3,
    radiance: Color,
    pdf_area: f32,
    p_ref: Vec3,
) -> Option<LightSample> {
    let d = p - p_ref;
    let d2 = d.length_squared();
    if d2 == 0.0 {
        return None;
    }
    let dist = d2.sqrt();
    let wi = d / dist;
    let cos = ng.dot(wi).abs();
    if cos == 0.0 {
        return None;
    }
    let li = if ns.dot(-wi) > 0.0 { radiance } else { Color::ZERO };
    Some(LightSample { wi, li, pdf: pdf_area * d2 / cos, delta: false, p, p_error, n: ng, infinite: false })
}

/// 1 − cos θmax of the cone a sphere subtends, accurate for distant spheres.
fn one_minus_cos_max(s: &Sphere, p: Vec3) -> f32 {
    let d2 = (p - s.center).length_squared();
    let sin2 = (s.radius * s.radius / d2).min(1.0);
    if sin2 < 0.000_685_23 {
        // Taylor expansion: 1 − √(1 − x) ≈ x/2 + x²/8.
        sin2 / 2.0 + sin2 * sin2 / 8.0
    } else {
        1.0 - (1.0 - sin2).max(0.0).sqrt()
    }
}

fn sample_sphere_cone(s: &Sphere, flip: bool, radiance: Color, p_ref: Vec3, u: Vec2) -> Option<LightSample> {
    let dc = (s.center - p_ref).length();
    let sin_max = s.radius / dc;
    let sin2_max = sin_max * sin_max;
    let cos_max = (1.0 - sin2_max).max(0.0).sqrt();
    let omc = one_minus_cos_max(s, p_ref);
    let mut cos_t = (cos_max - 1.0) * u.x + 1.0;
    let mut sin2_t = 1.0 - cos_t * cos_t;
    if sin2_max < 0.000_685_23 {
        sin2_t = sin2_max * u.x;
        cos_t = (1.0 - sin2_t).sqrt();
    }
    // Angle α from the centre to the sampled point on the sphere (pbrt-v4 Sphere::Sample).
    let cos_a = sin2_t / sin_max + cos_t * (1.0 - sin2_t / sin2_max).max(0.0).sqrt();
    let sin_a = (1.0 - cos_a * cos_a).max(0.0).sqrt();
    let phi = 2.0 * PI * u.y;
    let frame = Frame::from_normal((s.center - p_ref) / dc);
    let w = Vec3::new(sin_a * phi.cos(), sin_a * phi.sin(), cos_a);
    let n = frame.to_world(-w);
    let (p, err, n) = s.surface(s.center + n * s.radius);
    let d = p - p_ref;
    let dist = d.length();
    if dist == 0.0 {
        return None;
    }
    let wi = d / dist;
    let ns = if flip { -n } else { n };
    let li = if ns.dot(-wi) > 0.0 { radiance } else { Color::ZERO };
    Some(LightSample { wi, li, pdf: 1.0 / (2.0 * PI * omc), delta: false, p, p_error: err, n, infinite: false })
}

pub mod envmap;
pub mod sphquad;

#[cfg(test)]
mod tests;
