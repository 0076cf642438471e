//! Image files for textures, decoded to linear float32 with one or three channels (an alpha
//! channel is dropped, as Mitsuba's `bitmap` drops it; two-channel grey+alpha keeps grey).
//!
//! - PNG (8 and 16 bits, grey, RGB, palette, with or without alpha) and JPEG are sRGB-encoded:
//!   they are decoded with the exact sRGB curve unless `raw`, which keeps value / (2^bits − 1).
//! - OpenEXR and Radiance HDR (RGBE, flat or run-length encoded scanlines) are linear.

use super::Image;
use std::path::Path;

/// The sRGB transfer curve, inverted (encoded value in [0, 1] to linear).
#[inline]
pub fn srgb_to_linear(v: f32) -> f32 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

/// Reads an image file by its extension (png, jpg/jpeg, exr, hdr/rgbe/pic).
pub fn load(path: &Path, raw: bool) -> Result<Image, String> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read '{}': {e}", path.display()))?;
    let img = match ext.as_str() {
        "png" => load_png(&bytes, raw),
        "jpg" | "jpeg" => load_jpeg(&bytes, raw),
        "hdr" | "rgbe" | "pic" => load_rgbe(&bytes),
        "exr" => load_exr(path),
        _ => Err(format!("unknown image format '.{ext}' (roulette reads .png, .jpg, .exr and .hdr)")),
    }
    .map_err(|e| format!("'{}': {e}", path.display()))?;
    if img.width == 0 || img.height == 0 {
        return Err(format!("'{}': the image is empty", path.display()));
    }
    if img.values().any(|v| !v.is_finite()) {
        return Err(format!("'{}': holds non-finite values", path.display()));
    }
    Ok(img)
}

/// Of `samples` values per pixel, those kept: 1 (grey) or 3 (RGB; alpha is dropped).
fn kept(samples: usize) -> usize {
    if samples >= 3 {
        3
    } else {
        1
    }
}

/// 8-bit values, `samples` per pixel: held as bytes with the table of their linear values.
fn from_u8(width: usize, height: usize, mut vals: Vec<u8>, samples: usize, srgb: bool) -> Image {
    let used = kept(samples);
    let mut lut = [0f32; 256];
    for (v, l) in lut.iter_mut().enumerate() {
        let x = v as f32 / 255.0;
        *l = if srgb { srgb_to_linear(x) } else { x };
    }
    vals.truncate(width * height * samples);
    let data = if samples == used {
        vals
    } else {
        vals.chunks_exact(samples).flat_map(|px| px[..used].iter().copied()).collect()
    };
    Image::from_bytes(width, height, used, data, lut)
}

/// 16-bit values, `samples` per pixel, to linear floats.
fn from_u16(width: usize, height: usize, vals: &[u16], samples: usize, srgb: bool) -> Image {
    let used = kept(samples);
    let mut data = Vec::with_capacity(width * height * used);
    for px in vals.chunks_exact(samples) {
        for &v in &px[..used] {
            let x = v as f32 / 65535.0;
            data.push(if srgb { srgb_to_linear(x) } else { x });
        }
    }
    Image::new(width, height, used, data)
}

fn load_png(bytes: &[u8], raw: bool) -> Result<Image, String> {
    let mut dec = png::Decoder::new(std::io::Cursor::new(bytes));
    // Palettes and bit depths below 8 become 8-bit grey or RGB(A); 16 bits stay 16.
    dec.set_transformations(png::Transformations::EXPAND);
    let mut reader = dec.read_info().map_err(|e| format!("PNG: {e}"))?;
    check_decoded_size(
        "PNG",
        reader.info().width as u64,
        reader.info().height as u64,
        reader.output_buffer_size() as u64,
    )?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).map_err(|e| format!("PNG: {e}"))?;
    let (w, h) = (info.width as usize, info.height as usize);
    let samples = info.color_type.samples();
    match info.bit_depth {
        png::BitDepth::Sixteen => {
            let vals: Vec<u16> =
                buf[..info.buffer_size()].chunks_exact(2).map(|b| u16::from_be_bytes([b[0], b[1]])).collect();
            Ok(from_u16(w, h, &vals, samples, !raw))
        }
        png::BitDepth::Eight => {
            buf.truncate(info.buffer_size());
            Ok(from_u8(w, h, buf, samples, !raw))
        }
        d => Err(format!("PNG: unexpected bit depth {d:?} after expansion")),
    }
}

