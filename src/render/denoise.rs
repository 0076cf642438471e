//! A non-local-means filter for Monte Carlo images, guided by each pixel's variance (Rousselle,
//! Knaus and Zwicker 2012, "Adaptive rendering with non-local means filtering"): the pixel
//! estimate Ĩ of the learned terminations (`estimate=nlm`).
//!
//! Pixel p's output is Σ_q w(p, q) u(q) / Σ_q w(p, q) over the (2R+1)² window around p, with
//! w = exp(−max(0, D²)) (0 beyond D² = 16) and D² the mean, over a (2F+1)² patch and the three channels, of the
//! variance-cancelled distance
//!
//! d²(p, q) = ((u_p − u_q)² − (V_p + min(V_p, V_q))) / (ε + k² (V_p + V_q)),
//!
//! V being the variance of a pixel's mean (smoothed with a 5×5 box: a few iterations' spread
//! gives it per pixel with few degrees of freedom). Where two pixels differ by no more than
//! their noise, D² ≤ 0 and they are averaged with full weight; across an edge much larger
//! than the noise the weight vanishes, so bright pixels do not bleed into dark ones as they do
//! with a box filter.

use crate::math::Color;
use rayon::prelude::*;

/// Window radius R (a 15×15 search window).
const WINDOW: isize = 7;
/// Patch radius F (3×3 patches).
const PATCH: usize = 1;
/// Rousselle et al.'s k: the distance's scale in standard deviations.
const K: f32 = 0.45;
/// Keeps the distance finite where both variances are 0.
const EPS: f32 = 1e-10;
/// Beyond this D² a neighbour's weight is taken as 0 (exp(−16) ≈ 10⁻⁷ of the pixel's own).
const CUTOFF: f32 = 16.0;

/// e^(−x) for x in [0, 16], within 1.5·10⁻⁶ relative (1 at 0 exactly), in operations that
/// vectorise (libm's `expf` is a call per value, and was a fifth of the filter's time):
/// e^(−x) = 2^t with t = −x·log₂e split into the nearest integer n and f in [−½, ½]; 2^f by
/// its Taylor series to degree 6 (error below (½ ln 2)⁷/7! ≈ 1.2·10⁻⁷), 2^n by the exponent bits.
#[inline(always)]
fn exp_neg(x: f32) -> f32 {
    // Adding and subtracting 1.5·2²³ rounds to the nearest integer (|t| < 2²²).
    const ROUND: f32 = 12_582_912.0;
    let t = -x * std::f32::consts::LOG2_E;
    let n = (t + ROUND) - ROUND;
    let f = (t - n) * std::f32::consts::LN_2;
    let p = 1.0 + f * (1.0 + f * (0.5 + f * (1.0 / 6.0 + f * (1.0 / 24.0 + f * (1.0 / 120.0 + f * (1.0 / 720.0))))));
    // n ≥ −24: 2^n is a normal number.
    p * f32::from_bits(((n as i32 + 127) as u32) << 23)
}

/// A box filter of radius `r`, shrunk at the image edges (separable: rows, then columns).
pub fn box_filter(img: &[Color], width: usize, height: usize, r: usize) -> Vec<Color> {
    let mut rows = vec![Color::ZERO; width * height];
    for y in 0..height {
        for x in 0..width {
            let (a, b) = (x.saturating_sub(r), (x + r).min(width - 1));
            let s: Color = (a..=b).map(|k| img[y * width + k]).sum();
            rows[y * width + x] = s / (b - a + 1) as f32;
        }
    }
    let mut out = vec![Color::ZERO; width * height];
    for y in 0..height {
        let (a, b) = (y.saturating_sub(r), (y + r).min(height - 1));
        for x in 0..width {
            let s: Color = (a..=b).map(|k| rows[k * width + x]).sum();
            out[y * width + x] = s / (b - a + 1) as f32;
        }
    }
    out
}

