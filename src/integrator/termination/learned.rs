//! Learned roulette and splitting: EARS (Rath et al. 2022, efficiency-aware roulette and
//! splitting) and ADRRS (Vorba & Křivánek 2016, adjoint-driven weight windows), as policies
//! of the termination seam. The driver that trains them between iterations is
//! [`crate::render::learned`]; the cache is [`super::cache`].
//!
//! A decision is taken before a ray leaves a vertex x along ω with throughput T (the camera
//! weight, every BSDF weight and every earlier 1/q). With the pixel's estimate Ĩ and
//! T_rel = T / (Ĩ + ε), and the cache's moments of the radiance a continuation brings back
//! along (x, ω) (E\[L²\], Var\[L\], and its cost c in rays):
//!
//! - **EARS**: q_R = √(mean_c T_rel,c² E\[L_c²\] / c) · F and q_S = √(mean_c T_rel,c² Var\[L_c\] / c) · F,
//!   with F = √(C_img / V_img) from the last iteration's image (relative error per sample
//!   V_img, rays per sample C_img). q = q_R if q_R ≤ 1 (roulette), q_S if q_S ≥ 1
//!   (splitting), else 1; clamped to [min, max] = [0.05, 20]. This minimises
//!   V·C with V = A + T²M/q and C = B + q·c for the one vertex (M = E\[L²\] for roulette,
//!   Var\[L\] for splitting), applied as a fixed-point iteration.
//! - **ADRRS**: the predicted contribution r = mean_c T_rel,c · E\[L_c\] against the weight
//!   window [δ⁻, δ⁺] = [2/(1+s), 2s/(1+s)], s = 5: q = r/δ⁻ below it, r/δ⁺ above it, 1 inside.
//!
//! The camera ray's decision (its copies share its first hit, then each does its own light
//! sampling and bounce: the paper's splitting at the primary hit) uses the moments of the
//! camera rays of the pixel's 8×8 block, relative to each pixel's estimate. As in the paper,
//! q = 1 where the vertex left has no smooth lobe, ADRRS starts after the first hit, and the
//! first `pretrain` iterations use the scene's classic rule (statistics are still gathered);
//! only the iterations that start before 40% of the budget is spent record and train
//! (`train=P%`; `train=N`: the first N; `train=100%`: all, the paper's), the rest render with
//! the state they left.
//! Splitting stops where the expected branch count of the path tree (the product of the
//! factors so far) would pass `breadth` (a cap the paper does not have; any q > 0 stays
//! unbiased). Every factor is > 0, so every mode is unbiased.
//!
//! Copies made by a split share what was decided before them (the ray's hit), so splitting
//! reduces only the spread between copies, E\[Var\[L | hit\]\], not the bin's whole variance
//! (which holds the spread between the points the bin's rays reach). The cache also gathers
//! that spread from the decisions that split; `var=copies` has EARS's q_S read it for the
//! cells' bins where it is known (the camera decision keeps its block's variance), `var=bin`
//! (the default, the paper's) the variance.
//!
//! `at=hit` decides as the paper does: at the vertex a ray reached, after its emission and
//! before its light sample and bounce, keyed by that vertex and the arrival direction (rays
//! then get q = 1 once the learned factors are in use, and the camera ray is never split);
//! the statistics are those of the radiance the vertex reflects. `at=ray` is the default.

use super::cache::{BlockViews, CacheConfig, Views};
use super::{Classic, Policy, Scatter, Vertex, NO_KEY};
use crate::math::{channel_mean, max_comp, Color};
use std::fmt;
use std::str::FromStr;
use std::sync::Arc;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    Ears,
    Adrrs,
}

/// How a pixel's estimate Ĩ is made from the image so far.
#[derive(Clone, Debug, PartialEq)]
pub enum Estimate {
    /// A 5×5 box filter of the image so far (wider below 11 spp:
    /// [`crate::render::learned::blur_radius`]).
    Blur,
    /// The image so far, as it is.
    Raw,
    /// The default: a non-local-means filter of the image so far guided by each pixel's
    /// variance ([`crate::render::denoise`]: edges larger than the noise are kept; the paper
    /// denoises with OIDN). The box filter until the variance is known (two iterations) and
    /// the image has [`crate::render::learned::NLM_MIN_SPP`] samples per pixel.
    Nlm,
    /// A given image, read from an EXR when the strategy is parsed (a converged reference: an
    /// oracle that measures what a perfect denoiser would give; its size must be the film's).
    Image(Arc<OracleImage>),
}

/// The default share of the budget in which a learned render trains (`train=40%`): the
/// later iterations render with the state it left, without the records' cost (measured in
/// BENCHMARKS.md: 4–10% more efficient than training to the end on three interiors).
pub const DEFAULT_TRAIN_SHARE: f64 = 40.0;

/// `settle=`'s default for EARS: its training ends once two consecutive learned iterations
/// change F and the mean factor by at most 5% (BENCHMARKS.md, "`settle=0.05` at the issue's
/// protocol"). ADRRS's is 0 (never): its F and mean factor settle by its first two learned
/// iterations, before its cache is grown, and a cache frozen that young can be far off.
pub const DEFAULT_SETTLE: f64 = 0.05;

/// Which iterations of a learned render train (`train=`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Train {
    /// The first N iterations (`train=N`).
    Iterations(u32),
    /// The iterations that start before this share of the budget (spp or seconds) is spent by
    /// the schedule (`train=P%`, P in (0, 100]; 100%: every iteration, the paper's).
    Share(f64),
}

