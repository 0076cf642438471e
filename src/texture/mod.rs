//! Textures: spatially varying BSDF parameters looked up at a hit's uv, as Mitsuba 3's
//! `bitmap` and `checkerboard` plugins look them up.
//!
//! - `bitmap`: an image file (PNG, JPEG, OpenEXR, Radiance HDR; see [`load`]) held as linear
//!   linear values with one or three channels (8-bit files as their bytes and a table of the
//!   linear values, the rest as float32). 8- and 16-bit files are sRGB-decoded unless `raw`.
//!   uv (0, 0) is the image's top-left corner and v grows downward (Mitsuba's convention; the
//!   OBJ loader's `flip_tex_coords` makes OBJ files agree). `bilinear` filtering interpolates
//!   the four texels around uv·res − ½, `nearest` takes the texel ⌊uv·res⌋; `wrap_mode`
//!   repeat, mirror or clamp applies to texel indices. A float parameter reads the luminance
//!   of an RGB image. The texture's mean (for the plastics' lobe choice) is the mean luminance.
//! - `checkerboard`: `color0` where the fractional parts of u and v are both above ½ or both
//!   at most ½, `color1` elsewhere.
//!
//! Both apply `to_uv` (an affine map of the plane, from a 4×4 `<transform>`) first.

pub mod load;

use crate::math::{luminance, Color, Vec2};
use std::sync::Arc;

/// A decoded image in linear values, row-major from the top row.
#[derive(Debug)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    /// 1 (grey) or 3 (RGB).
    pub channels: usize,
    texels: Texels,
    /// The mean luminance, computed once (every texture of the image asks for it).
    mean: std::sync::OnceLock<f32>,
}

/// How the values are held: float32, or (for 8-bit files) the file's bytes and the table of
/// the 256 linear values they decode to. The bytes take a quarter of the memory, so the
/// large JPEG textures of real interiors miss the cache less (a bilinear lookup's time is
/// mostly its first texel's load), and a lookup returns the same float as a float32 image
/// decoded with the same table would.
#[derive(Debug)]
enum Texels {
    F32(Vec<f32>),
    U8 { data: Vec<u8>, lut: Box<[f32; 256]> },
}

impl Image {
    pub fn new(width: usize, height: usize, channels: usize, data: Vec<f32>) -> Image {
        debug_assert_eq!(data.len(), width * height * channels);
        Image { width, height, channels, texels: Texels::F32(data), mean: std::sync::OnceLock::new() }
    }

    /// An 8-bit image: value `v` of `data` stands for `lut[v]`.
    pub fn from_bytes(width: usize, height: usize, channels: usize, data: Vec<u8>, lut: [f32; 256]) -> Image {
        debug_assert_eq!(data.len(), width * height * channels);
        let texels = Texels::U8 { data, lut: Box::new(lut) };
        Image { width, height, channels, texels, mean: std::sync::OnceLock::new() }
    }

    /// The `i`-th value (channel `i % channels` of texel `i / channels`).
    #[inline]
    pub fn value(&self, i: usize) -> f32 {
        match &self.texels {
            Texels::F32(d) => d[i],
            Texels::U8 { data, lut } => lut[data[i] as usize],
        }
    }

