//! Partial films (`.rpart`): the exact per-pixel sums of part of a render, with what is needed
//! to check that parts belong together and to continue or merge them. A shard of the sample
//! range (`--shard I/N`) and a checkpoint (`--checkpoint`) are both written this way; `roulette
//! merge` adds parts into the image, `--resume` continues one.
//!
//! Format, version 1 (all integers little-endian):
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `RLTPART1` |
//! | 4 | u32 L, the header's length (at most 1 MiB) |
//! | L | the header, JSON ([`PartHeader`]) |
//! | W·H·100 | per pixel, row by row: u32 sample count, then i128 Σ value (R, G, B) in units of 2^−64 and i128 Σ value² (R, G, B) in units of 2^−48 (the film's exact sums, [`crate::film::SUM_SHIFT`]) |
//! | S | a learned render's state (`state_bytes` in the header, 0 otherwise): [`crate::render::learned::LearnedState::encode`] |
//! | 8 | u64 FNV-1a hash of every byte before it |
//!
//! A learned render's checkpoint holds, as its pixels, the film of the iteration in flight,
//! and the rest of the render (the cache, the combined image, the estimate, the counters) as
//! its state; it is resumed, never merged.
//!
//! A pixel's samples are the sample indices `samples[0] .. samples[0] + count` of its range:
//! passes render sample indices in increasing order, a cancelled pass leaves each pixel
//! either done or untouched, and every sample counts (a NaN one as 0), so the count says
//! exactly which samples a pixel has.

use crate::film::{Film, PixelSums};
use crate::hash::Fnv64;
use crate::integrator::PathStats;
use anyhow::{anyhow, bail, Context, Result};
use std::collections::BTreeMap;
use std::path::Path;

pub const MAGIC: &[u8; 8] = b"RLTPART1";
/// 2: a learned state's cache moments and views carry the spread between a decision's
/// copies (a format-1 state cannot be read into them).
pub const FORMAT: u32 = 2;
const PIXEL_BYTES: usize = 4 + 6 * 16;
const MAX_HEADER: usize = 1 << 20;

/// What a part holds and where it comes from.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PartHeader {
    pub format: u32,
    /// The renderer's version (parts of different versions do not merge).
    pub renderer: String,
    /// The scene as the user named it (a path or `builtin:NAME`), its `-D` parameters and the
    /// hash of its content (files included, [`crate::scene::xml::Object::content_hash`]).
    pub scene: String,
    pub defines: BTreeMap<String, String>,
    pub scene_hash: String,
    pub width: u32,
    pub height: u32,
    pub seed: u64,
    /// Samples per pixel of the whole render.
    pub spp: u32,
    /// This part's sample range `[start, end)`.
    pub samples: [u32; 2],
    /// `[I, N]` for a shard.
    pub shard: Option<[u32; 2]>,
    /// The options as given (to continue the render with).
    pub options: PartOptions,
    /// Everything that changes the image, resolved (parts merge only when it is equal).
    pub image_key: String,
    /// Every pixel has its range's samples.
    pub complete: bool,
    /// Render time so far (all runs of this part).
    pub seconds: f64,
    pub stats: PartStats,
    /// Bytes of a learned render's state after the pixels.
    #[serde(default)]
    pub state_bytes: u64,
}

/// The render options a part was made with, as the command line or Python gave them.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PartOptions {
    pub termination: Option<String>,
    pub dielectric: Option<String>,
    pub sampling: Option<String>,
    pub max_depth: Option<i64>,
    pub rr_depth: Option<u32>,
    pub rect_solid_angle: bool,
    /// The ray-tracing backend (`bvh`, `embree`): a resume or merge uses it too.
    #[serde(default)]
    pub accel: Option<String>,
    /// `--sampler` as given (None: the scene file's).
    #[serde(default)]
    pub sampler: Option<String>,
    /// Output variables (they do not change the film; a resumed render writes them too).
    #[serde(default)]
    pub aovs: Vec<String>,
}

