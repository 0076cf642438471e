//! Counters of a render's paths: rays, how paths ended, their lengths, roulette weights and
//! splits. Each tile keeps its own and they are merged in tile order.

/// Whether paths are counted (how they end, their lengths, roulette weights, splits). Only the
/// `no-path-stats` feature turns it off, to measure what the counting costs (BENCHMARKS.md).
pub const PATH_STATS: bool = !cfg!(feature = "no-path-stats");

/// Bins of the path-length histogram (the last collects everything longer).
pub const HIST_BINS: usize = 65;

/// Why a path ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum End {
    Escape,
    Absorb,
    Roulette,
    Cutoff,
}

/// Counters of one thread's work, merged at the end of a render.
#[derive(Clone, Debug)]
pub struct PathStats {
    pub samples: u64,
    pub rays: u64,
    pub shadow_rays: u64,
    pub nonfinite: u64,
    pub ended: [u64; 4],
    /// Number of scattering events per path.
    pub length_hist: [u64; HIST_BINS],
    /// Sum of scattering events over all paths (exact, unlike the capped histogram).
    pub length_sum: u64,
    pub roulette_weight_sum: f64,
    pub roulette_weight_max: f64,
    pub roulette_survivals: u64,
    /// Extra continuations created by splitting (primary-hit and dielectric).
    pub splits: u64,
    /// Decisions after the first hit (the rays leaving vertices, every decision, ended or
    /// not) and the sum of their factors q: the learned driver's mean factor.
    pub decisions: u64,
    pub decision_q_sum: f64,
}

impl Default for PathStats {
    fn default() -> Self {
        PathStats {
            samples: 0,
            rays: 0,
            shadow_rays: 0,
            nonfinite: 0,
            ended: [0; 4],
            length_hist: [0; HIST_BINS],
            length_sum: 0,
            roulette_weight_sum: 0.0,
            roulette_weight_max: 0.0,
            roulette_survivals: 0,
            splits: 0,
            decisions: 0,
            decision_q_sum: 0.0,
        }
    }
}

impl PathStats {
    pub fn merge(&mut self, o: &PathStats) {
        self.samples += o.samples;
        self.rays += o.rays;
        self.shadow_rays += o.shadow_rays;
        self.nonfinite += o.nonfinite;
        for i in 0..4 {
            self.ended[i] += o.ended[i];
        }
        for i in 0..HIST_BINS {
            self.length_hist[i] += o.length_hist[i];
        }
        self.length_sum += o.length_sum;
        self.roulette_weight_sum += o.roulette_weight_sum;
        self.roulette_weight_max = self.roulette_weight_max.max(o.roulette_weight_max);
        self.roulette_survivals += o.roulette_survivals;
        self.splits += o.splits;
        self.decisions += o.decisions;
        self.decision_q_sum += o.decision_q_sum;
    }

    #[inline]
    pub(crate) fn end(&mut self, why: End, bounces: u32) {
        if !PATH_STATS {
            return;
        }
        self.ended[why as usize] += 1;
        self.length_hist[(bounces as usize).min(HIST_BINS - 1)] += 1;
        self.length_sum += bounces as u64;
    }

    pub fn paths(&self) -> u64 {
        self.ended.iter().sum()
    }

    pub fn mean_path_length(&self) -> f64 {
        self.length_sum as f64 / self.paths().max(1) as f64
    }
}
