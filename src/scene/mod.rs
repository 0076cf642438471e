//! Scenes: the plain description that loaders fill ([`SceneDesc`]), and the immutable
//! render-time [`Scene`] built from it (acceleration structure, lights, light choice).

pub mod build;
pub mod error;
pub mod meshio;
pub mod shape;
pub mod xml;

use crate::accel::bvh::Bvh;
use crate::accel::{Accel, PrimGeom};
use crate::bsdf::Bsdf;
use crate::camera::Camera;
use crate::film::Filter;
use crate::geometry::{Hit, Ray, SurfaceInteraction};
use crate::integrator::termination::Termination;
use crate::lights::Light;
use crate::math::{Color, Distribution1D, Vec3};
use shape::{Shape, ShapeGeom};
use std::time::Instant;

/// Settings of the `path` integrator, in Mitsuba's terms.
#[derive(Clone, Debug)]
pub struct IntegratorSettings {
    /// Mitsuba's max_depth (number of scattering events + 1); None = unbounded (−1).
    pub max_depth: Option<u32>,
    pub rr_depth: u32,
    pub hide_emitters: bool,
    /// Which estimators of direct light are used (MIS by default, as Mitsuba).
    pub sampling: Sampling,
    /// How paths end (default: Mitsuba's roulette from rr_depth).
    pub termination: Termination,
    /// Choice or splitting at smooth dielectrics.
    pub dielectric: DielectricMode,
    /// Sample rectangle lights by solid angle (spherical rectangles) instead of by area.
    /// Off by default: on the Cornell box it costs 28% of samples/s for ~4% less error.
    pub rect_solid_angle: bool,
}

/// Parses `select`, `split` (K = 2) or `split:K` (K ≤ 64), as `--dielectric` takes them.
pub fn parse_dielectric(s: &str) -> std::result::Result<DielectricMode, String> {
    match s.split_once(':') {
        None if s == "select" => Ok(DielectricMode::Select),
        None if s == "split" => Ok(DielectricMode::Split(2)),
        Some(("split", k)) => match k.parse::<u32>() {
            Ok(k) if k <= 64 => Ok(DielectricMode::Split(k)),
            _ => Err(format!("--dielectric split:{k}: K must be an integer in 0..=64")),
        },
        _ => Err(format!("--dielectric '{s}': valid forms are select, split, split:K")),
    }
}

/// What happens at a smooth dielectric (and thin dielectric) interface.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DielectricMode {
    /// Choose reflection with probability F, refraction with 1 − F (weight / probability).
    Select,
    /// Trace both, weighted F and 1 − F, for the first K dielectric events; then select.
    Split(u32),
}

/// How direct light is estimated at each vertex.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sampling {
    /// Light sampling and BSDF sampling, combined with the power heuristic.
    Mis,
    /// Light sampling only; emitters hit by BSDF-sampled rays count only after delta bounces.
    Light,
    /// BSDF sampling only (point lights are then invisible).
    Bsdf,
}

impl Default for IntegratorSettings {
    fn default() -> Self {
        IntegratorSettings {
            max_depth: None,
            rr_depth: 5,
            hide_emitters: false,
            sampling: Sampling::Mis,
            termination: Termination::mitsuba(5),
            dielectric: DielectricMode::Select,
            rect_solid_angle: false,
        }
    }
}

/// What a scene file says, in render terms but without acceleration structures.
#[derive(Clone, Debug)]
pub struct SceneDesc {
    pub camera: Camera,
    pub filter: Filter,
    pub spp: u32,
    pub seed: u64,
    pub integrator: IntegratorSettings,
    pub shapes: Vec<Shape>,
    pub bsdfs: Vec<Bsdf>,
    /// Area emitter radiance per shape (same order as `shapes`).
    pub area_radiance: Vec<Option<Color>>,
    pub environment: Option<Color>,
    pub point_lights: Vec<(Vec3, Color)>,
    /// Warnings found while loading (unused properties, dropped triangles).
    pub warnings: Vec<String>,
    /// Hash of the scene's content (see `xml::Object::content_hash`); 0 when built directly.
    pub content_hash: u64,
}

/// The immutable scene a render traces.
pub struct Scene {
    pub camera: Camera,
    pub filter: Filter,
    pub spp: u32,
    pub seed: u64,
    pub integrator: IntegratorSettings,
    pub shapes: Vec<Shape>,
    pub bsdfs: Vec<Bsdf>,
    pub lights: Vec<Light>,
    /// Light choice ∝ power; None when no light emits.
    pub light_distr: Option<Distribution1D>,
    pub environment: Option<u32>,
    /// Primitive index → (shape, triangle).
    prims: Vec<(u32, u32)>,
    accel: Box<dyn Accel>,
    pub triangle_count: usize,
    /// Hash of the scene's content (cache key of study references).
    pub content_hash: u64,
    pub bvh_build_seconds: f64,
    pub accel_bytes: usize,
}

