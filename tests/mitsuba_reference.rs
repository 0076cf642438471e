//! roulette's Cornell box against Mitsuba 3's (reference/make_cornell_reference.py: 16 runs
//! × 256 spp of scalar_rgb, reduced to 4×4-pixel blocks with the variance of each block
//! mean estimated from the spread of the runs).
//!
//! Block z-test: z = (ours − ref) / √(var_ours + var_ref) per block and channel. If both
//! renderers compute the same expectation, z is ≈ N(0,1); the reference variance comes from
//! only 16 runs, so z has Student-t-like tails (≈1% beyond |z| > 3 instead of 0.27%, as the
//! helper measured when comparing Mitsuba's scalar and LLVM variants to each other).
//! Limits: fewer than 2% of blocks beyond |z| > 3, mean z² within [0.8, 1.3] (its standard
//! error over ~11k blocks is ≈ 0.02 for normal z, more for t tails), none beyond |z| > 7
//! (t with 15 dof: P(|t| > 7) ≈ 4e-6 per block). A bias of 1% in a bright region gives z of
//! several units across hundreds of blocks and fails all three.

mod common;
use common::*;
use roulette::accel::AccelKind;
use roulette::image::read_exr;
use roulette::integrator::PathIntegrator;
use roulette::scene::{build, Scene};
use std::collections::HashMap;
use std::path::Path;

#[test]
fn cornell_box_matches_mitsuba() {
    compare(false, AccelKind::default_kind());
}

/// The same, with the light sampled by solid angle (spherical rectangle).
#[test]
fn cornell_box_matches_mitsuba_with_solid_angle_light_sampling() {
    compare(true, AccelKind::default_kind());
}

/// The same through Embree without its robust mode (`--accel embree-fast`, Mitsuba 3's own
/// setting), which the rest of the suite does not run with.
#[test]
fn cornell_box_matches_mitsuba_with_embree_fast() {
    if AccelKind::EMBREE {
        compare(false, AccelKind::EmbreeFast);
    }
}

fn compare(rect_solid_angle: bool, accel: AccelKind) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("reference");
    let (rw, rh, ref_mean) = read_exr(&root.join("cornell-box-mitsuba-mean64.exr")).unwrap();
    let (_, _, ref_var) = read_exr(&root.join("cornell-box-mitsuba-var64.exr")).unwrap();
    assert_eq!((rw, rh), (64, 64));
    let params: HashMap<String, String> =
        [("spp", "64"), ("res", "256")].iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
    let mut desc = build::load("builtin:cornell-box", &params).unwrap();
    desc.seed = 12345;
    desc.rect_solid_angle = rect_solid_angle;
    let (settings, spp, seed) = (settings_of(&desc), desc.spp, desc.seed);
    let scene = Scene::with_accel(desc, accel);
    assert_eq!(scene.accel_kind, accel.resolve(scene.triangle_count));
    let out = render_scene(&scene, &PathIntegrator::new(settings), spp, seed, None);
    assert_eq!(out.stats.nonfinite, 0);
    let (w, b) = (256usize, 4usize);
    let (mut beyond3, mut z2sum, mut n, mut zmax) = (0usize, 0.0f64, 0usize, 0.0f64);
    let (mut rel_mse, mut rel_n) = (0.0f64, 0usize);
    for by in 0..64 {
        for bx in 0..64 {
            let mut m = [0f64; 3];
            let mut v = [0f64; 3];
            for y in by * b..(by + 1) * b {
                for x in bx * b..(bx + 1) * b {
                    let i = y * w + x;
                    let pm = out.film.mean(i);
                    let pv = out.film.variance_of_mean(i);
                    for c in 0..3 {
                        m[c] += pm[c] as f64 / 16.0;
                        v[c] += pv[c] as f64 / 256.0;
                    }
                }
            }
            let k = by * 64 + bx;
            for c in 0..3 {
                let r = ref_mean[k][c] as f64;
                let rv = ref_var[k][c] as f64;
                rel_mse += (m[c] - r).powi(2) / (r * r + 0.01);
                rel_n += 1;
                if v[c] + rv == 0.0 {
                    // Pure background in both: must agree exactly (both black).
                    assert!((m[c] - r).abs() < 1e-6, "block {bx},{by} channel {c}: {} vs {r}", m[c]);
                    continue;
                }
                let z = (m[c] - r) / (v[c] + rv).sqrt();
                n += 1;
                z2sum += z * z;
                zmax = zmax.max(z.abs());
                if z.abs() > 3.0 {
                    beyond3 += 1;
                }
            }
        }
    }
    let frac = beyond3 as f64 / n as f64;
    let mz2 = z2sum / n as f64;
    println!(
        "blocks {n}: |z|>3 {:.3}%, mean z² {mz2:.3}, max |z| {zmax:.2}, relMSE {:.3e}",
        100.0 * frac,
        rel_mse / rel_n as f64
    );
    assert!(frac < 0.02, "{:.2}% of blocks beyond 3σ", 100.0 * frac);
    assert!((0.8..1.3).contains(&mz2), "mean z² = {mz2}");
    assert!(zmax < 7.0, "max |z| = {zmax}");
}
