//! CMA-ES (Hansen's covariance matrix adaptation evolution strategy,
//! (μ/μ_w, λ) with rank-one and rank-μ updates and step-size control by the
//! evolution path) maximizing a function over the unit cube [0, 1]^n, with
//! bound handling by repair (a candidate outside the cube is evaluated, and
//! enters the update, at its projection onto the cube) and IPOP restarts (a
//! stalled run restarts from a fresh random mean with twice the
//! population). Every generation is handed to the caller as one batch, so
//! that the arms of a generation run together on a sweep backend.
//!
//! Deterministic: the normal draws come from the counter-based generator
//! of [`super::sampling`] keyed by the seed, so a seed and a budget give
//! the same points in the same order on any machine and thread count.
//!
//! Written here rather than taken from a crate: the search needs the whole
//! generation at once (to batch it on the GPU or the CPU lanes), repair to
//! the box, IPOP and a draw stream that is a pure function of (seed,
//! generation, candidate); the crates available do one or two of these.

use super::sampling::ArmStream;
use nalgebra::{DMatrix, DVector, SymmetricEigen};

/// Settings of a search.
#[derive(Clone, Copy, Debug)]
pub(crate) struct CmaSettings {
    pub seed: u64,
    /// Evaluations in all (the last generation is cut to fit).
    pub budget: u64,
    /// The first run's population (IPOP doubles it at each restart).
    pub population: usize,
    /// The first run's step size, in units of the cube's side.
    pub sigma0: f64,
}

/// One evaluated point: its generation (counted over restarts), the run it
/// belongs to (0 the first, then the restarts), the point and its value.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Evaluation {
    pub generation: u64,
    pub restart: u32,
    pub x: Vec<f64>,
    pub value: f64,
}

/// The default population for n dimensions, 4 + ⌊3 ln n⌋ (Hansen), at least
/// `at_least`, rounded up to a multiple of `multiple` (the backend's lanes).
pub(crate) fn default_population(n: usize, at_least: usize, multiple: usize) -> usize {
    let lambda = (4 + (3.0 * (n.max(1) as f64).ln()).floor() as usize).max(at_least).max(2);
    lambda.div_ceil(multiple.max(1)) * multiple.max(1)
}

/// The relative improvement of a run's best value that counts as progress.
pub(crate) const IMPROVEMENT: f64 = 1e-3;

/// The strategy's state for one run (one restart).
struct Run {
    n: usize,
    lambda: usize,
    mu: usize,
    weights: Vec<f64>,
    mu_eff: f64,
    c_sigma: f64,
    d_sigma: f64,
    c_c: f64,
    c_1: f64,
    c_mu: f64,
    chi_n: f64,
    mean: DVector<f64>,
    sigma: f64,
    c: DMatrix<f64>,
    /// C = B diag(d²) Bᵀ.
    b: DMatrix<f64>,
    d: DVector<f64>,
    p_sigma: DVector<f64>,
    p_c: DVector<f64>,
    generations: u64,
    best: f64,
    /// Generations since `best` last improved.
    stalled: u64,
}

