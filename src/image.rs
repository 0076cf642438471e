//! Image files: linear float32 EXR (with pbrt's metadata names and an optional variance
//! layer), 8-bit sRGB PNG with an exposure, and EXR reading for comparisons.

use crate::math::Color;
use anyhow::{Context, Result};
use exr::prelude::*;
use std::path::Path;

pub struct ExrMeta {
    pub spp: u32,
    pub seconds: f64,
    pub seed: u64,
}

pub fn write_exr(
    path: &Path,
    w: u32,
    h: u32,
    mean: &[Color],
    variance: Option<&[Color]>,
    meta: &ExrMeta,
) -> Result<()> {
    write_exr_with(path, w, h, mean, variance, &[], meta)
}

/// [`write_exr`] with extra single-channel layers (name, one value per pixel).
pub fn write_exr_with(
    path: &Path,
    w: u32,
    h: u32,
    mean: &[Color],
    variance: Option<&[Color]>,
    extra: &[(&str, &[f32])],
    meta: &ExrMeta,
) -> Result<()> {
    let (w, h) = (w as usize, h as usize);
    let plane = |img: &[Color], c: usize| FlatSamples::F32(img.iter().map(|p| p[c]).collect());
    let mut list: SmallVec<[AnyChannel<FlatSamples>; 4]> = SmallVec::new();
    for (c, name) in ["R", "G", "B"].iter().enumerate() {
        list.push(AnyChannel::new(*name, plane(mean, c)));
    }
    if let Some(var) = variance {
        for (c, name) in ["variance.R", "variance.G", "variance.B"].iter().enumerate() {
            list.push(AnyChannel::new(*name, plane(var, c)));
        }
    }
    for (name, values) in extra {
        list.push(AnyChannel::new(*name, FlatSamples::F32(values.to_vec())));
    }
    let layer = Layer::new((w, h), LayerAttributes::default(), Encoding::FAST_LOSSLESS, AnyChannels::sort(list));
    let mut image = Image::from_layer(layer);
    let other = &mut image.attributes.other;
    other.insert(Text::from("samplesPerPixel"), AttributeValue::I32(meta.spp.min(i32::MAX as u32) as i32));
    other.insert(Text::from("renderTimeSeconds"), AttributeValue::F32(meta.seconds as f32));
    other.insert(Text::from("seed"), AttributeValue::I32(meta.seed as i32));
    write_atomic(path, |tmp| image.write().to_file(tmp).map_err(Into::into))
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Writes a file atomically: `write` fills a temporary file beside `path` (same folder, so
/// the rename cannot cross file systems), which is synced to disk and then renamed over
/// `path`. A process killed meanwhile leaves the old file (or none) under the name, never a
/// half-written one.
pub fn write_atomic(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let name = path.file_name().ok_or_else(|| anyhow::anyhow!("{}: not a file name", path.display()))?;
    let tmp = path.with_file_name(format!(".{}.tmp-{}", name.to_string_lossy(), std::process::id()));
    // The data reaches the disk before the name does (fsync, then rename), so that a crash
    // of the machine cannot leave an empty file under the name either.
    let r = write(&tmp)
        .and_then(|()| std::fs::File::open(&tmp).and_then(|f| f.sync_all()).map_err(Into::into))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(Into::into));
    if r.is_err() {
        let _ = std::fs::remove_file(&tmp);
        return r;
    }
    // And the rename reaches the disk: the folder's entry is synced too (best effort: a folder
    // that cannot be opened, as on some file systems, keeps what the kernel does).
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    r
}

/// [`write_atomic`] of bytes.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, |tmp| std::fs::write(tmp, bytes).map_err(Into::into))
        .with_context(|| format!("cannot write {}", path.display()))
}

#[inline]
fn srgb(v: f32) -> u8 {
    let v = if v.is_finite() { v.clamp(0.0, 1.0) } else { 0.0 };
    let s = if v <= 0.003_130_8 { 12.92 * v } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0 + 0.5) as u8
}

/// 8-bit sRGB of a linear image scaled by 2^exposure, three bytes per pixel.
pub fn to_srgb8(mean: &[Color], exposure: f32) -> Vec<u8> {
    let scale = 2f32.powf(exposure);
    let mut data = Vec::with_capacity(mean.len() * 3);
    for p in mean {
        for c in 0..3 {
            data.push(srgb(p[c] * scale));
        }
    }
    data
}

