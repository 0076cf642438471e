//! Error metrics of images against a reference, and the bias/variance split of several
//! independent runs. Every sum is over pixels *and* channels (an RGB image of P pixels has 3P
//! entries), in f64. These functions are pure, so the tests check them on synthetic images
//! whose bias and variance are known exactly.
//!
//! Relative errors divide by r² + ε with ε = 0.01 (the usual relMSE of rendering papers, e.g.
//! Rousselle et al. and EARS), so dark pixels do not dominate.

use crate::math::Color;

/// The ε of relative errors: (x − r)² / (r² + ε).
pub const REL_EPS: f64 = 0.01;

#[inline]
fn rel_weight(r: f64) -> f64 {
    1.0 / (r * r + REL_EPS)
}

/// Per-channel comparison of image `a` with reference `b` (`roulette diff`).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct Diff {
    pub mse: [f64; 3],
    pub rel_mse: [f64; 3],
    pub mae: [f64; 3],
    pub max_abs_error: [f64; 3],
    pub mean_a: [f64; 3],
    pub mean_b: [f64; 3],
}

impl Diff {
    /// The average of the three channels of a per-channel metric.
    pub fn avg(v: &[f64; 3]) -> f64 {
        (v[0] + v[1] + v[2]) / 3.0
    }
}

/// Compares `a` with the reference `b` (same size).
pub fn diff(a: &[Color], b: &[Color]) -> Diff {
    assert_eq!(a.len(), b.len());
    let n = a.len().max(1) as f64;
    let mut d = Diff::default();
    for (x, r) in a.iter().zip(b) {
        for c in 0..3 {
            let (x, r) = (x[c] as f64, r[c] as f64);
            let e = x - r;
            d.mse[c] += e * e / n;
            d.rel_mse[c] += e * e * rel_weight(r) / n;
            d.mae[c] += e.abs() / n;
            d.max_abs_error[c] = d.max_abs_error[c].max(e.abs());
            d.mean_a[c] += x / n;
            d.mean_b[c] += r / n;
        }
    }
    d
}

/// Relative squared error of one image against the reference, averaged over channels, per
/// pixel (for false-colour maps).
pub fn rel_error_map(x: &[Color], r: &[Color]) -> Vec<f64> {
    x.iter()
        .zip(r)
        .map(|(x, r)| {
            (0..3)
                .map(|c| {
                    let e = (x[c] - r[c]) as f64;
                    e * e * rel_weight(r[c] as f64)
                })
                .sum::<f64>()
                / 3.0
        })
        .collect()
}

/// Relative MSE of one image against the reference: mean of (x − r)² / (r² + ε).
pub fn rel_mse(x: &[Color], r: &[Color]) -> f64 {
    let m = rel_error_map(x, r);
    m.iter().sum::<f64>() / m.len().max(1) as f64
}

/// One run's image: the per-pixel mean and the variance of that mean (from the film's
/// per-sample variance divided by the sample count).
pub struct RunImage<'a> {
    pub mean: &'a [Color],
    pub var_of_mean: &'a [Color],
}

/// What K independent runs of one strategy say about its error.
///
/// With x_k the K run images, x̄ their mean, s² their unbiased sample variance (per entry),
/// r the reference with variance v_r of its own mean, and w = 1/(r² + ε):
///
/// - `mse` = mean over runs and entries of (x_k − r)², `rel_mse` the same weighted by w;
/// - `rel_variance` = mean of w·s² (K ≥ 2), or of w·(the film's variance of the mean) when
///   K = 1: the relative variance of one run;
/// - `rel_bias2` = mean of w·[(x̄ − r)² − s²/K − v_r], which is unbiased for the relative
///   squared bias since E(x̄ − r)² = bias² + Var(x)/K + v_r; it may come out slightly negative
///   for an unbiased strategy. Its `rel_bias2_se` is the standard error of that mean, from the
///   spread of the per-pixel terms (channel-averaged, since a pixel's channels are correlated)
///   treated as independent: exactly right when the strategy is unbiased, for then every term
///   has mean 0 and pixels have independent samples;
/// - so `rel_mse` ≈ `rel_bias2` + `rel_variance` + `reference_rel_variance`;
/// - `bias` = mean of (x̄ − r) per channel, the signed bias of the image mean, and `bias_se`
///   its standard error from the runs' spread (the one run's per-pixel variance when K = 1)
///   and the reference's variance of the mean (entries are independent, so the variance of a
///   mean of P entries is the sum of their variances / P²).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct RunsMetrics {
    pub runs: usize,
    pub mse: f64,
    pub rel_mse: f64,
    pub rel_variance: f64,
    pub rel_bias2: f64,
    pub rel_bias2_se: f64,
    pub reference_rel_variance: f64,
    pub bias: [f64; 3],
    pub bias_se: [f64; 3],
    /// Mean of the runs' mean images, per channel.
    pub mean: [f64; 3],
}