impl Run {
    fn new(mean: &[f64], lambda: usize, sigma: f64) -> Run {
        let n = mean.len();
        let nf = n as f64;
        let mu = lambda / 2;
        let raw: Vec<f64> = (0..mu).map(|i| (mu as f64 + 0.5).ln() - ((i + 1) as f64).ln()).collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let c_1 = 2.0 / ((nf + 1.3).powi(2) + mu_eff);
        let c_mu = (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((nf + 2.0).powi(2) + mu_eff));
        Run {
            n,
            lambda,
            mu,
            weights,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n: nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf)),
            mean: DVector::from_column_slice(mean),
            sigma,
            c: DMatrix::identity(n, n),
            b: DMatrix::identity(n, n),
            d: DVector::from_element(n, 1.0),
            p_sigma: DVector::zeros(n),
            p_c: DVector::zeros(n),
            generations: 0,
            best: f64::NEG_INFINITY,
            stalled: 0,
        }
    }

    /// Candidate k of this generation, repaired into the cube.
    fn candidate(&self, normals: &[f64]) -> Vec<f64> {
        let z = DVector::from_column_slice(normals);
        let y = &self.b * self.d.component_mul(&z);
        (0..self.n).map(|i| (self.mean[i] + self.sigma * y[i]).clamp(0.0, 1.0)).collect()
    }

    /// The update from a full generation of (point, value), maximizing.
    fn update(&mut self, points: &[Vec<f64>], values: &[f64]) {
        let n = self.n;
        let mut order: Vec<usize> = (0..points.len()).collect();
        // Descending value; NaN (no value) last; ties by candidate order.
        order.sort_by(|&a, &b| rank_key(values[b]).total_cmp(&rank_key(values[a])).then(a.cmp(&b)));
        let old_mean = self.mean.clone();
        let ys: Vec<DVector<f64>> =
            order.iter().take(self.mu).map(|&k| (DVector::from_column_slice(&points[k]) - &old_mean) / self.sigma).collect();
        let mut y_w = DVector::zeros(n);
        for (w, y) in self.weights.iter().zip(&ys) {
            y_w += y * *w;
        }
        self.mean = &old_mean + &y_w * self.sigma;
        // C^{-1/2} y_w = B diag(1/d) Bᵀ y_w.
        let inv_sqrt_c_y = &self.b * (self.b.transpose() * &y_w).component_div(&self.d);
        self.p_sigma = &self.p_sigma * (1.0 - self.c_sigma) + inv_sqrt_c_y * (self.c_sigma * (2.0 - self.c_sigma) * self.mu_eff).sqrt();
        self.generations += 1;
        let norm_ps = self.p_sigma.norm();
        let h_sigma =
            norm_ps / (1.0 - (1.0 - self.c_sigma).powi(2 * self.generations as i32)).sqrt() < (1.4 + 2.0 / (n as f64 + 1.0)) * self.chi_n;
        let h = if h_sigma { 1.0 } else { 0.0 };
        self.p_c = &self.p_c * (1.0 - self.c_c) + &y_w * (h * (self.c_c * (2.0 - self.c_c) * self.mu_eff).sqrt());
        let mut rank_mu = DMatrix::zeros(n, n);
        for (w, y) in self.weights.iter().zip(&ys) {
            rank_mu += y * y.transpose() * *w;
        }
        let rank_one = &self.p_c * self.p_c.transpose() + &self.c * ((1.0 - h) * self.c_c * (2.0 - self.c_c));
        self.c = &self.c * (1.0 - self.c_1 - self.c_mu) + rank_one * self.c_1 + rank_mu * self.c_mu;
        // Symmetric by construction; enforce it against rounding before the
        // decomposition.
        self.c = (&self.c + self.c.transpose()) * 0.5;
        self.sigma *= ((self.c_sigma / self.d_sigma) * (norm_ps / self.chi_n - 1.0)).exp();
        let eigen = SymmetricEigen::new(self.c.clone());
        self.b = eigen.eigenvectors;
        self.d = eigen.eigenvalues.map(|v| v.max(1e-300).sqrt());
        // Progress is an improvement of the run's best by more than
        // IMPROVEMENT of it: creeping along a face by 1e-6 is a stall, and
        // the budget is better spent on a restart.
        let best = values.iter().copied().map(rank_key).fold(f64::NEG_INFINITY, f64::max);
        if best > self.best + IMPROVEMENT * self.best.abs() || self.best == f64::NEG_INFINITY {
            self.stalled = 0;
        } else {
            self.stalled += 1;
        }
        self.best = self.best.max(best);
    }

    /// Whether this run has converged or stalled (IPOP's restart criteria):
    /// the search distribution is smaller than 1e-7 of the cube, no
    /// improvement by more than [`IMPROVEMENT`] in 10 + 30n/λ generations,
    /// or C is ill-conditioned.
    fn finished(&self) -> bool {
        let d_max = self.d.max();
        let d_min = self.d.min();
        self.sigma * d_max < 1e-7
            || self.stalled > 10 + (30 * self.n).div_ceil(self.lambda) as u64
            || (d_max / d_min).powi(2) > 1e14
            || !self.sigma.is_finite()
    }
}