/// Filters `mean` (one value per pixel, row by row) guided by `variance`, the variance of each
/// pixel's mean, per channel. Negative outputs are clamped to 0. Bands of rows are filtered in
/// parallel; each pixel's sums are formed in the same order whatever the bands, so the result
/// does not depend on the thread count.
pub fn nl_means(mean: &[Color], variance: &[Color], width: u32, height: u32) -> Vec<Color> {
    let (w, h) = (width as usize, height as usize);
    assert!(mean.len() == w * h && variance.len() == w * h, "nl_means: {}×{} image of {} pixels", w, h, mean.len());
    let var = box_filter(&variance.iter().map(|v| v.max(Color::ZERO)).collect::<Vec<_>>(), w, h, 2);
    let (m, v) = (Planes::of(mean), Planes::of(&var));
    // Bands of at least 4 rows, about four per worker: a band computes its distances on
    // 2·PATCH rows beyond its own, so fewer, taller bands do less (the result is the same).
    let k = h.div_ceil(4 * rayon::current_num_threads()).max(4);
    let bands: Vec<Vec<Color>> =
        (0..h.div_ceil(k)).into_par_iter().map(|b| band(&m, &v, w, h, b * k, ((b + 1) * k).min(h))).collect();
    bands.concat()
}

/// An image as one plane per channel (so that the loops over a row vectorise).
struct Planes([Vec<f32>; 3]);

impl Planes {
    fn of(img: &[Color]) -> Planes {
        Planes([0, 1, 2].map(|c| img.iter().map(|p| p[c]).collect()))
    }
}

/// Adds to `out` the distance d² of one channel between the pixels `up`, `vp` and those at
/// the offset, `uq`, `vq` (slices of one length).
#[inline(always)]
fn add_distance(out: &mut [f32], up: &[f32], uq: &[f32], vp: &[f32], vq: &[f32]) {
    let k2 = K * K;
    for ((o, (&up, &uq)), (&vp, &vq)) in out.iter_mut().zip(up.iter().zip(uq)).zip(vp.iter().zip(vq)) {
        let diff = up - uq;
        *o += (diff * diff - (vp + vp.min(vq))) / (EPS + k2 * (vp + vq));
    }
}

/// The mean of each value and its two neighbours (the one or two there are at the ends).
#[inline(always)]
fn box3(d: &[f32], out: &mut [f32]) {
    let n = d.len();
    if n < 2 {
        out.copy_from_slice(d);
        return;
    }
    out[0] = (d[0] + d[1]) / 2.0;
    out[n - 1] = (d[n - 2] + d[n - 1]) / 2.0;
    for (o, ((&a, &b), &c)) in out[1..n - 1].iter_mut().zip(d.iter().zip(&d[1..]).zip(&d[2..])) {
        *o = (a + b + c) / 3.0;
    }
}

/// Rows `y0..y1` of [`nl_means`], with 8-wide vectors where the CPU has AVX2. Every value is
/// the same either way: the loops vectorise across pixels, each pixel's operations are the
/// same IEEE operations in the same order, and nothing is fused (no FMA).
fn band(m: &Planes, v: &Planes, w: usize, h: usize, y0: usize, y1: usize) -> Vec<Color> {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked above).
        return unsafe { band_avx2(m, v, w, h, y0, y1) };
    }
    band_body(m, v, w, h, y0, y1)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn band_avx2(m: &Planes, v: &Planes, w: usize, h: usize, y0: usize, y1: usize) -> Vec<Color> {
    band_body(m, v, w, h, y0, y1)
}

