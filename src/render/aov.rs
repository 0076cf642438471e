//! Arbitrary output variables: what the camera sees at the first hit (albedo, shading normal,
//! distance, position) and how many samples each pixel has, as extra image channels for
//! denoisers and tools, named as Mitsuba's `aov` integrator names them.
//!
//! The first-hit values are averaged over the same camera samples as the image: pixel `i`'s
//! samples 0..n (n its sample count), each drawn with the same random numbers and reconstruction
//! filter as the render, so each channel is the filter-weighted average of the value over the
//! pixel (E[w·v] with the filter-importance weight w, as the image is E[w·L]). A ray that leaves
//! the scene contributes 0, as in Mitsuba. Tracing only the camera ray, the channels cost one
//! intersection per sample, after the render and only when asked for.

use crate::film::Film;
use crate::math::{Color, Vec2, Vec3};
use crate::sampler::{Sampler, SamplerKind};
use crate::scene::Scene;
use rayon::prelude::*;
use std::fmt;
use std::str::FromStr;

/// One output variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Aov {
    /// The directional albedo ∫ f |cos| dωi of the BSDF at the first hit for the direction the
    /// camera sees it from: channels `albedo.R/G/B`.
    Albedo,
    /// The shading normal at the first hit (after normal or bump maps), world space: `N.X/Y/Z`.
    Normal,
    /// The distance from the camera to the first hit: `depth.T`.
    Depth,
    /// The first hit's world position: `P.X/Y/Z`.
    Position,
    /// The number of samples behind each pixel: `sample_count.T`.
    SampleCount,
    /// A learned termination's mean factor at the first bounce: `splitting` (made by the
    /// learned driver, not here).
    Splitting,
}

pub const ALL: [Aov; 6] = [Aov::Albedo, Aov::Normal, Aov::Depth, Aov::Position, Aov::SampleCount, Aov::Splitting];

impl Aov {
    pub fn name(self) -> &'static str {
        match self {
            Aov::Albedo => "albedo",
            Aov::Normal => "normal",
            Aov::Depth => "depth",
            Aov::Position => "position",
            Aov::SampleCount => "sample_count",
            Aov::Splitting => "splitting",
        }
    }

    /// The EXR channel names, in order.
    pub fn channels(self) -> &'static [&'static str] {
        match self {
            Aov::Albedo => &["albedo.R", "albedo.G", "albedo.B"],
            Aov::Normal => &["N.X", "N.Y", "N.Z"],
            Aov::Depth => &["depth.T"],
            Aov::Position => &["P.X", "P.Y", "P.Z"],
            Aov::SampleCount => &["sample_count.T"],
            Aov::Splitting => &["splitting"],
        }
    }

    /// Parses a comma-separated list (`albedo,normal`), keeping the first of repeats.
    pub fn parse_list(s: &str) -> Result<Vec<Aov>, String> {
        let mut v = Vec::new();
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let a: Aov = part.parse()?;
            if !v.contains(&a) {
                v.push(a);
            }
        }
        Ok(v)
    }
}

impl fmt::Display for Aov {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Aov {
    type Err = String;
    fn from_str(s: &str) -> Result<Aov, String> {
        ALL.iter().copied().find(|a| a.name() == s).ok_or_else(|| {
            let names: Vec<&str> = ALL.iter().map(|a| a.name()).collect();
            format!("'{s}' is not an output variable (available: {})", names.join(", "))
        })
    }
}

/// One channel of an output variable: its EXR name and its values, row by row.
#[derive(Clone, Debug, PartialEq)]
pub struct Channel {
    pub name: String,
    pub values: Vec<f32>,
}

/// The channels of `aovs` (except [`Aov::Splitting`]) for a film rendered with `seed`: the
/// first-hit values of the film's own camera samples, averaged per pixel.
pub fn render_aovs(scene: &Scene, film: &Film, seed: u64, kind: SamplerKind, aovs: &[Aov]) -> Vec<Channel> {
    let wanted: Vec<Aov> = aovs.iter().copied().filter(|a| *a != Aov::Splitting).collect();
    if wanted.is_empty() {
        return Vec::new();
    }
    let first_hit = wanted.iter().any(|a| !matches!(a, Aov::SampleCount));
    let (w, h) = (scene.camera.width, scene.camera.height);
    // Per pixel, per wanted variable: up to 3 values.
    let rows: Vec<Vec<[Vec3; 4]>> = (0..h)
        .into_par_iter()
        .map(|y| {
            (0..w)
                .map(|x| {
                    let i = (y * w + x) as usize;
                    let n = film.count(i);
                    let mut acc = [Vec3::ZERO; 4];
                    if first_hit {
                        for s in 0..n {
                            let v = first_hit_values(scene, seed, kind, x, y, s);
                            for k in 0..4 {
                                acc[k] += v[k];
                            }
                        }
                        let inv = 1.0 / n.max(1) as f32;
                        for a in &mut acc {
                            *a *= inv;
                        }
                    }
                    acc
                })
                .collect()
        })
        .collect();
    let px = |i: usize| &rows[i / w as usize][i % w as usize];
    let npix = (w * h) as usize;
    let mut out = Vec::new();
    for a in wanted {
        let slot = match a {
            Aov::Albedo => 0,
            Aov::Normal => 1,
            Aov::Position => 2,
            Aov::Depth => 3,
            Aov::SampleCount | Aov::Splitting => usize::MAX,
        };
        for (c, name) in a.channels().iter().enumerate() {
            let values: Vec<f32> = (0..npix)
                .map(|i| match a {
                    Aov::SampleCount => film.count(i) as f32,
                    Aov::Depth => px(i)[slot].x,
                    _ => px(i)[slot][c],
                })
                .collect();
            out.push(Channel { name: name.to_string(), values });
        }
    }
    out
}

/// Sample `s` of pixel (x, y): the filter weight times (albedo, normal, position, (depth, 0, 0))
/// at the first hit of the render's camera ray, zero where it leaves the scene.
fn first_hit_values(scene: &Scene, seed: u64, kind: SamplerKind, x: u32, y: u32, s: u32) -> [Vec3; 4] {
    let cam = &scene.camera;
    let pixel = y as u64 * cam.width as u64 + x as u64;
    // The camera ray of the render's sample (render_tile draws the same numbers).
    let mut sampler = Sampler::of_kind(kind, seed, pixel, s as u64);
    let lo = Vec2::new(-(x as f32 + 0.5), -(y as f32 + 0.5));
    let hi = Vec2::new(cam.width as f32 - x as f32 - 0.5, cam.height as f32 - y as f32 - 0.5);
    let u = sampler.next_2d();
    let (offset, fw) = scene.filter.sample_within(u, lo, hi, || sampler.next_2d());
    let pos = Vec2::new(x as f32 + 0.5, y as f32 + 0.5) + offset;
    let (ray, tmax) = cam.generate_ray(pos);
    let Some(mut si) = scene.intersect_with_uv(&ray, tmax) else {
        return [Vec3::ZERO; 4];
    };
    let wo = -ray.d;
    let material = scene.material(&si);
    // A blend shows one of its halves, chosen with the sample's next number.
    let material = if material.needs_choice() { material.choose(&si, sampler.next_1d()) } else { material };
    let shape = &scene.shapes[si.shape as usize];
    let bsdf = material.shade(&mut si, wo, shape);
    let albedo: Color = bsdf.albedo(si.frame.to_local(wo));
    let depth = si.t * ray.d.length();
    [albedo * fw, si.frame.n * fw, si.p * fw, Vec3::new(depth * fw, 0.0, 0.0)]
}