impl Train {
    /// Whether iteration `i`, starting when `spent` of `budget` (spp or seconds) is spent, trains.
    pub fn trains(self, i: u32, spent: f64, budget: f64) -> bool {
        match self {
            Train::Iterations(n) => i < n,
            // Multiplied out, so that whole budgets and shares compare exactly at the boundary.
            Train::Share(p) => 100.0 * spent < p * budget,
        }
    }
}

/// The image of [`Estimate::Image`], with the path it was read from.
#[derive(Debug, PartialEq)]
pub struct OracleImage {
    pub path: String,
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<Color>,
}

impl LearnedSpec {
    /// Whether the strategy can render a `width`×`height` film (an oracle estimate must
    /// have its size).
    pub fn check_size(&self, width: u32, height: u32) -> Result<(), String> {
        match &self.estimate {
            Estimate::Image(img) if (img.width, img.height) != (width, height) => {
                Err(format!("estimate={} is {}×{}, the film is {width}×{height}", img.path, img.width, img.height))
            }
            Estimate::Blur | Estimate::Raw | Estimate::Nlm | Estimate::Image(_) => Ok(()),
        }
    }
}

/// How the iterations' images are combined.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Combine {
    /// Weights spp_i / V_i, as the paper (the default), each checkerboard square of pixels
    /// weighted by the V of the other square, so that no pixel's weight depends on its own
    /// samples (the paper's self-weighting is biased low: an iteration that missed its rare
    /// bright samples gets a small V and a large weight).
    Variance,
    /// Weights spp_i, every sample alike: exactly unbiased, but the noisy pretraining
    /// iterations keep their share of the image.
    Spp,
}

/// A learned strategy as written: `ears`, `ears:rr`, `ears:nosplit-primary`, `adrrs`,
/// `adrrs:rr`, with modifiers.
#[derive(Clone, Debug, PartialEq)]
pub struct LearnedSpec {
    pub method: Method,
    /// Factors above 1 allowed (false: the `:rr` variants).
    pub split: bool,
    /// Decide at the camera ray too (EARS; false: `:nosplit-primary`, and always for ADRRS).
    pub primary: bool,
    /// Decide at the vertex a ray reaches, after its emission, keyed by that vertex and the
    /// arrival direction (`at=hit`, the paper's design), instead of before the ray is traced,
    /// keyed by the vertex it leaves and its direction (`at=ray`, the default).
    pub at_hit: bool,
    /// EARS's splitting form reads the spread between the copies of a decision where it is
    /// known (`var=copies`, the part of the variance splitting reduces; cells only, the camera
    /// decision keeps its block's variance) instead of the whole variance of the bin
    /// (`var=bin`, the default and the paper's).
    pub spread: bool,
    pub min: f32,
    pub max: f32,
    /// A floor on the camera decision's factor (`camera-min=Q`; 0, the default: only `min`).
    /// With 1 the camera ray is never ended by roulette: ray counts price a sample that ends
    /// before its first ray at nothing, and with them the fixed point can fall to a state
    /// where most samples trace no ray (BENCHMARKS.md, "EARS's image factor on two
    /// interiors"); the paper decides at the first hit, after the camera ray is paid.
    pub camera_min: f32,
    /// The absolute ε of T / (Ĩ + ε), in radiance units.
    pub eps: f32,
    /// ADRRS's weight-window ratio s.
    pub window: f32,
    /// Iterations rendered with the classic rule before the learned factors are used.
    pub pretrain: u32,
    /// Which iterations train (record their decisions into the cache); the later ones render
    /// with the state the last of them left, frozen, and record nothing.
    pub train: Train,
    /// Training also ends (`settle=X`; EARS's default [`DEFAULT_SETTLE`], ADRRS's 0: never)
    /// after two consecutive learned iterations whose image factors F and mean factors q
    /// differ by at most X, relatively: the fixed point is reached, and the records would
    /// cost rays for no change.
    pub settle: f64,
    /// Expected branches per camera sample past which no factor above 1 is given.
    pub breadth: f32,
    /// Fraction of pixels with the largest error left out of V_img (outlier rejection).
    pub trim: f64,
    /// Multiplies EARS's image factor F = √(C/V) (1: the paper's; a probe of how far F is
    /// from the efficiency's optimum).
    pub f_scale: f64,
    pub estimate: Estimate,
    pub combine: Combine,
    pub cache: CacheConfig,
}

impl LearnedSpec {
    pub fn new(method: Method) -> LearnedSpec {
        LearnedSpec {
            method,
            split: true,
            primary: method == Method::Ears,
            at_hit: false,
            spread: false,
            min: 0.05,
            max: 20.0,
            camera_min: 0.0,
            eps: 0.01,
            window: 5.0,
            pretrain: 3,
            train: Train::Share(DEFAULT_TRAIN_SHARE),
            settle: if method == Method::Ears { DEFAULT_SETTLE } else { 0.0 },
            breadth: 8.0,
            trim: 1e-3,
            f_scale: 1.0,
            estimate: Estimate::Nlm,
            combine: Combine::Variance,
            cache: CacheConfig::default(),
        }
    }