#[inline(always)]
fn band_body(m: &Planes, v: &Planes, w: usize, h: usize, y0: usize, y1: usize) -> Vec<Color> {
    // The distances are needed on the band's rows and PATCH rows either side.
    let (ya, yb) = (y0.saturating_sub(PATCH), (y1 + PATCH).min(h));
    let n = (y1 - y0) * w;
    let mut sum = [vec![0.0f32; n], vec![0.0f32; n], vec![0.0f32; n]];
    let mut weight = vec![0.0f32; n];
    let mut d2 = vec![0.0f32; (yb - ya) * w];
    let mut rows = vec![0.0f32; (yb - ya) * w];
    let mut wt = vec![0.0f32; w];
    for dy in -WINDOW..=WINDOW {
        for dx in -WINDOW..=WINDOW {
            // The per-pixel distance to the pixel at the offset (clamped into the image, so
            // that patches near the edges have a distance everywhere): in the row's middle
            // the pixels at the offset are a slice; at its ends, clamped one by one.
            let (xl, xr) = ((-dx).clamp(0, w as isize) as usize, (w as isize - dx).clamp(0, w as isize) as usize);
            let (xl, xr) = (xl.min(xr), xr);
            for y in ya..yb {
                let qy = (y as isize + dy).clamp(0, h as isize - 1) as usize;
                let (rp, rq) = (y * w, qy * w);
                let out = &mut d2[(y - ya) * w..(y - ya + 1) * w];
                out.fill(0.0);
                for c in 0..3 {
                    let (mc, vc) = (&m.0[c], &v.0[c]);
                    if xl < xr {
                        let q0 = (rq + xl) as isize + dx;
                        let q = q0 as usize..q0 as usize + (xr - xl);
                        add_distance(
                            &mut out[xl..xr],
                            &mc[rp + xl..rp + xr],
                            &mc[q.clone()],
                            &vc[rp + xl..rp + xr],
                            &vc[q],
                        );
                    }
                    for x in (0..xl).chain(xr.max(xl)..w) {
                        let q = rq + (x as isize + dx).clamp(0, w as isize - 1) as usize;
                        let p = rp + x;
                        add_distance(&mut out[x..=x], &mc[p..=p], &mc[q..=q], &vc[p..=p], &vc[q..=q]);
                    }
                }
                for o in out.iter_mut() {
                    *o /= 3.0;
                }
            }
            // Their mean over each pixel's 3×3 patch (a box shrunk at the image edges): along
            // the rows, then down the columns (PATCH = 1).
            for y in ya..yb {
                let r = (y - ya) * w;
                box3(&d2[r..r + w], &mut rows[r..r + w]);
            }
            for y in y0..y1 {
                let qy = y as isize + dy;
                if qy < 0 || qy >= h as isize || xl >= xr {
                    continue;
                }
                let row = |k: usize| &rows[(k - ya) * w..(k - ya + 1) * w][xl..xr];
                let (a, b) = (y.saturating_sub(PATCH), (y + PATCH).min(h - 1));
                let wt = &mut wt[xl..xr];
                match b - a {
                    2 => {
                        for (o, ((&r0, &r1), &r2)) in wt.iter_mut().zip(row(a).iter().zip(row(a + 1)).zip(row(b))) {
                            *o = (r0 + r1 + r2) / 3.0;
                        }
                    }
                    1 => {
                        for (o, (&r0, &r1)) in wt.iter_mut().zip(row(a).iter().zip(row(b))) {
                            *o = (r0 + r1) / 2.0;
                        }
                    }
                    _ => wt.copy_from_slice(row(a)),
                }
                // exp(−D²): 1 within the noise and 0 beyond D² = CUTOFF (NaN: 0).
                for o in wt.iter_mut() {
                    let patch = *o;
                    let e = exp_neg(patch.clamp(0.0, CUTOFF));
                    *o = if patch < CUTOFF { e } else { 0.0 };
                }
                let wt = &*wt;
                let (p0, q0) = ((y - y0) * w, (qy as usize * w) as isize + dx);
                for (sum, plane) in sum.iter_mut().zip(&m.0) {
                    let q = &plane[(q0 + xl as isize) as usize..(q0 + xr as isize) as usize];
                    for ((s, &u), &wt) in sum[p0 + xl..p0 + xr].iter_mut().zip(q).zip(wt) {
                        *s += u * wt;
                    }
                }
                for (s, &wt) in weight[p0 + xl..p0 + xr].iter_mut().zip(wt) {
                    *s += wt;
                }
            }
        }
    }
    // The centre offset has D² ≤ 0 (weight 1), so a weight sum is at least 1, unless a
    // variance overflowed to infinity (D² is then NaN): such a pixel keeps its own value.
    (0..n)
        .map(|p| {
            let f = Color::new(sum[0][p], sum[1][p], sum[2][p]) / weight[p];
            let own = m.0.each_ref().map(|c| c[y0 * w + p]);
            if weight[p] >= 1.0 && f.is_finite() { f } else { Color::from(own) }.max(Color::ZERO)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampler::Sampler;

    /// A w×h image of `f(x, y)` plus Gaussian noise of standard deviation `sigma(x, y)`.
    fn noisy(
        w: usize,
        h: usize,
        f: impl Fn(usize, usize) -> f32,
        sigma: impl Fn(usize, usize) -> f32,
    ) -> (Vec<Color>, Vec<Color>) {
        let mut s = Sampler::new(7, 0, 0);
        let mut img = Vec::new();
        let mut var = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let mut c = [0f32; 3];
                for v in &mut c {
                    // Box–Muller.
                    let (u1, u2) = (1.0 - s.next_1d(), s.next_1d());
                    let g = (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos();
                    *v = f(x, y) + sigma(x, y) * g;
                }
                img.push(Color::from(c));
                var.push(Color::splat(sigma(x, y).powi(2)));
            }
        }
        (img, var)
    }

    #[test]
    fn a_noisy_flat_image_is_smoothed_and_its_mean_kept() {
        // 64² pixels of 1 ± 0.2: the filter averages up to 225 neighbours, so the spread must
        // fall well below the input's 0.2 (we ask for < 0.06, i.e. at least ~11 effective
        // neighbours), and the mean stays within 0.005 of 1 (the input mean's own standard
        // error is 0.2/√(3·4096) = 0.0018; the filter is a weighted average of it).
        let (w, h) = (64, 64);
        let (img, var) = noisy(w, h, |_, _| 1.0, |_, _| 0.2);
        let out = nl_means(&img, &var, w as u32, h as u32);
        let vals: Vec<f32> = out.iter().flat_map(|c| [c.x, c.y, c.z]).collect();
        let m = vals.iter().sum::<f32>() / vals.len() as f32;
        let sd = (vals.iter().map(|v| (v - m).powi(2)).sum::<f32>() / vals.len() as f32).sqrt();
        assert!((m - 1.0).abs() < 0.005, "mean {m}");
        assert!(sd < 0.06, "spread {sd}");
    }

    #[test]
    fn an_edge_much_larger_than_the_noise_does_not_bleed() {
        // Left half 0.1, right half 10, noise 1% of each side: the box filter mixes the two
        // sides in the 2 columns next to the edge; NL-means must keep the dark side's pixels
        // next to the edge within 10% of 0.1 (the bright side is 30 000 variances away).
        let (w, h) = (32, 16);
        let f = |x: usize, _| if x < w / 2 { 0.1 } else { 10.0 };
        let (img, var) = noisy(w, h, f, |x, y| 0.01 * f(x, y));
        let out = nl_means(&img, &var, w as u32, h as u32);
        let boxed = box_filter(&img, w, h, 2);
        for y in 0..h {
            let p = y * w + w / 2 - 1;
            assert!((out[p].x - 0.1).abs() < 0.01, "dark pixel at the edge: {}", out[p].x);
            assert!(boxed[p].x > 2.0, "the box filter bleeds: {}", boxed[p].x);
        }
    }

    #[test]
    fn zero_variance_keeps_the_image() {
        // Exact pixels (a furnace, the black background): no neighbour that differs is within
        // their (zero) noise, so each keeps its value; equal neighbours average to the same.
        let (w, h) = (9, 7);
        let img: Vec<Color> = (0..w * h).map(|i| Color::splat((i % 5) as f32)).collect();
        let out = nl_means(&img, &vec![Color::ZERO; w * h], w as u32, h as u32);
        assert_eq!(out, img);
    }

    #[test]
    fn an_infinite_variance_keeps_the_pixel_finite() {
        // A variance that overflowed (a firefly of 1e30 squared) must not make a NaN estimate.
        let (w, h) = (5, 4);
        let img: Vec<Color> = (0..w * h).map(|i| Color::splat(1.0 + (i % 3) as f32)).collect();
        let mut var = vec![Color::splat(0.1); w * h];
        var[7] = Color::splat(f32::INFINITY);
        let out = nl_means(&img, &var, w as u32, h as u32);
        assert!(out.iter().all(|c| c.is_finite()), "{out:?}");
    }

    #[test]
    fn bands_give_the_whole_image_s_filter() {
        // The filter runs in bands of rows: each band's rows must be exactly those of the
        // whole image filtered at once (the patch rows beyond a band's edge are its
        // neighbours', not clamped), whatever the height's remainder.
        let (w, h) = (13, 11);
        let (img, var) = noisy(w, h, |x, y| 0.5 + 0.3 * ((x + 2 * y) % 3) as f32, |_, _| 0.1);
        let smoothed = box_filter(&var, w, h, 2);
        let whole = band(&Planes::of(&img), &Planes::of(&smoothed), w, h, 0, h);
        assert_eq!(nl_means(&img, &var, w as u32, h as u32), whole);
        assert_ne!(whole, img);
        // Bands of any height give the same rows (the band height follows the thread count).
        let (m, v) = (Planes::of(&img), Planes::of(&smoothed));
        for k in [1, 3, 4, 7] {
            let rows: Vec<Color> =
                (0..h.div_ceil(k)).flat_map(|b| band(&m, &v, w, h, b * k, ((b + 1) * k).min(h))).collect();
            assert_eq!(rows, whole, "bands of {k} rows");
        }
    }

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn avx2_and_sse2_give_the_same_bits() {
        // Images must not depend on the machine: the AVX2 build of a band is the SSE2 one's,
        // bit for bit, on an image with edges, zero and tiny variances (every branch of the
        // weight), and odd sizes (the vector loops' remainders).
        if !std::arch::is_x86_feature_detected!("avx2") {
            eprintln!("no AVX2 here: nothing to compare");
            return;
        }
        let (w, h) = (37, 23);
        let (img, mut var) =
            noisy(w, h, |x, y| if (x + y) % 11 < 5 { 0.1 } else { 3.0 + x as f32 }, |x, _| 0.02 * x as f32);
        var[40] = Color::ZERO;
        var[41] = Color::splat(1e-30);
        let smoothed = box_filter(&var, w, h, 2);
        let (m, v) = (Planes::of(&img), Planes::of(&smoothed));
        let sse2 = band_body(&m, &v, w, h, 0, h);
        // SAFETY: AVX2 checked above.
        let avx2 = unsafe { band_avx2(&m, &v, w, h, 0, h) };
        let bits =
            |c: &[Color]| c.iter().flat_map(|p| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]).collect::<Vec<_>>();
        assert_eq!(bits(&sse2), bits(&avx2));
        assert_ne!(sse2, img);
    }

    #[test]
    fn exp_neg_is_exp_within_its_bound() {
        // Every 1/4096 of [0, 16]: relative error below 1.5·10⁻⁶ (the Taylor remainder's
        // 1.2·10⁻⁷, and t = −x·log₂e rounded to f32: half an ulp of t is up to 9.5·10⁻⁷ near
        // t = −23, i.e. 6.6·10⁻⁷ relative in 2^t, plus the product's own rounding; measured
        // worst 1.04·10⁻⁶).
        assert_eq!(exp_neg(0.0), 1.0);
        let mut worst = 0f64;
        for i in 0..=16 * 4096 {
            let x = i as f32 / 4096.0;
            let (got, want) = (exp_neg(x) as f64, (-(x as f64)).exp());
            worst = worst.max(((got - want) / want).abs());
        }
        assert!(worst < 1.5e-6, "relative error {worst:e}");
    }
}
