//! Path termination: the one place that decides how paths end.
//!
//! After the bounce at vertex `depth` has been sampled, a strategy looks at the path state
//! and returns a survival probability q ∈ [0, 1]: the path goes on with probability q and
//! everything it gathers from then on is weighted 1/q. Since
//! E = q·(X/q) + (1 − q)·0 = X, any q > 0 keeps the estimator unbiased; q only trades
//! variance against time. Emission found at a vertex is gathered before that vertex's own
//! roulette, so it is never divided by that q.
//!
//! Splitting is the same idea with q > 1: at the first surface hit, `split:K` traces
//! n = ⌊K + ξ⌋ continuations, each weighted 1/K; E[n] = K keeps it unbiased.
//!
//! A cutoff (`cutoff:N`, or the `depth=N` safety modifier) simply stops after N scattering
//! events: it drops every longer path and is biased (too dark).
//!
//! Specs (`--termination SPEC`, or `<string name="termination" value="SPEC"/>`):
//!
//! | SPEC | survival probability q at depth ≥ start |
//! |---|---|
//! | `cutoff:N` | 1 up to N scattering events, then the path stops (biased) |
//! | `rr:constant:P` | P (smallpaint: 0.9 from depth 5) |
//! | `rr:albedo[:max|:lum]` | the albedo of the surface just hit, reduced by max (default) or luminance (smallpt) |
//! | `rr:throughput` | max(throughput·η²) when it is below 1, else 1 (pbrt-v4) |
//! | `rr:mitsuba` | min(max(throughput)·η², 0.95) (Mitsuba 3, the default) |
//! | `rr:cycles` | min(√max(throughput), 1) (Blender Cycles) |
//!
//! Modifiers, comma-separated after a roulette rule: `start=D` (first depth at which the rule
//! plays), `min=P` / `max=P` (clamp q), `depth=N` (safety cutoff after N scattering events,
//! biased). `split:K+RULE` adds primary-hit splitting by K before any rule.

use crate::math::{luminance, max_comp, Color};

