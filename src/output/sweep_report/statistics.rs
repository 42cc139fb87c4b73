//! The statistics of the report: nearest-rank quantiles, Spearman's rank
//! correlation, and power laws fitted in log-log with their confidence
//! intervals. Plain functions of slices, with nothing of the report in them.

/// min, p50, p90, p99, max of the finite values (None if there are none).
pub(crate) fn quantiles(values: &[f64]) -> Option<[f64; 5]> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    // Nearest-rank quantile.
    let q = |p: f64| v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
    Some([v[0], q(0.5), q(0.9), q(0.99), v[v.len() - 1]])
}

/// Ranks 1..n with ties given their average rank.
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        let avg = (i + j) as f64 / 2.0 + 1.0;
        for k in i..=j {
            r[idx[k]] = avg;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation over the rows where both are finite; None
/// when fewer than 3 such rows or either side is constant.
pub(crate) fn spearman(x: &[f64], y: &[f64]) -> Option<f64> {
    let (a, b): (Vec<f64>, Vec<f64>) = x.iter().zip(y).filter(|(p, q)| p.is_finite() && q.is_finite()).map(|(p, q)| (*p, *q)).unzip();
    if a.len() < 3 {
        return None;
    }
    let (ra, rb) = (ranks(&a), ranks(&b));
    let n = ra.len() as f64;
    let (ma, mb) = (ra.iter().sum::<f64>() / n, rb.iter().sum::<f64>() / n);
    let cov: f64 = ra.iter().zip(&rb).map(|(p, q)| (p - ma) * (q - mb)).sum();
    let va: f64 = ra.iter().map(|p| (p - ma).powi(2)).sum();
    let vb: f64 = rb.iter().map(|q| (q - mb).powi(2)).sum();
    (va > 0.0 && vb > 0.0).then(|| cov / (va * vb).sqrt())
}

/// The p quantile (p > ½) of Student's t with `dof` degrees of freedom:
/// exact for 1 and 2, else the Cornish–Fisher expansion about the normal
/// quantile (within 4e-3 at dof 3 and 1e-3 from dof 5 at p = 0.975).
pub(crate) fn student_t_quantile(p: f64, dof: f64) -> f64 {
    if dof == 1.0 {
        return (std::f64::consts::PI * (p - 0.5)).tan();
    }
    if dof == 2.0 {
        return (2.0 * p - 1.0) / (2.0 * p * (1.0 - p)).sqrt();
    }
    // The normal quantile by Acklam's rational approximation.
    let z = {
        let (a, b, c, d) = (
            [-3.969683028665376e1, 2.209460984245205e2, -2.759285104469687e2, 1.38357751867269e2, -3.066479806614716e1, 2.506628277459239],
            [-5.447609879822406e1, 1.615858368580409e2, -1.556989798598866e2, 6.680131188771972e1, -1.328068155288572e1],
            [-7.784894002430293e-3, -3.223964580411365e-1, -2.400758277161838, -2.549732539343734, 4.374664141464968, 2.938163982698783],
            [7.784695709041462e-3, 3.224671290700398e-1, 2.445134137142996, 3.754408661907416],
        );
        let q = (-2.0 * (1.0 - p).ln()).sqrt();
        if p > 0.97575 {
            -(((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) / ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1.0)
        } else {
            let q = p - 0.5;
            let r = q * q;
            (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q
                / (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1.0)
        }
    };
    // Cornish–Fisher expansion of t in terms of z.
    let (z2, n) = (z * z, dof);
    let g1 = (z2 + 1.0) * z / 4.0;
    let g2 = ((5.0 * z2 + 16.0) * z2 + 3.0) * z / 96.0;
    let g3 = (((3.0 * z2 + 19.0) * z2 + 17.0) * z2 - 15.0) * z / 384.0;
    let g4 = ((((79.0 * z2 + 776.0) * z2 + 1482.0) * z2 - 1920.0) * z2 - 945.0) * z / 92160.0;
    z + g1 / n + g2 / (n * n) + g3 / (n * n * n) + g4 / (n * n * n * n)
}

/// A least-squares power law y ∝ x^p fitted in log-log: the exponent and its
/// 95% confidence half-width (Student's t, n − 2 degrees of freedom; None
/// with fewer than three points). The one-regressor case of
/// [`power_law_multi`], which the tests hold it to.
#[cfg(test)]
pub(crate) fn power_law(x: &[f64], y: &[f64]) -> Option<(f64, Option<f64>)> {
    power_law_multi(&[x.to_vec()], y).map(|fit| fit[0])
}

/// A least-squares power law y ∝ x₁^p₁ ⋯ x_k^p_k, fitted as a linear model
/// of ln y in the ln x_j: each exponent with its 95% confidence half-width
/// (Student's t with n − k − 1 degrees of freedom, from the residual
/// variance and (XᵀX)⁻¹; None when n = k + 1). Points where y or an x is
/// not positive are left out; None when the rest cannot determine the
/// exponents (too few points, or regressors that move together).
pub(crate) fn power_law_multi(xs: &[Vec<f64>], y: &[f64]) -> Option<Vec<(f64, Option<f64>)>> {
    use nalgebra::{DMatrix, DVector};
    let k = xs.len();
    let rows: Vec<usize> = (0..y.len()).filter(|&i| y[i] > 0.0 && xs.iter().all(|x| x.get(i).is_some_and(|v| *v > 0.0))).collect();
    let n = rows.len();
    if k == 0 || n < k + 1 {
        return None;
    }
    // Centred columns: the intercept drops out, and XᵀX is better conditioned.
    let mean = |f: &dyn Fn(usize) -> f64| rows.iter().map(|&i| f(i)).sum::<f64>() / n as f64;
    let x_means: Vec<f64> = xs.iter().map(|x| mean(&|i| x[i].ln())).collect();
    let y_mean = mean(&|i| y[i].ln());
    let design = DMatrix::from_fn(n, k, |r, j| xs[j][rows[r]].ln() - x_means[j]);
    let target = DVector::from_fn(n, |r, _| y[rows[r]].ln() - y_mean);
    let gram = design.transpose() * &design;
    // Regressors that move together leave XᵀX singular: no fit, not a wild one.
    let scale = gram.diagonal().max();
    let inverse = gram.clone().try_inverse().filter(|_| gram.determinant().abs() > 1e-12 * scale.powi(k as i32))?;
    let slopes = &inverse * design.transpose() * &target;
    let dof = n - k - 1;
    let ci = |j: usize| {
        (dof > 0).then(|| {
            let residual = (&target - &design * &slopes).norm_squared();
            student_t_quantile(0.975, dof as f64) * (residual / dof as f64 * inverse[(j, j)]).sqrt()
        })
    };
    Some((0..k).map(|j| (slopes[j], ci(j))).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn student_t_quantiles_match_the_tables() {
        // t_{0.975} for 1, 2, 3, 5, 10, 30 degrees of freedom (standard tables).
        for (dof, want) in [(1.0, 12.706), (2.0, 4.303), (3.0, 3.182), (5.0, 2.571), (10.0, 2.228), (30.0, 2.042)] {
            let got = student_t_quantile(0.975, dof);
            let tol = if dof == 3.0 { 5e-3 } else { 1e-3 };
            assert!((got - want).abs() < tol, "dof {dof}: {got} vs {want}");
        }
        assert!((student_t_quantile(0.975, 1e9) - 1.95996).abs() < 1e-4);
    }

    #[test]
    fn a_power_law_is_recovered_with_a_confidence_interval_that_covers_it() {
        let x: Vec<f64> = (1..=6).map(|k| 10f64.powf(k as f64 / 2.0)).collect();
        let exact: Vec<f64> = x.iter().map(|v| 3.0 * v.powf(0.5)).collect();
        let (p, ci) = power_law(&x, &exact).unwrap();
        assert!((p - 0.5).abs() < 1e-12 && ci.unwrap() < 1e-9, "{p} ± {ci:?}");
        // With multiplicative noise the interval is wider and still covers ½.
        let noisy: Vec<f64> = exact.iter().zip([1.1, 0.93, 1.05, 0.97, 1.08, 0.95]).map(|(y, f)| y * f).collect();
        let (p, ci) = power_law(&x, &noisy).unwrap();
        let ci = ci.unwrap();
        assert!(ci > 0.0 && (p - 0.5).abs() < ci, "{p} ± {ci}");
        assert_eq!(power_law(&[1.0, 1.0], &[2.0, 3.0]), None, "no spread in x");
    }

    #[test]
    fn a_factorial_grid_gives_each_parameter_its_own_exponent() {
        // y = 2 a^0.5 b^−1 on a 3 × 3 grid: a fit against a alone would mix b in.
        let (mut a, mut b) = (Vec::new(), Vec::new());
        for i in 0..3 {
            for j in 0..3 {
                a.push(10f64.powi(i));
                b.push(2f64.powi(j));
            }
        }
        let y: Vec<f64> = a.iter().zip(&b).map(|(a, b)| 2.0 * a.sqrt() / b).collect();
        let fit = power_law_multi(&[a.clone(), b.clone()], &y).unwrap();
        assert!((fit[0].0 - 0.5).abs() < 1e-12 && (fit[1].0 + 1.0).abs() < 1e-12, "{fit:?}");
        assert!(fit.iter().all(|(_, ci)| ci.unwrap() < 1e-9));
        // One regressor: the same as the one-dimensional fit.
        let one = power_law_multi(&[a.clone()], &y).unwrap()[0];
        let (p, ci) = power_law(&a, &y).unwrap();
        assert!((one.0 - p).abs() < 1e-15 && (one.1.unwrap() - ci.unwrap()).abs() < 1e-15);
        // Two regressors that move together cannot be told apart.
        let twice: Vec<f64> = a.iter().map(|v| v * v).collect();
        assert_eq!(power_law_multi(&[a, twice], &y), None);
    }

    #[test]
    fn quantiles_are_nearest_rank_and_ignore_non_finite_values() {
        let v: Vec<f64> = (1..=100).map(|i| i as f64).chain([f64::NAN, f64::INFINITY]).collect();
        assert_eq!(quantiles(&v), Some([1.0, 50.0, 90.0, 99.0, 100.0]));
        assert_eq!(quantiles(&[f64::NAN]), None);
    }
}