impl Scene {
    pub fn new(desc: SceneDesc) -> Scene {
        let SceneDesc {
            camera,
            filter,
            spp,
            seed,
            integrator,
            mut shapes,
            bsdfs,
            area_radiance,
            environment,
            point_lights,
            content_hash,
            ..
        } = desc;
        let mut geoms = Vec::new();
        let mut prims = Vec::new();
        let mut triangle_count = 0;
        let mut bmin = Vec3::splat(f32::INFINITY);
        let mut bmax = Vec3::splat(f32::NEG_INFINITY);
        for (si, s) in shapes.iter().enumerate() {
            match &s.geom {
                ShapeGeom::Mesh(m) => {
                    for t in 0..m.indices.len() {
                        let tri = m.triangle(t);
                        for v in tri {
                            bmin = bmin.min(v);
                            bmax = bmax.max(v);
                        }
                        geoms.push(PrimGeom::Triangle(tri));
                        prims.push((si as u32, t as u32));
                    }
                    triangle_count += m.indices.len();
                }
                ShapeGeom::Sphere(sp) => {
                    bmin = bmin.min(sp.center - Vec3::splat(sp.radius));
                    bmax = bmax.max(sp.center + Vec3::splat(sp.radius));
                    geoms.push(PrimGeom::Sphere(*sp));
                    prims.push((si as u32, 0));
                }
            }
        }
        let start = Instant::now();
        let bvh = Bvh::build(&geoms);
        let bvh_build_seconds = start.elapsed().as_secs_f64();
        let accel_bytes = bvh.memory_bytes();
        drop(geoms);
        let scene_radius = if bmin.x <= bmax.x { 0.5 * (bmax - bmin).length() } else { 1.0 };

        if !integrator.rect_solid_angle {
            for s in shapes.iter_mut() {
                s.rect = None;
            }
        }
        let mut lights = Vec::new();
        for (si, radiance) in area_radiance.iter().enumerate() {
            if let Some(radiance) = radiance {
                let s = &mut shapes[si];
                let triangles = match &s.geom {
                    ShapeGeom::Mesh(m) => {
                        Distribution1D::new(&(0..m.indices.len()).map(|i| m.triangle_area(i)).collect::<Vec<_>>())
                    }
                    ShapeGeom::Sphere(_) => None,
                };
                s.light = Some(lights.len() as u32);
                lights.push(Light::Area { shape: si as u32, radiance: *radiance, triangles, area: s.area() });
            }
        }
        let environment = environment.map(|radiance| {
            lights.push(Light::Constant { radiance });
            (lights.len() - 1) as u32
        });
        for (position, intensity) in point_lights {
            lights.push(Light::Point { position, intensity });
        }
        let powers: Vec<f32> = lights.iter().map(|l| l.power(scene_radius)).collect();
        let light_distr = Distribution1D::new(&powers);
        Scene {
            camera,
            filter,
            spp,
            seed,
            integrator,
            shapes,
            bsdfs,
            lights,
            light_distr,
            environment,
            prims,
            accel: Box::new(bvh),
            triangle_count,
            content_hash,
            bvh_build_seconds,
            accel_bytes,
        }
    }

    #[inline]
    pub fn intersect(&self, ray: &Ray, tmax: f32) -> Option<SurfaceInteraction> {
        let hit: Hit = self.accel.intersect(ray, tmax)?;
        let (shape, sub) = self.prims[hit.prim as usize];
        Some(self.shapes[shape as usize].interaction(shape, sub, hit.uv, ray.at(hit.t), hit.t))
    }

    #[inline]
    pub fn occluded(&self, ray: &Ray, tmax: f32) -> bool {
        self.accel.occluded(ray, tmax)
    }

    /// Probability that light sampling picks light `l`.
    #[inline]
    pub fn light_pmf(&self, l: u32) -> f32 {
        self.light_distr.as_ref().map_or(0.0, |d| d.pmf(l as usize))
    }

    #[inline]
    pub fn bsdf_of(&self, si: &SurfaceInteraction) -> &Bsdf {
        &self.bsdfs[self.shapes[si.shape as usize].bsdf as usize]
    }
}
