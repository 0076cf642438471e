//! The study's `index.html`: one self-contained page (images as PNG data URIs, plots as inline
//! SVG drawn by plotters, no external files, no network), with a table of every metric.

use super::metrics::Diff;
use super::{StrategyResult, StudyResult};
use crate::image::{encode_png, to_srgb8};
use crate::math::Color;
use anyhow::{anyhow, Result};
use plotters::prelude::*;
use plotters::style::Color as _;
use std::fmt::Write as _;

/// Standard base64 (RFC 4648) for data URIs.
pub fn base64(data: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(data.len().div_ceil(3) * 4);
    for ch in data.chunks(3) {
        let b = [ch[0], *ch.get(1).unwrap_or(&0), *ch.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for i in 0..4 {
            if i <= ch.len() {
                s.push(T[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// Viridis, sampled at 9 stops (from matplotlib's published table), interpolated linearly.
const VIRIDIS: [[f32; 3]; 9] = [
    [0.267, 0.005, 0.329],
    [0.283, 0.141, 0.458],
    [0.254, 0.265, 0.530],
    [0.207, 0.372, 0.553],
    [0.164, 0.471, 0.558],
    [0.128, 0.567, 0.551],
    [0.135, 0.659, 0.518],
    [0.267, 0.749, 0.441],
    [0.993, 0.906, 0.144],
];

pub fn viridis(t: f64) -> [u8; 3] {
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 } as f32 * 8.0;
    let i = (t.floor() as usize).min(7);
    let f = t - i as f32;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    let mut o = [0u8; 3];
    for c in 0..3 {
        o[c] = ((a[c] + (b[c] - a[c]) * f) * 255.0 + 0.5) as u8;
    }
    o
}

/// A false-colour map of non-negative values on a log scale from `lo` to `hi` (values ≤ lo,
/// zero included, are the darkest colour).
pub fn falsecolor(values: &[f64], lo: f64, hi: f64) -> Vec<u8> {
    let (l0, l1) = (lo.log10(), hi.log10().max(lo.log10() + 1e-9));
    values
        .iter()
        .flat_map(|&v| {
            let t = if v > lo { (v.log10() - l0) / (l1 - l0) } else { 0.0 };
            viridis(t)
        })
        .collect()
}

/// A log range [lo, hi] covering the 1st to 99th percentile of the positive values.
pub fn log_range<'a>(maps: impl IntoIterator<Item = &'a [f64]>) -> (f64, f64) {
    let mut v: Vec<f64> = maps.into_iter().flatten().copied().filter(|x| *x > 0.0 && x.is_finite()).collect();
    if v.is_empty() {
        return (1e-6, 1.0);
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| v[((v.len() - 1) as f64 * p) as usize];
    let (lo, hi) = (q(0.01), q(0.99));
    if hi > lo * 1.0001 {
        (lo, hi)
    } else {
        (lo / 10.0, lo * 10.0)
    }
}

fn png_uri(w: u32, h: u32, rgb: &[u8]) -> Result<String> {
    Ok(format!("data:image/png;base64,{}", base64(&encode_png(w, h, rgb)?)))
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Exposure (stops) that maps the reference's mean luminance to 0.18.
pub fn auto_exposure(reference: &[Color]) -> f32 {
    let n = reference.len().max(1) as f64;
    let mean: f64 = reference.iter().map(|c| (0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z) as f64).sum::<f64>() / n;
    if mean > 0.0 && mean.is_finite() {
        (0.18 / mean).log2().clamp(-20.0, 20.0) as f32
    } else {
        0.0
    }
}

pub const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

fn css(c: RGBColor) -> String {
    format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2)
}

/// One line of a convergence plot.
pub struct Series<'a> {
    pub name: &'a str,
    pub points: Vec<(f64, f64)>,
    /// A dashed horizontal line (the strategy's bias²), when the strategy is biased.
    pub level: Option<f64>,
}

/// A log-log plot of relMSE (y) against `xlabel` (x) as an SVG string. `floor` draws a dotted
/// grey line (the reference's own noise).
pub fn loglog_svg(title: &str, xlabel: &str, series: &[Series], floor: Option<f64>) -> Result<String> {
    let pos = |v: f64| v > 0.0 && v.is_finite();
    let xs: Vec<f64> = series.iter().flat_map(|s| s.points.iter().map(|p| p.0)).filter(|&v| pos(v)).collect();
    let ys: Vec<f64> = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1).chain(s.level))
        .chain(floor)
        .filter(|&v| pos(v))
        .collect();
    if xs.is_empty() || ys.is_empty() {
        return Ok(format!("<p>{}: nothing to plot</p>", esc(title)));
    }
    let (x0, x1) = (xs.iter().cloned().fold(f64::MAX, f64::min), xs.iter().cloned().fold(0.0, f64::max));
    let (y0, y1) = (ys.iter().cloned().fold(f64::MAX, f64::min), ys.iter().cloned().fold(0.0, f64::max));
    let (x0, x1) = (x0 / 1.3, x1 * 1.3);
    let (y0, y1) = (y0 / 2.0, y1 * 2.0);
    let mut svg = String::new();
    let e = |e: &dyn std::fmt::Debug| anyhow!("plot '{title}': {e:?}");
    {
        let root = SVGBackend::with_string(&mut svg, (600, 420)).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(42)
            .y_label_area_size(70)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .x_desc(xlabel)
            .y_desc("relMSE")
            .x_label_formatter(&|v| if *v >= 1.0 { format!("{v:.0}") } else { format!("{v:.3}") })
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()
            .map_err(|x| e(&x))?;
        if let Some(f) = floor.filter(|&f| pos(f)) {
            chart
                .draw_series(DashedLineSeries::new(vec![(x0, f), (x1, f)], 2, 4, RGBColor(120, 120, 120).into()))
                .map_err(|x| e(&x))?
                .label("reference noise")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RGBColor(120, 120, 120)));
        }
        for (i, s) in series.iter().enumerate() {
            let col = PALETTE[i % PALETTE.len()];
            let pts: Vec<(f64, f64)> = s.points.iter().copied().filter(|p| pos(p.0) && pos(p.1)).collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
                .map_err(|x| e(&x))?
                .label(s.name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2)));
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, col.filled()))).map_err(|x| e(&x))?;
            if let Some(b) = s.level.filter(|&b| pos(b)) {
                chart
                    .draw_series(DashedLineSeries::new(vec![(x0, b), (x1, b)], 8, 5, col.stroke_width(1)))
                    .map_err(|x| e(&x))?;
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::LowerLeft)
            .draw()
            .map_err(|x| e(&x))?;
        root.present().map_err(|x| e(&x))?;
    }
    Ok(svg)
}