pub fn runs_metrics(runs: &[RunImage], reference: &[Color], reference_var: Option<&[Color]>) -> RunsMetrics {
    let k = runs.len();
    assert!(k > 0, "at least one run");
    let n = reference.len();
    for r in runs {
        assert_eq!(r.mean.len(), n);
        assert_eq!(r.var_of_mean.len(), n);
    }
    let kf = k as f64;
    let entries = (3 * n).max(1) as f64;
    let mut m = RunsMetrics { runs: k, ..Default::default() };
    // Per-entry bias² terms, for the standard error of their mean.
    let (mut t_sum, mut t_sq) = (0.0f64, 0.0f64);
    let mut var_mean_sum = [0.0f64; 3];
    for p in 0..n {
        // The channels of one pixel are correlated (grey scenes: identical), so the standard
        // error of bias² is taken over pixels, of the pixel's channel-mean term.
        let mut t_pixel = 0.0;
        for c in 0..3 {
            let r = reference[p][c] as f64;
            let vr = reference_var.map_or(0.0, |v| v[p][c] as f64);
            let w = rel_weight(r);
            let mut xbar = 0.0;
            for run in runs {
                let x = run.mean[p][c] as f64;
                let e = x - r;
                m.mse += e * e;
                m.rel_mse += w * e * e;
                xbar += x / kf;
            }
            let s2 = if k >= 2 {
                runs.iter().map(|run| (run.mean[p][c] as f64 - xbar).powi(2)).sum::<f64>() / (kf - 1.0)
            } else {
                runs[0].var_of_mean[p][c] as f64
            };
            let term = w * ((xbar - r).powi(2) - s2 / kf - vr);
            t_pixel += term / 3.0;
            m.rel_variance += w * s2;
            m.reference_rel_variance += w * vr;
            m.bias[c] += xbar - r;
            m.mean[c] += xbar;
            // The variance of x̄: from the runs' spread when there are several (right for any
            // sampler, Sobol's included), else from the run's own per-pixel variance.
            let of_xbar = if k >= 2 { s2 / kf } else { runs[0].var_of_mean[p][c] as f64 };
            var_mean_sum[c] += of_xbar + vr;
        }
        t_sum += t_pixel;
        t_sq += t_pixel * t_pixel;
    }
    m.mse /= kf * entries;
    m.rel_mse /= kf * entries;
    m.rel_variance /= entries;
    m.reference_rel_variance /= entries;
    let np = n.max(1) as f64;
    m.rel_bias2 = t_sum / np;
    let t_var = (t_sq / np - m.rel_bias2 * m.rel_bias2).max(0.0) * np / (np - 1.0).max(1.0);
    m.rel_bias2_se = (t_var / np).sqrt();
    for (c, v) in var_mean_sum.iter().enumerate() {
        m.bias[c] /= np;
        m.mean[c] /= np;
        m.bias_se[c] = v.sqrt() / np;
    }
    m
}

/// The strategy's own relative error: what its relMSE would be against the exact image,
/// variance plus squared bias, the reference's noise taken out (relMSE ≈ rel_bias2 +
/// rel_variance + reference_rel_variance, and a bias² estimate below 0 counts as 0). Where
/// the reference is noisy next to the strategies' own error, relMSE pulls every
/// strategy's efficiency towards the same value; this does not.
pub fn own_rel_error(m: &RunsMetrics) -> f64 {
    m.rel_variance + m.rel_bias2.max(0.0)
}

