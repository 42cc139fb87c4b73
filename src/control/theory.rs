//! Theorem 3.1 and Remark 3.1 (and Theorem 2.1 as the ε = 0 case), per arm,
//! from the arm's true parameters; and the designer's `A_box` from the design
//! box alone (model.md §7).

use crate::plant::{mass_matrix_at_cos, ArmParams, N_JOINTS};

/// Lower and upper bounds of every physical parameter: the design box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamBox {
    pub lo: ArmParams<f64>,
    pub hi: ArmParams<f64>,
}

impl ParamBox {
    pub fn contains(&self, p: &ArmParams<f64>) -> bool {
        let (lo, hi, v) = (self.lo.to_array(), self.hi.to_array(), p.to_array());
        (0..v.len()).all(|i| lo[i] <= v[i] && v[i] <= hi[i])
    }
}

/// The inertia extremes m1 = min_q λ_min M(q), m2 = max_q λ_max M(q) of eq. (12).
/// M depends on q only through c2 = cos q2 and both extremes lie at c2 = ±1.
pub(crate) fn inertia_bounds(p: &ArmParams<f64>) -> (f64, f64) {
    let (min_a, max_a) = mass_matrix_at_cos(p, 1.0).sym_eigenvalues();
    let (min_b, max_b) = mass_matrix_at_cos(p, -1.0).sym_eigenvalues();
    (min_a.min(min_b), max_a.max(max_b))
}

/// The constants of Lemma 2.1 and Theorem 3.1 for one arm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Theory {
    pub m1: f64,
    pub m2: f64,
    pub lambda1: f64,
    pub lambda2: f64,
    pub lambda3: f64,
    pub lambda: f64,
    /// 𝒜 = ε/(λ1 λ) (eq. 49).
    pub a: f64,
    /// ℬ = (λ2/λ1)‖x(0)‖² − 𝒜 (eq. 50).
    pub b: f64,
    /// √𝒜: ultimate bound on ‖r‖ (eq. 58, t → ∞).
    pub r_ult_pred: f64,
    /// n√𝒜/α: ultimate bound on ‖e‖ (eq. 59, t → ∞).
    pub e_ult_pred: f64,
    /// √(2ε/(λ m1)): the same Lyapunov argument with ½ m1 ‖r‖² ≤ V.
    pub r_ult_tight: f64,
    /// ε/λ: the ultimate bound on V that V̇ ≤ −λV + ε gives (model.md §11).
    pub v_ult_pred: f64,
}

impl Theory {
    /// ‖r(t)‖ ≤ (𝒜 + ℬ e^{−λt})^{1/2} (eq. 48).
    pub fn envelope_r(&self, t: f64) -> f64 {
        // soft_exp: the same algorithm as the kernel's f64 path (`envelope_r`).
        (self.a + self.b * crate::numeric::soft_math::soft_exp(-self.lambda * t)).max(0.0).sqrt()
    }
}

/// Inputs of Theorem 3.1 that do not come from the arm's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TheoryInputs {
    pub alpha: f64,
    pub k_l: f64,
    pub k_e: f64,
    /// k̲ of the robust law; for Theorem 2.1 (exact model) pass the arm's
    /// smallest torque constant so that λ3 = min(k_L, k_E) (eq. 29).
    pub k_lower: f64,
    /// ε = ε_L + ε_E (eq. 51); 0 for Theorem 2.1.
    pub eps: f64,
    /// ‖x(0)‖ with x = (r, η) (eq. 26).
    pub x0_norm: f64,
}

/// Theorem 3.1 from the inertia extremes and inductance bounds.
pub(crate) fn theory_from_bounds(m1: f64, m2: f64, l_min: f64, l_max: f64, lambda3: f64, inp: &TheoryInputs) -> Theory {
    let lambda1 = 0.5 * m1.min(l_min); // eq. (27)
    let lambda2 = 0.5 * m2.max(l_max); // eq. (28)
    let lambda = lambda3 / lambda2; // eq. (30)
    let a = inp.eps / (lambda1 * lambda); // eq. (49)
    let b = lambda2 / lambda1 * inp.x0_norm * inp.x0_norm - a; // eq. (50)
    let r_ult_pred = a.sqrt();
    Theory {
        m1,
        m2,
        lambda1,
        lambda2,
        lambda3,
        lambda,
        a,
        b,
        r_ult_pred,
        e_ult_pred: N_JOINTS as f64 * r_ult_pred / inp.alpha,
        r_ult_tight: (2.0 * inp.eps / (lambda * m1)).sqrt(),
        v_ult_pred: inp.eps / lambda,
    }
}

/// Theorem 3.1 for one arm with its true parameters (model.md §7).
pub fn arm_theory(p: &ArmParams<f64>, inp: &TheoryInputs) -> Theory {
    let (m1, m2) = inertia_bounds(p);
    let l_min = p.L1.min(p.L2);
    let l_max = p.L1.max(p.L2);
    // eq. (55): Q = diag(K k_L/k̲, k_E)
    let lambda3 = (inp.k_l * p.K1.min(p.K2) / inp.k_lower).min(inp.k_e);
    theory_from_bounds(m1, m2, l_min, l_max, lambda3, inp)
}

/// Every corner of the box in the four inertia parameters (l1, l2, m1, m2).
fn inertia_corners(b: &ParamBox) -> impl Iterator<Item = ArmParams<f64>> + '_ {
    (0..16u32).map(move |bits| {
        let pick = |k: u32, lo: f64, hi: f64| if bits >> k & 1 == 1 { hi } else { lo };
        ArmParams {
            l1: pick(0, b.lo.l1, b.hi.l1),
            l2: pick(1, b.lo.l2, b.hi.l2),
            m1: pick(2, b.lo.m1, b.hi.m1),
            m2: pick(3, b.lo.m2, b.hi.m2),
            ..b.hi
        }
    })
}

/// λ_max of M over the box: at every parameter's upper bound and c2 = 1
/// (M's entries are then all at their maxima and nonnegative, so by
/// Perron–Frobenius its largest eigenvalue is too). model.md §5 m̄.
pub(crate) fn box_inertia_max(b: &ParamBox) -> f64 {
    mass_matrix_at_cos(&b.hi, 1.0).sym_eigenvalues().1
}

/// The designer's prediction: Theorem 3.1 with box values (model.md §7).
pub(crate) fn box_theory(b: &ParamBox, inp: &TheoryInputs) -> Theory {
    let m1 = inertia_corners(b).map(|p| inertia_bounds(&p).0).fold(f64::INFINITY, f64::min);
    let m2 = box_inertia_max(b);
    let l_min = b.lo.L1.min(b.lo.L2);
    let l_max = b.hi.L1.max(b.hi.L2);
    theory_from_bounds(m1, m2, l_min, l_max, inp.k_l.min(inp.k_e), inp)
}