    /// Whether `s` names a learned strategy (so that the caller parses it as one).
    pub fn is_learned(s: &str) -> bool {
        let head = s.trim().split([',', ':']).next().unwrap_or("");
        head == "ears" || head == "adrrs"
    }
}

pub const LEARNED_FORMS: &str = "learned forms: ears | ears:rr | ears:nosplit-primary | adrrs | adrrs:rr, \
optionally followed by ,min=P ,max=K ,eps=E ,pretrain=N ,train=N|P% ,settle=X ,breadth=B ,trim=F ,estimate=nlm|blur|raw|FILE.exr \
,combine=variance|spp ,memory=MiB ,split-at=N ,valid-at=N ,decay=D ,at=ray|hit (ears also ,f-scale=S ,var=copies|bin ,camera-min=Q; adrrs also ,s=S)";

impl FromStr for LearnedSpec {
    type Err = String;

    fn from_str(spec: &str) -> Result<LearnedSpec, String> {
        let err = |reason: String| format!("'{}': {reason}; {LEARNED_FORMS}", spec.trim());
        let mut parts = spec.trim().split(',');
        let head = parts.next().unwrap_or("").trim();
        let mut words = head.split(':');
        let method = match words.next() {
            Some("ears") => Method::Ears,
            Some("adrrs") => Method::Adrrs,
            other => return Err(err(format!("unknown learned method '{}'", other.unwrap_or("")))),
        };
        let mut t = LearnedSpec::new(method);
        for w in words {
            match (w, method) {
                ("rr", _) => t.split = false,
                ("nosplit-primary", Method::Ears) => t.primary = false,
                _ => return Err(err(format!("unknown variant ':{w}' of {head}"))),
            }
        }
        let num = |k: &str, v: &str| -> Result<f64, String> {
            let x: f64 = v.parse().map_err(|_| err(format!("{k}='{v}' is not a number")))?;
            if !x.is_finite() {
                return Err(err(format!("{k}={v} is not finite")));
            }
            Ok(x)
        };
        for m in parts {
            let (k, v) = m.trim().split_once('=').ok_or_else(|| err(format!("modifier '{m}' is not KEY=VALUE")))?;
            let (k, v) = (k.trim(), v.trim());
            match k {
                "min" => t.min = num(k, v)? as f32,
                "max" => t.max = num(k, v)? as f32,
                "camera-min" if t.method == Method::Ears => t.camera_min = num(k, v)? as f32,
                "camera-min" => return Err(err("camera-min is EARS's (ADRRS never decides at the camera)".into())),
                "eps" => t.eps = num(k, v)? as f32,
                "s" if method == Method::Adrrs => t.window = num(k, v)? as f32,
                "pretrain" => t.pretrain = v.parse().map_err(|_| err(format!("pretrain='{v}' is not a count")))?,
                "train" => {
                    t.train = if let Some(p) = v.strip_suffix('%') {
                        let p = num(k, p)?;
                        if !(p > 0.0 && p <= 100.0) {
                            return Err(err(format!("train={v}: the share must be in (0, 100]%")));
                        }
                        Train::Share(p)
                    } else {
                        let n: u32 = v
                            .parse()
                            .map_err(|_| err(format!("train='{v}' is neither a count nor a share like 25%")))?;
                        if n == 0 {
                            return Err(err("train=0 would learn nothing: give at least 1".into()));
                        }
                        Train::Iterations(n)
                    };
                }
                "settle" => {
                    t.settle = num(k, v)?;
                    if !(0.0..1.0).contains(&t.settle) {
                        return Err(err(format!(
                            "settle={v} must be in [0, 1) (a relative change; 0: train to train=)"
                        )));
                    }
                }
                "breadth" => t.breadth = num(k, v)? as f32,
                "trim" => t.trim = num(k, v)?,
                "f-scale" if t.method == Method::Ears => t.f_scale = num(k, v)?,
                "f-scale" => return Err(err("f-scale is EARS's (ADRRS has no image factor)".into())),
                "estimate" => {
                    t.estimate = match v {
                        "blur" => Estimate::Blur,
                        "raw" => Estimate::Raw,
                        "nlm" => Estimate::Nlm,
                        _ if v.to_ascii_lowercase().ends_with(".exr") => {
                            let (width, height, pixels) = crate::image::read_exr(std::path::Path::new(v))
                                .map_err(|e| err(format!("estimate={v}: {}", crate::error_text(&e))))?;
                            if pixels.iter().any(|c| !(c[0].is_finite() && c[1].is_finite() && c[2].is_finite())) {
                                return Err(err(format!("estimate={v}: the image has NaN or infinite pixels")));
                            }
                            Estimate::Image(Arc::new(OracleImage { path: v.to_string(), width, height, pixels }))
                        }
                        _ => return Err(err(format!("estimate='{v}': blur, nlm, raw or an image FILE.exr"))),
                    }
                }
                "combine" => {
                    t.combine = match v {
                        "variance" => Combine::Variance,
                        "spp" => Combine::Spp,
                        _ => return Err(err(format!("combine='{v}': variance or spp"))),
                    }
                }
                "memory" => t.cache.memory = (num(k, v)? * (1 << 20) as f64) as usize,
                "split-at" => t.cache.split_at = num(k, v)?,
                "valid-at" => t.cache.valid_at = num(k, v)?,
                "decay" => t.cache.decay = num(k, v)?,
                "var" if t.method == Method::Ears => {
                    t.spread = match v {
                        "copies" => true,
                        "bin" => false,
                        _ => return Err(err(format!("var='{v}': copies or bin"))),
                    }
                }
                "var" => return Err(err("var is EARS's splitting form (ADRRS reads the mean only)".into())),
                "at" => {
                    t.at_hit = match v {
                        "ray" => false,
                        "hit" => true,
                        _ => return Err(err(format!("at='{v}': ray or hit"))),
                    }
                }
                _ => return Err(err(format!("unknown modifier '{k}'"))),
            }
        }
        if !(0.0..=1.0).contains(&t.camera_min) {
            return Err(err(format!("camera-min={} must be in [0, 1]", t.camera_min)));
        }
        if !(t.min > 0.0 && t.min <= 1.0) {
            return Err(err(format!("min={} must be in (0, 1] (a factor of 0 would bias)", t.min)));
        }
        if !(1.0..=1024.0).contains(&t.max) {
            return Err(err(format!("max={} must be in [1, 1024]", t.max)));
        }
        if t.eps <= 0.0 {
            return Err(err(format!("eps={} must be > 0", t.eps)));
        }
        if t.window <= 1.0 {
            return Err(err(format!("s={} must be > 1", t.window)));
        }
        if t.breadth < 1.0 {
            return Err(err(format!("breadth={} must be ≥ 1", t.breadth)));
        }
        if !(0.0..0.5).contains(&t.trim) {
            return Err(err(format!("trim={} must be in [0, 0.5)", t.trim)));
        }
        if !(t.f_scale > 0.0 && t.f_scale <= 100.0) {
            return Err(err(format!("f-scale={} must be in (0, 100]", t.f_scale)));
        }
        if t.cache.memory < 1 << 20 {
            return Err(err("memory must be at least 1 MiB".into()));
        }
        if !(t.cache.split_at >= 1.0 && t.cache.valid_at >= 1.0) {
            return Err(err("split-at and valid-at must be ≥ 1".into()));
        }
        if !(t.cache.decay > 0.0 && t.cache.decay <= 1.0) {
            return Err(err(format!(
                "decay={} must be in (0, 1] (the share of the statistics kept at each build)",
                t.cache.decay
            )));
        }
        Ok(t)
    }
}