/// The value used to rank: +∞ (a diverged arm) is the best there is, NaN
/// (no value) the worst.
fn rank_key(v: f64) -> f64 {
    if v.is_nan() {
        f64::NEG_INFINITY
    } else {
        v
    }
}

/// A standard normal from two uniform draws (Box–Muller).
fn normal(stream: &ArmStream, draw: u32) -> f64 {
    let u1 = 1.0 - stream.uniform(draw);
    let u2 = stream.uniform(draw + 1);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The key of the search's draws: not the sampler's (seed, i) streams.
fn search_key(seed: u64) -> u64 {
    seed ^ 0x9E37_79B9_7F4A_7C15
}

/// Maximizes over [0, 1]^n, starting from `mean`: `evaluate(generation,
/// restart, points)` returns one value per point (NaN: no value; +∞: the best
/// possible, e.g. a diverged arm). Returns every evaluation, in order.
pub(crate) fn maximize<E>(
    mean: &[f64],
    settings: &CmaSettings,
    mut evaluate: impl FnMut(u64, u32, &[Vec<f64>]) -> Result<Vec<f64>, E>,
) -> Result<Vec<Evaluation>, E> {
    let n = mean.len();
    let mut out: Vec<Evaluation> = Vec::new();
    let mut run = Run::new(mean, settings.population.max(2), settings.sigma0);
    let mut restart = 0u32;
    let mut generation = 0u64;
    while (out.len() as u64) < settings.budget && n > 0 {
        let left = (settings.budget - out.len() as u64) as usize;
        let size = run.lambda.min(left);
        let stream = ArmStream::new(search_key(settings.seed), generation);
        let points: Vec<Vec<f64>> = (0..size)
            .map(|k| {
                let normals: Vec<f64> = (0..n).map(|i| normal(&stream, (2 * (k * n + i)) as u32)).collect();
                run.candidate(&normals)
            })
            .collect();
        let values = evaluate(generation, restart, &points)?;
        assert_eq!(values.len(), points.len(), "one value per point");
        for (x, value) in points.iter().zip(&values) {
            out.push(Evaluation { generation, restart, x: x.clone(), value: *value });
        }
        generation += 1;
        if size < run.lambda {
            break;
        }
        run.update(&points, &values);
        if run.finished() {
            restart += 1;
            let stream = ArmStream::new(search_key(settings.seed) ^ 0x5245_5354_4152_5400, restart as u64);
            let fresh: Vec<f64> = (0..n).map(|i| stream.uniform(i as u32)).collect();
            run = Run::new(&fresh, run.lambda * 2, settings.sigma0);
        }
    }
    Ok(out)
}

/// The index of the largest value (the first of equals; NaN is no value).
pub(crate) fn best_index(values: &[f64]) -> Option<usize> {
    let mut best: Option<usize> = None;
    for (k, v) in values.iter().enumerate() {
        if !v.is_nan() && best.is_none_or(|b| *v > values[b]) {
            best = Some(k);
        }
    }
    best
}

/// The best evaluation (the first of equals), if any has a value.
#[cfg(test)]
fn best(evaluations: &[Evaluation]) -> Option<&Evaluation> {
    best_index(&evaluations.iter().map(|e| e.value).collect::<Vec<_>>()).map(|k| &evaluations[k])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(seed: u64, budget: u64, n: usize) -> CmaSettings {
        CmaSettings { seed, budget, population: default_population(n, 8, 8), sigma0: 0.3 }
    }

    fn run(f: impl Fn(&[f64]) -> f64, n: usize, budget: u64) -> Vec<Evaluation> {
        let evaluate = |_: u64, _: u32, pts: &[Vec<f64>]| -> Result<Vec<f64>, ()> { Ok(pts.iter().map(|x| f(x)).collect()) };
        maximize(&vec![0.5; n], &settings(3, budget, n), evaluate).unwrap()
    }

    /// A maximum at a known corner: a tilted plane with interactions, whose
    /// maximum over the cube is the vertex (1, 0, 1, 0, …).
    #[test]
    fn finds_the_corner_of_a_tilted_objective() {
        let n = 10;
        let f = |x: &[f64]| (0..x.len()).map(|i| if i % 2 == 0 { x[i] } else { -x[i] }).sum::<f64>() + 0.3 * x[0] * x[2];
        let evals = run(f, n, 2000);
        let b = best(&evals).unwrap();
        let corner: Vec<f64> = (0..n).map(|i| if i % 2 == 0 { 1.0 } else { 0.0 }).collect();
        let distance = b.x.iter().zip(&corner).map(|(a, c)| (a - c).abs()).fold(0.0, f64::max);
        assert!(distance < 1e-3, "best {:?} (value {}) is {distance} from the corner", b.x, b.value);
        assert!(f(&corner) - b.value < 1e-3, "{} against {}", b.value, f(&corner));
    }

    /// A maximum at a known interior point of a rotated, badly scaled
    /// quadratic: CMA-ES must learn the covariance.
    #[test]
    fn finds_the_interior_maximum_of_a_rotated_ellipsoid() {
        let n = 6;
        let target: Vec<f64> = (0..n).map(|i| 0.2 + 0.1 * i as f64).collect();
        let t = target.clone();
        let f = move |x: &[f64]| {
            let d: Vec<f64> = x.iter().zip(&t).map(|(a, b)| a - b).collect();
            // Rotated coordinates (pairs mixed at 45°), scales 1 to 1e3.
            (0..n)
                .map(|i| {
                    let u = if i % 2 == 0 { d[i] + d[(i + 1) % n] } else { d[i] - d[i - 1] };
                    -10f64.powf(3.0 * i as f64 / (n - 1) as f64) * u * u
                })
                .sum::<f64>()
        };
        let evals = run(f, n, 4000);
        let b = best(&evals).unwrap();
        let distance = b.x.iter().zip(&target).map(|(a, c)| (a - c).abs()).fold(0.0, f64::max);
        assert!(distance < 1e-4, "best {:?} is {distance} from {target:?}", b.x);
    }

    #[test]
    fn the_same_seed_gives_the_same_points_and_another_seed_others() {
        let f = |x: &[f64]| -(x[0] - 0.3).powi(2) - (x[1] - 0.6).powi(2) - x[2];
        let evaluate = |_: u64, _: u32, pts: &[Vec<f64>]| -> Result<Vec<f64>, ()> { Ok(pts.iter().map(|x| f(x)).collect()) };
        let a = maximize(&[0.5; 3], &settings(7, 300, 3), evaluate).unwrap();
        let b = maximize(&[0.5; 3], &settings(7, 300, 3), evaluate).unwrap();
        let c = maximize(&[0.5; 3], &settings(8, 300, 3), evaluate).unwrap();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_eq!(a.len(), 300, "the budget is spent exactly");
    }

    #[test]
    fn points_stay_in_the_cube_and_a_diverged_point_is_the_best() {
        // +∞ beyond x0 > 0.9: a diverging region is the worst case found.
        let f = |x: &[f64]| if x[0] > 0.9 { f64::INFINITY } else { x[0] };
        let evals = run(f, 4, 600);
        assert!(evals.iter().all(|e| e.x.iter().all(|v| (0.0..=1.0).contains(v))));
        assert_eq!(best(&evals).unwrap().value, f64::INFINITY);
    }

    #[test]
    fn a_stalled_run_restarts_with_a_larger_population() {
        // A flat function stalls at once: IPOP must restart and double λ.
        let evals = run(|_| 1.0, 5, 3000);
        let restarts = evals.iter().map(|e| e.restart).max().unwrap();
        assert!(restarts >= 1, "no restart on a flat function");
        let first = evals.iter().filter(|e| e.restart == 0 && e.generation == 0).count();
        let second_gen = evals.iter().find(|e| e.restart == 1).unwrap().generation;
        let second = evals.iter().filter(|e| e.generation == second_gen).count();
        assert_eq!(second, 2 * first);
    }
}
