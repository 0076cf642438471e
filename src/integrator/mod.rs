//! Integrators: what a camera ray brings back. [`PathIntegrator`] is the path tracer of
//! [`path`]; [`settings`] holds its parameters, [`termination`] decides how paths end or
//! split, [`stats`] counts what paths did. The [`Integrator`] trait is what the renderer
//! calls; an integrator is built apart from the scene, so one scene serves many.

// A new variant must be handled everywhere: no catch-all arms over enums here.
#![deny(clippy::wildcard_enum_match_arm)]

pub mod path;
pub mod settings;
pub mod stats;
pub mod termination;

pub use path::{PathIntegrator, Scratch};
pub use settings::{DielectricMode, PathSettings, Sampling};
pub use stats::{End, PathStats, HIST_BINS, PATH_STATS};

use crate::geometry::Ray;
use crate::math::Color;
use crate::sampler::Sampler;
use crate::scene::Scene;
use termination::VertexRecord;

/// What one camera sample gets besides its ray: its pixel, its counters, reusable scratch
/// space, and (when the integrator learns) where its vertex records go.
pub struct SampleCtx<'a> {
    pub pixel: u64,
    pub stats: &'a mut PathStats,
    pub scratch: &'a mut Scratch,
    pub records: Option<&'a mut Vec<VertexRecord>>,
}

pub trait Integrator: Sync {
    /// Radiance arriving along a camera ray; `sampler` is the sample's stream, past the
    /// dimensions the camera used.
    fn li(&self, scene: &Scene, ray: Ray, tmax: f32, sampler: &mut Sampler, cx: &mut SampleCtx) -> Color;
    /// Whether the renderer should collect vertex records for [`Integrator::end_pass`].
    fn learns(&self) -> bool {
        false
    }
    /// Called between passes with the pass's records, in tile order.
    fn end_pass(&self, _records: &[VertexRecord]) {}
    /// How the renderer draws each sample's numbers.
    fn sampler_kind(&self) -> crate::sampler::SamplerKind {
        crate::sampler::SamplerKind::Independent
    }
}
