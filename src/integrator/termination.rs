//! Path termination: the one place that decides whether a path goes on.
//!
//! A strategy looks at the state of the path after a bounce has been sampled and returns a
//! factor q. q < 1 plays Russian roulette (survive with probability q, weight 1/q); q = 1
//! continues. Any 0 < q ≤ 1 leaves the estimator unbiased: E = q·(X/q) + (1 − q)·0 = X.
//!
//! The default is Mitsuba 3's rule: from depth `rr_depth` on, q = min(max(throughput)·η², 0.95).

use crate::math::{max_comp, Color};

/// What a strategy may look at, after the bounce at `depth` was sampled.
#[derive(Clone, Copy, Debug)]
pub struct PathState {
    /// Index of the vertex just scattered at (0 = first surface seen by the camera).
    pub depth: u32,
    /// Throughput including this bounce's sample weight (and all earlier 1/q factors).
    pub throughput: Color,
    /// Product of squared relative indices of refraction crossed so far.
    pub eta2: f32,
}

/// Mitsuba 3's roulette, applied from `rr_depth` on.
#[derive(Clone, Copy, Debug)]
pub struct MitsubaRoulette {
    pub rr_depth: u32,
}

impl MitsubaRoulette {
    /// The continuation factor q ∈ [0, 1].
    #[inline]
    pub fn factor(&self, s: &PathState) -> f32 {
        if s.depth < self.rr_depth {
            return 1.0;
        }
        (max_comp(s.throughput) * s.eta2).min(0.95)
    }
}
