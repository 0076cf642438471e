//! Mitsuba's `envmap`: an equirectangular (latitude–longitude) image at infinity. A world
//! direction d maps, through the inverse of `to_world`, to v and then to uv =
//! (atan2(v.x, −v.z)/2π, acos(v.y)/π), row 0 at the zenith (+y). Radiance is the bilinear
//! interpolation of the pixels exactly as Mitsuba 3 does it: the first column repeated after
//! the last for periodicity, texel columns centred at (i + ½)/W, rows at j/(H − 1), times
//! `scale`. Directions are importance-sampled cell by cell of that bilinear grid, ∝ the
//! cell's mean luminance × sin θ, uniformly within a cell in uv; pdf = p_cell·W(H − 1) /
//! (2π² sin θ).

use crate::math::{channel_mean, luminance, prefetch, Color, Distribution1D, DistributionRows, Mat4, Vec2, Vec3};
use std::f32::consts::PI;

/// Texels (12 bytes) per 64-byte cache line, rounded down.
const TEXELS_PER_LINE: usize = 5;

#[derive(Debug)]
pub struct EnvMap {
    /// (W + 1) × H linear RGB, row 0 at the zenith, the last column a copy of the first.
    data: Vec<Color>,
    w: usize,
    h: usize,
    scale: f32,
    to_world: Mat4,
    to_local: Mat4,
    /// Rows (H − 1) chosen ∝ their total, then a cell (W) within the row.
    rows: Option<Distribution1D>,
    cells: DistributionRows,
}

impl EnvMap {
    /// `pixels` is W × H, row 0 at the top (as image files store it).
    pub fn new(w: usize, h: usize, pixels: &[Color], scale: f32, to_world: Mat4) -> EnvMap {
        let mut data = Vec::with_capacity((w + 1) * h);
        for y in 0..h {
            data.extend_from_slice(&pixels[y * w..(y + 1) * w]);
            data.push(pixels[y * w]);
        }
        let at = |x: usize, y: usize| luminance(data[y * (w + 1) + x]).max(0.0);
        let mut row_w = Vec::with_capacity(h - 1);
        let cells = DistributionRows::new(h - 1, w, |y| {
            let sin = (PI * (y as f32 + 0.5) / (h - 1) as f32).sin();
            let wts: Vec<f32> =
                (0..w).map(|x| 0.25 * (at(x, y) + at(x + 1, y) + at(x, y + 1) + at(x + 1, y + 1)) * sin).collect();
            row_w.push(wts.iter().sum::<f32>());
            wts
        });
        EnvMap { data, w, h, scale, to_world, to_local: to_world.inverse(), rows: Distribution1D::new(&row_w), cells }
    }

    fn half_texel(&self) -> f32 {
        0.5 / self.w as f32
    }

    /// World direction `d` in the map's frame, normalised.
    #[inline]
    fn local(&self, d: Vec3) -> Vec3 {
        self.to_local.transform_vector3(d).normalize_or_zero()
    }

    #[inline]
    fn uv(v: Vec3) -> Vec2 {
        Vec2::new(v.x.atan2(-v.z) * (0.5 / PI), v.y.clamp(-1.0, 1.0).acos() / PI)
    }

    /// Radiance arriving from world direction `d` (the direction of travel of an escaping ray).
    pub fn eval(&self, d: Vec3) -> Color {
        self.eval_uv(Self::uv(self.local(d)))
    }

    /// The data's index of the texel at the top left of the bilinear cell of `uv`, and the
    /// fractions across it.
    #[inline]
    fn texel(&self, uv: Vec2) -> (usize, f32, f32) {
        let (rx, ry) = (self.w as f32, (self.h - 1) as f32);
        let mut u = uv.x - self.half_texel();
        u -= u.floor();
        // v is clamped, not wrapped (Mitsuba wraps the exact nadir to the zenith: measure zero).
        let v = uv.y.clamp(0.0, 1.0);
        let (x, y) = (u * rx, v * ry);
        let (ix, iy) = ((x as usize).min(self.w - 1), (y as usize).min(self.h - 2));
        (iy * (self.w + 1) + ix, x - ix as f32, y - iy as f32)
    }

    #[inline]
    fn eval_uv(&self, uv: Vec2) -> Color {
        let (i, fx, fy) = self.texel(uv);
        let stride = self.w + 1;
        let p = |k: usize| self.data[k];
        let v0 = p(i) * (1.0 - fx) + p(i + 1) * fx;
        let v1 = p(i + stride) * (1.0 - fx) + p(i + stride + 1) * fx;
        (v0 * (1.0 - fy) + v1 * fy) * self.scale
    }