fn colorbar(lo: f64, hi: f64, what: &str) -> String {
    let stops: String = (0..=8)
        .map(|i| {
            let c = viridis(i as f64 / 8.0);
            format!("<stop offset=\"{}%\" stop-color=\"rgb({},{},{})\"/>", i * 100 / 8, c[0], c[1], c[2])
        })
        .collect();
    format!(
        "<div class=\"bar\"><span>{lo:.1e}</span><svg width=\"240\" height=\"14\"><defs><linearGradient \
         id=\"g{id}\">{stops}</linearGradient></defs><rect width=\"240\" height=\"14\" fill=\"url(#g{id})\"/></svg>\
         <span>{hi:.1e}</span> <em>{what}, log scale</em></div>",
        id = what.len()
    )
}

fn fmt_e(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else {
        format!("{v:.3e}")
    }
}

/// Four significant digits, plainly for moderate numbers.
fn sig4(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.abs().log10().floor() as i32;
    if (-3..6).contains(&mag) {
        format!("{:.*}", (3 - mag).max(0) as usize, v)
    } else {
        format!("{v:.3e}")
    }
}

fn row(s: &StrategyResult, i: usize) -> String {
    let m = &s.metrics;
    let col = css(PALETTE[i % PALETTE.len()]);
    format!(
        "<tr{cls}><td><span class=\"sw\" style=\"background:{col}\"></span>{name}{star}</td><td>{spp:.0}</td>\
         <td>{secs:.3}</td><td>{sps:.3}</td><td>{rps:.3}</td><td>{len:.2}</td><td>{mse}</td><td>{rel} ± {relse}</td>\
         <td>{b2} ± {b2se}</td><td>{var}</td><td>{bias}</td><td>{eff} ± {effse}</td><td>{reff:.2}×</td>\
         <td>{roff:.2}×</td></tr>",
        cls = if s.best { " class=\"best\"" } else { "" },
        name = esc(&s.name),
        star = if s.best { " ★" } else { "" },
        spp = s.spp,
        secs = s.seconds,
        sps = s.samples_per_second / 1e6,
        rps = s.rays_per_second / 1e6,
        len = s.mean_path_length,
        mse = fmt_e(m.mse),
        rel = fmt_e(m.rel_mse),
        relse = fmt_e(s.rel_mse_se),
        b2 = fmt_e(m.rel_bias2),
        b2se = fmt_e(m.rel_bias2_se),
        var = fmt_e(m.rel_variance),
        bias = format_args!("{:+.2e} ± {:.1e}", Diff::avg(&m.bias), Diff::avg(&m.bias_se)),
        eff = sig4(s.efficiency),
        effse = sig4(s.efficiency_se),
        reff = s.relative_efficiency,
        roff = s.relative_own_efficiency,
    )
}

