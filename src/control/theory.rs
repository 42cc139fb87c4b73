//! Theorem 3.1 and Remark 3.1 (and Theorem 2.1 as the ε = 0 case), per arm,
//! from the arm's true parameters; and the designer's `A_box` from the design
//! box alone (model.md §7).

use crate::plant::chain::MotorSpec;
use crate::plant::{mass_matrix_at_cos, ArmParams, N_JOINTS};

/// The slack of a per-arm check of Theorem 3.1's bounds (model.md §11):
/// rounding and the converged RK4 error, relative to the bound.
pub(crate) const THEOREM_SLACK: f64 = 1e-6;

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

/// The inertia and inductance extremes Theorem 3.1 is built from, for an
/// arm of `joints` joints.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Extremes {
    pub joints: usize,
    /// m1 ≤ λ_min M(q) over every q (and the box).
    pub m1: f64,
    /// m2 ≥ λ_max M(q).
    pub m2: f64,
    pub l_min: f64,
    pub l_max: f64,
}

/// Theorem 3.1 from the inertia extremes and inductance bounds.
pub(crate) fn theory_from_bounds(x: &Extremes, lambda3: f64, inp: &TheoryInputs) -> Theory {
    let Extremes { joints, m1, m2, l_min, l_max } = *x;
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
        e_ult_pred: joints as f64 * r_ult_pred / inp.alpha,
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
    theory_from_bounds(&Extremes { joints: N_JOINTS, m1, m2, l_min, l_max }, lambda3, inp)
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
    theory_from_bounds(&Extremes { joints: N_JOINTS, m1, m2, l_min, l_max }, inp.k_l.min(inp.k_e), inp)
}

/// Theorem 3.1 for one n-link arm from its bounds (`plant::chain::bounds`
/// over the arm alone) and its motors: λ3 as in [`arm_theory`] (eq. 55).
pub(crate) fn chain_arm_theory(m1: f64, m2: f64, motors: &[MotorSpec], inp: &TheoryInputs) -> Theory {
    let fold = |get: fn(&MotorSpec) -> f64, pick: fn(f64, f64) -> f64, start: f64| motors.iter().map(get).fold(start, pick);
    let l_min = fold(|m| m.inductance, f64::min, f64::INFINITY);
    let l_max = fold(|m| m.inductance, f64::max, 0.0);
    let k_min = fold(|m| m.torque_constant, f64::min, f64::INFINITY);
    let lambda3 = (inp.k_l * k_min / inp.k_lower).min(inp.k_e);
    theory_from_bounds(&Extremes { joints: motors.len(), m1, m2, l_min, l_max }, lambda3, inp)
}

#[cfg(test)]
mod tests {
    //! The generic n-link bounds of `plant::chain::bounds` against the
    //! two-link closed forms above, on the paper's arm as a chain.

    use super::*;
    use crate::numeric::V2;
    use crate::plant::chain::bounds::{point_boxes, theory_bounds, BoundMethod};
    use crate::plant::chain::paper::paper_arm_spec;
    use crate::plant::chain::JointBox;
    use crate::plant::gravity;

    fn relative_difference(a: f64, b: f64) -> f64 {
        (a - b).abs() / a.abs().max(b.abs())
    }

    #[test]
    fn chain_bounds_of_the_paper_arm_are_its_closed_forms() {
        let p = ArmParams::paper_nominal();
        let spec = paper_arm_spec(&p);
        let bounds = theory_bounds(&spec, &point_boxes(&spec));
        let (m1, m2) = inertia_bounds(&p);
        let c_bar = 3f64.sqrt() * p.m2 * p.l1 * p.l2;
        let g_bar = gravity(&p, V2::zero()).norm();
        assert!(matches!(bounds.m1_method, BoundMethod::ChainSplit | BoundMethod::TipRecursion), "{:?}", bounds.m1_method);
        // m1 is a lower bound, m2, c̄, ḡ upper bounds: each on its safe side
        // of the exact value, and within rounding of it.
        assert!(bounds.m1 <= m1 && relative_difference(bounds.m1, m1) < 1e-6, "m1 {} vs {m1}", bounds.m1);
        assert!(bounds.m2 >= m2 && relative_difference(bounds.m2, m2) < 1e-9, "m2 {} vs {m2}", bounds.m2);
        assert!(bounds.c_bar >= c_bar && relative_difference(bounds.c_bar, c_bar) < 1e-9, "c̄ {} vs {c_bar}", bounds.c_bar);
        assert!(bounds.g_bar >= g_bar && relative_difference(bounds.g_bar, g_bar) < 1e-9, "ḡ {} vs {g_bar}", bounds.g_bar);
    }

    #[test]
    fn chain_bounds_of_the_paper_box_are_within_its_box_constants() {
        let nominal = ArmParams::paper_nominal();
        let spec = paper_arm_spec(&nominal);
        let half = |v: f64| (0.5 * v, 1.5 * v);
        // The ±50% box in l1, l2, m1, m2; the chain's box lets link 0's tip
        // and joint 1's origin (both l1) vary independently, a superset.
        let boxes: Vec<JointBox> = [nominal.m1, nominal.m2]
            .map(|mass| JointBox {
                mass: half(mass),
                com_scale: half(1.0),
                inertia_scale: (1.0, 1.0),
                length_scale: half(1.0),
                rotor_inertia: (0.0, 0.0),
            })
            .to_vec();
        let bounds = theory_bounds(&spec, &boxes);
        let scaled = |s: f64| ArmParams { l1: s * nominal.l1, l2: s * nominal.l2, m1: s * nominal.m1, m2: s * nominal.m2, ..nominal };
        let param_box = ParamBox { lo: scaled(0.5), hi: scaled(1.5) };
        let hi = &param_box.hi;
        let inputs = TheoryInputs { alpha: 1.0, k_l: 1.0, k_e: 1.0, k_lower: 1.0, eps: 1.0, x0_norm: 1.0 };
        let box_m1 = box_theory(&param_box, &inputs).m1;
        let box_m2 = box_inertia_max(&param_box);
        let box_c = 3f64.sqrt() * hi.m2 * hi.l1 * hi.l2;
        let box_g = gravity(hi, V2::zero()).norm();
        println!("paper ±50% box: chain m1 {:.6} vs {box_m1:.6} (×{:.1} lower)", bounds.m1, box_m1 / bounds.m1);
        assert!(bounds.m1 <= box_m1);
        assert!(relative_difference(bounds.m2, box_m2) < 1e-9 && bounds.m2 >= box_m2);
        assert!(relative_difference(bounds.c_bar, box_c) < 1e-9 && bounds.c_bar >= box_c);
        assert!(relative_difference(bounds.g_bar, box_g) < 1e-9 && bounds.g_bar >= box_g);
    }
}
