//! Scenes: the plain description that loaders fill ([`SceneDesc`]), and the immutable
//! render-time [`Scene`] built from it (shapes, materials, lights, light choice and the
//! acceleration structure). The scene knows nothing of integrators: one scene serves any
//! number of them.

pub mod build;
pub mod error;
pub mod meshio;
pub mod spectrum;
pub mod xml;

use crate::accel::{self, Accel, AccelKind};
use crate::bsdf::{Bsdf, Material};
use crate::camera::Camera;
use crate::film::Filter;
use crate::geometry::shape::Shape;
use crate::geometry::{Hit, Ray, SurfaceInteraction};
use crate::lights::Light;
use crate::math::{Color, Distribution1D, Vec3};
use std::time::Instant;

/// What a scene file's `<integrator>` says, as plain data; the integrator's own settings are
/// made from it by [`crate::integrator::PathSettings::from_desc`].
#[derive(Clone, Debug)]
pub struct IntegratorDesc {
    /// Mitsuba's max_depth (number of scattering events + 1); None = unbounded (−1).
    pub max_depth: Option<u32>,
    pub rr_depth: u32,
    pub hide_emitters: bool,
    /// roulette's `termination` string and where it was written.
    pub termination: Option<(String, error::Loc)>,
    /// The sensor's `<sampler type>`.
    pub sampler: crate::sampler::SamplerKind,
    /// A volumetric integrator (volpath): shapes' media are rendered.
    pub volumetric: bool,
}

impl Default for IntegratorDesc {
    fn default() -> Self {
        IntegratorDesc {
            max_depth: None,
            rr_depth: 5,
            hide_emitters: false,
            termination: None,
            sampler: Default::default(),
            volumetric: false,
        }
    }
}

/// What a scene file says, in render terms but without acceleration structures.
#[derive(Clone, Debug)]
pub struct SceneDesc {
    pub camera: Camera,
    pub filter: Filter,
    /// The sampler's sample_count and seed (defaults of a render job).
    pub spp: u32,
    pub seed: u64,
    pub integrator: IntegratorDesc,
    pub shapes: Vec<Shape>,
    pub materials: Vec<Material>,
    /// Sample rectangle lights by solid angle (spherical rectangles) instead of by area.
    /// Off by default: on the Cornell box it costs 28% of samples/s for ~4% less error.
    pub rect_solid_angle: bool,
    /// Area emitter radiance per shape (same order as `shapes`).
    pub area_radiance: Vec<Option<Color>>,
    pub environment: Option<Color>,
    pub point_lights: Vec<(Vec3, Color)>,
    pub spot_lights: Vec<crate::lights::Spot>,
    /// An image environment (at most one environment emitter in all).
    pub envmap: Option<std::sync::Arc<crate::lights::envmap::EnvMap>>,
    /// Directional lights: (direction of travel, unit; irradiance).
    pub directional_lights: Vec<(Vec3, Color)>,
    /// Warnings found while loading (unused properties, dropped triangles).
    pub warnings: Vec<String>,
    /// Hash of the scene's content (see `xml::Object::content_hash`); 0 when built directly.
    pub content_hash: u64,
}

/// The immutable scene a render traces.
pub struct Scene {
    pub camera: Camera,
    pub filter: Filter,
    pub shapes: Vec<Shape>,
    pub materials: Vec<Material>,
    pub lights: Vec<Light>,
    /// Light choice ∝ power; None when no light emits.
    pub light_distr: Option<Distribution1D>,
    /// The lights that rays leaving the scene see.
    pub infinite_lights: Vec<u32>,
    /// Per shape: hits compute uv (its material reads it).
    uv_shapes: Vec<bool>,
    /// Per shape: hits orient the shading frame by ∂p/∂u (its material needs the tangent).
    tangent_shapes: Vec<bool>,
    accel: Box<dyn Accel>,
    pub triangle_count: usize,
    /// Rectangle lights are sampled by solid angle.
    pub rect_solid_angle: bool,
    /// Hash of the scene's content (cache key of study references).
    pub content_hash: u64,
    pub bvh_build_seconds: f64,
    pub accel_bytes: usize,
    /// The backend that traces rays (it changes an image's last bits, not its distribution).
    pub accel_kind: AccelKind,
    /// Bounds of every shape (an empty box, min > max, for a scene with none).
    pub bounds: accel::Aabb,
    /// Some shape bounds an absorbing medium.
    pub has_media: bool,
}

impl Scene {
    pub fn new(desc: SceneDesc) -> Scene {
        Self::with_accel(desc, AccelKind::default_kind())
    }

