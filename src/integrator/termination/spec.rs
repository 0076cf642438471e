//! The text form of a termination strategy (`--termination SPEC`, `<string name="termination">`,
//! a study's strategy): parsed into a [`Spec`], printed back by `Display` in a normal form that
//! parses to the same `Spec` (what reaches a report, a JSON file or a cache key).
//!
//! | SPEC | survival probability q at depth ≥ start (the vertex just scattered at) | default start |
//! |---|---|---|
//! | `cutoff:N` | 1 up to N scattering events, then the path stops (biased) | — |
//! | `rr:constant:P` | P (smallpaint: 0.9 from its fifth bounce) | `rr_depth` − 1 |
//! | `rr:albedo[:max\|:lum]` | the albedo of the surface just scattered at, by max or luminance | `rr_depth` − 1 |
//! | `rr:throughput` | max(throughput·η²) when it is below 1, else 1 (pbrt-v4) | 1 |
//! | `rr:mitsuba` | min(max(throughput)·η², 0.95) (Mitsuba 3, the default) | `rr_depth` − 1 |
//! | `rr:cycles` | min(√max(throughput), 1) (Blender Cycles) | 1 |
//!
//! Modifiers, comma-separated after a rule: `start=D`, `min=P`, `max=P` (clamp q), `depth=N`
//! (safety cutoff after N scattering events, biased). `split:K+RULE` adds primary-hit splitting
//! by K; `split:K` alone is `split:K+rr:mitsuba`.
//!
//! A start left unset is not filled in here: the integrator resolves it from `rr_depth` when it
//! is built, so a scene file's `rr:mitsuba` follows a `--rr-depth` given later. `rr_depth`
//! counts as Mitsuba's does (bounces, from 1), `start` as roulette's depth does (vertices, from
//! 0): `rr_depth` 5 is `start=4`, the decision after the fifth bounce ([`Rule::default_start`]).

use std::fmt;
use std::str::FromStr;

/// How a rule's channels are reduced to one probability.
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

impl Rule {
    /// The first depth (the vertex just scattered at) at which the rule plays when the spec
    /// gives no `start`: for the rules Mitsuba-style integrators start at `rr_depth`, the
    /// vertex Mitsuba's counting gives, `rr_depth − 1`; the origin renderer's own start for
    /// pbrt's and Cycles' rules.
    ///
    /// Mitsuba 3 (and 0.6) count a path's depth from 1 after the bounce at its first surface
    /// and play roulette once that count reaches `rr_depth`: with the default 5, the first
    /// decision follows the fifth bounce, at vertex 4 (smallpaint's 0.9 from its fifth ray is
    /// the same). `rr_depth` 0 and 1 both start at vertex 0.
    pub fn default_start(self, rr_depth: u32) -> u32 {
        if self.starts_at_rr_depth() {
            rr_depth.saturating_sub(1)
        } else if self == Rule::None {
            0
        } else {
            1
        }
    }

    /// Whether the rule's default start comes from `rr_depth` (else it is the rule's own).
    pub fn starts_at_rr_depth(self) -> bool {
        match self {
            Rule::Constant(_) | Rule::Albedo(_) | Rule::Mitsuba => true,
            Rule::None | Rule::Throughput | Rule::Cycles => false,
        }
    }
}

/// A parsed termination strategy.
#[derive(Clone, Debug, PartialEq)]
pub struct Spec {
    pub rule: Rule,
    /// First depth at which the rule plays; None: the rule's default (see [`Rule::default_start`]).
    pub start: Option<u32>,
    pub min: f32,
    pub max: f32,
    /// Stop after this many scattering events (cutoff:N or depth=N). Biased.
    pub max_bounces: Option<u32>,
    /// Primary-hit splitting factor (> 1), if any.
    pub split: Option<f32>,
}

/// A strategy that does not parse: the text and why. Names no command-line flag (the caller
/// knows where the text came from).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("'{spec}': {reason}; {VALID_FORMS}")]
pub struct SpecError {
    pub spec: String,
    pub reason: String,
}

pub const VALID_FORMS: &str = "valid forms: cutoff:N | rr:constant:P | rr:albedo[:max|:lum] | rr:throughput | \
rr:mitsuba | rr:cycles, each optionally followed by ,start=D ,min=P ,max=P ,depth=N; \
and split:K or split:K+RULE (e.g. split:4+rr:albedo,start=3,min=0.05)";

impl Default for Spec {
    /// Mitsuba 3's rule from `rr_depth` on.
    fn default() -> Self {
        Spec { rule: Rule::Mitsuba, start: None, min: 0.0, max: 1.0, max_bounces: None, split: None }
    }
}

impl Spec {
    /// True when paths may be cut off (the estimate then misses longer paths).
    pub fn is_biased(&self) -> bool {
        self.max_bounces.is_some()
    }

    pub fn needs_albedo(&self) -> bool {
        matches!(self.rule, Rule::Albedo(_))
    }

    /// The start in force under the integrator's `rr_depth`.
    pub fn resolved_start(&self, rr_depth: u32) -> u32 {
        self.start.unwrap_or_else(|| self.rule.default_start(rr_depth))
    }
}

impl FromStr for Spec {
    type Err = SpecError;