/// Per-pixel maps of one strategy, for the page.
pub struct Maps {
    /// Mean over runs of the per-pixel relative squared error.
    pub error: Vec<f64>,
    /// Per-pixel relative variance of one run's pixel mean.
    pub variance: Vec<f64>,
    /// Learned strategies: the mean factor at the ray leaving the first hit, and the path
    /// tree's size (rays after decisions per camera sample), per pixel, mean over runs.
    pub splitting: Option<Vec<f64>>,
    pub tree: Option<Vec<f64>>,
}

/// The two convergence plots (relMSE against seconds, against spp) as SVG.
pub fn plots(study: &StudyResult) -> Result<(String, String)> {
    let curve = |by_time: bool| -> Vec<Series> {
        study
            .strategies
            .iter()
            .map(|s| Series {
                name: &s.name,
                points: s.curve.iter().map(|p| (if by_time { p.seconds } else { p.spp }, p.rel_mse)).collect(),
                level: (s.metrics.rel_bias2 > 3.0 * s.metrics.rel_bias2_se && s.metrics.rel_bias2 > 0.0)
                    .then_some(s.metrics.rel_bias2),
            })
            .collect()
    };
    let floor = (study.reference_rel_variance > 0.0).then_some(study.reference_rel_variance);
    let plot_t = loglog_svg("relMSE against render time", "seconds", &curve(true), floor)?;
    let plot_s = loglog_svg("relMSE against samples per pixel", "samples per pixel", &curve(false), floor)?;
    Ok((plot_t, plot_s))
}