    /// Every value in order (width × height × channels of them).
    pub fn values(&self) -> impl Iterator<Item = f32> + '_ {
        let n = self.width * self.height * self.channels;
        (0..n).map(|i| self.value(i))
    }

    #[inline]
    fn texel(&self, x: usize, y: usize) -> Color {
        let i = (y * self.width + x) * self.channels;
        match &self.texels {
            Texels::F32(d) if self.channels == 1 => Color::splat(d[i]),
            Texels::F32(d) => Color::new(d[i], d[i + 1], d[i + 2]),
            Texels::U8 { data, lut } if self.channels == 1 => Color::splat(lut[data[i] as usize]),
            Texels::U8 { data, lut } => {
                let p = &data[i..i + 3];
                Color::new(lut[p[0] as usize], lut[p[1] as usize], lut[p[2] as usize])
            }
        }
    }

    /// Mean luminance over all texels (Mitsuba's `mean()` in its RGB variants).
    pub fn mean_luminance(&self) -> f32 {
        *self.mean.get_or_init(|| self.compute_mean())
    }

    fn compute_mean(&self) -> f32 {
        let n = self.width * self.height;
        let sum: f64 = (0..n).map(|i| luminance(self.texel(i % self.width, i / self.width)) as f64).sum();
        (sum / n.max(1) as f64) as f32
    }

    /// Bytes of texel data.
    pub fn bytes(&self) -> usize {
        match &self.texels {
            Texels::F32(d) => d.len() * 4,
            Texels::U8 { data, .. } => data.len() + 256 * 4,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FilterType {
    Bilinear,
    Nearest,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WrapMode {
    Repeat,
    Mirror,
    Clamp,
}

impl WrapMode {
    #[inline]
    fn apply(self, i: i64, n: usize) -> usize {
        let n = n as i64;
        (match self {
            WrapMode::Repeat => i.rem_euclid(n),
            WrapMode::Clamp => i.clamp(0, n - 1),
            WrapMode::Mirror => {
                let k = i.rem_euclid(2 * n);
                if k >= n {
                    2 * n - 1 - k
                } else {
                    k
                }
            }
        }) as usize
    }
}

/// An affine map of texture coordinates: uv' = (a·u + b·v + c, d·u + e·v + f).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UvTransform(pub [f32; 6]);

impl UvTransform {
    pub const IDENTITY: UvTransform = UvTransform([1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);

    /// The plane part of a 4×4 transform (its x and y rows, without z), as Mitsuba reads `to_uv`.
    pub fn from_mat4(m: &crate::math::Mat4) -> UvTransform {
        let r = m.transpose();
        let (r0, r1) = (r.x_axis, r.y_axis);
        UvTransform([r0.x, r0.y, r0.w, r1.x, r1.y, r1.w])
    }

    #[inline]
    pub fn apply(&self, uv: Vec2) -> Vec2 {
        let m = &self.0;
        Vec2::new(m[0] * uv.x + m[1] * uv.y + m[2], m[3] * uv.x + m[4] * uv.y + m[5])
    }
}

/// The four texels around uv·res − ½ (wrapped) and the bilinear weights between them.
struct Footprint {
    xa: usize,
    xb: usize,
    ya: usize,
    yb: usize,
    tx: f32,
    ty: f32,
}

impl Footprint {
    #[inline]
    fn at(uv: Vec2, w: usize, h: usize, wrap: WrapMode) -> Footprint {
        let px = uv.x * w as f32 - 0.5;
        let py = uv.y * h as f32 - 0.5;
        let (fx, fy) = (px.floor(), py.floor());
        let (x0, y0) = (fx as i64, fy as i64);
        Footprint {
            xa: wrap.apply(x0, w),
            xb: wrap.apply(x0 + 1, w),
            ya: wrap.apply(y0, h),
            yb: wrap.apply(y0 + 1, h),
            tx: px - fx,
            ty: py - fy,
        }
    }
}

#[derive(Clone, Debug)]
pub enum Texture {
    Bitmap { image: Arc<Image>, filter: FilterType, wrap: WrapMode, to_uv: UvTransform, mean: f32 },
    Checkerboard { color0: Color, color1: Color, to_uv: UvTransform },
}

impl Texture {
    pub fn bitmap(image: Arc<Image>, filter: FilterType, wrap: WrapMode, to_uv: UvTransform) -> Texture {
        let mean = image.mean_luminance();
        Texture::Bitmap { image, filter, wrap, to_uv, mean }
    }

    /// The colour at texture coordinates `uv`.
    pub fn eval(&self, uv: Vec2) -> Color {
        match self {
            Texture::Bitmap { image, filter, wrap, to_uv, .. } => {
                let uv = to_uv.apply(uv);
                let (w, h) = (image.width, image.height);
                match filter {
                    FilterType::Nearest => {
                        let x = wrap.apply((uv.x * w as f32).floor() as i64, w);
                        let y = wrap.apply((uv.y * h as f32).floor() as i64, h);
                        image.texel(x, y)
                    }
                    FilterType::Bilinear => {
                        let Footprint { xa, xb, ya, yb, tx, ty } = Footprint::at(uv, w, h, *wrap);
                        let top = image.texel(xa, ya) * (1.0 - tx) + image.texel(xb, ya) * tx;
                        let bottom = image.texel(xa, yb) * (1.0 - tx) + image.texel(xb, yb) * tx;
                        top * (1.0 - ty) + bottom * ty
                    }
                }
            }
            Texture::Checkerboard { color0, color1, to_uv } => {
                let uv = to_uv.apply(uv);
                let mx = uv.x - uv.x.floor() > 0.5;
                let my = uv.y - uv.y.floor() > 0.5;
                if mx == my {
                    *color0
                } else {
                    *color1
                }
            }
        }
    }

    /// A scalar at `uv` (for roughness, opacity and blend weights): the luminance of an RGB
    /// value. A checkerboard's scalar is Mitsuba 3.9.1's: its `eval_1` shows `color1` where
    /// its `eval` shows `color0` and the other way round (measured there), and roulette renders
    /// Mitsuba's scenes as Mitsuba does.
    #[inline]
    pub fn eval_1(&self, uv: Vec2) -> f32 {
        match self {
            Texture::Bitmap { image, .. } if image.channels == 1 => self.eval(uv).x,
            Texture::Bitmap { .. } => luminance(self.eval(uv)),
            Texture::Checkerboard { color0, color1, to_uv } => {
                let uv = to_uv.apply(uv);
                let same = (uv.x - uv.x.floor() > 0.5) == (uv.y - uv.y.floor() > 0.5);
                luminance(if same { *color1 } else { *color0 })
            }
        }
    }

    /// The gradient of [`Texture::eval_1`] with respect to uv, as Mitsuba's `eval_1_grad`:
    /// the derivative of the bilinear interpolation (zero for nearest filtering and for the
    /// checkerboard), through `to_uv`.
    pub fn eval_1_grad(&self, uv: Vec2) -> Vec2 {
        match self {
            Texture::Bitmap { image, filter: FilterType::Bilinear, wrap, to_uv, .. } => {
                let (w, h) = (image.width, image.height);
                let Footprint { xa, xb, ya, yb, tx, ty } = Footprint::at(to_uv.apply(uv), w, h, *wrap);
                let v = |x, y| {
                    let c = image.texel(x, y);
                    if image.channels == 1 {
                        c.x
                    } else {
                        luminance(c)
                    }
                };
                let (f00, f10, f01, f11) = (v(xa, ya), v(xb, ya), v(xa, yb), v(xb, yb));
                // In the texture's own uv, then back through to_uv's linear part.
                let gx = ((1.0 - ty) * (f10 - f00) + ty * (f11 - f01)) * w as f32;
                let gy = ((1.0 - tx) * (f01 - f00) + tx * (f11 - f10)) * h as f32;
                let m = &to_uv.0;
                Vec2::new(m[0] * gx + m[3] * gy, m[1] * gx + m[4] * gy)
            }
            Texture::Bitmap { .. } | Texture::Checkerboard { .. } => Vec2::ZERO,
        }
    }

    /// The texture's mean, as Mitsuba's `Texture::mean` (what the plastics' lobe choice uses).
    pub fn mean(&self) -> f32 {
        match self {
            Texture::Bitmap { mean, .. } => *mean,
            Texture::Checkerboard { color0, color1, .. } => {
                0.5 * (crate::math::channel_mean(*color0) + crate::math::channel_mean(*color1))
            }
        }
    }

    /// The largest value it takes (for checks that a parameter stays in range).
    pub fn max_value(&self) -> f32 {
        match self {
            Texture::Bitmap { image, .. } => image.values().fold(0.0, f32::max),
            Texture::Checkerboard { color0, color1, .. } => color0.max_element().max(color1.max_element()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2×2 RGB image: red, green on the top row; blue, white below.
    fn quad() -> Arc<Image> {
        let px = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0]];
        Arc::new(Image::new(2, 2, 3, px.concat()))
    }

    // The expected values below were printed by Mitsuba 3.9.1 (scalar_rgb) for the same
    // image, written as an 8-bit PNG (reference/mitsuba_texture_lookups.py prints them).
    #[test]
    fn bitmap_lookups_match_mitsuba() {
        let n = Texture::bitmap(quad(), FilterType::Nearest, WrapMode::Repeat, UvTransform::IDENTITY);
        assert_eq!(n.eval(Vec2::new(0.25, 0.25)), Color::new(1.0, 0.0, 0.0));
        assert_eq!(n.eval(Vec2::new(0.75, 0.25)), Color::new(0.0, 1.0, 0.0));
        assert_eq!(n.eval(Vec2::new(0.25, 0.75)), Color::new(0.0, 0.0, 1.0));
        assert_eq!(n.eval(Vec2::new(1.1, -0.2)), Color::new(0.0, 0.0, 1.0));
        assert!((n.eval_1(Vec2::new(0.75, 0.25)) - 0.71516).abs() < 1e-5);
        assert!((n.mean() - 0.5).abs() < 1e-6);
        let b = Texture::bitmap(quad(), FilterType::Bilinear, WrapMode::Repeat, UvTransform::IDENTITY);
        let close = |a: Color, e: [f32; 3]| (a - Color::from(e)).abs().max_element() < 1e-5;
        assert!(close(b.eval(Vec2::new(0.5, 0.5)), [0.5, 0.5, 0.5]));
        assert!(close(b.eval(Vec2::new(0.1, 0.9)), [0.42, 0.3, 0.7]));
        assert!(close(b.eval(Vec2::new(1.1, -0.2)), [0.34, 0.3, 0.9]));
        // to_uv = translate(0.5, 0) · scale(2, 1).
        let m = crate::math::Mat4::from_translation(crate::math::Vec3::new(0.5, 0.0, 0.0))
            * crate::math::Mat4::from_scale(crate::math::Vec3::new(2.0, 1.0, 1.0));
        let t = Texture::bitmap(quad(), FilterType::Nearest, WrapMode::Repeat, UvTransform::from_mat4(&m));
        assert_eq!(t.eval(Vec2::new(0.1, 0.25)), Color::new(0.0, 1.0, 0.0));
    }

    #[test]
    fn wrap_modes_match_mitsuba() {
        let red = Color::new(1.0, 0.0, 0.0);
        let green = Color::new(0.0, 1.0, 0.0);
        for (wrap, expect) in
            [(WrapMode::Clamp, [green, green, red, red, green]), (WrapMode::Mirror, [green, red, red, green, red])]
        {
            let t = Texture::bitmap(quad(), FilterType::Nearest, wrap, UvTransform::IDENTITY);
            for (u, e) in [1.2, 1.7, -0.2, -0.7, 2.2].into_iter().zip(expect) {
                assert_eq!(t.eval(Vec2::new(u, 0.25)), e, "{wrap:?} at u = {u}");
            }
        }
    }

    #[test]
    fn checkerboard_matches_mitsuba() {
        let (c0, c1) = (Color::new(0.1, 0.2, 0.3), Color::new(0.9, 0.8, 0.7));
        let t = Texture::Checkerboard { color0: c0, color1: c1, to_uv: UvTransform::IDENTITY };
        for (uv, e) in [
            ((0.25, 0.25), c0),
            ((0.75, 0.25), c1),
            ((0.25, 0.75), c1),
            ((0.75, 0.75), c0),
            ((1.25, 0.25), c0),
            ((-0.25, 0.25), c1),
            ((0.5, 0.25), c0),
        ] {
            assert_eq!(t.eval(Vec2::new(uv.0, uv.1)), e, "at {uv:?}");
            // Mitsuba 3.9.1's scalar lookup shows the other colour (its eval_1 at (0.25, 0.25)
            // with color0 0.05 and color1 0.4 is 0.4).
            let other = if e == c0 { c1 } else { c0 };
            assert_eq!(t.eval_1(Vec2::new(uv.0, uv.1)), luminance(other), "eval_1 at {uv:?}");
        }
        assert!((t.mean() - 0.5).abs() < 1e-6);
    }

    /// An 8-bit image held as bytes and a table looks up exactly what the same image held as
    /// float32 (each byte replaced by its table value) does, with both filters, for colours,
    /// scalars, gradients and the mean, in a quarter of the memory.
    #[test]
    fn byte_images_look_up_what_float_images_do() {
        let (w, h) = (5usize, 3usize);
        let mut lut = [0f32; 256];
        for (v, l) in lut.iter_mut().enumerate() {
            *l = load::srgb_to_linear(v as f32 / 255.0);
        }
        for channels in [1, 3] {
            let bytes: Vec<u8> = (0..w * h * channels).map(|i| (i * 37 % 256) as u8).collect();
            let floats: Vec<f32> = bytes.iter().map(|&b| lut[b as usize]).collect();
            let a = Arc::new(Image::from_bytes(w, h, channels, bytes, lut));
            let b = Arc::new(Image::new(w, h, channels, floats));
            assert_eq!(a.values().collect::<Vec<_>>(), b.values().collect::<Vec<_>>());
            assert_eq!(a.bytes() - 1024, b.bytes() / 4);
            for filter in [FilterType::Nearest, FilterType::Bilinear] {
                let ta = Texture::bitmap(a.clone(), filter, WrapMode::Repeat, UvTransform::IDENTITY);
                let tb = Texture::bitmap(b.clone(), filter, WrapMode::Repeat, UvTransform::IDENTITY);
                assert_eq!(ta.mean().to_bits(), tb.mean().to_bits());
                assert_eq!(ta.max_value(), tb.max_value());
                for k in 0..50 {
                    let uv = Vec2::new(k as f32 * 0.137 - 1.3, k as f32 * 0.071 + 0.02);
                    assert_eq!(ta.eval(uv), tb.eval(uv), "{channels} channel(s), {filter:?} at {uv:?}");
                    assert_eq!(ta.eval_1(uv).to_bits(), tb.eval_1(uv).to_bits());
                    assert_eq!(ta.eval_1_grad(uv), tb.eval_1_grad(uv));
                }
            }
        }
    }
}