/// Encodes 8-bit RGB pixels as a PNG file in memory.
pub fn encode_png(w: u32, h: u32, rgb: &[u8]) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
        let mut wr = enc.write_header()?;
        wr.write_image_data(rgb)?;
    }
    Ok(out)
}

pub fn write_png(path: &Path, w: u32, h: u32, mean: &[Color], exposure: f32) -> Result<()> {
    write_png_rgb8(path, w, h, &to_srgb8(mean, exposure))
}

pub fn write_png_rgb8(path: &Path, w: u32, h: u32, rgb: &[u8]) -> Result<()> {
    let bytes = encode_png(w, h, rgb)?;
    write_bytes_atomic(path, &bytes)
}

/// Reads the RGB channels of the first layer of an EXR file.
/// EXR images larger than this are refused when read (a header that lies).
pub const MAX_EXR_BYTES: u64 = 4 << 30;

/// Reads an EXR's header and refuses it when its layers would decode to more than
/// [`MAX_EXR_BYTES`] (before the decoder allocates them).
fn exr_guard(path: &Path) -> Result<()> {
    let meta = exr::meta::MetaData::read_from_file(path, false)
        .with_context(|| format!("cannot read EXR {}", path.display()))?;
    for layer in &meta.headers {
        let (w, h) = (layer.layer_size.0 as u64, layer.layer_size.1 as u64);
        let bytes = w * h * 4 * layer.channels.list.len().max(4) as u64;
        if bytes > MAX_EXR_BYTES {
            anyhow::bail!(
                "EXR {}: the header claims {w}×{h} pixels, {:.1} GiB decoded (limit {} GiB); refusing",
                path.display(),
                bytes as f64 / (1u64 << 30) as f64,
                MAX_EXR_BYTES >> 30
            );
        }
    }
    Ok(())
}

pub fn read_exr(path: &Path) -> Result<(u32, u32, Vec<Color>)> {
    exr_guard(path)?;
    let img = read_first_rgba_layer_from_file(
        path,
        |res, _| (res.0, res.1, vec![Color::ZERO; res.0 * res.1]),
        |(w, _, px): &mut (usize, usize, Vec<Color>), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
            px[pos.1 * *w + pos.0] = Color::new(r, g, b);
        },
    )
    .with_context(|| format!("cannot read EXR {}", path.display()))?;
    let (w, h, px) = img.layer_data.channel_data.pixels;
    Ok((w as u32, h as u32, px))
}

/// An image read back: width, height, RGB, and the variance channels when the file has them.
pub type ExrWithVariance = (u32, u32, Vec<Color>, Option<Vec<Color>>);

/// Reads an EXR's RGB channels and, when present, its `variance.R/G/B` channels (as written by
/// `--variance`).
pub fn read_exr_with_variance(path: &Path) -> Result<ExrWithVariance> {
    let (w, h, chans) = read_exr_channels(path)?;
    let n = w as usize * h as usize;
    // Three channels named `prefix`R/G/B, as one image (None if any is missing).
    let rgb = |prefix: &str| -> Option<Vec<Color>> {
        let get = |c: &str| {
            let (_, v) = chans.iter().find(|(name, _)| *name == format!("{prefix}{c}"))?;
            (v.len() == n).then_some(v)
        };
        let (r, g, b) = (get("R")?, get("G")?, get("B")?);
        Some((0..n).map(|i| Color::new(r[i], g[i], b[i])).collect())
    };
    let mean = rgb("").ok_or_else(|| anyhow::anyhow!("{}: no R, G and B channels", path.display()))?;
    Ok((w, h, mean, rgb("variance.")))
}

/// An image's channels read back: width, height, and every channel by name (row-major values),
/// in the file's order.
pub type ExrChannels = (u32, u32, Vec<(String, Vec<f32>)>);

/// Reads every channel of an EXR's first layer (as converted to f32).
pub fn read_exr_channels(path: &Path) -> Result<ExrChannels> {
    exr_guard(path)?;
    let img = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .with_context(|| format!("cannot read EXR {}", path.display()))?;
    let size = img.layer_data.size;
    let chans = img
        .layer_data
        .channel_data
        .list
        .iter()
        .map(|ch| (ch.name.to_string(), ch.sample_data.values_as_f32().collect()))
        .collect();
    Ok((size.0 as u32, size.1 as u32, chans))
}
