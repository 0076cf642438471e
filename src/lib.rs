//! roulette: a physically based Monte Carlo path tracer whose subject is how light paths end.
//!
//! The library knows no command line; `main.rs` is a thin front end over it.

pub mod accel;
pub mod api;
pub mod bsdf;
pub mod bytes;
pub mod camera;
pub mod chi2;
pub mod film;
pub mod geometry;
pub mod hash;
pub mod image;
pub mod integrator;
pub mod lights;
pub mod math;
pub mod partial;
pub mod render;
pub mod sampler;
pub mod scene;
pub mod study;
pub mod tev;
pub mod texture;