    /// A direction (world) toward the map, its radiance and solid-angle pdf.
    pub fn sample(&self, u: Vec2) -> Option<(Vec3, Color, f32)> {
        let rows = self.rows.as_ref()?;
        let (y, uy) = rows.sample(u.y);
        // The row's cell entries load while θ's sine and cosine are computed, and with them
        // the texels of the cells the sample can fall in (at most four cache lines per row).
        if let Some((lo, hi)) = self.cells.prefetch(y, u.x) {
            let i = y * (self.w + 1) + lo;
            for k in (0..=(hi - lo).min(3 * TEXELS_PER_LINE)).step_by(TEXELS_PER_LINE) {
                prefetch(&self.data[i + k]);
                prefetch(&self.data[i + k + self.w + 1]);
            }
        }
        let theta = (y as f32 + uy) / (self.h - 1) as f32 * PI;
        let (sin, cos) = (theta.sin(), theta.cos());
        if sin <= 0.0 {
            return None;
        }
        let (x, ux) = self.cells.sample(y, u.x)?;
        // The texels the radiance below reads (the cell's, unless rounding moves the
        // direction across its border): their load overlaps the trigonometry before it.
        let i = y * (self.w + 1) + x;
        prefetch(&self.data[i]);
        prefetch(&self.data[i + self.w + 1]);
        let phi = ((x as f32 + ux) / self.w as f32 + self.half_texel()) * 2.0 * PI;
        let local = Vec3::new(phi.sin() * sin, cos, -phi.cos() * sin);
        let d = self.to_world.transform_vector3(local).normalize();
        // The density and radiance of the cell the direction falls in, computed as `pdf` and
        // `eval` compute them, so that they agree even where rounding moves a direction across
        // a cell border.
        let v = self.local(d);
        let uv = Self::uv(v);
        let pdf = self.pdf_local(v, uv);
        (pdf > 0.0).then(|| (d, self.eval_uv(uv), pdf))
    }

    /// The pdf with which [`EnvMap::sample`] picks world direction `d`.
    pub fn pdf(&self, d: Vec3) -> f32 {
        let v = self.local(d);
        self.pdf_local(v, Self::uv(v))
    }

    #[inline]
    fn pdf_local(&self, v: Vec3, uv: Vec2) -> f32 {
        let Some(rows) = self.rows.as_ref() else { return 0.0 };
        let mut u = uv.x - self.half_texel();
        u -= u.floor();
        let x = ((u * self.w as f32) as usize).min(self.w - 1);
        let y = ((uv.y * (self.h - 1) as f32) as usize).min(self.h - 2);
        let sin = (v.x * v.x + v.z * v.z).sqrt();
        if sin <= 0.0 {
            return 0.0;
        }
        rows.pmf(y) * self.cells.pmf(y, x) * (self.w * (self.h - 1)) as f32 / (2.0 * PI * PI * sin)
    }

    /// Mean radiance, for choosing among lights (power ∝ 4π²r² · mean as for `constant`).
    pub fn mean_radiance(&self) -> f32 {
        let n = self.data.len() as f32;
        self.data.iter().map(|&c| channel_mean(c)).sum::<f32>() / n * self.scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chi2::chi2_sphere;
    use crate::sampler::Sampler;

    fn map() -> EnvMap {
        // 16 × 9 with a bright spot, a dark band and a gradient; rotated.
        let (w, h) = (16, 9);
        let px: Vec<Color> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let mut c = Color::new(0.2 + x as f32 / 16.0, 0.5, 1.0 - y as f32 / 9.0);
                if (x, y) == (5, 3) {
                    c = Color::splat(40.0);
                }
                if y == 6 {
                    c = Color::ZERO;
                }
                c
            })
            .collect();
        EnvMap::new(w, h, &px, 1.5, Mat4::from_rotation_y(0.7) * Mat4::from_rotation_x(0.3))
    }

    #[test]
    fn sampling_matches_pdf_chi2() {
        let m = map();
        let mut s = Sampler::new(3, 0, 0);
        // The pdf is piecewise constant in uv (discontinuous at cell borders): a fine midpoint
        // rule (16² points per χ² cell) keeps the expected counts accurate.
        let r = chi2_sphere(400_000, 30, 60, 16, |_| m.sample(s.next_2d()).map(|x| x.0), |d| m.pdf(d) as f64);
        assert!(r.p_value > 1e-3, "chi2 {} dof {} p {}", r.statistic, r.dof, r.p_value);
        assert!((r.pdf_integral - 1.0).abs() < 5e-3, "∫pdf {}", r.pdf_integral);
        let mut s = Sampler::new(4, 0, 0);
        for _ in 0..1000 {
            if let Some((d, l, pdf)) = m.sample(s.next_2d()) {
                assert!((m.pdf(d) - pdf).abs() <= 1e-3 * pdf.max(1.0), "{} vs {pdf}", m.pdf(d));
                assert!((m.eval(d) - l).abs().max_element() < 1e-5);
            }
        }
    }

    #[test]
    fn lookup_follows_mitsubas_convention() {
        // Identity transform, constant rows: the zenith (+y) is row 0, the nadir the last row;
        // uv (½ + ½/W, ½) is the centre of column W/2, in direction −z·(−1)… i.e. +z.
        let (w, h) = (8, 5);
        let px: Vec<Color> = (0..w * h).map(|i| Color::new((i % w) as f32, (i / w) as f32, 0.0)).collect();
        let m = EnvMap::new(w, h, &px, 1.0, Mat4::IDENTITY);
        assert!((m.eval(Vec3::Y).y - 0.0).abs() < 1e-5);
        assert!((m.eval(Vec3::new(1e-3, -1.0, 0.0)).y - 4.0).abs() < 5e-3);
        // φ = atan2(x, −z): direction +z has φ = π, u = ½: column centres at (i + ½)/8 → i = 3.5
        // between columns 3 and 4, so the red channel (= column index) is 3.5.
        assert!((m.eval(Vec3::Z).x - 3.5).abs() < 1e-4, "{}", m.eval(Vec3::Z));
        assert!((m.eval(Vec3::Z).y - 2.0).abs() < 1e-4);
    }
}