/// Builds the page.
pub fn html(study: &StudyResult, reference: &[Color], images: &[Vec<Color>], maps: &[Maps]) -> Result<String> {
    let (w, h) = (study.width, study.height);
    let exposure = auto_exposure(reference);
    let (elo, ehi) = log_range(maps.iter().map(|m| m.error.as_slice()));
    let (vlo, vhi) = log_range(maps.iter().map(|m| m.variance.as_slice()));
    let (plot_t, plot_s) = plots(study)?;

    let mut o = String::new();
    let title = format!("roulette study: {}", study.scene);
    write!(
        o,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{t}</title><style>\n\
         body{{font-family:system-ui,sans-serif;margin:1.5em;color:#222;max-width:1400px}}\
         table{{border-collapse:collapse;font-size:13px}}td,th{{border:1px solid #ccc;padding:3px 7px;text-align:right}}\
         td:first-child,th:first-child{{text-align:left}}tr.best{{background:#fff4c2;font-weight:600}}\
         .sw{{display:inline-block;width:10px;height:10px;margin-right:6px}}\
         .grid{{display:flex;flex-wrap:wrap;gap:14px}}figure{{margin:0}}figcaption{{font-size:12px;max-width:{dw}px}}\
         img.px{{image-rendering:pixelated;width:{dw}px}}.bar{{font-size:12px;display:flex;gap:6px;align-items:center;margin:4px 0}}\
         .plots{{display:flex;flex-wrap:wrap;gap:10px}}code{{background:#f3f3f3;padding:1px 3px}}\n\
         </style></head><body>\n<h1>{t}</h1>\n",
        t = esc(&title),
        dw = w * 256u32.div_ceil(w).max(1),
    )?;
    writeln!(
        o,
        "<p>{w}×{h} pixels; {mode}; {runs} independent run(s) per strategy (seeds {s0}…); reference: {r}. \
         Command: <code>{cmd}</code></p>",
        mode = esc(&study.mode),
        runs = study.runs,
        s0 = study.seed,
        r = esc(&study.reference),
        cmd = esc(&study.command),
    )?;
    o.push_str(
        "<p>relMSE = mean of (x − r)² / (r² + 0.01) over pixels and channels; bias² and variance are its \
         parts (relative, so relMSE ≈ bias² + variance + the reference's own noise); bias is the signed error \
         of the image mean; efficiency = 1 / (relMSE × seconds per run). ★ marks the most efficient strategy. \
         The last column compares 1 / ((variance + bias²) × seconds): the error with the reference's own noise \
         taken out, which a noisy reference does not pull towards one value for every strategy. \
         A dashed line in the plots is a biased strategy's bias²: its error cannot fall below it.</p>\n",
    );
    o.push_str(
        "<table><tr><th>strategy</th><th>spp</th><th>seconds</th><th>M samples/s</th><th>M rays/s</th>\
         <th>mean path length</th><th>MSE</th><th>relMSE ± SE</th><th>bias² ± SE</th><th>variance</th>\
         <th>bias of mean ± SE</th><th>efficiency ± SE</th><th>vs best</th><th>vs best, own error</th></tr>\n",
    );
    for (i, s) in study.strategies.iter().enumerate() {
        o.push_str(&row(s, i));
        o.push('\n');
    }
    o.push_str("</table>\n");
    for n in &study.notes {
        writeln!(o, "<p><strong>Note:</strong> {}</p>", esc(n))?;
    }
    write!(o, "<h2>Convergence</h2>\n<div class=\"plots\">{plot_t}{plot_s}</div>\n")?;
    // A figure; `i` is the strategy whose colour swatch starts the caption.
    let fig = |uri: String, cap: &str, i: Option<usize>| {
        let sw = i.map_or(String::new(), |i| {
            format!("<span class=\"sw\" style=\"background:{}\"></span>", css(PALETTE[i % PALETTE.len()]))
        });
        format!(
            "<figure><img class=\"px\" alt=\"{c}\" src=\"{uri}\"><figcaption>{sw}{c}</figcaption></figure>\n",
            c = esc(cap)
        )
    };
    writeln!(
        o,
        "<h2>Images</h2>\n<p>The reference and each strategy's first run, side by side; exposure \
         {exposure:+.2} stops for every image (the reference's mean at 0.18).</p>"
    )?;
    o.push_str("<div class=\"grid\">\n");
    o.push_str(&fig(png_uri(w, h, &to_srgb8(reference, exposure))?, "reference", None));
    for (i, s) in study.strategies.iter().enumerate() {
        o.push_str(&fig(png_uri(w, h, &to_srgb8(&images[i], exposure))?, &s.name, Some(i)));
    }
    o.push_str(
        "</div>\n<h2>Error</h2>\n<p>Relative squared error (x − r)²/(r² + 0.01) per pixel, mean over \
                runs and channels, one colour scale for all.</p>\n",
    );
    o.push_str(&colorbar(elo, ehi, "relative squared error"));
    o.push_str("<div class=\"grid\">\n");
    for (i, s) in study.strategies.iter().enumerate() {
        let uri = png_uri(w, h, &falsecolor(&maps[i].error, elo, ehi))?;
        o.push_str(&fig(uri, &format!("{}: relMSE {}", s.name, fmt_e(s.metrics.rel_mse)), Some(i)));
    }
    o.push_str(
        "</div>\n<h2>Variance</h2>\n<p>Relative variance of a run's pixel mean (across runs; within \
                the run when there is one), one colour scale for all.</p>\n",
    );
    o.push_str(&colorbar(vlo, vhi, "relative variance"));
    o.push_str("<div class=\"grid\">\n");
    for (i, s) in study.strategies.iter().enumerate() {
        let uri = png_uri(w, h, &falsecolor(&maps[i].variance, vlo, vhi))?;
        o.push_str(&fig(uri, &format!("{}: variance {}", s.name, fmt_e(s.metrics.rel_variance)), Some(i)));
    }
    o.push_str("</div>\n");
    learned_section(&mut o, study, maps, &fig)?;
    // Lets a headless browser (tests/report_browser.rs) confirm that every image decoded.
    o.push_str(
        "<script>window.addEventListener('error',function(e){document.body.setAttribute('data-errors',\
         (document.body.getAttribute('data-errors')||'')+' '+(e.message||'resource failed'));},true);\
         window.addEventListener('load',function(){var i=document.images,n=0;\
         for(var k=0;k<i.length;k++){if(i[k].complete&&i[k].naturalWidth>0)n++;}\
         document.body.setAttribute('data-images-loaded',n+'/'+i.length);});</script>\n",
    );
    o.push_str("</body></html>\n");
    Ok(o)
}

/// For learned strategies: the iterations of the first run, and false-colour maps of the
/// splitting factor at the first bounce and of the path tree's size.
fn learned_section(
    o: &mut String,
    study: &StudyResult,
    maps: &[Maps],
    fig: &dyn Fn(String, &str, Option<usize>) -> String,
) -> Result<()> {
    let learned: Vec<usize> = (0..study.strategies.len()).filter(|&i| study.strategies[i].learned.is_some()).collect();
    if learned.is_empty() {
        return Ok(());
    }
    let (w, h) = (study.width, study.height);
    o.push_str(
        "<h2>Learned strategies</h2>\n<p>Each learned run renders in iterations with a frozen policy, trained \
         between them; every sample counts toward the image, and the training time is part of the render time. \
         V: relative squared error per sample (the 0.1% worst pixels left out); F = √(C/V), C rays per sample; \
         mean factor: over the decisions after the first hit (killed paths included); paths per sample: the \
         path tree's branches; relMSE: of the image after the iteration. First run shown.</p>\n",
    );
    for &i in &learned {
        let s = &study.strategies[i];
        let l = s.learned.as_ref().expect("learned");
        writeln!(
            o,
            "<h3>{}</h3>\n<p>cache {} cells ({:.2} MiB); training, statistics and cache builds {:.3} s of {:.3} s; \
             mean factor at the first bounce {:.3}, path tree {:.2} rays per sample</p>",
            esc(&s.name),
            l.cache_cells,
            l.cache_bytes as f64 / (1 << 20) as f64,
            l.training_seconds,
            s.seconds,
            l.mean_splitting,
            l.mean_tree
        )?;
        o.push_str(
            "<table><tr><th>iteration</th><th>policy</th><th>spp</th><th>seconds</th><th>V</th><th>F</th>\
             <th>mean factor</th><th>paths / sample</th><th>rays / sample</th><th>relMSE after</th></tr>\n",
        );
        for (k, (it, e)) in l.iterations.iter().zip(&l.rel_mse).enumerate() {
            writeln!(
                o,
                "<tr><td>{k}</td><td>{}</td><td>{}</td><td>{:.3}</td><td>{}</td><td>{:.3}</td><td>{:.3}</td>\
                 <td>{:.2}</td><td>{:.2}</td><td>{}</td></tr>",
                if it.learned { "learned" } else { "classic" },
                it.spp,
                it.seconds + it.bookkeeping_seconds,
                fmt_e(it.rel_variance),
                it.image_factor,
                it.mean_factor,
                it.paths_per_sample,
                it.rays_per_sample,
                fmt_e(*e)
            )?;
        }
        o.push_str("</table>\n");
    }
    let split: Vec<&[f64]> = learned.iter().filter_map(|&i| maps[i].splitting.as_deref()).collect();
    let tree: Vec<&[f64]> = learned.iter().filter_map(|&i| maps[i].tree.as_deref()).collect();
    let (slo, shi) = log_range(split.iter().copied());
    let (tlo, thi) = log_range(tree.iter().copied());
    o.push_str(&colorbar(slo, shi, "mean factor q at the first bounce"));
    o.push_str("<div class=\"grid\">\n");
    for &i in &learned {
        if let Some(m) = &maps[i].splitting {
            let cap = format!("{}: factor at the first bounce", study.strategies[i].name);
            o.push_str(&fig(png_uri(w, h, &falsecolor(m, slo, shi))?, &cap, Some(i)));
        }
    }
    o.push_str("</div>\n");
    o.push_str(&colorbar(tlo, thi, "path tree: rays after decisions per sample"));
    o.push_str("<div class=\"grid\">\n");
    for &i in &learned {
        if let Some(m) = &maps[i].tree {
            let cap = format!("{}: path tree size", study.strategies[i].name);
            o.push_str(&fig(png_uri(w, h, &falsecolor(m, tlo, thi))?, &cap, Some(i)));
        }
    }
    o.push_str("</div>\n");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_rfc4648_vectors() {
        for (i, o) in
            [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foob", "Zm9vYg=="), ("foobar", "Zm9vYmFy")]
        {
            assert_eq!(base64(i.as_bytes()), o);
        }
    }

    #[test]
    fn falsecolor_ends_and_log_range() {
        let px = falsecolor(&[0.0, 1e-3, 1e-1, 10.0], 1e-3, 1e-1);
        assert_eq!(&px[0..3], &viridis(0.0));
        assert_eq!(&px[3..6], &viridis(0.0));
        assert_eq!(&px[6..9], &viridis(1.0));
        assert_eq!(&px[9..12], &viridis(1.0));
        let v: Vec<f64> = (1..=100).map(|i| i as f64).collect();
        let (lo, hi) = log_range([v.as_slice()]);
        assert_eq!((lo, hi), (1.0, 99.0));
    }
}
