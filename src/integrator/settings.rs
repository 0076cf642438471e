//! The path tracer's settings (Mitsuba's `path` integrator parameters plus roulette's own):
//! what a scene file's `<integrator>` says, overridden by the command line, and given to
//! [`super::PathIntegrator::new`]. The scene never holds them.

use super::termination::learned::LearnedSpec;
use super::termination::spec::{Spec, SpecError};
use crate::sampler::SamplerKind;
use crate::scene::error::SceneError;
use crate::scene::IntegratorDesc;
use std::fmt;
use std::str::FromStr;

/// Settings of the `path` integrator, in Mitsuba's terms.
#[derive(Clone, Debug, PartialEq)]
pub struct PathSettings {
    /// Mitsuba's max_depth (number of scattering events + 1); None = unbounded (−1).
    pub max_depth: Option<u32>,
    /// The depth at which roulette rules without an explicit `start` begin.
    pub rr_depth: u32,
    pub hide_emitters: bool,
    /// Which estimators of direct light are used (MIS by default, as Mitsuba).
    pub sampling: Sampling,
    /// How paths end (default: Mitsuba's roulette from rr_depth).
    pub termination: Spec,
    /// Choice or splitting at smooth dielectrics.
    pub dielectric: DielectricMode,
    /// A learned termination named by the scene file (`ears`, `adrrs`, …), rendered by
    /// [`crate::render::learned`]; `termination` is then the rule it pretrains with.
    pub learned: Option<LearnedSpec>,
    /// How the render draws its numbers (`<sampler type>` or `--sampler`).
    pub sampler: SamplerKind,
}

impl Default for PathSettings {
    fn default() -> Self {
        PathSettings {
            max_depth: None,
            rr_depth: 5,
            hide_emitters: false,
            sampling: Sampling::Mis,
            termination: Spec::default(),
            dielectric: DielectricMode::Select,
            learned: None,
            sampler: SamplerKind::Independent,
        }
    }
}

impl PathSettings {
    /// The settings a scene file's `<integrator>` gives (a bad `termination` is an error at
    /// its location in the file).
    pub fn from_desc(d: &IntegratorDesc) -> Result<PathSettings, SceneError> {
        let (termination, learned) = match &d.termination {
            None => (Spec::default(), None),
            Some((s, loc)) if LearnedSpec::is_learned(s) => {
                let l = s.parse::<LearnedSpec>().map_err(|e| SceneError::at(loc, format!("termination {e}")))?;
                (Spec::default(), Some(l))
            }
            Some((s, loc)) => {
                (s.parse().map_err(|e: SpecError| SceneError::at(loc, format!("termination {e}")))?, None)
            }
        };
        Ok(PathSettings {
            max_depth: d.max_depth,
            rr_depth: d.rr_depth,
            hide_emitters: d.hide_emitters,
            termination,
            learned,
            sampler: d.sampler,
            ..PathSettings::default()
        })
    }

    /// The start of roulette in force (the rule's own or `rr_depth`).
    pub fn roulette_start(&self) -> u32 {
        self.termination.resolved_start(self.rr_depth)
    }

    /// The render is biased by construction: a cutoff, a `depth=` limit or a finite max_depth.
    pub fn is_biased(&self) -> bool {
        self.termination.is_biased() || self.max_depth.is_some()
    }
}

/// What happens at a smooth dielectric (and thin dielectric) interface.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DielectricMode {
    /// Choose reflection with probability F, refraction with 1 − F (weight / probability).
    Select,
    /// Trace both, weighted F and 1 − F, for the first K dielectric events; then select.
    Split(u32),
}

impl fmt::Display for DielectricMode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DielectricMode::Select => f.write_str("select"),
            DielectricMode::Split(k) => write!(f, "split:{k}"),
        }
    }
}

impl FromStr for DielectricMode {
    type Err = SpecError;
    /// `select`, `split` (K = 2) or `split:K` (K ≤ 64).
    fn from_str(s: &str) -> Result<Self, SpecError> {
        let err = |reason: String| SpecError { spec: s.to_string(), reason };
        match s.trim().split_once(':') {
            None if s.trim() == "select" => Ok(DielectricMode::Select),
            None if s.trim() == "split" => Ok(DielectricMode::Split(2)),
            Some(("split", k)) => match k.parse::<u32>() {
                Ok(k) if k <= 64 => Ok(DielectricMode::Split(k)),
                _ => Err(err(format!(
                    "split:{k}: K must be an integer in 0..=64; valid forms are select, split, split:K"
                ))),
            },
            _ => Err(err("valid forms are select, split, split:K".into())),
        }
    }
}

/// How direct light is estimated at each vertex.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sampling {
    /// Light sampling and BSDF sampling, combined with the power heuristic.
    Mis,
    /// Light sampling only; emitters hit by BSDF-sampled rays count only after delta bounces.
    Light,
    /// BSDF sampling only (point lights are then invisible).
    Bsdf,
}

impl fmt::Display for Sampling {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Sampling::Mis => "mis",
            Sampling::Light => "light",
            Sampling::Bsdf => "bsdf",
        })
    }
}

impl FromStr for Sampling {
    type Err = SpecError;
    fn from_str(s: &str) -> Result<Self, SpecError> {
        match s.trim() {
            "mis" => Ok(Sampling::Mis),
            "light" => Ok(Sampling::Light),
            "bsdf" => Ok(Sampling::Bsdf),
            _ => Err(SpecError { spec: s.to_string(), reason: "valid forms are mis, light, bsdf".into() }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn modes_round_trip() {
        for s in ["select", "split:0", "split:2", "split:64"] {
            let m: DielectricMode = s.parse().unwrap();
            assert_eq!(m.to_string(), s);
        }
        assert_eq!("split".parse::<DielectricMode>().unwrap(), DielectricMode::Split(2));
        assert!("split:65".parse::<DielectricMode>().is_err());
        assert!("mirror".parse::<DielectricMode>().is_err());
        for s in ["mis", "light", "bsdf"] {
            assert_eq!(s.parse::<Sampling>().unwrap().to_string(), s);
        }
        assert!("both".parse::<Sampling>().is_err());
    }
}