impl fmt::Display for LearnedSpec {
    /// The normal form: the method, its variants, then the modifiers that differ from their
    /// defaults.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let d = LearnedSpec::new(self.method);
        f.write_str(match self.method {
            Method::Ears => "ears",
            Method::Adrrs => "adrrs",
        })?;
        if !self.split {
            f.write_str(":rr")?;
        }
        if self.method == Method::Ears && !self.primary {
            f.write_str(":nosplit-primary")?;
        }
        if self.min != d.min {
            write!(f, ",min={}", self.min)?;
        }
        if self.max != d.max {
            write!(f, ",max={}", self.max)?;
        }
        if self.camera_min != d.camera_min {
            write!(f, ",camera-min={}", self.camera_min)?;
        }
        if self.eps != d.eps {
            write!(f, ",eps={}", self.eps)?;
        }
        if self.window != d.window {
            write!(f, ",s={}", self.window)?;
        }
        if self.pretrain != d.pretrain {
            write!(f, ",pretrain={}", self.pretrain)?;
        }
        if self.train != d.train {
            match self.train {
                Train::Iterations(n) => write!(f, ",train={n}")?,
                Train::Share(p) => write!(f, ",train={p}%")?,
            }
        }
        if self.settle != d.settle {
            write!(f, ",settle={}", self.settle)?;
        }
        if self.breadth != d.breadth {
            write!(f, ",breadth={}", self.breadth)?;
        }
        if self.trim != d.trim {
            write!(f, ",trim={}", self.trim)?;
        }
        match &self.estimate {
            Estimate::Nlm => {}
            Estimate::Blur => f.write_str(",estimate=blur")?,
            Estimate::Raw => f.write_str(",estimate=raw")?,
            Estimate::Image(img) => write!(f, ",estimate={}", img.path)?,
        }
        if self.combine != d.combine {
            f.write_str(match self.combine {
                Combine::Variance => ",combine=variance",
                Combine::Spp => ",combine=spp",
            })?;
        }
        if self.cache.memory != d.cache.memory {
            write!(f, ",memory={}", self.cache.memory as f64 / (1 << 20) as f64)?;
        }
        if self.cache.split_at != d.cache.split_at {
            write!(f, ",split-at={}", self.cache.split_at)?;
        }
        if self.cache.valid_at != d.cache.valid_at {
            write!(f, ",valid-at={}", self.cache.valid_at)?;
        }
        if self.cache.decay != d.cache.decay {
            write!(f, ",decay={}", self.cache.decay)?;
        }
        if self.f_scale != d.f_scale {
            write!(f, ",f-scale={}", self.f_scale)?;
        }
        if self.spread != d.spread {
            f.write_str(if self.spread { ",var=copies" } else { ",var=bin" })?;
        }
        if self.at_hit != d.at_hit {
            f.write_str(if self.at_hit { ",at=hit" } else { ",at=ray" })?;
        }
        Ok(())
    }
}

/// What an iteration's decisions read: the cache views, the pixel blocks, 1/(Ĩ + ε) per pixel
/// and the image factor F = √(C_img / V_img).
pub struct Learned {
    pub views: Views,
    pub blocks: BlockViews,
    pub inv_norm: Vec<Color>,
    pub image_factor: f32,
}

