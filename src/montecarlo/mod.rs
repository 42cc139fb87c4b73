//! Monte Carlo over the uncertainty box: arm i drawn from (seed, i)
//! ([`sampling`]), batches of arms run on a backend ([`sweep`]), one row per
//! arm in an Arrow file ([`results`]) described by its [`run_info`], a
//! sweep cut into shards ([`shard`], also as a Slurm job array: [`slurm`]),
//! its step size checked at dt/2 ([`dt_check`]), its checkpoint continued
//! after a crash ([`resume`]), shard files merged
//! ([`merge`]), backends held against each other
//! ([`validation`]); a scenario's single arm, recorded ([`single`]); and the
//! worst-case search over the sampled ranges ([`worst`], by [`cmaes`]); a
//! backend lost on purpose for tests ([`fault`]).

pub(crate) mod chain;
pub(crate) mod chain_worst;
pub(crate) mod checks;
pub(crate) mod cmaes;
pub(crate) mod dt_check;
pub(crate) mod fault;
pub(crate) mod margin;
pub(crate) mod merge;
pub(crate) mod results;
pub(crate) mod resume;
pub(crate) mod run_info;
pub(crate) mod sampling;
pub(crate) mod shard;
pub(crate) mod single;
pub(crate) mod slurm;
pub(crate) mod sweep;
pub(crate) mod validation;
pub(crate) mod worst;