fn load_jpeg(bytes: &[u8], raw: bool) -> Result<Image, String> {
    use zune_jpeg::zune_core::colorspace::ColorSpace;
    use zune_jpeg::zune_core::options::DecoderOptions;
    let opts = DecoderOptions::default().jpeg_set_out_colorspace(ColorSpace::RGB);
    let mut dec = zune_jpeg::JpegDecoder::new_with_options(bytes, opts);
    dec.decode_headers().map_err(|e| format!("JPEG: {e:?}"))?;
    let (w, h) = dec.dimensions().ok_or("JPEG: no image header")?;
    check_decoded_size("JPEG", w as u64, h as u64, w as u64 * h as u64 * 3)?;
    let px = dec.decode().map_err(|e| format!("JPEG: {e:?}"))?;
    let info = dec.info().ok_or("JPEG: no image header")?;
    let (w, h) = (info.width as usize, info.height as usize);
    let samples = px.len() / (w * h).max(1);
    if samples == 0 || px.len() != w * h * samples {
        return Err(format!("JPEG: {} bytes decoded for {w}×{h} pixels", px.len()));
    }
    Ok(from_u8(w, h, px, samples, !raw))
}

/// Decoded images larger than this are refused (a header that lies, or an absurd texture).
pub const MAX_DECODED_BYTES: u64 = 4 << 30;

/// Refuses an image whose header claims more than [`MAX_DECODED_BYTES`] decoded, before the
/// decoder allocates it.
fn check_decoded_size(format: &str, w: u64, h: u64, bytes: u64) -> Result<(), String> {
    if bytes > MAX_DECODED_BYTES {
        return Err(format!(
            "{format}: the header claims {w}×{h} pixels, {:.1} GiB decoded (limit {} GiB); refusing",
            bytes as f64 / (1u64 << 30) as f64,
            MAX_DECODED_BYTES >> 30
        ));
    }
    Ok(())
}

fn load_exr(path: &Path) -> Result<Image, String> {
    let (w, h, px) = crate::image::read_exr(path).map_err(|e| crate::error_text(&e))?;
    let data = px.iter().flat_map(|c| [c.x, c.y, c.z]).collect();
    Ok(Image::new(w as usize, h as usize, 3, data))
}