/// The policy of one iteration: the classic rule while pretraining, the learned factors after.
pub struct LearnedPolicy {
    pub spec: LearnedSpec,
    pub classic: Classic,
    pub learned: Option<Arc<Learned>>,
    /// Whether the iteration trains (its decisions are recorded); false once frozen.
    pub record: bool,
    /// The state whose views name the records' cache keys ([`Policy::factor_keyed`]): the
    /// latest build, whose tree is the trainer's until its next build (pretraining included;
    /// None: the records name none, and the trainer finds them).
    pub keys: Option<Arc<Learned>>,
}

impl LearnedPolicy {
    /// The factor from the learned state (see the module documentation).
    /// `key` is set to the cache key of the lookup, if one was made.
    #[inline]
    fn learned_factor(&self, l: &Learned, v: &Vertex, key: &mut u32) -> f32 {
        let spec = &self.spec;
        let inv = l.inv_norm.get(v.pixel as usize).copied().unwrap_or(Color::ONE);
        let (view, t) = match &v.from {
            None => {
                if !spec.primary {
                    return 1.0;
                }
                // Block moments are relative already; the camera weight is 1.
                match l.blocks.lookup(v.pixel) {
                    Some(view) => (view, Color::ONE),
                    None => return 1.0,
                }
            }
            Some(from) => {
                if !from.flags.has_smooth() || (spec.at_hit && v.depth == 0 && !spec.primary) {
                    return 1.0;
                }
                let (k, view) = l.views.find(from.si.p, v.direction);
                *key = k;
                match view {
                    Some(view) => (view, v.throughput * inv),
                    None => return 1.0,
                }
            }
        };
        let q = match spec.method {
            Method::Ears => {
                // q² = mean_c(T_c² M_c) F²: each case's test on the square, one root taken.
                let t2 = t * t;
                let f2 = l.image_factor * l.image_factor * (1.0 / 3.0);
                let r2 = (t2 * view.second_per_cost).element_sum() * f2;
                if r2 <= 1.0 {
                    r2.max(0.0).sqrt()
                } else {
                    // (Blocks gather no copies: their spread is their variance.)
                    let m = if spec.spread { view.spread_per_cost } else { view.variance_per_cost };
                    let s2 = (t2 * m).element_sum() * f2;
                    if s2 >= 1.0 {
                        s2.sqrt()
                    } else {
                        1.0
                    }
                }
            }
            Method::Adrrs => {
                if max_comp(view.mean) <= 0.0 {
                    return 1.0;
                }
                let r = channel_mean(t * view.mean);
                let lo = 2.0 / (1.0 + spec.window);
                let hi = spec.window * lo;
                if r < lo {
                    r / lo
                } else if r > hi {
                    r / hi
                } else {
                    1.0
                }
            }
        };
        if q.is_nan() {
            return 1.0;
        }
        let mut q = q.clamp(spec.min, spec.max);
        if v.from.is_none() {
            q = q.max(spec.camera_min);
        }
        if !spec.split {
            q = q.min(1.0);
        }
        if q > 1.0 {
            // The breadth cap: no more splitting once the tree is wide enough.
            q = q.min((spec.breadth / v.breadth.max(1e-30)).max(1.0));
        }
        q
    }
}

impl LearnedPolicy {
    /// `key` as a record of the decision at `v` must name it: the factor's lookup's when its
    /// views are the keys' (the same build); otherwise (pretraining, or no lookup made) a
    /// descent of the keys' tree.
    fn record_key(&self, v: &Vertex, key: u32) -> u32 {
        let same = matches!((&self.learned, &self.keys), (Some(a), Some(b)) if Arc::ptr_eq(a, b));
        if same && key != NO_KEY {
            return key;
        }
        match (&self.keys, &v.from) {
            (Some(k), Some(from)) => k.views.key(from.si.p, v.direction),
            _ => NO_KEY,
        }
    }
}

impl Policy for LearnedPolicy {
    /// Before a ray: the classic rule while pretraining; then the learned factor, or 1 where
    /// the policy decides at hits.
    #[inline]
    fn factor(&self, v: &Vertex) -> f32 {
        if v.throughput.is_nan() {
            return 0.0;
        }
        match &self.learned {
            None => self.classic.factor(v),
            Some(_) if self.spec.at_hit => 1.0,
            Some(l) => self.learned_factor(l, v, &mut 0),
        }
    }

    #[inline]
    fn factor_keyed(&self, v: &Vertex) -> (f32, u32) {
        if v.throughput.is_nan() {
            return (0.0, NO_KEY);
        }
        if self.spec.at_hit {
            // Records are taken at the hits.
            return (self.factor(v), NO_KEY);
        }
        let mut key = NO_KEY;
        let q = match &self.learned {
            None => self.classic.factor(v),
            Some(l) => self.learned_factor(l, v, &mut key),
        };
        (q, self.record_key(v, key))
    }

    fn at_hit(&self) -> bool {
        self.spec.at_hit
    }

    #[inline]
    fn hit_factor_keyed(&self, v: &Vertex) -> (f32, u32) {
        if !self.spec.at_hit {
            return (1.0, NO_KEY);
        }
        if v.throughput.is_nan() {
            return (0.0, NO_KEY);
        }
        let mut key = NO_KEY;
        let q = match &self.learned {
            // Pretraining: the classic rule decided before the ray.
            None => 1.0,
            Some(l) => self.learned_factor(l, v, &mut key),
        };
        (q, self.record_key(v, key))
    }

