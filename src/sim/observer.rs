//! What a run shows of itself: every step end k = 0 … N, to an
//! [`Observer`] (the statistics' accumulator, a recorded trajectory). Its
//! own file, so that the step loop (`engine`) and the observers it feeds
//! (`accumulator`) both use it and neither uses the other's.

use crate::control::{ErrorState, Observation};
use crate::numeric::Lanes;
use crate::plant::{ArmKind, PaperArm};

/// One step end as an [`Observer`] sees it.
pub struct Step<'a, L: Lanes, K: ArmKind = PaperArm> {
    /// Step index k; t_k = k·dt.
    pub k: u64,
    /// t_k \[s\], from the integer index in f64.
    pub t: f64,
    /// The state in error coordinates (e, ė, I).
    pub x: &'a ErrorState<L, K>,
    /// What is monitored at t_k (model.md §6).
    pub obs: &'a Observation<L, K>,
    /// Per lane: 1 while the arm runs, 0 once it has diverged (its values
    /// are then meaningless and must not be folded in).
    pub alive: L::Wide,
    /// Where the drive's limits acted on the applied voltage (none in the
    /// ideal loop).
    pub drive: super::drive::DriveFlags<L::Wide>,
}

/// Receives every step end k = 0 … N of a run.
pub trait Observer<L: Lanes, K: ArmKind = PaperArm> {
    /// Called at each step end, k = 0 … N, in order.
    fn observe(&mut self, step: &Step<'_, L, K>);
}

impl<L: Lanes, K: ArmKind, O: Observer<L, K>> Observer<L, K> for &mut O {
    #[inline(always)]
    fn observe(&mut self, step: &Step<'_, L, K>) {
        (**self).observe(step)
    }
}