    fn from_str(spec: &str) -> Result<Spec, SpecError> {
        let err = |reason: String| SpecError { spec: spec.to_string(), reason };
        let s = spec.trim();
        let (split, rest) = match s.strip_prefix("split:") {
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
            None => (None, Some(s)),
        };
        let mut t = match rest {
            None => Spec::default(),
            Some(r) => parse_rule(r).map_err(err)?,
        };
        t.split = split.filter(|&k| k > 1.0);
        Ok(t)
    }
}

fn parse_rule(s: &str) -> Result<Spec, String> {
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
    let (rule, max_bounces) = match head.split(':').collect::<Vec<_>>().as_slice() {
        ["cutoff", n] => (Rule::None, Some(count(n, "cutoff depth")?)),
        ["rr", "constant", p] => (Rule::Constant(prob(p, "survival probability")?), None),
        ["rr", "albedo"] | ["rr", "albedo", "max"] => (Rule::Albedo(Reduce::Max), None),
        ["rr", "albedo", "lum"] => (Rule::Albedo(Reduce::Luminance), None),
        ["rr", "throughput"] => (Rule::Throughput, None),
        ["rr", "mitsuba"] => (Rule::Mitsuba, None),
        ["rr", "cycles"] => (Rule::Cycles, None),
        _ => return Err(format!("unknown rule '{head}'")),
    };
    let mut t = Spec { rule, start: None, min: 0.0, max: 1.0, max_bounces, split: None };
    for m in parts {
        let (k, v) = m.trim().split_once('=').ok_or_else(|| format!("modifier '{m}' is not KEY=VALUE"))?;
        if rule == Rule::None {
            return Err(format!("a cutoff takes no modifiers (found '{m}')"));
        }
        match k.trim() {
            "start" => t.start = Some(count(v.trim(), "start")?),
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

impl fmt::Display for Spec {
    /// The normal form: `split:K+` (if any), the rule, then the modifiers that differ from
    /// their defaults, in the order start, min, max, depth.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(k) = self.split {
            write!(f, "split:{k}+")?;
        }
        match self.rule {
            Rule::None => return write!(f, "cutoff:{}", self.max_bounces.unwrap_or(0)),
            Rule::Constant(p) => write!(f, "rr:constant:{p}")?,
            Rule::Albedo(Reduce::Max) => f.write_str("rr:albedo")?,
            Rule::Albedo(Reduce::Luminance) => f.write_str("rr:albedo:lum")?,
            Rule::Throughput => f.write_str("rr:throughput")?,
            Rule::Mitsuba => f.write_str("rr:mitsuba")?,
            Rule::Cycles => f.write_str("rr:cycles")?,
        }
        if let Some(s) = self.start {
            write!(f, ",start={s}")?;
        }
        if self.min != 0.0 {
            write!(f, ",min={}", self.min)?;
        }
        if self.max != 1.0 {
            write!(f, ",max={}", self.max)?;
        }
        if let Some(n) = self.max_bounces {
            write!(f, ",depth={n}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(s: &str) -> Spec {
        s.parse().unwrap()
    }

    #[test]
    fn parses_every_form() {
        let t = p("rr:albedo,start=3,min=0.05");
        assert_eq!((t.rule, t.start, t.min, t.max), (Rule::Albedo(Reduce::Max), Some(3), 0.05, 1.0));
        assert_eq!(p("cutoff:5").max_bounces, Some(5));
        assert_eq!(p("rr:mitsuba").start, None);
        // Mitsuba's rr_depth counts bounces from 1: rr_depth 7 is vertex 6.
        assert_eq!(p("rr:mitsuba").resolved_start(7), 6);
        assert_eq!(p("rr:mitsuba").resolved_start(1), 0);
        assert_eq!(p("rr:mitsuba").resolved_start(0), 0);
        assert_eq!(p("rr:mitsuba,start=7").resolved_start(7), 7);
        assert_eq!(p("rr:throughput").resolved_start(7), 1);
        assert_eq!(p("rr:constant:0.9").rule, Rule::Constant(0.9));
        assert_eq!(p("rr:albedo:lum").rule, Rule::Albedo(Reduce::Luminance));
        let t = p("split:4+rr:throughput,depth=64");
        assert_eq!((t.split, t.rule, t.max_bounces), (Some(4.0), Rule::Throughput, Some(64)));
        assert!(p("split:2").rule == Rule::Mitsuba);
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
            let e = bad.parse::<Spec>().unwrap_err();
            assert_eq!(e.spec, bad);
            let msg = e.to_string();
            assert!(msg.contains("valid forms") && !msg.contains("--"), "{bad}: {msg}");
        }
    }

    #[test]
    fn display_round_trips() {
        for s in [
            "cutoff:0",
            "cutoff:5",
            "rr:constant:0.9",
            "rr:albedo",
            "rr:albedo:max",
            "rr:albedo:lum,start=2",
            "rr:throughput",
            "rr:mitsuba",
            "rr:cycles,min=0.05,max=0.9,depth=20",
            " rr:albedo,depth=4,start=0 ",
            "split:2",
            "split:2.5+rr:albedo,start=2",
            "split:1+rr:cycles",
        ] {
            let a = p(s);
            let text = a.to_string();
            assert_eq!(p(&text), a, "{s} → {text}");
            assert_eq!(p(&text).to_string(), text);
        }
        assert_eq!(p("rr:albedo:max").to_string(), "rr:albedo");
        assert_eq!(p("split:2").to_string(), "split:2+rr:mitsuba");
        assert_eq!(p(" rr:albedo,depth=4,start=0 ").to_string(), "rr:albedo,start=0,depth=4");
    }
}