    fn lobe_counts(&self, at: &Scatter, _depth: u32, lobe_splits: u32) -> Option<[f32; 2]> {
        self.classic.lobe_counts(at, lobe_splits)
    }

    fn max_bounces(&self) -> Option<u32> {
        self.classic.spec.max_bounces
    }

    fn wants_records(&self) -> bool {
        self.record
    }

    fn name(&self) -> String {
        self.spec.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_print_back() {
        for s in [
            "ears",
            "ears:rr",
            "ears:nosplit-primary",
            "ears:rr:nosplit-primary",
            "adrrs",
            "adrrs:rr",
            "ears,min=0.1,max=8,eps=0.05,pretrain=1,train=6,breadth=16,trim=0,estimate=raw,combine=spp",
            "adrrs,s=3,memory=4,split-at=500,valid-at=1000",
            "ears:rr,estimate=blur",
            "ears,train=30%",
            "adrrs:rr,train=12.5%",
            "ears,decay=0.5",
            "ears:rr,f-scale=1.5",
            "ears,var=copies",
            "ears,at=hit",
            "adrrs:rr,at=hit",
            "ears:nosplit-primary,var=copies,at=hit",
            "ears,camera-min=1",
            "ears:rr,camera-min=0.5",
            "ears,settle=0.02",
            "ears,settle=0",
            "adrrs,settle=0.05",
        ] {
            let a: LearnedSpec = s.parse().unwrap();
            let text = a.to_string();
            assert_eq!(text.parse::<LearnedSpec>().unwrap(), a, "{s} → {text}");
            assert_eq!(text, s);
        }
        let e: LearnedSpec = "ears".parse().unwrap();
        assert!(e.split && e.primary && e.min == 0.05 && e.max == 20.0 && e.pretrain == 3);
        assert_eq!(e.settle, DEFAULT_SETTLE);
        assert_eq!("adrrs".parse::<LearnedSpec>().unwrap().settle, 0.0);
        let a: LearnedSpec = "adrrs:rr".parse().unwrap();
        assert!(!a.split && !a.primary);
        for bad in [
            "ears:zap",
            "adrrs:nosplit-primary",
            "ears,min=0",
            "ears,max=0.5",
            "ears,eps=-1",
            "ears,s=3",
            "ears,foo=1",
            "ears,min",
            "ears,estimate=oidn",
            "ears,pretrain=-1",
            "ears,train=0",
            "ears,train=0%",
            "ears,train=150%",
            "ears,train=x%",
            "ears,train=-1",
            "ears,settle=1",
            "ears,settle=-0.1",
            "ears,memory=0.1",
            "ears,max=nan",
            "ears,decay=0",
            "ears,decay=1.5",
            "ears,f-scale=0",
            "ears,f-scale=-1",
            "adrrs,f-scale=2",
            "ears,var=all",
            "adrrs,var=copies",
            "ears,at=vertex",
            "ears,camera-min=2",
            "ears,camera-min=-0.1",
            "adrrs,camera-min=1",
        ] {
            let msg = bad.parse::<LearnedSpec>().unwrap_err();
            assert!(msg.contains("learned forms") && msg.contains(bad), "{bad}: {msg}");
        }
        assert!(LearnedSpec::is_learned("ears:rr,min=0.1") && LearnedSpec::is_learned("adrrs"));
        assert!("ears,estimate=/nonexistent/ref.exr"
            .parse::<LearnedSpec>()
            .unwrap_err()
            .contains("/nonexistent/ref.exr"));
        assert!(!LearnedSpec::is_learned("rr:albedo") && !LearnedSpec::is_learned("earsx"));
    }
}

#[cfg(test)]
mod oracle_tests {
    use super::*;
    use crate::image::{write_exr, ExrMeta};
    use crate::render::learned::pixel_estimate;

