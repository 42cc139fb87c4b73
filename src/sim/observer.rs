//! What a run shows of itself: every step end k = 0 … N, to an
//! [`Observer`] (the statistics' accumulator, a recorded trajectory). Its
//! own file, so that the step loop (`engine`) and the observers it feeds
//! (`accumulator`) both use it and neither uses the other's.

use crate::control::{ErrorState, Observation};
use crate::numeric::Lanes;

/// One step end as an [`Observer`] sees it.
pub struct Step<'a, L: Lanes> {
    /// Step index k; t_k = k·dt.
    pub k: u64,
    /// t_k \[s\], from the integer index in f64.
    pub t: f64,
    /// The state in error coordinates (e, ė, I).
    pub x: &'a ErrorState<L>,
    /// What is monitored at t_k (model.md §6).
    pub obs: &'a Observation<L>,
    /// Per lane: 1 while the arm runs, 0 once it has diverged (its values
    /// are then meaningless and must not be folded in).
    pub alive: L::Wide,
}

/// Receives every step end k = 0 … N of a run.
pub trait Observer<L: Lanes> {
    /// Called at each step end, k = 0 … N, in order.
    fn observe(&mut self, step: &Step<'_, L>);
}

impl<L: Lanes, O: Observer<L>> Observer<L> for &mut O {
    #[inline(always)]
    fn observe(&mut self, step: &Step<'_, L>) {
        (**self).observe(step)
    }
}