/// [`PathStats`] in a serialisable form.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PartStats {
    pub samples: u64,
    pub rays: u64,
    pub shadow_rays: u64,
    pub nonfinite: u64,
    pub ended: [u64; 4],
    pub length_hist: Vec<u64>,
    pub length_sum: u64,
    pub roulette_weight_sum: f64,
    pub roulette_weight_max: f64,
    pub roulette_survivals: u64,
    pub splits: u64,
    #[serde(default)]
    pub decisions: u64,
    #[serde(default)]
    pub decision_q_sum: f64,
}

impl From<&PathStats> for PartStats {
    fn from(s: &PathStats) -> PartStats {
        PartStats {
            samples: s.samples,
            rays: s.rays,
            shadow_rays: s.shadow_rays,
            nonfinite: s.nonfinite,
            ended: s.ended,
            length_hist: s.length_hist.to_vec(),
            length_sum: s.length_sum,
            roulette_weight_sum: s.roulette_weight_sum,
            roulette_weight_max: s.roulette_weight_max,
            roulette_survivals: s.roulette_survivals,
            splits: s.splits,
            decisions: s.decisions,
            decision_q_sum: s.decision_q_sum,
        }
    }
}

impl PartStats {
    pub fn to_stats(&self) -> PathStats {
        let mut s = PathStats {
            samples: self.samples,
            rays: self.rays,
            shadow_rays: self.shadow_rays,
            nonfinite: self.nonfinite,
            ended: self.ended,
            length_sum: self.length_sum,
            roulette_weight_sum: self.roulette_weight_sum,
            roulette_weight_max: self.roulette_weight_max,
            roulette_survivals: self.roulette_survivals,
            splits: self.splits,
            decisions: self.decisions,
            decision_q_sum: self.decision_q_sum,
            ..PathStats::default()
        };
        for (d, v) in s.length_hist.iter_mut().zip(&self.length_hist) {
            *d = *v;
        }
        s
    }
}