/// Efficiency 1 / (relMSE × seconds): how much error a second of rendering buys off.
pub fn efficiency(rel_mse: f64, seconds: f64) -> f64 {
    let d = rel_mse * seconds;
    if d > 0.0 && d.is_finite() {
        1.0 / d
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn img(v: &[[f32; 3]]) -> Vec<Color> {
        v.iter().map(|c| Color::new(c[0], c[1], c[2])).collect()
    }

    #[test]
    fn diff_on_a_known_pair() {
        let b = img(&[[1.0, 0.0, 2.0], [0.5, 0.5, 0.5]]);
        let a = img(&[[1.5, 0.1, 2.0], [0.5, 0.0, 1.5]]);
        let d = diff(&a, &b);
        // Channel R: errors 0.5, 0 → MSE 0.125, MAE 0.25, max 0.5, relMSE (0.25/1.01)/2.
        assert!((d.mse[0] - 0.125).abs() < 1e-12);
        assert!((d.mae[0] - 0.25).abs() < 1e-12);
        assert!((d.max_abs_error[0] - 0.5).abs() < 1e-12);
        assert!((d.rel_mse[0] - 0.25 / 1.01 / 2.0).abs() < 1e-9);
        // Channel G: errors 0.1 (r = 0), −0.5 (r = 0.5).
        let g = (0.01 / 0.01 + 0.25 / 0.26) / 2.0;
        assert!((d.rel_mse[1] - g).abs() < 1e-6, "{} vs {g}", d.rel_mse[1]);
        assert!((d.mae[1] - 0.3).abs() < 1e-7);
        // Channel B: errors 0, 1.0.
        assert!((d.mse[2] - 0.5).abs() < 1e-12);
        assert!((d.mean_a[2] - 1.75).abs() < 1e-12 && (d.mean_b[2] - 1.25).abs() < 1e-12);
        // An image against itself has no error.
        let z = diff(&b, &b);
        assert!(z.mse.iter().chain(&z.rel_mse).chain(&z.mae).all(|&v| v == 0.0));
    }

    /// Synthetic runs with a known bias and spread: run k = r + β + σ·e_k with e = (+1, −1,
    /// +1, −1), so x̄ = r + β exactly, s² = σ²·K/(K−1), and every metric has a closed form.
    #[test]
    fn runs_metrics_on_synthetic_runs_with_known_bias_and_variance() {
        let refs = [0.2f32, 1.0, 3.0, 0.0];
        let r: Vec<Color> = refs.iter().map(|&v| Color::splat(v)).collect();
        let (beta, sigma) = (0.1f64, 0.05f64);
        let k = 4;
        let means: Vec<Vec<Color>> = (0..k)
            .map(|i| {
                let e = if i % 2 == 0 { 1.0 } else { -1.0 };
                r.iter().map(|c| Color::splat((c.x as f64 + beta + sigma * e) as f32)).collect()
            })
            .collect();
        let var = vec![Color::splat(0.0); r.len()];
        let runs: Vec<RunImage> = means.iter().map(|m| RunImage { mean: m, var_of_mean: &var }).collect();
        let m = runs_metrics(&runs, &r, None);
        let kf = k as f64;
        let s2 = sigma * sigma * kf / (kf - 1.0);
        let w: Vec<f64> = refs.iter().map(|&v| 1.0 / ((v as f64).powi(2) + REL_EPS)).collect();
        let wbar = w.iter().sum::<f64>() / w.len() as f64;
        // Every run's error is β ± σ: mean squared error β² + σ².
        let tol = 1e-5; // f32 storage of the synthetic images
        assert!((m.mse - (beta * beta + sigma * sigma)).abs() < tol, "mse {}", m.mse);
        assert!((m.rel_mse - wbar * (beta * beta + sigma * sigma)).abs() < tol * wbar, "rel_mse {}", m.rel_mse);
        assert!((m.rel_variance - wbar * s2).abs() < tol * wbar, "rel_variance {}", m.rel_variance);
        let b2 = wbar * (beta * beta - s2 / kf);
        assert!((m.rel_bias2 - b2).abs() < tol * wbar, "rel_bias2 {} vs {b2}", m.rel_bias2);
        for c in 0..3 {
            assert!((m.bias[c] - beta).abs() < 1e-6, "bias {:?}", m.bias);
            // From the runs' spread: each of the n pixels has variance of x̄ = s²/K.
            let n = refs.len() as f64;
            let se = (n * s2 / kf).sqrt() / n;
            assert!((m.bias_se[c] - se).abs() < 1e-6 * se, "bias_se {:?} vs {se}", m.bias_se);
        }
        // relMSE = bias² + variance exactly (no reference noise here).
        assert!((m.rel_mse - (m.rel_bias2 + m.rel_variance)).abs() < 1e-9 * wbar);
    }

    #[test]
    fn bias_se_and_reference_noise() {
        // One run; its film says each pixel mean has variance 0.04; the reference's own
        // variance is 0.01. Bias SE of a mean of P = 2 pixels: sqrt(2·(0.04 + 0.01)) / 2.
        let r = vec![Color::splat(1.0); 2];
        let x = vec![Color::splat(1.0); 2];
        let v = vec![Color::splat(0.04); 2];
        let vr = vec![Color::splat(0.01); 2];
        let m = runs_metrics(&[RunImage { mean: &x, var_of_mean: &v }], &r, Some(&vr));
        let want = (2.0f64 * 0.05).sqrt() / 2.0;
        assert!((m.bias_se[0] - want).abs() < 1e-7, "{} vs {want}", m.bias_se[0]);
        // x = r exactly: bias² estimate = w·(0 − 0.04 − 0.01), the variances taken out.
        let w = 1.0 / 1.01;
        assert!((m.rel_bias2 + w * 0.05).abs() < 1e-7, "{}", m.rel_bias2);
        assert!((m.reference_rel_variance - w * 0.01).abs() < 1e-9);
        assert!((m.rel_variance - w * 0.04).abs() < 1e-8);
        assert_eq!(m.rel_bias2_se, 0.0);
    }

    #[test]
    fn the_own_error_takes_the_reference_noise_out() {
        // Two unbiased runs x = t ± 0.1 around the truth t = 1 on 512 pixels, against a
        // reference that is off by ±0.2 (variance 0.04, said by its variance image): relMSE
        // is about w·(σ² + 0.04), the own error w·σ² (σ² = 0.01, w = 1/1.01), within the
        // sampling error of 1536 entries (a few %).
        let n = 512;
        let truth = vec![Color::splat(1.0); n];
        let sign = |i: usize, k: u32| if (i.wrapping_mul(2654435761) >> k) & 1 == 0 { 1.0 } else { -1.0 };
        let r: Vec<Color> = (0..n).map(|i| truth[i] + Color::splat(0.2 * sign(i, 7))).collect();
        let a: Vec<Color> = (0..n).map(|i| truth[i] + Color::splat(0.1 * sign(i, 3))).collect();
        let b: Vec<Color> = (0..n).map(|i| truth[i] + Color::splat(0.1 * sign(i, 5))).collect();
        let zero = vec![Color::ZERO; n];
        let vr = vec![Color::splat(0.04); n];
        let runs = [RunImage { mean: &a, var_of_mean: &zero }, RunImage { mean: &b, var_of_mean: &zero }];
        let m = runs_metrics(&runs, &r, Some(&vr));
        let wbar = m.reference_rel_variance / 0.04;
        assert!((m.rel_mse / wbar - 0.05).abs() < 0.005, "relMSE {}", m.rel_mse / wbar);
        assert!((own_rel_error(&m) / wbar - 0.01).abs() < 0.002, "own {}", own_rel_error(&m) / wbar);
    }

    #[test]
    fn efficiency_is_inverse_of_error_times_time() {
        assert!((efficiency(0.01, 2.0) - 50.0).abs() < 1e-12);
        assert_eq!(efficiency(0.0, 1.0), 0.0);
    }
}