    pub fn with_accel(desc: SceneDesc, kind: AccelKind) -> Scene {
        let SceneDesc {
            camera,
            filter,
            mut shapes,
            materials,
            rect_solid_angle,
            area_radiance,
            environment,
            point_lights,
            spot_lights,
            directional_lights,
            envmap,
            content_hash,
            ..
        } = desc;
        let mut triangle_count = 0;
        let mut bmin = Vec3::splat(f32::INFINITY);
        let mut bmax = Vec3::splat(f32::NEG_INFINITY);
        for s in &shapes {
            let b = s.geom.bounds();
            bmin = bmin.min(b.min);
            bmax = bmax.max(b.max);
            triangle_count += s.geom.triangle_count();
        }
        let start = Instant::now();
        let (accel, accel_kind, accel_warning) = accel::build(kind, &shapes);
        if let Some(w) = accel_warning {
            eprintln!("warning: {w}");
        }
        let bvh_build_seconds = start.elapsed().as_secs_f64();
        let accel_bytes = accel.memory_bytes();
        let scene_radius = if bmin.x <= bmax.x { 0.5 * (bmax - bmin).length() } else { 1.0 };

        if !rect_solid_angle {
            for s in shapes.iter_mut() {
                s.rect = None;
            }
        }
        let mut lights = Vec::new();
        for (si, radiance) in area_radiance.iter().enumerate() {
            if let Some(radiance) = radiance {
                let s = &mut shapes[si];
                s.light = Some(lights.len() as u32);
                lights.push(Light::area(si as u32, s, *radiance));
            }
        }
        if let Some(radiance) = environment {
            lights.push(Light::Constant { radiance });
        }
        if let Some(e) = envmap {
            lights.push(Light::EnvMap(e));
        }
        for (position, intensity) in point_lights {
            lights.push(Light::Point { position, intensity });
        }
        for s in spot_lights {
            lights.push(Light::Spot(s));
        }
        for (direction, irradiance) in directional_lights {
            lights.push(Light::Directional { direction, irradiance });
        }
        let has_media = shapes.iter().any(|s| s.medium.is_some());
        let infinite_lights = (0..lights.len() as u32).filter(|&l| lights[l as usize].is_infinite()).collect();
        let uv_shapes = shapes.iter().map(|s| materials[s.material as usize].reads_uv()).collect();
        let tangent_shapes = shapes.iter().map(|s| materials[s.material as usize].needs_tangent()).collect();
        let powers: Vec<f32> = lights.iter().map(|l| l.power(scene_radius)).collect();
        let light_distr = Distribution1D::new(&powers);
        Scene {
            camera,
            filter,
            shapes,
            materials,
            lights,
            light_distr,
            infinite_lights,
            uv_shapes,
            tangent_shapes,
            accel,
            accel_kind,
            triangle_count,
            rect_solid_angle,
            content_hash,
            bvh_build_seconds,
            accel_bytes,
            bounds: accel::Aabb { min: bmin, max: bmax },
            has_media,
        }
    }

    #[inline]
    pub fn intersect(&self, ray: &Ray, tmax: f32) -> Option<SurfaceInteraction> {
        let hit: Hit = self.accel.intersect(ray, tmax)?;
        let s = hit.shape as usize;
        let shape = &self.shapes[s];
        Some(shape.interaction(hit.shape, hit.prim, hit.uv, ray, hit.t, self.uv_shapes[s], self.tangent_shapes[s]))
    }

    /// The full interaction at a hit, with its uv whatever the material (for tests, AOVs and
    /// tools).
    pub fn intersect_with_uv(&self, ray: &Ray, tmax: f32) -> Option<SurfaceInteraction> {
        let hit: Hit = self.accel.intersect(ray, tmax)?;
        let s = hit.shape as usize;
        Some(self.shapes[s].interaction(hit.shape, hit.prim, hit.uv, ray, hit.t, true, self.tangent_shapes[s]))
    }

    /// The extinction of the medium a ray leaving `si` along `d` travels in, coming from one
    /// of extinction `current`: the shape's interior or exterior medium when it bounds media,
    /// else `current`.
    #[inline]
    pub fn medium_after(&self, current: Color, si: &SurfaceInteraction, d: Vec3) -> Color {
        if !self.has_media {
            return current;
        }
        match &self.shapes[si.shape as usize].medium {
            None => current,
            Some(m) => (if d.dot(si.ng) > 0.0 { m.exterior } else { m.interior }).unwrap_or(Color::ZERO),
        }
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

    /// The BSDF at a hit: the shape's material's textured parameters evaluated there (without
    /// a normal or bump map's frame, and for a blend its first half: what the integrator uses
    /// is `shade`, after `Material::choose`).
    #[inline]
    pub fn bsdf_at(&self, si: &SurfaceInteraction) -> Bsdf {
        self.materials[self.shapes[si.shape as usize].material as usize].bsdf_at(si)
    }

    /// The BSDF at a hit, with the hit's shading frame perturbed by a normal map if the
    /// material has one ([`Material::shade`]); what the integrator uses.
    #[inline]
    pub fn shade(&self, si: &mut SurfaceInteraction, wo: Vec3) -> Bsdf {
        let shape = &self.shapes[si.shape as usize];
        self.material(si).shade(si, wo, shape)
    }

    /// The material of the shape hit.
    #[inline]
    pub fn material(&self, si: &SurfaceInteraction) -> &Material {
        &self.materials[self.shapes[si.shape as usize].material as usize]
    }
}