/// Writes a part atomically: to a temporary file beside `path`, then renamed over it, so that
/// a killed process never leaves a half-written part under the name.
/// `state` is a learned render's (its length goes into the header's `state_bytes`).
pub fn write_part(path: &Path, header: &PartHeader, film: &Film, state: Option<&[u8]>) -> Result<()> {
    let state = state.unwrap_or_default();
    let header = PartHeader { state_bytes: state.len() as u64, ..header.clone() };
    let json = serde_json::to_vec(&header)?;
    let n = film.width as usize * film.height as usize;
    let mut bytes = Vec::with_capacity(8 + 4 + json.len() + n * PIXEL_BYTES + state.len() + 8);
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&(json.len() as u32).to_le_bytes());
    bytes.extend_from_slice(&json);
    for i in 0..n {
        let (p, count) = film.pixel(i);
        bytes.extend_from_slice(&count.to_le_bytes());
        for v in p.sum.iter().chain(&p.sum_sq) {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    bytes.extend_from_slice(state);
    let mut h = Fnv64::new();
    h.write(&bytes);
    bytes.extend_from_slice(&h.finish().to_le_bytes());
    crate::image::write_bytes_atomic(path, &bytes)
}

/// Reads a part, checking its magic, sizes and hash before trusting any of it (a learned
/// render's state, if it has one, is checked and left out: see [`read_part_state`]).
pub fn read_part(path: &Path) -> Result<(PartHeader, Film)> {
    read_part_state(path).map(|(h, f, _)| (h, f))
}

/// [`read_part`] with a learned render's state (empty if it has none).
pub fn read_part_state(path: &Path) -> Result<(PartHeader, Film, Vec<u8>)> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    let bad = |what: &str| anyhow!("{}: not a roulette partial film ({what})", path.display());
    if bytes.len() < 8 + 4 + 8 || &bytes[..8] != MAGIC {
        return Err(bad("no RLTPART1 magic"));
    }
    let (body, tail) = bytes.split_at(bytes.len() - 8);
    let mut h = Fnv64::new();
    h.write(body);
    if h.finish().to_le_bytes() != tail {
        return Err(bad("its checksum does not match: truncated or damaged"));
    }
    let len = u32::from_le_bytes(body[8..12].try_into().unwrap()) as usize;
    if len > MAX_HEADER || 12 + len > body.len() {
        return Err(bad("header length out of range"));
    }
    let header: PartHeader = serde_json::from_slice(&body[12..12 + len]).map_err(|e| bad(&format!("header: {e}")))?;
    if header.format != FORMAT {
        bail!("{}: partial film format {} (this roulette reads format {FORMAT})", path.display(), header.format);
    }
    let n = header.width as usize * header.height as usize;
    let rest = &body[12 + len..];
    let want = n.checked_mul(PIXEL_BYTES).ok_or_else(|| bad("size overflow"))?;
    let state = usize::try_from(header.state_bytes).map_err(|_| bad("state size overflow"))?;
    if Some(rest.len()) != want.checked_add(state) {
        return Err(bad(&format!(
            "{} bytes of pixels and state for {}×{} pixels and {state} bytes of state",
            rest.len(),
            header.width,
            header.height
        )));
    }
    let (pixels, state) = rest.split_at(want);
    let mut film = Film::new(header.width, header.height);
    let range = header.samples[1].saturating_sub(header.samples[0]);
    for (i, px) in pixels.chunks_exact(PIXEL_BYTES).enumerate() {
        let count = u32::from_le_bytes(px[..4].try_into().unwrap());
        if count > range {
            return Err(bad(&format!("pixel {i} has {count} samples, more than its range's {range}")));
        }
        let v = |k: usize| i128::from_le_bytes(px[4 + 16 * k..20 + 16 * k].try_into().unwrap());
        let sums = PixelSums { sum: [v(0), v(1), v(2)], sum_sq: [v(3), v(4), v(5)] };
        film.set_pixel(i, sums, count);
    }
    Ok((header, film, state.to_vec()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::film::FilmTile;
    use crate::math::Color;

    fn header() -> PartHeader {
        PartHeader {
            format: FORMAT,
            renderer: "x".into(),
            scene: "builtin:cornell-box".into(),
            defines: BTreeMap::new(),
            scene_hash: "0".into(),
            width: 3,
            height: 2,
            seed: 1,
            spp: 8,
            samples: [0, 4],
            shard: Some([0, 2]),
            options: PartOptions::default(),
            image_key: "k".into(),
            complete: true,
            seconds: 0.5,
            stats: PartStats::default(),
            state_bytes: 0,
        }
    }

    #[test]
    fn parts_round_trip_and_damage_is_refused() {
        let dir = std::env::temp_dir().join(format!("roulette-part-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut film = Film::new(3, 2);
        let mut t = FilmTile::new(0, 0, 3, 2);
        for (k, v) in [0.25f32, 3.5, 1e-3, 7.0].iter().enumerate() {
            t.add(k as u32 % 3, k as u32 / 3, Color::new(*v, -*v, 2.0 * v));
        }
        film.merge_tile(&t);
        let p = dir.join("a.rpart");
        write_part(&p, &header(), &film, None).unwrap();
        let (h, f) = read_part(&p).unwrap();
        assert_eq!((h, f), (header(), film.clone()));
        // A learned render's state follows the pixels, its length in the header.
        let q = dir.join("s.rpart");
        write_part(&q, &header(), &film, Some(b"state")).unwrap();
        let (h, f, state) = read_part_state(&q).unwrap();
        assert_eq!((h.state_bytes, &f, &state[..]), (5, &film, &b"state"[..]));
        let bytes = std::fs::read(&p).unwrap();
        for (name, b) in [
            ("truncated", bytes[..bytes.len() - 9].to_vec()),
            ("flipped", {
                let mut b = bytes.clone();
                b[40] ^= 1;
                b
            }),
        ] {
            let q = dir.join(format!("{name}.rpart"));
            std::fs::write(&q, b).unwrap();
            let e = read_part(&q).unwrap_err().to_string();
            assert!(e.contains(&format!("{name}.rpart")) && e.contains("not a roulette partial film"), "{e}");
        }
        std::fs::write(dir.join("empty.rpart"), b"").unwrap();
        assert!(read_part(&dir.join("empty.rpart")).is_err());
        assert!(read_part(&dir.join("missing.rpart")).unwrap_err().to_string().contains("cannot read"));
    }
}
