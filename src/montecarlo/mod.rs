//! Monte Carlo over the uncertainty box: arm i drawn from (seed, i)
//! ([`sampling`]), batches of arms run on a backend ([`sweep`]), one row per
//! arm in an Arrow file ([`results`]) described by its [`run_info`], a
//! sweep cut into shards ([`shard`], also as a Slurm job array: [`slurm`]),
//! its checkpoint continued after a crash ([`resume`]), shard files merged
//! ([`merge`]), backends held against each other
//! ([`validation`]); a scenario's single arm, recorded ([`single`]); and the
//! worst-case search over the sampled ranges ([`worst`], by [`cmaes`]); a
//! backend lost on purpose for tests ([`fault`]).

pub mod checks;
pub mod cmaes;
pub mod fault;
pub mod merge;
pub mod results;
pub mod resume;
pub mod run_info;
pub mod sampling;
pub mod shard;
pub mod single;
pub mod slurm;
pub mod sweep;
pub mod validation;
pub mod worst;