    #[test]
    fn an_image_estimate_is_read_checked_against_the_film_and_used_as_it_is() {
        let dir = std::env::temp_dir().join(format!("roulette-oracle-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("ref.exr");
        let px: Vec<Color> = (0..6).map(|i| Color::splat(i as f32 * 0.5 - 0.5)).collect();
        write_exr(&path, 3, 2, &px, None, &ExrMeta { spp: 1, seconds: 0.0, seed: 0 }).unwrap();
        let text = format!("ears:rr,estimate={}", path.display());
        let spec: LearnedSpec = text.parse().unwrap();
        assert_eq!(spec.to_string(), text);
        assert_eq!(spec.to_string().parse::<LearnedSpec>().unwrap(), spec);
        assert!(spec.check_size(3, 2).is_ok());
        let e = spec.check_size(4, 2).unwrap_err();
        assert!(e.contains("3×2") && e.contains("4×2"), "{e}");
        // The estimate is the image (negative values clamped at 0), whatever the film holds.
        let est = pixel_estimate(&[Color::splat(9.0); 6], None, 1, 3, 2, &spec.estimate);
        assert_eq!(est[0], Color::ZERO);
        assert_eq!(est[5], Color::splat(2.0));
        std::fs::remove_dir_all(&dir).ok();
    }
}

#[cfg(test)]
mod factor_tests {
    use super::*;
    use crate::accel::Aabb;
    use crate::bsdf::{Bsdf, Bxdf, Diffuse};
    use crate::integrator::settings::DielectricMode;
    use crate::integrator::termination::cache::{Blocks, Trainer, BLOCK_VALID_AT};
    use crate::integrator::termination::tests::{camera_vertex, diffuse_scatter, si_at};
    use crate::math::Vec3;

    /// A learned state whose one trained bin (around the origin, direction +z) has radiance
    /// samples 1 and 3 (mean 2, E\[L²\] = 5, Var = 1) at cost 2 each; pixel estimate Ĩ = 1 − ε.
    fn state(factor: f32) -> Learned {
        let cfg = CacheConfig { split_at: 1e9, valid_at: 1.0, ..CacheConfig::default() };
        let mut t = Trainer::new(Aabb { min: Vec3::splat(-1.0), max: Vec3::splat(1.0) }, cfg);
        for l in [1.0, 3.0] {
            t.add(Vec3::splat(0.01), Vec3::Z, Color::splat(l), 2.0);
        }
        Learned {
            views: t.build(),
            blocks: Blocks::new(1, 1).build(),
            inv_norm: vec![Color::ONE],
            image_factor: factor,
        }
    }

    /// The policy of `spec` over `learned` (None: pretraining with rr:mitsuba from rr_depth 5).
    fn policy(spec: &str, learned: Option<Learned>) -> LearnedPolicy {
        LearnedPolicy {
            spec: spec.parse().unwrap(),
            classic: Classic::new(Default::default(), 5, DielectricMode::Select),
            learned: learned.map(Arc::new),
            record: true,
            keys: None,
        }
    }

    fn q(spec: &str, factor: f32, throughput: f32, breadth: f32) -> f32 {
        let policy = policy(spec, Some(state(factor)));
        let si = si_at(Vec3::splat(0.01));
        let bsdf = Bsdf::single(Bxdf::Diffuse(Diffuse { reflectance: Color::splat(0.5) }));
        let from = diffuse_scatter(&si, &bsdf);
        let v = Vertex {
            depth: 2,
            throughput: Color::splat(throughput),
            eta2: 1.0,
            pixel: 0,
            direction: Vec3::Z,
            breadth,
            from: Some(from),
        };
        policy.factor(&v)
    }

    #[test]
    fn ears_takes_the_roulette_or_the_splitting_optimum_or_one() {
        // q_R = T·√(5/2)·F, q_S = T·√(1/2)·F (T_rel = T / (Ĩ + ε) = T).
        let (r, s) = (2.5f32.sqrt(), 0.5f32.sqrt());
        let close = |a: f32, b: f32| (a - b).abs() < 1e-5 * b.max(1.0);
        // Roulette: q_R = 0.2·1.58·1 = 0.316 ≤ 1.
        assert!(close(q("ears", 1.0, 0.2, 1.0), 0.2 * r));
        // Splitting: q_S = 4·0.707·1 = 2.83 ≥ 1.
        assert!(close(q("ears", 1.0, 4.0, 1.0), 4.0 * s));
        // In between (q_R = 1.58 > 1 > q_S = 0.71): 1.
        assert_eq!(q("ears", 1.0, 1.0, 1.0), 1.0);
        // The clamp [0.05, 20] and its modifiers; :rr never splits.
        assert_eq!(q("ears", 1.0, 0.001, 1.0), 0.05);
        // (The clamp is tested with the tree cap out of the way.)
        assert_eq!(q("ears,breadth=1000", 1.0, 1000.0, 1.0), 20.0);
        assert_eq!(q("ears", 1.0, 1000.0, 1.0), 8.0);
        assert_eq!(q("ears,max=3", 1.0, 1000.0, 1.0), 3.0);
        assert_eq!(q("ears:rr", 1.0, 4.0, 1.0), 1.0);
        assert!(close(q("ears:rr", 1.0, 0.2, 1.0), 0.2 * r));
        // F scales both forms.
        assert!(close(q("ears", 2.0, 0.2, 1.0), 0.4 * r));
        // The breadth cap: a path tree already 6 wide may only grow to 8; one past the cap
        // is not split, but roulette still plays.
        assert!(close(q("ears", 1.0, 1000.0, 6.0), 8.0 / 6.0));
        assert_eq!(q("ears", 1.0, 1000.0, 100.0), 1.0);
        assert!(close(q("ears", 1.0, 0.2, 100.0), 0.2 * r));
    }

    #[test]
    fn camera_min_floors_the_camera_decision_only() {
        // A block whose camera rays brought 1 and 3 (relative) at cost 2: q_R = √(5/2)·F,
        // q_S = √(1/2)·F at the camera (its weight is 1).
        let mut blocks = Blocks::new(1, 1);
        for i in 0..(BLOCK_VALID_AT as u32 + 2) {
            blocks.add(0, Color::splat(if i % 2 == 0 { 1.0 } else { 3.0 }), 2.0);
        }
        let camera = |spec: &str, factor: f32| {
            policy(spec, Some(Learned { blocks: blocks.build(), ..state(factor) })).factor(&camera_vertex())
        };
        let (r, s) = (2.5f32.sqrt(), 0.5f32.sqrt());
        let close = |a: f32, b: f32| (a - b).abs() < 1e-4 * b.max(1.0);
        // Roulette at the camera, unless floored.
        assert!(close(camera("ears", 0.2), 0.2 * r), "{}", camera("ears", 0.2));
        assert_eq!(camera("ears,camera-min=1", 0.2), 1.0);
        assert!(close(camera("ears,camera-min=0.5", 0.2), 0.5));
        // Splitting is left as it was.
        assert!(close(camera("ears,camera-min=1", 4.0), 4.0 * s));
        // Decisions after the camera still play roulette.
        assert!(close(q("ears,camera-min=1", 1.0, 0.2, 1.0), 0.2 * r));
    }

    #[test]
    fn adrrs_is_a_weight_window_around_the_pixel_estimate() {
        // r = T·E[L] = 2T against [1/3, 5/3] (s = 5).
        assert!((q("adrrs", 1.0, 0.1, 1.0) - 0.2 * 3.0).abs() < 1e-5);
        assert_eq!(q("adrrs", 1.0, 0.5, 1.0), 1.0);
        assert!((q("adrrs", 1.0, 2.0, 1.0) - 4.0 * 0.6).abs() < 1e-5);
        assert_eq!(q("adrrs:rr", 1.0, 2.0, 1.0), 1.0);
        assert!((q("adrrs,s=3", 1.0, 0.1, 1.0) - 0.2 * 2.0).abs() < 1e-5);
    }

    #[test]
    fn no_data_and_no_smooth_lobe_leave_the_path_alone() {
        // Pretraining (no learned state) uses the classic rule: rr:mitsuba from rr_depth 5.
        let policy = policy("ears", None);
        let v = camera_vertex();
        assert_eq!(policy.factor(&v), 1.0);
        // A NaN throughput ends the path.
        assert_eq!(policy.factor(&Vertex { throughput: Color::splat(f32::NAN), ..v }), 0.0);
        // The camera ray with no valid block: 1.
        let l = LearnedPolicy { learned: Some(Arc::new(state(1.0))), ..policy };
        assert_eq!(l.factor(&v), 1.0);
    }

    #[test]
    fn records_are_keyed_where_the_trainer_puts_them_and_the_factor_is_unchanged() {
        // A trainer whose tree has split (a leaf splits at 10 samples in a bin): the key a
        // policy names for a decision, from its factor's lookup or a descent of its own, must
        // be the trainer's key until the next build, with every combination of factor and key
        // states.
        let mut rng = crate::sampler::Sampler::new(11, 0, 0);
        let mut point = || Vec3::new(rng.next_1d(), rng.next_1d(), rng.next_1d()) * 2.0 - Vec3::ONE;
        let cfg = CacheConfig { split_at: 10.0, valid_at: 1.0, ..CacheConfig::default() };
        let mut t = Trainer::new(Aabb { min: Vec3::splat(-1.0), max: Vec3::splat(1.0) }, cfg);
        let build = |t: &mut Trainer, point: &mut dyn FnMut() -> Vec3, n: u32| {
            for i in 0..n {
                let (p, d) = (point(), point().normalize());
                t.add(p, d, Color::splat((i % 7) as f32), 3.0);
            }
            Arc::new(Learned {
                views: t.build(),
                blocks: Blocks::new(1, 1).build(),
                inv_norm: vec![Color::ONE],
                image_factor: 1.0,
            })
        };
        let old = build(&mut t, &mut point, 1000);
        let new = build(&mut t, &mut point, 20000);
        assert!(
            t.cells() > old.views.cells() && old.views.cells() > 8,
            "the tree did not grow: {} then {} cells",
            old.views.cells(),
            t.cells()
        );
        let bsdf = Bsdf::single(Bxdf::Diffuse(Diffuse { reflectance: Color::splat(0.5) }));
        // With at=hit, the same for the decisions at hits; the rays get the classic rule while
        // pretraining, then 1, and name no key.
        for (learned, keys, hit) in [false, true].into_iter().flat_map(|hit| {
            [(None, Some(&new)), (Some(&new), Some(&new)), (Some(&old), Some(&new)), (Some(&new), None)]
                .map(|(l, k)| (l, k, hit))
        }) {
            let policy = LearnedPolicy {
                spec: if hit { "ears,at=hit" } else { "ears" }.parse().unwrap(),
                classic: Classic::new(Default::default(), 0, DielectricMode::Select),
                learned: learned.cloned(),
                record: true,
                keys: keys.cloned(),
            };
            for _ in 0..2000 {
                let si = si_at(point());
                let d = point().normalize();
                let from = diffuse_scatter(&si, &bsdf);
                let v = Vertex {
                    depth: 3,
                    throughput: Color::splat(0.3),
                    eta2: 1.0,
                    pixel: 0,
                    direction: d,
                    breadth: 1.0,
                    from: Some(from),
                };
                let (q, key) = if hit { policy.hit_factor_keyed(&v) } else { policy.factor_keyed(&v) };
                let expect = match (&policy.learned, hit) {
                    (Some(l), true) => policy.learned_factor(l, &v, &mut 0),
                    (None, true) => 1.0,
                    (_, false) => policy.factor(&v),
                };
                assert_eq!(q.to_bits(), expect.to_bits());
                assert_eq!(key, if keys.is_some() { t.key(si.p, d) } else { NO_KEY });
                if hit {
                    let ray = if policy.learned.is_some() { 1.0 } else { policy.classic.factor(&v) };
                    assert_eq!(policy.factor_keyed(&v), (ray, NO_KEY));
                    assert_eq!(policy.factor(&v), ray);
                }
            }
        }
    }
}