/// What a strategy may look at, after the bounce at `depth` was sampled.
#[derive(Clone, Copy, Debug)]
pub struct PathState {
    /// Index of the vertex just scattered at (0 = first surface seen by the camera).
    pub depth: u32,
    /// Throughput including this bounce's sample weight (and all earlier 1/q factors).
    pub throughput: Color,
    /// Product of squared relative indices of refraction crossed so far.
    pub eta2: f32,
    /// Directional albedo of the BSDF at this vertex for the incoming direction
    /// (only computed when the rule needs it; see [`Termination::needs_albedo`]).
    pub albedo: Color,
    /// Sample weight f·cos/pdf of this bounce.
    pub bsdf_weight: Color,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reduce {
    Max,
    Luminance,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Rule {
    /// No roulette: only the cutoff (if any) ends paths.
    None,
    Constant(f32),
    Albedo(Reduce),
    Throughput,
    Mitsuba,
    Cycles,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Termination {
    pub rule: Rule,
    /// First depth at which the rule plays.
    pub start: u32,
    pub min: f32,
    pub max: f32,
    /// Stop after this many scattering events (cutoff:N or depth=N). Biased.
    pub max_bounces: Option<u32>,
    /// Primary-hit splitting factor (> 1), if any.
    pub split: Option<f32>,
    /// The spec as given (normalised), for reports.
    pub spec: String,
}

pub const VALID_FORMS: &str = "valid forms: cutoff:N | rr:constant:P | rr:albedo[:max|:lum] | rr:throughput | \
rr:mitsuba | rr:cycles, each optionally followed by ,start=D ,min=P ,max=P ,depth=N; \
and split:K or split:K+RULE (e.g. split:4+rr:albedo,start=3,min=0.05)";

impl Termination {
    /// Mitsuba 3's default rule from `rr_depth` on.
    pub fn mitsuba(rr_depth: u32) -> Termination {
        Termination {
            rule: Rule::Mitsuba,
            start: rr_depth,
            min: 0.0,
            max: 1.0,
            max_bounces: None,
            split: None,
            spec: format!("rr:mitsuba,start={rr_depth}"),
        }
    }

    /// Parses a SPEC; `rr_depth` is the integrator's, the default start of `rr:mitsuba`.
    pub fn parse(spec: &str, rr_depth: u32) -> Result<Termination, String> {
        let err = |m: String| format!("--termination '{spec}': {m}; {VALID_FORMS}");
        let spec_t = spec.trim();
        let (split, rest) = match spec_t.strip_prefix("split:") {
            Some(r) => {
                let (k, rest) = match r.split_once('+') {
                    Some((k, rest)) => (k, Some(rest)),
                    None => (r, None),
                };
                let k: f32 = k.parse().map_err(|_| err(format!("split factor '{k}' is not a number")))?;
                if !(k.is_finite() && (1.0..=1024.0).contains(&k)) {
                    return Err(err(format!("split factor {k} must be in [1, 1024]")));
                }
                (Some(k), rest)
            }
            None => (None, Some(spec_t)),
        };
        let mut t = match rest {
            None => Termination::mitsuba(rr_depth),
            Some(r) => Self::parse_rule(r, rr_depth).map_err(err)?,
        };
        t.split = split.filter(|&k| k > 1.0);
        t.spec = spec_t.to_string();
        Ok(t)
    }

    fn parse_rule(s: &str, rr_depth: u32) -> Result<Termination, String> {
        let mut parts = s.split(',');
        let head = parts.next().unwrap_or("").trim();
        let prob = |v: &str, what: &str| -> Result<f32, String> {
            let p: f32 = v.parse().map_err(|_| format!("{what} '{v}' is not a number"))?;
            if !(p > 0.0 && p <= 1.0) {
                return Err(format!("{what} {p} must be in (0, 1]"));
            }
            Ok(p)
        };
        let count = |v: &str, what: &str| -> Result<u32, String> {
            v.parse::<u32>().map_err(|_| format!("{what} '{v}' is not a non-negative integer"))
        };
        let (rule, start, max_bounces) = match head.split(':').collect::<Vec<_>>().as_slice() {
            ["cutoff", n] => (Rule::None, 0, Some(count(n, "cutoff depth")?)),
            ["rr", "constant", p] => (Rule::Constant(prob(p, "survival probability")?), 5, None),
            ["rr", "albedo"] | ["rr", "albedo", "max"] => (Rule::Albedo(Reduce::Max), 5, None),
            ["rr", "albedo", "lum"] => (Rule::Albedo(Reduce::Luminance), 5, None),
            ["rr", "throughput"] => (Rule::Throughput, 1, None),
            ["rr", "mitsuba"] => (Rule::Mitsuba, rr_depth, None),
            ["rr", "cycles"] => (Rule::Cycles, 1, None),
            _ => return Err(format!("unknown rule '{head}'")),
        };
        let mut t = Termination { rule, start, min: 0.0, max: 1.0, max_bounces, split: None, spec: s.to_string() };
        for m in parts {
            let (k, v) = m.trim().split_once('=').ok_or_else(|| format!("modifier '{m}' is not KEY=VALUE"))?;
            if rule == Rule::None {
                return Err(format!("a cutoff takes no modifiers (found '{m}')"));
            }
            match k.trim() {
                "start" => t.start = count(v.trim(), "start")?,
                "min" => t.min = prob(v.trim(), "min")?,
                "max" => t.max = prob(v.trim(), "max")?,
                "depth" => t.max_bounces = Some(count(v.trim(), "depth")?),
                other => return Err(format!("unknown modifier '{other}'")),
            }
        }
        if t.min > t.max {
            return Err(format!("min={} is above max={}", t.min, t.max));
        }
        Ok(t)
    }

    /// True when paths may be cut off (the estimate then misses longer paths).
    pub fn is_biased(&self) -> bool {
        self.max_bounces.is_some()
    }

    pub fn needs_albedo(&self) -> bool {
        matches!(self.rule, Rule::Albedo(_))
    }

    /// The splitting factor at `depth` (1 = no splitting).
    #[inline]
    pub fn split_factor(&self, depth: u32) -> f32 {
        match self.split {
            Some(k) if depth == 0 => k,
            _ => 1.0,
        }
    }

    /// Survival probability q ∈ [0, 1] after the bounce at `s.depth`.
    #[inline]
    pub fn survival(&self, s: &PathState) -> f32 {
        if s.depth < self.start {
            return 1.0;
        }
        if s.throughput.is_nan() {
            return 0.0;
        }
        let q = match self.rule {
            Rule::None => return 1.0,
            Rule::Constant(p) => p,
            Rule::Albedo(Reduce::Max) => max_comp(s.albedo),
            Rule::Albedo(Reduce::Luminance) => luminance(s.albedo),
            Rule::Throughput => {
                let m = max_comp(s.throughput) * s.eta2;
                if m >= 1.0 {
                    return 1.0;
                }
                m
            }
            Rule::Mitsuba => (max_comp(s.throughput) * s.eta2).min(0.95),
            Rule::Cycles => max_comp(s.throughput).max(0.0).sqrt().min(1.0),
        };
        // NaN (from a degenerate state) is treated as 0: the path ends.
        let q = if q.is_nan() { 0.0 } else { q };
        q.clamp(self.min, self.max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(depth: u32, tp: f32, albedo: f32) -> PathState {
        PathState {
            depth,
            throughput: Color::splat(tp),
            eta2: 1.0,
            albedo: Color::splat(albedo),
            bsdf_weight: Color::ONE,
        }
    }

    #[test]
    fn parses_every_form() {
        let t = Termination::parse("rr:albedo,start=3,min=0.05", 5).unwrap();
        assert_eq!((t.rule, t.start, t.min, t.max), (Rule::Albedo(Reduce::Max), 3, 0.05, 1.0));
        assert_eq!(Termination::parse("cutoff:5", 5).unwrap().max_bounces, Some(5));
        assert_eq!(Termination::parse("rr:mitsuba", 7).unwrap().start, 7);
        assert_eq!(Termination::parse("rr:constant:0.9", 5).unwrap().rule, Rule::Constant(0.9));
        assert_eq!(Termination::parse("rr:albedo:lum", 5).unwrap().rule, Rule::Albedo(Reduce::Luminance));
        let t = Termination::parse("split:4+rr:throughput,depth=64", 5).unwrap();
        assert_eq!((t.split, t.rule, t.max_bounces), (Some(4.0), Rule::Throughput, Some(64)));
        assert!(Termination::parse("split:2", 5).unwrap().rule == Rule::Mitsuba);
        for bad in [
            "rr:foo",
            "cutoff:x",
            "rr:constant:0",
            "rr:constant:1.5",
            "rr:albedo,min=2",
            "rr:albedo,start",
            "split:0.5",
            "rr:cycles,zap=1",
            "cutoff:3,min=0.1",
            "rr:albedo,min=0.5,max=0.2",
        ] {
            let e = Termination::parse(bad, 5).unwrap_err();
            assert!(e.contains("valid forms"), "{bad}: {e}");
        }
    }

    #[test]
    fn rules_give_the_documented_probabilities() {
        let m = Termination::parse("rr:mitsuba", 5).unwrap();
        assert_eq!(m.survival(&state(4, 0.1, 0.5)), 1.0);
        assert_eq!(m.survival(&state(5, 0.1, 0.5)), 0.1);
        assert_eq!(m.survival(&state(5, 3.0, 0.5)), 0.95);
        let p = Termination::parse("rr:throughput", 5).unwrap();
        assert_eq!(p.survival(&state(0, 0.3, 0.5)), 1.0);
        assert_eq!(p.survival(&state(1, 0.3, 0.5)), 0.3);
        assert_eq!(p.survival(&state(1, 2.0, 0.5)), 1.0);
        let c = Termination::parse("rr:cycles", 5).unwrap();
        assert!((c.survival(&state(2, 0.25, 0.5)) - 0.5).abs() < 1e-6);
        let a = Termination::parse("rr:albedo,start=0,min=0.6", 5).unwrap();
        assert_eq!(a.survival(&state(0, 1.0, 0.5)), 0.6);
        assert_eq!(a.survival(&state(0, 1.0, 0.8)), 0.8);
        let k = Termination::parse("rr:constant:0.9", 5).unwrap();
        assert_eq!(k.survival(&state(5, 1.0, 0.1)), 0.9);
        let mut nan = state(9, f32::NAN, 0.5);
        nan.eta2 = 1.0;
        assert_eq!(m.survival(&nan), 0.0);
    }
}