/// Radiance RGBE (`.hdr`): a text header, a `-Y h +X w` resolution line, then scanlines, each
/// either flat RGBE quadruples or (widths 8 to 32767) four run-length encoded channel runs.
pub fn load_rgbe(bytes: &[u8]) -> Result<Image, String> {
    let mut pos = 0;
    let mut line = || -> Option<String> {
        let start = pos;
        let end = start + bytes[start..].iter().position(|&b| b == b'\n')?;
        pos = end + 1;
        Some(String::from_utf8_lossy(&bytes[start..end]).trim().to_string())
    };
    let magic = line().ok_or("Radiance HDR: empty file")?;
    if !magic.starts_with("#?") {
        return Err("Radiance HDR: no '#?RADIANCE' signature".into());
    }
    loop {
        let l = line().ok_or("Radiance HDR: the header does not end")?;
        if l.is_empty() {
            break;
        }
        if let Some(f) = l.strip_prefix("FORMAT=") {
            if f != "32-bit_rle_rgbe" {
                return Err(format!("Radiance HDR: format {f} is not supported (only 32-bit_rle_rgbe)"));
            }
        }
    }
    let res = line().ok_or("Radiance HDR: no resolution line")?;
    let parts: Vec<&str> = res.split_whitespace().collect();
    let (h, w) = match parts.as_slice() {
        ["-Y", h, "+X", w] => (
            h.parse::<usize>().map_err(|_| format!("Radiance HDR: bad resolution '{res}'"))?,
            w.parse::<usize>().map_err(|_| format!("Radiance HDR: bad resolution '{res}'"))?,
        ),
        _ => return Err(format!("Radiance HDR: orientation '{res}' is not supported (only -Y h +X w)")),
    };
    if w == 0 || h == 0 || w.checked_mul(h).is_none_or(|n| n > 1 << 28) {
        return Err(format!("Radiance HDR: absurd resolution '{res}'"));
    }
    let short = || "Radiance HDR: the file ends early".to_string();
    // Each scanline takes at least 4 bytes per pixel flat, or its 4-byte head and 4 channels
    // of runs of at most 127 pixels in 2 bytes each: a header claiming more is refused before
    // anything is allocated.
    let min_line = if (8..=32767).contains(&w) { 4 + 4 * 2 * w.div_ceil(127) } else { 4 * w };
    if (h as u128) * (min_line as u128) > (bytes.len() - pos) as u128 {
        return Err(format!("Radiance HDR: the header claims {w}×{h} pixels, more than the file's data can hold"));
    }
    let mut data = Vec::with_capacity(w * h * 3);
    let mut scan = vec![[0u8; 4]; w];
    for _ in 0..h {
        let head = bytes.get(pos..pos + 4).ok_or_else(short)?;
        let rle = (8..=32767).contains(&w) && head[0] == 2 && head[1] == 2 && head[2] & 0x80 == 0;
        if rle {
            if ((head[2] as usize) << 8 | head[3] as usize) != w {
                return Err("Radiance HDR: scanline width mismatch".into());
            }
            pos += 4;
            for c in 0..4 {
                let mut x = 0;
                while x < w {
                    let n = *bytes.get(pos).ok_or_else(short)? as usize;
                    pos += 1;
                    if n > 128 {
                        let (n, v) = (n - 128, *bytes.get(pos).ok_or_else(short)?);
                        pos += 1;
                        if x + n > w {
                            return Err("Radiance HDR: run past the end of a scanline".into());
                        }
                        scan[x..x + n].iter_mut().for_each(|p| p[c] = v);
                        x += n;
                    } else {
                        if n == 0 || x + n > w {
                            return Err("Radiance HDR: bad run in a scanline".into());
                        }
                        let src = bytes.get(pos..pos + n).ok_or_else(short)?;
                        scan[x..x + n].iter_mut().zip(src).for_each(|(p, &v)| p[c] = v);
                        pos += n;
                        x += n;
                    }
                }
            }
        } else {
            for p in scan.iter_mut() {
                let q = bytes.get(pos..pos + 4).ok_or_else(short)?;
                if q[0] == 1 && q[1] == 1 && q[2] == 1 {
                    return Err("Radiance HDR: old-style run-length encoding is not supported".into());
                }
                p.copy_from_slice(q);
                pos += 4;
            }
        }
        for p in &scan {
            // Ward's rgbe2float: value = mantissa · 2^(e − 136); e = 0 is black.
            let f = if p[3] == 0 { 0.0 } else { (p[3] as f32 - 136.0).exp2() };
            data.extend([p[0] as f32 * f, p[1] as f32 * f, p[2] as f32 * f]);
        }
    }
    Ok(Image::new(w, h, 3, data))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_curve() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-6);
        // Mitsuba 3 decodes 128/255 in an 8-bit PNG to 0.21586.
        assert!((srgb_to_linear(128.0 / 255.0) - 0.21586).abs() < 1e-5);
    }

    fn rgbe_file(w: usize, h: usize, body: &[u8]) -> Vec<u8> {
        let mut f = format!("#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y {h} +X {w}\n").into_bytes();
        f.extend_from_slice(body);
        f
    }

    #[test]
    fn rgbe_flat_and_rle() {
        // Flat: two pixels, 1.0 (128·2^(129−136)) and 0 (e = 0).
        let img = load_rgbe(&rgbe_file(2, 1, &[128, 64, 32, 129, 9, 9, 9, 0])).unwrap();
        assert_eq!(img.values().collect::<Vec<_>>(), vec![1.0, 0.5, 0.25, 0.0, 0.0, 0.0]);
        // RLE, width 8: R a run of 8×128, G literal 0..7, B run of 8×0, E run of 8×129.
        let mut body = vec![2, 2, 0, 8, 128 + 8, 128, 8];
        body.extend(0..8u8);
        body.extend([128 + 8, 0, 128 + 8, 129]);
        let img = load_rgbe(&rgbe_file(8, 1, &body)).unwrap();
        for x in 0..8 {
            assert_eq!([img.value(3 * x), img.value(3 * x + 1), img.value(3 * x + 2)], [1.0, x as f32 / 128.0, 0.0]);
        }
        // Cut short: below the least a scanline takes, refused up front; above it, found when
        // the data runs out.
        assert!(load_rgbe(&rgbe_file(8, 1, &body[..10])).unwrap_err().contains("more than the file's data can hold"));
        assert!(load_rgbe(&rgbe_file(8, 1, &body[..14])).unwrap_err().contains("ends early"));
        assert!(load_rgbe(b"P6\n").is_err());
    }

    #[test]
    fn png_is_srgb_decoded_unless_raw() {
        let bytes = crate::image::encode_png(2, 1, &[128, 0, 255, 0, 0, 0]).unwrap();
        let img = load_png(&bytes, false).unwrap();
        assert_eq!((img.width, img.height, img.channels), (2, 1, 3));
        assert!((img.value(0) - 0.21586).abs() < 1e-5 && img.value(2) == 1.0);
        // Held as its 6 bytes and the 256-entry table, not as 6 floats.
        assert_eq!(img.bytes(), 6 + 256 * 4);
        let img = load_png(&bytes, true).unwrap();
        assert!((img.value(0) - 128.0 / 255.0).abs() < 1e-7);
    }
}

