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
    let layer = Layer::new((w, h), LayerAttributes::default(), Encoding::FAST_LOSSLESS, AnyChannels::sort(list));
    let mut image = Image::from_layer(layer);
    let other = &mut image.attributes.other;
    other.insert(Text::from("samplesPerPixel"), AttributeValue::I32(meta.spp.min(i32::MAX as u32) as i32));
    other.insert(Text::from("renderTimeSeconds"), AttributeValue::F32(meta.seconds as f32));
    other.insert(Text::from("seed"), AttributeValue::I32(meta.seed as i32));
    image.write().to_file(path).with_context(|| format!("cannot write {}", path.display()))
}

#[inline]
fn srgb(v: f32) -> u8 {
    let v = if v.is_finite() { v.clamp(0.0, 1.0) } else { 0.0 };
    let s = if v <= 0.003_130_8 { 12.92 * v } else { 1.055 * v.powf(1.0 / 2.4) - 0.055 };
    (s * 255.0 + 0.5) as u8
}

pub fn write_png(path: &Path, w: u32, h: u32, mean: &[Color], exposure: f32) -> Result<()> {
    let scale = 2f32.powf(exposure);
    let mut data = Vec::with_capacity(mean.len() * 3);
    for p in mean {
        for c in 0..3 {
            data.push(srgb(p[c] * scale));
        }
    }
    let file = std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    let mut wr = enc.write_header().with_context(|| format!("cannot write {}", path.display()))?;
    wr.write_image_data(&data).with_context(|| format!("cannot write {}", path.display()))?;
    Ok(())
}

/// Reads the RGB channels of the first layer of an EXR file.
pub fn read_exr(path: &Path) -> Result<(u32, u32, Vec<Color>)> {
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