#[cfg(test)]
mod jpeg_tests {
    use super::*;

    /// JPEG decoders may differ (the standard allows IDCT rounding differences and leaves
    /// chroma upsampling open). Against libjpeg's decoding of the same file (Mitsuba's, kept
    /// as a lossless PNG by reference/make_texture_images.py): at most 4 levels of 255 and
    /// under 1 on average, except in the last two columns, where zune-jpeg's chroma
    /// upsampling at the image's edge differs by up to ~25 levels (documented in the README).
    #[test]
    fn jpeg_decodes_as_libjpeg_does() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("reference/scenes");
        let ours = load(&dir.join("tex-gradient.jpg"), true).unwrap();
        let theirs = load(&dir.join("tex-gradient-libjpeg.png"), true).unwrap();
        assert_eq!((ours.width, ours.height, ours.channels), (theirs.width, theirs.height, 3));
        let (mut max, mut sum, mut n) = (0f32, 0f32, 0);
        for y in 0..ours.height {
            for x in 0..ours.width - 2 {
                for c in 0..3 {
                    let i = (y * ours.width + x) * 3 + c;
                    let d = (ours.value(i) - theirs.value(i)).abs() * 255.0;
                    max = max.max(d);
                    sum += d;
                    n += 1;
                }
            }
        }
        assert!(max <= 4.0 + 1e-3, "max difference {max} levels");
        assert!(sum / (n as f32) < 1.0, "mean difference {} levels", sum / n as f32);
    }
}
