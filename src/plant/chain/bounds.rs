//! Guaranteed bounds on an n-link arm's mechanical constants, over every
//! configuration q ∈ ℝⁿ (joint limits ignored) and every parameter point of
//! an uncertainty box: the m1, m2 of Property 2.1 (eq. 12), c̄ with
//! ‖C(q, q̇)‖₂ ≤ c̄‖q̇‖ (C from the Christoffel symbols of M) and ḡ ≥ ‖G(q)‖.
//!
//! These are bounds, not sampled estimates: every inequality below holds for
//! every q and every arm in the box, and each bound is built from the box's
//! extreme values (the largest masses, lengths, centre-of-mass offsets,
//! inertia scales and rotor inertias for m2, c̄, ḡ; for m1 the smallest on
//! the side that helps and the largest on the side that hurts), through
//! expressions that only grow with them, so that widening the box never
//! lowers m2, c̄, ḡ nor raises m1 (m1's chain split is a numerical search:
//! monotone up to its convergence, 10⁻⁶ relative in the tests).
//!
//! # Notation
//!
//! Joints and links are numbered 0 … n − 1 from the base (mod.rs). In world
//! coordinates ω_i is joint i's unit axis, o_i its origin (on the axis), p_l
//! link l's centre of mass, I_l its inertia about p_l, m_l its mass,
//! r_il = p_l − o_i, and armature_i = J_m,i N_i². With J_v,l's column i equal
//! to ω_i × r_il and J_ω,l's to ω_i (i ≤ l, zero past l),
//!
//! ```text
//!   M(q) = Σ_l (m_l J_v,lᵀ J_v,l + J_ω,lᵀ I_l J_ω,l) + diag(armature)
//!   M_ij = Σ_{l ≥ max(i,j)} [ m_l (ω_i × r_il)·(ω_j × r_jl) + ω_iᵀ I_l ω_j ] + δ_ij armature_i
//! ```
//!
//! # The geometric constants (at the box's upper ends)
//!
//! Two axes are fixed in link f's frame: ω_f (a_f there) and ω_{f+1}
//! (R_{f+1} a_{f+1}). The line angle ψ_m = ∠(ω_m, ω_{m+1}) ∈ [0, π/2] is
//! therefore constant, and since the line angle is a metric,
//! ∠(ω_x, ω_y) ≤ Σ_{m between} ψ_m and
//!
//! ```text
//!   ‖ω_x × ω_y‖ ≤ S_xy := sin min(π/2, Σ_{m=min(x,y)}^{max(x,y)−1} ψ_m)      (S_xx = 0).
//! ```
//!
//! Writing ω_x = α u + β e with u an axis fixed in the vector's frame,
//! e ⊥ u, |α| ≤ 1, |β| ≤ S, any linear map L obeys ‖L ω_x‖ ≤ ‖L u‖ + S ‖L‖
//! (the *anchored* bound, also ≤ ‖L‖). With it, and the triangle inequality
//! along the chain p_l − o_a = Σ_{m=a+1}^{l} t_m + c_l (joint m's origin
//! translations t_m, link l's centre of mass c_l, each in its own frame, each
//! times its largest scale):
//!
//! - D(x, a, l) ≥ ‖ω_x × (p_l − o_a)‖; D(i, l) := D(i, i, l), the distance of
//!   p_l from axis i;
//! - O(x, a, b) ≥ ‖ω_x × (o_b − o_a)‖;
//! - R(a, l) ≥ ‖p_l − o_a‖;
//! - √J(x, l) ≥ ‖I_l^{1/2} ω_x‖, K(x, l) ≥ ‖I_l ω_x‖ and K°(x, l) ≥
//!   ‖(I_l − c 1) ω_x‖ (c the midpoint of I_l's eigenvalues, so ‖I_l − c 1‖
//!   is half their spread), all exact for x = l.
//!
//! D(a, a, l), O(a, a, b) and R(a, l) are then tightened where a cylinder
//! enclosure is tighter ([`AxialCylinder`]): the set of p_l − o_a over all
//! angles lies in a solid cylinder about axis a, built from the tip inwards;
//! adding a translation c and a cylinder of radius ρ about u, a point
//! c_h + r e (e ⊥ u, r ≤ ρ) has ‖P(c_h + r e)‖² ≤ ‖P c_h‖² + 2ρ‖P_u P c_h‖ + ρ²
//! for any orthogonal projection P, which is exact for a perpendicular
//! offset (a Puma's shoulder) where the triangle inequality adds lengths.
//!
//! # m2 (λ_max M ≤ m2)
//!
//! For a unit x, xᵀMx = Σ armature_i x_i² +
//! Σ_l [m_l ‖Σ_{i≤l} x_i ω_i × r_il‖² + ‖I_l^{1/2} Σ x_i ω_i‖²]. By the triangle inequality,
//! ‖Σ x_i ω_i × r_il‖ ≤ Σ |x_i| D(i, l) and ‖I_l^{1/2} Σ x_i ω_i‖ ≤ Σ |x_i| √J(i, l), so
//!
//! ```text
//!   xᵀ M(q) x ≤ |x|ᵀ M̄ |x|,   M̄_ij = δ_ij armature_i + Σ_{l ≥ max(i,j)} [m_l D(i,l) D(j,l) + √J(i,l) √J(j,l)]
//! ```
//!
//! M̄ is nonnegative, so the largest |x|ᵀM̄|x| over unit x is λ_max(M̄)
//! (Perron–Frobenius): m2 = λ_max(M̄). It is at most M̄'s largest row sum
//! (Gershgorin) and its trace, the simpler bounds it replaces; for a planar
//! chain whose links can line up it is attained (the paper's arm at q2 = 0).
//! Every entry of M̄ grows with the box, and so does λ_max of a nonnegative
//! matrix.
//!
//! # m1 (λ_min M ≥ m1)
//!
//! M_rigid ⪰ 0 gives m1 ≥ min_i armature_i, which is 0 for an arm without
//! rotor inertia. Two sharper bounds, both rigorous; m1 is the largest of
//! the three ([`BoundMethod`] says which). Both use κ_l = a_lᵀ I_l a_l +
//! m_l ‖a_l × c_l‖², link l's inertia about its own axis (a constant, at the
//! box's lower ends), and lose where some κ_l = 0 and armature_l = 0: M is then
//! singular for some arms, and the bound [`BoundMethod::Degenerate`] (m1 = 0).
//!
//! *Chain split.* Link l's spatial velocity is its own joint's part x_l s_l
//! (kinetic-energy norm² κ_l x_l²) plus the proximal joints' part b_l, with
//! ‖b_l‖² ≤ m_l (Σ_{i<l} |x_i| D(i,l))² + (Σ_{i<l} |x_i| √J(i,l))² =: |x|ᵀ N_l |x|.
//! For ε_l ∈ (0, 1], ‖a + b‖² ≥ (1 − ε)‖a‖² − (1/ε − 1)‖b‖² (from
//! 2‖a‖‖b‖ ≤ ε‖a‖² + ‖b‖²/ε), so xᵀMx ≥ |x|ᵀ A |x| with
//! A = diag(armature_l + (1 − ε_l) κ_l) − Σ_l (1/ε_l − 1) N_l, and
//! λ_min(A) ≤ λ_min(M(q)) for every q. In c_l = 1/ε_l − 1, A is
//! Loewner-concave and a Z-matrix; the search alternates the best c for a
//! Collatz–Wielandt vector v (t = min_i (Av)_i/v_i ≤ λ_min A, solved from the
//! tip inwards by bisection on t) with v the eigenvector of λ_min(A). Any c
//! it stops at gives a valid bound.
//!
//! *Tip recursion.* μ_l ≤ λ_min of M_{≥l} (the trailing block of joints
//! l … n − 1: the sub-chain's own mass matrix). μ_{n−1} = armature + κ
//! exactly. For l < n − 1 write M_{≥l} = [[M_ll, mᵀ], [m, M_{>l}]]: M_ll ≥
//! armature_l + κ_l + h with h ∈ [0, H_l] the energy of the locked distal
//! links (H_l = Σ_{k>l} m_k D(l,k)² + J(l,k)), m mᵀ ⪯ h M_{>l} (Cauchy–Schwarz
//! in the kinetic-energy inner product) and |m_j| ≤ M̄_lj. By the Schur
//! complement, λ_min(M_{≥l}) ≥ μ when μ < μ_{l+1} and
//! M_ll − μ ≥ mᵀ(M_{>l} − μ)⁻¹m, which holds for every q when
//! (armature_l + κ_l − μ)(μ_{l+1} − μ) ≥ μ·min(H_l, ‖M̄_l,>l‖²/μ_{l+1}):
//! μ_l is the smaller root. Exact for the paper's arm, like the split;
//! better than the split on long chains whose light distal links barely
//! move the heavy proximal ones (a Puma without rotors: ×280 below the
//! sampled λ_min instead of ×10⁵), worse on others.
//!
//! # c̄ (‖C(q, q̇)‖₂ ≤ c̄ ‖q̇‖)
//!
//! A rotation about axis k moves everything distal to joint k rigidly and
//! nothing proximal. M_ij is a sum of inner products of vectors that are all
//! distal to joint k when k ≤ min(i, j), so ∂M_ij/∂q_k = 0 there. For i ≤ j
//! and k > i, with d_ik = o_k − o_i (fixed under q_k) and r = r_kl
//! (rotating), each term's derivative is bounded through ‖ω_k × v‖ ≤ ‖v‖,
//! ‖ω_x × ω_k‖ ≤ S_xk and Cauchy–Schwarz, in whichever of two ways is smaller:
//! rotating the distal part, or equivalently the proximal part backwards:
//!
//! ```text
//!   i < k ≤ j:  B_ijk = Σ_{l≥j} m_l D(j,l) min(O(i,i,k) + S_ik R(k,l),  S_ik R(i,l) + O(k,i,k)) + S_ik K(j,l)
//!   k > j ≥ i:  B_ijk = Σ_{l≥k} m_l min(AC, B) + S_ik K°(j,l) + S_jk K°(i,l)
//!     AC = min(½R(k,l)² (S_ik + S_jk),  D(k,l)(D(i,k,l) + D(j,k,l)))  +  D(k,l)(O(i,i,k) + O(j,j,k))
//!     B  = (S_ik R(i,l) + O(k,i,k)) D(j,l) + D(i,l)(S_jk R(j,l) + O(k,j,k))
//! ```
//!
//! so |∂M_ij/∂q_k| ≤ B_ijk. (For k > j a rotated tensor X enters as
//! ω_iᵀ(ω_k × X − X ω_k ×)ω_j, which does not change when X is shifted by a
//! multiple of 1: hence K° with half the inertia's eigenvalue spread, and
//! ½‖r‖² for X = ‖r‖² 1 − r rᵀ.) Then |Γ_ijk| ≤ Γ̄_ijk = ½(B_ijk + B_ikj + B_jki),
//! except Γ_iji = ½∂_j M_ii and Γ_iik = ½∂_k M_ii, whose other two terms
//! cancel exactly. For unit u, w: uᵀ C w = Σ Γ_ijk u_i w_j q̇_k ≤
//! Σ Γ̄_ijk |u_i||w_j||q̇_k|, which is at most ‖Γ̄_(m)‖₂ ‖q̇‖ for each of the
//! three unfoldings Γ̄_(m) of the nonnegative tensor into an n × n² matrix
//! (Cauchy–Schwarz; the k-unfolding's is the bound on ‖C‖_F). c̄ is the
//! smallest of the three (and of ‖Γ̄‖_F). For the paper's arm it is
//! √3 m2 l1 l2, rled's closed form.
//!
//! # ḡ (‖G(q)‖ ≤ ḡ)
//!
//! G_i = ∂P/∂q_i = −Σ_{l≥i} m_l g·(ω_i × r_il) = (g × ω_i)·w_i with
//! w_i = Σ_{l≥i} m_l r_il, and g × ω_i ⊥ ω_i, so
//! |G_i| ≤ ‖g × ω_i‖ ‖ω_i × w_i‖ ≤ γ_i Σ_{l≥i} m_l D(i,l), with γ_i the
//! anchored bound of ‖g × ω_i‖ on joint 0's fixed world axis
//! (γ_0 = ‖g × ω_0‖ exactly: zero for a vertical first axis), and
//! ḡ = (Σ_i (γ_i Σ_{l≥i} m_l D(i,l))²)^{1/2}.
//!
//! # Rounding
//!
//! Every bound is widened by [`ROUNDING_MARGIN`] (relative, of the matrix's
//! Frobenius norm where an eigenvalue is taken): far above the rounding of
//! its own evaluation and of a backward-stable symmetric eigensolver
//! (≈ n·2⁻⁵² relative), and far below anything the theorem check resolves.

use super::{ArmSpec, JointBox, M3, V3};
use nalgebra::{DMatrix, Matrix3};

/// How m1 was obtained.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoundMethod {
    /// The smallest armature J_m N² (M_rigid ⪰ 0); the chain split gave no more.
    Armature,
    /// The chain split (module doc, "m1"): above the smallest armature.
    ChainSplit,
    /// The Schur-complement recursion from the tip (module doc, "m1").
    TipRecursion,
    /// No positive lower bound was found: m1 = 0. A theorem check needs a
    /// sampled estimate instead and is conditional on it.
    Degenerate,
}

/// Guaranteed mechanical constants of an arm over its uncertainty box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChainBounds {
    /// m1 ≤ λ_min M(q) for all q and all arms in the box [kg·m²].
    pub m1: f64,
    /// m2 ≥ λ_max M(q) [kg·m²].
    pub m2: f64,
    /// ‖C(q, q̇)‖₂ ≤ c̄ ‖q̇‖ (C from the Christoffel symbols of M) [kg·m²].
    pub c_bar: f64,
    /// ḡ ≥ ‖G(q)‖ \[N·m\].
    pub g_bar: f64,
    /// How m1 was obtained.
    pub m1_method: BoundMethod,
    /// The armature-only lower bound min_i J_m,i N_i² (box lower ends), for
    /// comparison: m1 ≥ it always.
    pub m1_armature: f64,
}

/// Relative widening of every bound for the floating-point rounding of its
/// own evaluation (module doc, "Rounding").
pub(crate) const ROUNDING_MARGIN: f64 = 1e-10;

/// The degenerate box of one arm: every range is the spec's own value
/// (scales 1, the motors' rotor inertias).
pub(crate) fn point_boxes(spec: &ArmSpec) -> Vec<JointBox> {
    spec.links
        .iter()
        .zip(&spec.motors)
        .map(|(link, motor)| JointBox {
            mass: (link.mass, link.mass),
            com_scale: (1.0, 1.0),
            inertia_scale: (1.0, 1.0),
            length_scale: (1.0, 1.0),
            rotor_inertia: (motor.rotor_inertia, motor.rotor_inertia),
        })
        .collect()
}

/// m1, m2, c̄ and ḡ of `spec` over `boxes` (one per joint, mod.rs
/// [`JointBox`]; the nominal masses and rotor inertias of `spec` are
/// replaced by the boxes' ranges, the gear ratios and geometry are the
/// spec's). Derivations in the module doc.
pub(crate) fn theory_bounds(spec: &ArmSpec, boxes: &[JointBox]) -> ChainBounds {
    if spec.links.is_empty() {
        return ChainBounds { m1: 0.0, m2: 0.0, c_bar: 0.0, g_bar: 0.0, m1_method: BoundMethod::Degenerate, m1_armature: 0.0 };
    }
    let chain = ChainExtremes::new(spec, boxes);
    let lower = inertia_lower_bound(&chain);
    ChainBounds {
        m1: lower.m1,
        m2: inertia_upper_bound(&chain),
        c_bar: coriolis_bound(&chain),
        g_bar: gravity_bound(&chain),
        m1_method: lower.method,
        m1_armature: lower.armature_only,
    }
}

// ---------------------------------------------------------------------------
// The chain's extreme constants.

/// The geometric and inertial constants of the module doc, at the box's
/// extremes, for joints/links 0 … n − 1.
struct ChainExtremes {
    n: usize,
    /// S_xy ≥ ‖ω_x × ω_y‖.
    sin_angle: Vec<Vec<f64>>,
    /// D(x, a, l) ≥ ‖ω_x × (p_l − o_a)‖, indexed `[x][a][l]` (a ≤ l).
    com_distance: Vec<Vec<Vec<f64>>>,
    /// O(x, a, b) ≥ ‖ω_x × (o_b − o_a)‖, indexed `[x][a][b]` (a ≤ b).
    origin_distance: Vec<Vec<Vec<f64>>>,
    /// R(a, l) ≥ ‖p_l − o_a‖, indexed `[a][l]` (a ≤ l).
    reach_table: Vec<Vec<f64>>,
    /// √J(x, l) ≥ ‖I_l^{1/2} ω_x‖.
    inertia_root_along: Vec<Vec<f64>>,
    /// K(x, l) ≥ ‖I_l ω_x‖.
    inertia_image_along: Vec<Vec<f64>>,
    /// K°(x, l) ≥ ‖(I_l − c_l 1) ω_x‖, c_l the midpoint of I_l's eigenvalues.
    inertia_deviation_along: Vec<Vec<f64>>,
    mass_upper: Vec<f64>,
    armature_lower: Vec<f64>,
    armature_upper: Vec<f64>,
    /// κ_l at the box's lower ends: a_lᵀ I_l a_l + m_l ‖a_l × c_l‖².
    own_axis_inertia_lower: Vec<f64>,
    /// γ_i ≥ ‖g × ω_i‖.
    gravity_off_axis: Vec<f64>,
}

/// The largest |s| over an interval.
fn largest_magnitude((lo, hi): (f64, f64)) -> f64 {
    lo.abs().max(hi.abs())
}

/// The smallest |s| over an interval (0 if it contains 0).
fn smallest_magnitude((lo, hi): (f64, f64)) -> f64 {
    if lo <= 0.0 && hi >= 0.0 {
        0.0
    } else {
        lo.abs().min(hi.abs())
    }
}

fn dot(a: V3<f64>, b: V3<f64>) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: V3<f64>, b: V3<f64>) -> V3<f64> {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn norm(a: V3<f64>) -> f64 {
    dot(a, a).sqrt()
}

fn mat_vec(m: &M3<f64>, v: V3<f64>) -> V3<f64> {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}

fn unit(v: V3<f64>) -> V3<f64> {
    let length = norm(v);
    assert!(length > 0.0, "a joint axis must not be the zero vector");
    [v[0] / length, v[1] / length, v[2] / length]
}

/// The line angle ∠(a, b) ∈ [0, π/2] of two unit vectors.
fn line_angle(a: V3<f64>, b: V3<f64>) -> f64 {
    norm(cross(a, b)).atan2(dot(a, b).abs())
}

/// The inertia tensor, symmetrized, its largest eigenvalue (≥ 0) and the
/// midpoint of its eigenvalues, each widened for rounding.
fn symmetric_inertia(inertia: &M3<f64>) -> (Matrix3<f64>, f64, f64) {
    let m = Matrix3::from_fn(|r, c| 0.5 * (inertia[r][c] + inertia[c][r]));
    let eigenvalues = m.symmetric_eigenvalues();
    let largest = eigenvalues.max().max(0.0);
    let midpoint = 0.5 * (eigenvalues.max() + eigenvalues.min());
    (m, largest * (1.0 + ROUNDING_MARGIN) + ROUNDING_MARGIN * m.norm(), midpoint)
}

impl ChainExtremes {
    fn new(spec: &ArmSpec, boxes: &[JointBox]) -> Self {
        let n = spec.links.len();
        assert_eq!(boxes.len(), n, "theory_bounds needs one JointBox per joint");
        assert_eq!(spec.motors.len(), n, "theory_bounds needs one motor per joint");
        let links = &spec.links;
        let axis: Vec<V3<f64>> = links.iter().map(|l| unit(l.axis)).collect();
        // The two axes fixed in link f's frame, in its coordinates: (joint, axis).
        let anchors = |f: usize| -> Vec<(usize, V3<f64>)> {
            let mut a = vec![(f, axis[f])];
            if f + 1 < n {
                a.push((f + 1, unit(mat_vec(&links[f + 1].rotation, axis[f + 1]))));
            }
            a
        };
        let step_angle: Vec<f64> = (0..n.saturating_sub(1)).map(|m| line_angle(axis[m], anchors(m)[1].1)).collect();
        let sin_angle: Vec<Vec<f64>> = (0..n)
            .map(|x| {
                (0..n)
                    .map(|y| {
                        let (a, b) = (x.min(y), x.max(y));
                        let total: f64 = step_angle[a..b].iter().sum();
                        if a == b {
                            0.0
                        } else if total >= std::f64::consts::FRAC_PI_2 {
                            1.0
                        } else {
                            total.sin().min(1.0)
                        }
                    })
                    .collect()
            })
            .collect();
        // ‖L ω_x‖ ≤ min(‖L‖, min_y ‖L u_y‖ + S_xy ‖L‖) over the anchors of frame f.
        let anchored = |x: usize, f: usize, operator_norm: f64, image_of_anchor: &dyn Fn(V3<f64>) -> f64| -> f64 {
            anchors(f).iter().map(|&(y, u)| image_of_anchor(u) + sin_angle[x][y] * operator_norm).fold(operator_norm, f64::min)
        };

        let length_scale: Vec<f64> = boxes.iter().map(|b| largest_magnitude(b.length_scale)).collect();
        let com_scale: Vec<f64> = boxes.iter().map(|b| largest_magnitude(b.com_scale)).collect();
        let inertia_scale: Vec<f64> = boxes.iter().map(|b| largest_magnitude(b.inertia_scale)).collect();
        let translation_length: Vec<f64> = (0..n).map(|m| norm(links[m].translation) * length_scale[m]).collect();
        let com_length: Vec<f64> = (0..n).map(|l| norm(links[l].com) * com_scale[l]).collect();
        let translation_off_axis: Vec<Vec<f64>> = (0..n)
            .map(|x| {
                (0..n)
                    .map(|m| {
                        if m == 0 {
                            return 0.0;
                        }
                        let t = links[m].translation;
                        anchored(x, m - 1, norm(t), &|u| norm(cross(u, t))) * length_scale[m]
                    })
                    .collect()
            })
            .collect();
        let com_off_axis: Vec<Vec<f64>> = (0..n)
            .map(|x| (0..n).map(|l| anchored(x, l, norm(links[l].com), &|u| norm(cross(u, links[l].com))) * com_scale[l]).collect())
            .collect();

        // The chain sums of the module doc, then the tighter cylinder
        // enclosures (`AxialCylinder`) where they are tighter.
        let mut com_distance = vec![vec![vec![0.0; n]; n]; n];
        let mut origin_distance = vec![vec![vec![0.0; n]; n]; n];
        let mut reach_table = vec![vec![0.0; n]; n];
        for a in 0..n {
            for l in a..n {
                reach_table[a][l] = (a + 1..=l).map(|m| translation_length[m]).sum::<f64>() + com_length[l];
                for x in 0..n {
                    let origins: f64 = (a + 1..=l).map(|m| translation_off_axis[x][m]).sum();
                    origin_distance[x][a][l] = origins;
                    com_distance[x][a][l] = origins + com_off_axis[x][l];
                }
            }
        }
        let translations: Vec<(V3<f64>, (f64, f64))> = (0..n).map(|m| (links[m].translation, boxes[m].length_scale)).collect();
        let joint_axis_in_parent: Vec<V3<f64>> = (0..n).map(|m| unit(mat_vec(&links[m].rotation, axis[m]))).collect();
        for top in 0..n {
            for target in [CylinderTarget::CentreOfMass, CylinderTarget::Origin] {
                let mut cylinder = match target {
                    CylinderTarget::CentreOfMass => AxialCylinder::of_segment(axis[top], links[top].com, boxes[top].com_scale),
                    CylinderTarget::Origin => AxialCylinder::of_segment(axis[top], [0.0; 3], (1.0, 1.0)),
                };
                for a in (0..top).rev() {
                    let (translation, scale) = translations[a + 1];
                    let (enclosing, norm_bound) = cylinder.enclose(joint_axis_in_parent[a + 1], translation, scale, axis[a]);
                    cylinder = enclosing;
                    match target {
                        CylinderTarget::CentreOfMass => {
                            cylinder = cylinder.capped(com_distance[a][a][top], reach_table[a][top]);
                            com_distance[a][a][top] = cylinder.radius;
                            reach_table[a][top] = reach_table[a][top].min(norm_bound).min(cylinder.farthest());
                        }
                        CylinderTarget::Origin => {
                            let length: f64 = (a + 1..=top).map(|m| translation_length[m]).sum();
                            cylinder = cylinder.capped(origin_distance[a][a][top], length);
                            origin_distance[a][a][top] = cylinder.radius;
                        }
                    }
                }
                if target == CylinderTarget::CentreOfMass {
                    com_distance[top][top][top] = com_distance[top][top][top].min(cylinder.radius);
                }
            }
        }
        // Other axes through the anchors of frame a: a itself, and a + 1 (whose
        // line passes ‖(R_{a+1} a_{a+1}) × t_{a+1}‖ from o_a's).
        for x in 0..n {
            for a in 0..n {
                for l in a..n {
                    let mut com = com_distance[a][a][l] + sin_angle[x][a] * reach_table[a][l];
                    let mut origin = origin_distance[a][a][l] + sin_angle[x][a] * (a + 1..=l).map(|m| translation_length[m]).sum::<f64>();
                    if a < l {
                        let (t, scale) = translations[a + 1];
                        let offset = norm(cross(joint_axis_in_parent[a + 1], t)) * largest_magnitude(scale);
                        com = com.min(offset + com_distance[a + 1][a + 1][l] + sin_angle[x][a + 1] * reach_table[a][l]);
                        let length: f64 = (a + 1..=l).map(|m| translation_length[m]).sum();
                        origin = origin.min(offset + origin_distance[a + 1][a + 1][l] + sin_angle[x][a + 1] * length);
                    }
                    com_distance[x][a][l] = com_distance[x][a][l].min(com);
                    origin_distance[x][a][l] = origin_distance[x][a][l].min(origin);
                }
            }
        }

        let inertias: Vec<(Matrix3<f64>, f64, f64)> = links.iter().map(|l| symmetric_inertia(&l.inertia)).collect();
        let along = |m: &Matrix3<f64>, u: V3<f64>| -> nalgebra::Vector3<f64> { m * nalgebra::Vector3::from(u) };
        let inertia_root_along = (0..n)
            .map(|x| {
                (0..n)
                    .map(|l| {
                        let (tensor, largest, _) = &inertias[l];
                        let root = |u: V3<f64>| nalgebra::Vector3::from(u).dot(&along(tensor, u)).max(0.0).sqrt();
                        anchored(x, l, largest.sqrt(), &root) * inertia_scale[l].sqrt()
                    })
                    .collect()
            })
            .collect();
        let inertia_image_along = (0..n)
            .map(|x| {
                (0..n)
                    .map(|l| {
                        let (tensor, largest, _) = &inertias[l];
                        anchored(x, l, *largest, &|u| along(tensor, u).norm()) * inertia_scale[l]
                    })
                    .collect()
            })
            .collect();
        let inertia_deviation_along = (0..n)
            .map(|x| {
                (0..n)
                    .map(|l| {
                        let (tensor, _, midpoint) = &inertias[l];
                        let deviator = tensor - Matrix3::identity() * *midpoint;
                        let spread = deviator.symmetric_eigenvalues().amax() * (1.0 + ROUNDING_MARGIN) + ROUNDING_MARGIN * tensor.norm();
                        anchored(x, l, spread, &|u| along(&deviator, u).norm()) * inertia_scale[l]
                    })
                    .collect()
            })
            .collect();

        let mass_upper: Vec<f64> = boxes.iter().map(|b| largest_magnitude(b.mass)).collect();
        let gear_squared: Vec<f64> = spec.motors.iter().map(|m| m.gear_ratio * m.gear_ratio).collect();
        let armature_lower = (0..n).map(|i| boxes[i].rotor_inertia.0.max(0.0) * gear_squared[i]).collect();
        let armature_upper = (0..n).map(|i| largest_magnitude(boxes[i].rotor_inertia) * gear_squared[i]).collect();
        let own_axis_inertia_lower = (0..n)
            .map(|l| {
                let b = &boxes[l];
                let (tensor, _, _) = &inertias[l];
                let axial = nalgebra::Vector3::from(axis[l]).dot(&along(tensor, axis[l])).max(0.0) * b.inertia_scale.0.max(0.0);
                let offset = norm(cross(axis[l], links[l].com)) * smallest_magnitude(b.com_scale);
                axial + b.mass.0.max(0.0) * offset * offset
            })
            .collect();

        let g = spec.gravity;
        // Joint 0's axis is fixed in the world: R_0 a_0.
        let base_axis = unit(mat_vec(&links[0].rotation, axis[0]));
        let gravity_off_axis = (0..n).map(|i| (norm(cross(g, base_axis)) + sin_angle[0][i] * norm(g)).min(norm(g))).collect();

        ChainExtremes {
            n,
            sin_angle,
            com_distance,
            origin_distance,
            reach_table,
            inertia_root_along,
            inertia_image_along,
            inertia_deviation_along,
            mass_upper,
            armature_lower,
            armature_upper,
            own_axis_inertia_lower,
            gravity_off_axis,
        }
    }

    /// O(x, a, b) ≥ ‖ω_x × (o_b − o_a)‖ (a ≤ b).
    fn origins_off_axis(&self, x: usize, a: usize, b: usize) -> f64 {
        self.origin_distance[x][a][b]
    }

    /// D(x, a, l) ≥ ‖ω_x × (p_l − o_a)‖ (a ≤ l).
    fn com_from_origin_off_axis(&self, x: usize, a: usize, l: usize) -> f64 {
        self.com_distance[x][a][l]
    }

    /// D(i, l) ≥ ‖ω_i × r_il‖, the distance of link l's centre of mass from axis i.
    fn com_off_axis_of_joint(&self, i: usize, l: usize) -> f64 {
        self.com_distance[i][i][l]
    }

    /// R(k, l) ≥ ‖p_l − o_k‖.
    fn reach(&self, k: usize, l: usize) -> f64 {
        self.reach_table[k][l]
    }
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum CylinderTarget {
    CentreOfMass,
    Origin,
}

/// A solid cylinder about a frame's own joint axis a (through the frame's
/// origin, in its coordinates): { h a + r e : e ⊥ a unit, 0 ≤ r ≤ radius,
/// h ∈ axial }. Rotation about a maps it onto itself, so it holds the
/// vectors p_l − o_a (or o_b − o_a) for every angle of the joints from a on.
#[derive(Clone, Copy, Debug)]
struct AxialCylinder {
    radius: f64,
    axial: (f64, f64),
}

impl AxialCylinder {
    /// The cylinder about `axis` holding { s v : s ∈ scale }.
    fn of_segment(axis: V3<f64>, v: V3<f64>, (lo, hi): (f64, f64)) -> Self {
        let along = dot(axis, v);
        AxialCylinder {
            radius: norm(cross(axis, v)) * lo.abs().max(hi.abs()),
            axial: ((lo * along).min(hi * along), (lo * along).max(hi * along)),
        }
    }

    /// The cylinder about `parent_axis` holding { s t + X : s ∈ scale, X in
    /// this cylinder, its axis `u` in the parent's coordinates } (the joint's
    /// origin moves it by s t), and a bound on the norm of its vectors.
    /// A point c_h + r e (c_h = s t + h u, e ⊥ u) has
    /// ‖P(c_h + r e)‖² ≤ ‖P c_h‖² + 2 radius ‖P_u P c_h‖ + radius² for any
    /// orthogonal projection P (P = 1 − a aᵀ for the distance from a, P = 1
    /// for the norm), since (P c_h)·e ≤ ‖P_u P c_h‖; this is convex in (s, h)
    /// and so largest at a corner. The axial coordinate a·(c_h + r e) moves
    /// by at most radius ‖a × u‖.
    fn enclose(&self, u: V3<f64>, t: V3<f64>, (s_lo, s_hi): (f64, f64), parent_axis: V3<f64>) -> (AxialCylinder, f64) {
        let a = parent_axis;
        let off = |v: V3<f64>, axis: V3<f64>| {
            let along = dot(axis, v);
            [v[0] - along * axis[0], v[1] - along * axis[1], v[2] - along * axis[2]]
        };
        let (mut radius_squared, mut norm_squared): (f64, f64) = (0.0, 0.0);
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for s in [s_lo, s_hi] {
            for h in [self.axial.0, self.axial.1] {
                let c = [s * t[0] + h * u[0], s * t[1] + h * u[1], s * t[2] + h * u[2]];
                let pc = off(c, a);
                radius_squared = radius_squared.max(dot(pc, pc) + 2.0 * self.radius * norm(off(pc, u)) + self.radius * self.radius);
                norm_squared = norm_squared.max(dot(c, c) + 2.0 * self.radius * norm(off(c, u)) + self.radius * self.radius);
                lo = lo.min(dot(a, c));
                hi = hi.max(dot(a, c));
            }
        }
        let tilt = self.radius * norm(cross(a, u));
        (AxialCylinder { radius: radius_squared.sqrt(), axial: (lo - tilt, hi + tilt) }, norm_squared.sqrt())
    }

    /// The same cylinder cut down to a known radius and a known largest norm.
    fn capped(self, radius: f64, largest_norm: f64) -> Self {
        AxialCylinder { radius: self.radius.min(radius), axial: (self.axial.0.max(-largest_norm), self.axial.1.min(largest_norm)) }
    }

    /// The largest norm of its vectors.
    fn farthest(&self) -> f64 {
        let h = self.axial.0.abs().max(self.axial.1.abs());
        (self.radius * self.radius + h * h).sqrt()
    }
}

// ---------------------------------------------------------------------------
// Eigenvalue bounds of small symmetric matrices.

/// An upper bound on λ_max of a symmetric matrix: the backward-stable
/// eigensolver's value widened by the rounding margin, or the largest
/// absolute row sum (Gershgorin), whichever is smaller.
fn largest_eigenvalue_upper(a: &DMatrix<f64>) -> f64 {
    if a.is_empty() {
        return 0.0;
    }
    let solved = a.symmetric_eigenvalues().max() + ROUNDING_MARGIN * a.norm();
    let gershgorin = a.row_iter().map(|row| row.iter().map(|v| v.abs()).sum::<f64>()).fold(0.0, f64::max) * (1.0 + ROUNDING_MARGIN);
    solved.min(gershgorin)
}

/// A lower bound on λ_min of a symmetric matrix.
fn smallest_eigenvalue_lower(a: &DMatrix<f64>) -> f64 {
    a.symmetric_eigenvalues().min() - ROUNDING_MARGIN * a.norm()
}

// ---------------------------------------------------------------------------
// m2.

/// M̄ of the module doc ("m2"): |x|ᵀ M̄ |x| ≥ xᵀ M(q) x.
fn inertia_majorant(ch: &ChainExtremes) -> DMatrix<f64> {
    DMatrix::from_fn(ch.n, ch.n, |i, j| {
        let links: f64 = (i.max(j)..ch.n)
            .map(|l| {
                ch.mass_upper[l] * ch.com_off_axis_of_joint(i, l) * ch.com_off_axis_of_joint(j, l)
                    + ch.inertia_root_along[i][l] * ch.inertia_root_along[j][l]
            })
            .sum();
        links + if i == j { ch.armature_upper[i] } else { 0.0 }
    })
}

fn inertia_upper_bound(ch: &ChainExtremes) -> f64 {
    largest_eigenvalue_upper(&inertia_majorant(ch))
}

// ---------------------------------------------------------------------------
// m1.

struct LowerInertia {
    m1: f64,
    method: BoundMethod,
    armature_only: f64,
}

/// The chain split of the module doc ("m1"), in c_l = 1/ε_l − 1 ∈ [0, ∞]:
/// A(c) = diag(armature_l + κ_l c_l/(1 + c_l)) − Σ_l c_l N_l, with c_l = ∞
/// only where N_l = 0.
struct ChainSplit {
    n: usize,
    armature: Vec<f64>,
    own: Vec<f64>,
    /// N_l, zero outside the joints < l (and zero for l = 0).
    proximal: Vec<DMatrix<f64>>,
}

/// c/(1 + c), 1 at c = ∞.
fn own_share(c: f64) -> f64 {
    if c.is_infinite() {
        1.0
    } else {
        c / (1.0 + c)
    }
}

impl ChainSplit {
    fn new(ch: &ChainExtremes) -> Self {
        let n = ch.n;
        let proximal = (0..n)
            .map(|l| {
                DMatrix::from_fn(n, n, |i, j| {
                    if i >= l || j >= l {
                        return 0.0;
                    }
                    ch.mass_upper[l] * ch.com_off_axis_of_joint(i, l) * ch.com_off_axis_of_joint(j, l)
                        + ch.inertia_root_along[i][l] * ch.inertia_root_along[j][l]
                })
            })
            .collect();
        ChainSplit { n, armature: ch.armature_lower.clone(), own: ch.own_axis_inertia_lower.clone(), proximal }
    }

    fn matrix(&self, c: &[f64]) -> DMatrix<f64> {
        let mut a = DMatrix::from_fn(self.n, self.n, |i, j| if i == j { self.armature[i] + self.own[i] * own_share(c[i]) } else { 0.0 });
        for (l, n_l) in self.proximal.iter().enumerate() {
            if c[l] > 0.0 && c[l].is_finite() {
                a -= n_l * c[l];
            }
        }
        a
    }

    /// For a positive v, the c that maximizes t = min_i (A(c) v)_i / v_i
    /// (≤ λ_min A(c) by Collatz–Wielandt: A(c) is a Z-matrix). Row i is
    /// armature_i + κ_i c_i/(1 + c_i) − Σ_{l>i} c_l (N_l v)_i / v_i: it rises
    /// with its own c_i and falls with the distal ones only, so for a given t
    /// the smallest feasible c is found from the last joint inwards, and t by
    /// bisection.
    fn best_split_for(&self, v: &[f64]) -> Vec<f64> {
        let n = self.n;
        let weight: Vec<Vec<f64>> =
            self.proximal.iter().map(|n_l| (0..n).map(|i| (0..n).map(|j| n_l[(i, j)] * v[j]).sum::<f64>() / v[i]).collect()).collect();
        let free: Vec<bool> = self.proximal.iter().map(|n_l| n_l.iter().all(|&x| x == 0.0)).collect();
        let split_reaching = |t: f64| -> Option<Vec<f64>> {
            let mut c = vec![0.0; n];
            for i in (0..n).rev() {
                let distal: f64 = (i + 1..n).filter(|&l| weight[l][i] > 0.0).map(|l| c[l] * weight[l][i]).sum();
                let need = t - self.armature[i] + distal;
                if need <= 0.0 {
                    continue;
                }
                if need > self.own[i] || (need == self.own[i] && !free[i]) {
                    return None;
                }
                c[i] = if free[i] { f64::INFINITY } else { need / (self.own[i] - need) };
            }
            Some(c)
        };
        let mut reached = self.armature.iter().copied().fold(f64::INFINITY, f64::min);
        let mut beyond = (0..n).map(|i| self.armature[i] + self.own[i]).fold(f64::INFINITY, f64::min);
        for _ in 0..100 {
            let mid = 0.5 * (reached + beyond);
            if mid <= reached || mid >= beyond {
                break;
            }
            if split_reaching(mid).is_some() {
                reached = mid;
            } else {
                beyond = mid;
            }
        }
        split_reaching(reached).unwrap_or_else(|| vec![0.0; n])
    }

    /// Alternates the best split for v and v the eigenvector of A(c)'s
    /// smallest eigenvalue; λ_min(A(c)) never falls from one round to the
    /// next (each t is at least the previous λ_min).
    fn maximize(&self) -> Vec<f64> {
        let n = self.n;
        let mut v = vec![1.0; n];
        let mut best_split = vec![0.0; n];
        let mut best = self.matrix(&best_split).symmetric_eigenvalues().min();
        for _round in 0..60 {
            let split = self.best_split_for(&v);
            let eigen = self.matrix(&split).symmetric_eigen();
            let (smallest, value) = eigen.eigenvalues.argmin();
            if value <= best + 1e-13 * best.abs() {
                break;
            }
            best = value;
            best_split = split;
            let column = eigen.eigenvectors.column(smallest);
            let largest = column.amax();
            v = column.iter().map(|x| x.abs().max(1e-14 * largest)).collect();
        }
        best_split
    }
}

/// μ_0 of the tip recursion (module doc, "m1"): μ_l ≤ λ_min of the
/// trailing block M_{≥l} (joints l … n − 1), from μ_{l+1}.
fn tip_recursion_lower_bound(ch: &ChainExtremes) -> f64 {
    let n = ch.n;
    let majorant = inertia_majorant(ch);
    let own = |l: usize| ch.armature_lower[l] + ch.own_axis_inertia_lower[l];
    let mut distal = own(n - 1);
    for l in (0..n - 1).rev() {
        if distal <= 0.0 {
            return 0.0;
        }
        let locked: f64 =
            (l + 1..n).map(|k| ch.mass_upper[k] * ch.com_off_axis_of_joint(l, k).powi(2) + ch.inertia_root_along[l][k].powi(2)).sum();
        let coupling: f64 = (l + 1..n).map(|j| majorant[(l, j)].powi(2)).sum();
        let effective = locked.min(coupling / distal);
        // The smaller root of (own − μ)(distal − μ) = μ · effective.
        let sum = own(l) + distal + effective;
        let root = (sum * sum - 4.0 * own(l) * distal).max(0.0).sqrt();
        distal = 2.0 * own(l) * distal / (sum + root);
    }
    distal * (1.0 - ROUNDING_MARGIN)
}

fn inertia_lower_bound(ch: &ChainExtremes) -> LowerInertia {
    let armature_only = ch.armature_lower.iter().copied().fold(f64::INFINITY, f64::min);
    let split = ChainSplit::new(ch);
    let split_bound = smallest_eigenvalue_lower(&split.matrix(&split.maximize()));
    let tip_bound = tip_recursion_lower_bound(ch);
    let (best, method) =
        [(armature_only, BoundMethod::Armature), (split_bound, BoundMethod::ChainSplit), (tip_bound, BoundMethod::TipRecursion)]
            .into_iter()
            .fold((0.0, BoundMethod::Degenerate), |best, candidate| if candidate.0 > best.0 { candidate } else { best });
    LowerInertia { m1: best, method, armature_only }
}

// ---------------------------------------------------------------------------
// c̄.

/// B_ijk ≥ |∂M_ij/∂q_k| over every q and the box (module doc, "c̄").
fn mass_derivative_bound(ch: &ChainExtremes, i: usize, j: usize, k: usize) -> f64 {
    let (i, j) = (i.min(j), i.max(j));
    if k <= i {
        return 0.0;
    }
    let s = &ch.sin_angle;
    let d = |x: usize, l: usize| ch.com_off_axis_of_joint(x, l);
    if k <= j {
        (j..ch.n)
            .map(|l| {
                let distal_rotates = ch.origins_off_axis(i, i, k) + s[i][k] * ch.reach(k, l);
                let proximal_rotates = s[i][k] * ch.reach(i, l) + ch.origins_off_axis(k, i, k);
                ch.mass_upper[l] * d(j, l) * distal_rotates.min(proximal_rotates) + s[i][k] * ch.inertia_image_along[j][l]
            })
            .sum()
    } else {
        (k..ch.n)
            .map(|l| {
                let reach = ch.reach(k, l);
                let rigid = (0.5 * reach * reach * (s[i][k] + s[j][k]))
                    .min(d(k, l) * (ch.com_from_origin_off_axis(i, k, l) + ch.com_from_origin_off_axis(j, k, l)));
                let distal_rotates = rigid + d(k, l) * (ch.origins_off_axis(i, i, k) + ch.origins_off_axis(j, j, k));
                let proximal_rotates = (s[i][k] * ch.reach(i, l) + ch.origins_off_axis(k, i, k)) * d(j, l)
                    + d(i, l) * (s[j][k] * ch.reach(j, l) + ch.origins_off_axis(k, j, k));
                ch.mass_upper[l] * distal_rotates.min(proximal_rotates)
                    + s[i][k] * ch.inertia_deviation_along[j][l]
                    + s[j][k] * ch.inertia_deviation_along[i][l]
            })
            .sum()
    }
}

/// Γ̄_ijk ≥ |Γ_ijk|, flattened as `[i][j][k]`.
fn christoffel_bounds(ch: &ChainExtremes) -> Vec<f64> {
    let n = ch.n;
    let mut b = vec![0.0; n * n * n];
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                b[(i * n + j) * n + k] = mass_derivative_bound(ch, i, j, k);
            }
        }
    }
    let at = |i: usize, j: usize, k: usize| b[(i * n + j) * n + k];
    let mut gamma = vec![0.0; n * n * n];
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                // Γ_ijk = ½(∂_k M_ij + ∂_j M_ik − ∂_i M_jk): for i = k the first and
                // last terms cancel (M symmetric), for i = j the last two.
                gamma[(i * n + j) * n + k] = 0.5
                    * if i == k {
                        at(i, i, j)
                    } else if i == j {
                        at(i, i, k)
                    } else {
                        at(i, j, k) + at(i, k, j) + at(j, k, i)
                    };
            }
        }
    }
    gamma
}

fn coriolis_bound(ch: &ChainExtremes) -> f64 {
    let n = ch.n;
    let gamma = christoffel_bounds(ch);
    let at = |i: usize, j: usize, k: usize| gamma[(i * n + j) * n + k];
    // Γ̄_(m) Γ̄_(m)ᵀ for the unfolding along index m (0: i, 1: j, 2: k).
    let gram = |mode: usize| {
        DMatrix::from_fn(n, n, |a, b| {
            let mut sum = 0.0;
            for p in 0..n {
                for r in 0..n {
                    sum += match mode {
                        0 => at(a, p, r) * at(b, p, r),
                        1 => at(p, a, r) * at(p, b, r),
                        _ => at(p, r, a) * at(p, r, b),
                    };
                }
            }
            sum
        })
    };
    let frobenius = gamma.iter().map(|v| v * v).sum::<f64>().sqrt() * (1.0 + ROUNDING_MARGIN);
    (0..3).map(|mode| largest_eigenvalue_upper(&gram(mode)).max(0.0).sqrt()).fold(frobenius, f64::min)
}

// ---------------------------------------------------------------------------
// ḡ.

fn gravity_bound(ch: &ChainExtremes) -> f64 {
    let squares: f64 = (0..ch.n)
        .map(|i| {
            let moment: f64 = (i..ch.n).map(|l| ch.mass_upper[l] * ch.com_off_axis_of_joint(i, l)).sum();
            (ch.gravity_off_axis[i] * moment).powi(2)
        })
        .sum();
    squares.sqrt() * (1.0 + ROUNDING_MARGIN)
}

#[cfg(test)]
mod tests {
    //! The bounds against an independent evaluation of M(q), ∂M/∂q and G(q):
    //! forward kinematics and Jacobians written here from the frame
    //! conventions of mod.rs, derivatives by dual numbers.

    use super::*;
    use crate::numeric::{Dual, Real};
    use crate::plant::chain::{LinkSpec, MotorSpec};
    use crate::plant::ArmParams;

    // ----------------------------------------------------------------------
    // Random numbers (SplitMix64).

    struct SplitMix(u64);

    impl SplitMix {
        fn next_u64(&mut self) -> u64 {
            crate::numeric::splitmix64(&mut self.0)
        }
        fn uniform(&mut self) -> f64 {
            (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
        }
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.uniform()
        }
        fn coin(&mut self, p: f64) -> bool {
            self.uniform() < p
        }
        fn vector(&mut self, half_width: f64) -> V3<f64> {
            [self.range(-half_width, half_width), self.range(-half_width, half_width), self.range(-half_width, half_width)]
        }
        fn unit_vector(&mut self) -> V3<f64> {
            loop {
                let v = self.vector(1.0);
                let length = norm(v);
                if length > 0.1 && length <= 1.0 {
                    return v.map(|x| x / length);
                }
            }
        }
        /// A rotation from a uniform random unit quaternion.
        fn rotation(&mut self) -> M3<f64> {
            let (u1, u2, u3) = (self.uniform(), self.uniform() * std::f64::consts::TAU, self.uniform() * std::f64::consts::TAU);
            let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
            let (w, x, y, z) = (a * u2.sin(), a * u2.cos(), b * u3.sin(), b * u3.cos());
            [
                [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
                [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
                [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)],
            ]
        }
    }

    // ----------------------------------------------------------------------
    // Arms.

    const IDENTITY: M3<f64> = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

    fn diagonal(d: V3<f64>) -> M3<f64> {
        [[d[0], 0.0, 0.0], [0.0, d[1], 0.0], [0.0, 0.0, d[2]]]
    }

    fn link(translation: V3<f64>, axis: V3<f64>, mass: f64, com: V3<f64>, inertia: M3<f64>) -> LinkSpec {
        LinkSpec { joint: String::new(), link: String::new(), rotation: IDENTITY, translation, axis, mass, com, inertia, limits: None }
    }

    fn motor(rotor_inertia: f64, gear_ratio: f64) -> MotorSpec {
        MotorSpec { resistance: 1.0, inductance: 0.01, torque_constant: 1.0, gear_ratio, rotor_inertia, viscous: 0.0, coulomb: 0.0 }
    }

    /// The paper's arm: point masses m1, m2 at the tips of links l1, l2, in
    /// the vertical x-y plane (axes z, gravity −y), no rotor inertia.
    fn paper_arm(p: &ArmParams<f64>) -> ArmSpec {
        ArmSpec {
            name: "paper".into(),
            links: vec![
                link([0.0; 3], [0.0, 0.0, 1.0], p.m1, [p.l1, 0.0, 0.0], [[0.0; 3]; 3]),
                link([p.l1, 0.0, 0.0], [0.0, 0.0, 1.0], p.m2, [p.l2, 0.0, 0.0], [[0.0; 3]; 3]),
            ],
            motors: vec![motor(0.0, 1.0); 2],
            gravity: [0.0, -p.g, 0.0],
        }
    }

    /// The ±50% box of the main job in l1, l2, m1, m2. The chain box lets
    /// link 0's tip (l1) and joint 1's origin (l1) vary independently, a
    /// superset of the two-link box.
    fn paper_half_box(nominal: &ArmParams<f64>) -> Vec<JointBox> {
        let half = |v: f64| (0.5 * v, 1.5 * v);
        [nominal.m1, nominal.m2]
            .map(|mass| JointBox {
                mass: half(mass),
                com_scale: half(1.0),
                inertia_scale: (1.0, 1.0),
                length_scale: half(1.0),
                rotor_inertia: (0.0, 0.0),
            })
            .to_vec()
    }

    /// A Puma-560-like arm (geometry and masses after Armstrong, Khatib and
    /// Burdick 1986 and Corke's model, inertias made physical, rotor
    /// inertias and gear ratios of the Puma's motors); `with_rotors` false
    /// drops the rotor inertias.
    fn puma_like(with_rotors: bool) -> ArmSpec {
        let z = [0.0, 0.0, 1.0];
        let y = [0.0, 1.0, 0.0];
        let links = vec![
            link([0.0, 0.0, 0.6718], z, 13.0, [0.0, 0.0, -0.1], diagonal([0.2, 0.2, 0.35])),
            link([0.0, 0.2435, 0.0], y, 17.4, [0.2159, 0.0, 0.0], diagonal([0.13, 0.524, 0.539])),
            link([0.4318, -0.0934, 0.0], y, 4.8, [0.0, 0.0, 0.2], diagonal([0.066, 0.074, 0.0125])),
            link([0.0203, 0.0, 0.4318], z, 0.82, [0.0, 0.0, -0.019], diagonal([1.8e-3, 1.8e-3, 1.3e-3])),
            link([0.0; 3], y, 0.34, [0.0, 0.0, 0.02], diagonal([0.3e-3, 0.3e-3, 0.4e-3])),
            link([0.0, 0.0, 0.0565], z, 0.09, [0.0, 0.0, 0.032], diagonal([0.15e-3, 0.15e-3, 0.04e-3])),
        ];
        let rotor = [200e-6, 200e-6, 200e-6, 33e-6, 33e-6, 33e-6];
        let gear = [62.6111, 107.815, 53.7063, 76.0364, 71.923, 76.686];
        let motors = (0..6).map(|i| motor(if with_rotors { rotor[i] } else { 0.0 }, gear[i])).collect();
        ArmSpec { name: "puma-like".into(), links, motors, gravity: [0.0, 0.0, -9.81] }
    }

    /// A physical inertia tensor: principal moments from second moments
    /// (triangle inequality holds), rotated at random.
    fn random_inertia(rng: &mut SplitMix, mass: f64) -> M3<f64> {
        let s = [rng.range(0.0, 0.02), rng.range(0.0, 0.02), rng.range(0.0, 0.02)];
        let principal = [mass * (s[1] + s[2]), mass * (s[0] + s[2]), mass * (s[0] + s[1])];
        let r = rng.rotation();
        let mut inertia = [[0.0; 3]; 3];
        for (a, row) in inertia.iter_mut().enumerate() {
            for (b, entry) in row.iter_mut().enumerate() {
                *entry = (0..3).map(|c| r[a][c] * principal[c] * r[b][c]).sum();
            }
        }
        inertia
    }

    fn random_chain(rng: &mut SplitMix, n: usize) -> ArmSpec {
        let coordinate_axes = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        let links = (0..n)
            .map(|_| {
                let mass = rng.range(0.1, 5.0);
                LinkSpec {
                    rotation: if rng.coin(0.3) { IDENTITY } else { rng.rotation() },
                    axis: if rng.coin(0.4) { coordinate_axes[(rng.next_u64() % 3) as usize] } else { rng.unit_vector() },
                    translation: if rng.coin(0.15) { [0.0; 3] } else { rng.vector(0.5) },
                    com: rng.vector(0.3),
                    inertia: random_inertia(rng, mass),
                    ..link([0.0; 3], [0.0; 3], mass, [0.0; 3], [[0.0; 3]; 3])
                }
            })
            .collect();
        let motors = (0..n).map(|_| motor(if rng.coin(0.3) { 0.0 } else { rng.range(1e-6, 1e-4) }, rng.range(1.0, 150.0))).collect();
        let gravity = if rng.coin(0.5) { [0.0, 0.0, -9.81] } else { rng.unit_vector().map(|v| 9.81 * v) };
        ArmSpec { name: format!("random-{n}"), links, motors, gravity }
    }

    /// Every range of the spec's values widened by a relative `width` (0:
    /// the point box).
    fn relative_boxes(spec: &ArmSpec, width: &mut dyn FnMut() -> f64) -> Vec<JointBox> {
        let around = |v: f64, w: f64| (v * (1.0 - w), v * (1.0 + w));
        spec.links
            .iter()
            .zip(&spec.motors)
            .map(|(l, m)| JointBox {
                mass: around(l.mass, width()),
                com_scale: around(1.0, width()),
                inertia_scale: around(1.0, width()),
                length_scale: around(1.0, width()),
                rotor_inertia: around(m.rotor_inertia, width()),
            })
            .collect()
    }

    // ----------------------------------------------------------------------
    // An arm at one parameter point of a box, and its dynamics.

    struct ConcreteLink {
        rotation: M3<f64>,
        translation: V3<f64>,
        axis: V3<f64>,
        mass: f64,
        com: V3<f64>,
        inertia: M3<f64>,
        armature: f64,
    }

    struct ConcreteArm {
        links: Vec<ConcreteLink>,
        gravity: V3<f64>,
    }

    /// The arm whose every uncertain quantity is `pick(range)`.
    fn concrete_arm(spec: &ArmSpec, boxes: &[JointBox], pick: &mut dyn FnMut((f64, f64)) -> f64) -> ConcreteArm {
        let links = spec
            .links
            .iter()
            .zip(&spec.motors)
            .zip(boxes)
            .map(|((l, m), b)| {
                let (length, com, inertia) = (pick(b.length_scale), pick(b.com_scale), pick(b.inertia_scale));
                ConcreteLink {
                    rotation: l.rotation,
                    translation: l.translation.map(|v| v * length),
                    axis: unit(l.axis),
                    mass: pick(b.mass),
                    com: l.com.map(|v| v * com),
                    inertia: l.inertia.map(|row| row.map(|v| v * inertia)),
                    armature: pick(b.rotor_inertia) * m.gear_ratio * m.gear_ratio,
                }
            })
            .collect();
        ConcreteArm { links, gravity: spec.gravity }
    }

    type V<T> = [T; 3];
    type M<T> = [[T; 3]; 3];

    fn lift<T: Real>(v: V3<f64>) -> V<T> {
        v.map(T::from_f64)
    }
    fn lift_matrix<T: Real>(m: &M3<f64>) -> M<T> {
        m.map(|row| row.map(T::from_f64))
    }
    fn t_dot<T: Real>(a: V<T>, b: V<T>) -> T {
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    }
    fn t_cross<T: Real>(a: V<T>, b: V<T>) -> V<T> {
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    }
    fn t_add<T: Real>(a: V<T>, b: V<T>) -> V<T> {
        [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
    }
    fn t_sub<T: Real>(a: V<T>, b: V<T>) -> V<T> {
        [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
    }
    fn t_apply<T: Real>(m: &M<T>, v: V<T>) -> V<T> {
        [t_dot(m[0], v), t_dot(m[1], v), t_dot(m[2], v)]
    }
    fn t_mul<T: Real>(a: &M<T>, b: &M<T>) -> M<T> {
        std::array::from_fn(|r| std::array::from_fn(|c| a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c]))
    }
    fn t_transpose<T: Real>(a: &M<T>) -> M<T> {
        std::array::from_fn(|r| std::array::from_fn(|c| a[c][r]))
    }

    /// Rotation by `angle` about the unit `axis` (Rodrigues).
    fn rotation_about<T: Real>(axis: V3<f64>, angle: T) -> M<T> {
        let (s, c) = angle.sin_cos();
        let k = T::from_f64;
        let v = T::one() - c;
        let [x, y, z] = axis;
        [
            [c + k(x * x) * v, k(x * y) * v - k(z) * s, k(x * z) * v + k(y) * s],
            [k(y * x) * v + k(z) * s, c + k(y * y) * v, k(y * z) * v - k(x) * s],
            [k(z * x) * v - k(y) * s, k(z * y) * v + k(x) * s, c + k(z * z) * v],
        ]
    }

    /// World quantities of one link: joint axis ω, joint origin o, centre of
    /// mass p, orientation.
    struct LinkPose<T> {
        axis: V<T>,
        origin: V<T>,
        com: V<T>,
        rotation: M<T>,
    }

    fn link_poses<T: Real>(arm: &ConcreteArm, q: &[T]) -> Vec<LinkPose<T>> {
        let mut rotation = lift_matrix::<T>(&IDENTITY);
        let mut origin = [T::zero(); 3];
        arm.links
            .iter()
            .zip(q)
            .map(|(l, &angle)| {
                origin = t_add(origin, t_apply(&rotation, lift(l.translation)));
                let joint = t_mul(&rotation, &lift_matrix(&l.rotation));
                let axis = t_apply(&joint, lift(l.axis));
                rotation = t_mul(&joint, &rotation_about(l.axis, angle));
                LinkPose { axis, origin, com: t_add(origin, t_apply(&rotation, lift(l.com))), rotation }
            })
            .collect()
    }

    /// M(q) = Σ_l m_l J_vᵀ J_v + J_ωᵀ I_l J_ω + diag(armature).
    fn mass_matrix<T: Real>(arm: &ConcreteArm, q: &[T]) -> Vec<Vec<T>> {
        let n = arm.links.len();
        let poses = link_poses(arm, q);
        let mut m = vec![vec![T::zero(); n]; n];
        for (l, (link, pose)) in arm.links.iter().zip(&poses).enumerate() {
            let inertia = t_mul(&t_mul(&pose.rotation, &lift_matrix(&link.inertia)), &t_transpose(&pose.rotation));
            let linear: Vec<V<T>> = (0..=l).map(|i| t_cross(poses[i].axis, t_sub(pose.com, poses[i].origin))).collect();
            for i in 0..=l {
                for j in 0..=l {
                    m[i][j] +=
                        T::from_f64(link.mass) * t_dot(linear[i], linear[j]) + t_dot(poses[i].axis, t_apply(&inertia, poses[j].axis));
                }
            }
        }
        for (i, link) in arm.links.iter().enumerate() {
            m[i][i] += T::from_f64(link.armature);
        }
        m
    }

    /// P(q) = −Σ m_l g·p_l.
    fn potential<T: Real>(arm: &ConcreteArm, q: &[T]) -> T {
        let g = lift::<T>(arm.gravity);
        link_poses(arm, q).iter().zip(&arm.links).fold(T::zero(), |p, (pose, link)| p - T::from_f64(link.mass) * t_dot(g, pose.com))
    }

    fn seeded(q: &[f64], k: usize) -> Vec<Dual<f64>> {
        q.iter().enumerate().map(|(i, &v)| Dual::new(v, if i == k { 1.0 } else { 0.0 })).collect()
    }

    /// ∂M/∂q_k as `[k][i][j]`.
    fn mass_matrix_derivatives(arm: &ConcreteArm, q: &[f64]) -> Vec<Vec<Vec<f64>>> {
        (0..q.len()).map(|k| mass_matrix(arm, &seeded(q, k)).iter().map(|row| row.iter().map(|d| d.eps).collect()).collect()).collect()
    }

    /// G(q) = ∂P/∂q.
    fn gravity_torque(arm: &ConcreteArm, q: &[f64]) -> Vec<f64> {
        (0..q.len()).map(|k| potential(arm, &seeded(q, k)).eps).collect()
    }

    /// Γ_ijk = ½(∂_k M_ij + ∂_j M_ik − ∂_i M_jk), as `[i][j][k]`.
    fn christoffel(dm: &[Vec<Vec<f64>>]) -> Vec<Vec<Vec<f64>>> {
        let n = dm.len();
        (0..n).map(|i| (0..n).map(|j| (0..n).map(|k| 0.5 * (dm[k][i][j] + dm[j][i][k] - dm[i][j][k])).collect()).collect()).collect()
    }

    fn coriolis_matrix(gamma: &[Vec<Vec<f64>>], qd: &[f64]) -> DMatrix<f64> {
        let n = qd.len();
        DMatrix::from_fn(n, n, |i, j| (0..n).map(|k| gamma[i][j][k] * qd[k]).sum())
    }

    /// max ‖C(q, q̇)‖₂ over unit q̇, from below: alternating maximization of
    /// Σ Γ_ijk u_i w_j q̇_k from random starts (every value is a sample).
    fn coriolis_gain(gamma: &[Vec<Vec<f64>>], rng: &mut SplitMix) -> f64 {
        let n = gamma.len();
        let mut best: f64 = 0.0;
        for _start in 0..2 {
            let mut qd: Vec<f64> = (0..n).map(|_| rng.range(-1.0, 1.0)).collect();
            for _ in 0..10 {
                let length = qd.iter().map(|v| v * v).sum::<f64>().sqrt();
                if length == 0.0 {
                    break;
                }
                qd.iter_mut().for_each(|v| *v /= length);
                let svd = coriolis_matrix(gamma, &qd).svd(true, true);
                let (top, sigma) = svd.singular_values.argmax();
                best = best.max(sigma);
                let (u, vt) = (svd.u.unwrap(), svd.v_t.unwrap());
                qd = (0..n)
                    .map(|k| {
                        (0..n).flat_map(|i| (0..n).map(move |j| (i, j))).map(|(i, j)| gamma[i][j][k] * u[(i, top)] * vt[(top, j)]).sum()
                    })
                    .collect();
            }
        }
        best
    }

    fn eigenvalue_range(m: &[Vec<f64>]) -> (f64, f64) {
        let n = m.len();
        let e = DMatrix::from_fn(n, n, |i, j| m[i][j]).symmetric_eigenvalues();
        (e.min(), e.max())
    }

    // ----------------------------------------------------------------------
    // Sampling against the bounds.

    /// The sampled extremes: min λ_min, max λ_max, max ‖C‖₂/‖q̇‖, max ‖G‖.
    #[derive(Clone, Copy, Debug)]
    struct Sampled {
        lambda_min: f64,
        lambda_max: f64,
        coriolis: f64,
        gravity: f64,
    }

    /// `samples` parameter points (a quarter at random corners of the box,
    /// a few at its all-lower and all-upper corners, the rest inside) and
    /// configurations (a third on the grid of multiples of π/2); every
    /// sample is checked against the bounds, and the fine-grained ones
    /// (|M_ij| ≤ M̄_ij, |∂M_ij/∂q_k| ≤ B_ijk) too.
    fn sample_against_bounds(spec: &ArmSpec, boxes: &[JointBox], samples: usize, rng: &mut SplitMix) -> (ChainBounds, Sampled) {
        let n = spec.links.len();
        let bounds = theory_bounds(spec, boxes);
        let chain = ChainExtremes::new(spec, boxes);
        let majorant = inertia_majorant(&chain);
        let derivative_bound: Vec<f64> = (0..n * n * n).map(|f| mass_derivative_bound(&chain, f / (n * n), f / n % n, f % n)).collect();
        let split = ChainSplit::new(&chain);
        let split_bound = smallest_eigenvalue_lower(&split.matrix(&split.maximize()));
        let tip_bound = tip_recursion_lower_bound(&chain);
        let entry_tolerance = 1e-9 * majorant.norm();
        let derivative_tolerance = 1e-9 * derivative_bound.iter().fold(0.0, |a: f64, &b| a.max(b)).max(majorant.norm());
        // A bound that is exactly 0 (a 1-link C, a vertical first axis) meets
        // samples of rounding size: the comparison allows 10⁻¹² of the scale.
        let coriolis_tolerance = 1e-12 * bounds.m2;
        let gravity_tolerance = 1e-12 * norm(spec.gravity) * chain.mass_upper.iter().sum::<f64>() * chain.reach(0, n - 1);
        let mut seen = Sampled { lambda_min: f64::INFINITY, lambda_max: 0.0, coriolis: 0.0, gravity: 0.0 };
        for s in 0..samples {
            let arm = match s % 8 {
                0 => concrete_arm(spec, boxes, &mut |r| r.0),
                1 => concrete_arm(spec, boxes, &mut |r| r.1),
                2 | 3 => concrete_arm(spec, boxes, &mut |r| if rng.coin(0.5) { r.0 } else { r.1 }),
                _ => concrete_arm(spec, boxes, &mut |r| rng.range(r.0, r.1)),
            };
            let q: Vec<f64> = (0..n)
                .map(|_| if s % 3 == 0 { (rng.next_u64() % 4) as f64 * std::f64::consts::FRAC_PI_2 } else { rng.range(-3.2, 3.2) })
                .collect();
            check_geometry(&chain, &arm, &q);
            let m = mass_matrix::<f64>(&arm, &q);
            let (lambda_min, lambda_max) = eigenvalue_range(&m);
            assert!(
                lambda_min >= split_bound && lambda_min >= tip_bound,
                "{}: λ_min {lambda_min} < split {split_bound} or tip {tip_bound}",
                spec.name
            );
            assert!(lambda_min >= bounds.m1, "{}: λ_min {lambda_min} < m1 {} at q = {q:?}", spec.name, bounds.m1);
            assert!(lambda_max <= bounds.m2, "{}: λ_max {lambda_max} > m2 {} at q = {q:?}", spec.name, bounds.m2);
            for i in 0..n {
                for j in 0..n {
                    assert!(
                        m[i][j].abs() <= majorant[(i, j)] + entry_tolerance,
                        "{}: |M_{i}{j}| = {} > M̄ = {}",
                        spec.name,
                        m[i][j],
                        majorant[(i, j)]
                    );
                }
            }
            let dm = mass_matrix_derivatives(&arm, &q);
            for k in 0..n {
                for i in 0..n {
                    for j in 0..n {
                        let bound = derivative_bound[(i * n + j) * n + k];
                        assert!(
                            dm[k][i][j].abs() <= bound + derivative_tolerance,
                            "{}: |∂M_{i}{j}/∂q_{k}| = {} > B = {bound}",
                            spec.name,
                            dm[k][i][j]
                        );
                    }
                }
            }
            let gamma = christoffel(&dm);
            // The test's own C: Ṁ − 2C is skew (eq. 13).
            let qd: Vec<f64> = (0..n).map(|_| rng.range(-1.0, 1.0)).collect();
            let c = coriolis_matrix(&gamma, &qd);
            let m_dot = DMatrix::from_fn(n, n, |i, j| (0..n).map(|k| dm[k][i][j] * qd[k]).sum());
            let skew = &m_dot - &c * 2.0;
            assert!((&skew + skew.transpose()).norm() <= 1e-9 * (1.0 + m_dot.norm()), "Ṁ − 2C not skew");
            let gain = coriolis_gain(&gamma, rng);
            assert!(gain <= bounds.c_bar + coriolis_tolerance, "{}: ‖C‖₂/‖q̇‖ = {gain} > c̄ {} at q = {q:?}", spec.name, bounds.c_bar);
            let g = gravity_torque(&arm, &q).iter().map(|v| v * v).sum::<f64>().sqrt();
            assert!(g <= bounds.g_bar + gravity_tolerance, "{}: ‖G‖ = {g} > ḡ {} at q = {q:?}", spec.name, bounds.g_bar);
            seen = Sampled {
                lambda_min: seen.lambda_min.min(lambda_min),
                lambda_max: seen.lambda_max.max(lambda_max),
                coriolis: seen.coriolis.max(gain),
                gravity: seen.gravity.max(g),
            };
        }
        (bounds, seen)
    }

    /// The geometric constants against the arm's poses at q: S, D, O, R, √J, K.
    fn check_geometry(chain: &ChainExtremes, arm: &ConcreteArm, q: &[f64]) {
        let n = q.len();
        let poses = link_poses::<f64>(arm, q);
        let scale = 1e-12 * (1.0 + chain.reach(0, n - 1));
        let inertia_scale = 1e-12 * (1.0 + arm.links.iter().map(|l| l.inertia.iter().flatten().map(|v| v.abs()).sum::<f64>()).sum::<f64>());
        for x in 0..n {
            let w = poses[x].axis;
            for (y, other) in poses.iter().enumerate() {
                assert!(norm(cross(w, other.axis)) <= chain.sin_angle[x][y] + 1e-12, "S_{x}{y}");
            }
            for a in 0..n {
                for l in a..n {
                    let to_com = t_sub(poses[l].com, poses[a].origin);
                    let to_origin = t_sub(poses[l].origin, poses[a].origin);
                    assert!(norm(cross(w, to_com)) <= chain.com_from_origin_off_axis(x, a, l) + scale, "D({x}, {a}, {l})");
                    assert!(norm(cross(w, to_origin)) <= chain.origins_off_axis(x, a, l) + scale, "O({x}, {a}, {l})");
                    if x == 0 {
                        assert!(norm(to_com) <= chain.reach(a, l) + scale, "R({a}, {l})");
                    }
                }
            }
            for (l, (link, pose)) in arm.links.iter().zip(&poses).enumerate() {
                let inertia = t_mul(&t_mul(&pose.rotation, &link.inertia), &t_transpose(&pose.rotation));
                let image = t_apply(&inertia, w);
                assert!(dot(w, image).max(0.0).sqrt() <= chain.inertia_root_along[x][l] + inertia_scale.sqrt(), "√J({x}, {l})");
                assert!(norm(image) <= chain.inertia_image_along[x][l] + inertia_scale, "K({x}, {l})");
                let eigenvalues = DMatrix::from_fn(3, 3, |r, c| inertia[r][c]).symmetric_eigenvalues();
                let midpoint = 0.5 * (eigenvalues.max() + eigenvalues.min());
                let deviation = [image[0] - midpoint * w[0], image[1] - midpoint * w[1], image[2] - midpoint * w[2]];
                assert!(norm(deviation) <= chain.inertia_deviation_along[x][l] + inertia_scale, "K°({x}, {l})");
            }
        }
    }

    /// Bound over sampled extreme, each ≥ 1 (m1: sampled over bound).
    fn looseness(bounds: &ChainBounds, seen: &Sampled) -> [f64; 4] {
        [seen.lambda_min / bounds.m1, bounds.m2 / seen.lambda_max, bounds.c_bar / seen.coriolis, bounds.g_bar / seen.gravity]
    }

    fn report(label: &str, spec: &ArmSpec, boxes: &[JointBox], bounds: &ChainBounds, seen: &Sampled) {
        let [l1, l2, lc, lg] = looseness(bounds, seen);
        let chain = ChainExtremes::new(spec, boxes);
        let split = ChainSplit::new(&chain);
        let split_bound = smallest_eigenvalue_lower(&split.matrix(&split.maximize()));
        println!(
            "{label}: m1 {:.6} ({:?}; armature alone {:.3e}, split {split_bound:.3e}, tip {:.3e}) vs sampled min λ_min {:.6} (×{l1:.3}); m2 {:.6} vs {:.6} (×{l2:.3}); \
             c̄ {:.6} vs {:.6} (×{lc:.3}); ḡ {:.6} vs {:.6} (×{lg:.3})",
            bounds.m1,
            bounds.m1_method,
            bounds.m1_armature,
            tip_recursion_lower_bound(&chain),
            seen.lambda_min,
            bounds.m2,
            seen.lambda_max,
            bounds.c_bar,
            seen.coriolis,
            bounds.g_bar,
            seen.gravity
        );
    }

    fn relative_difference(a: f64, b: f64) -> f64 {
        (a - b).abs() / a.abs().max(b.abs())
    }

    // ----------------------------------------------------------------------
    // Tests.

    #[test]
    fn random_chains_stay_within_their_bounds() {
        let mut rng = SplitMix(0x5EED_0001);
        let mut total = 0;
        for n in 1..=7 {
            for chain in 0..6 {
                let spec = random_chain(&mut rng, n);
                let boxes = if chain == 0 {
                    point_boxes(&spec)
                } else {
                    let widest = rng.range(0.0, 0.5);
                    relative_boxes(&spec, &mut || if rng.coin(0.2) { 0.0 } else { rng.range(0.0, widest) })
                };
                let (bounds, seen) = sample_against_bounds(&spec, &boxes, 300, &mut rng);
                total += 300;
                assert!(bounds.m1 >= bounds.m1_armature && bounds.m1 <= seen.lambda_min);
                if chain <= 1 {
                    report(&format!("random n = {n} #{chain}"), &spec, &boxes, &bounds, &seen);
                }
            }
        }
        assert!(total >= 10_000);
    }

    #[test]
    fn chains_of_spinning_bodies_stay_within_their_bounds() {
        // Every link's centre of mass on its joint's origin, all origins at one
        // point: M is rotational only, so its inertia terms are tested alone.
        let mut rng = SplitMix(0x5EED_0009);
        for n in 2..=7 {
            for _ in 0..4 {
                let mut spec = random_chain(&mut rng, n);
                for link in &mut spec.links {
                    link.translation = [0.0; 3];
                    link.com = [0.0; 3];
                    link.inertia = random_inertia(&mut rng, 20.0 * link.mass);
                }
                let boxes = relative_boxes(&spec, &mut || rng.range(0.0, 0.3));
                sample_against_bounds(&spec, &boxes, 300, &mut rng);
            }
        }
    }

    #[test]
    fn paper_arm_bounds_are_attained() {
        // The comparison with rled's two-link closed forms is in
        // control/theory.rs (a layer above); here: the bounds hold over
        // 20 000 sampled configurations and m1, m2, ḡ are attained.
        let p = ArmParams::paper_nominal();
        let spec = paper_arm(&p);
        let mut rng = SplitMix(0x5EED_0002);
        let (bounds, seen) = sample_against_bounds(&spec, &point_boxes(&spec), 20_000, &mut rng);
        report("paper arm", &spec, &point_boxes(&spec), &bounds, &seen);
        assert!(matches!(bounds.m1_method, BoundMethod::ChainSplit | BoundMethod::TipRecursion), "{:?}", bounds.m1_method);
        // m1, m2 and ḡ are attained (at q2 = 0, q1 = 0).
        let [l1, l2, _, lg] = looseness(&bounds, &seen);
        assert!(l1 < 1.0 + 1e-6 && l2 < 1.0 + 1e-6 && lg < 1.0 + 1e-6, "{:?}", looseness(&bounds, &seen));
    }

    #[test]
    fn paper_arm_box_bounds_hold_over_the_box() {
        let nominal = ArmParams::paper_nominal();
        let spec = paper_arm(&nominal);
        let mut rng = SplitMix(0x5EED_0003);
        let boxes = paper_half_box(&nominal);
        let (bounds, seen) = sample_against_bounds(&spec, &boxes, 10_000, &mut rng);
        report("paper arm ±50% box", &spec, &boxes, &bounds, &seen);
    }

    #[test]
    fn puma_like_arm_stays_within_its_bounds() {
        let mut rng = SplitMix(0x5EED_0004);
        for with_rotors in [true, false] {
            let spec = puma_like(with_rotors);
            let (bounds, seen) = sample_against_bounds(&spec, &point_boxes(&spec), 10_000, &mut rng);
            report(&format!("puma-like, rotors {with_rotors}"), &spec, &point_boxes(&spec), &bounds, &seen);
            assert!(bounds.m1 > 0.0, "the chain split gives a positive m1");
            let boxes = relative_boxes(&spec, &mut || 0.2);
            let (bounds, seen) = sample_against_bounds(&spec, &boxes, 2_000, &mut rng);
            report(&format!("puma-like ±20% box, rotors {with_rotors}"), &spec, &boxes, &bounds, &seen);
        }
    }

    #[test]
    fn one_link_bounds_are_exact() {
        let mut rng = SplitMix(0x5EED_0005);
        for _ in 0..20 {
            let spec = random_chain(&mut rng, 1);
            let boxes = point_boxes(&spec);
            let bounds = theory_bounds(&spec, &boxes);
            let arm = concrete_arm(&spec, &boxes, &mut |r| r.0);
            let inertia = mass_matrix::<f64>(&arm, &[0.3])[0][0];
            assert!(relative_difference(bounds.m1, inertia) < 1e-9 && relative_difference(bounds.m2, inertia) < 1e-9);
            assert_eq!(bounds.c_bar, 0.0);
            // G = (g × ω)·(m r) with r turning about ω: its largest value is attained.
            let largest = (0..3600).map(|s| gravity_torque(&arm, &[s as f64 * 0.1f64.to_radians()])[0].abs()).fold(0.0, f64::max);
            assert!(bounds.g_bar >= largest && bounds.g_bar - largest <= 1e-5 * bounds.g_bar + 1e-12, "{} vs {largest}", bounds.g_bar);
        }
    }

    #[test]
    fn a_link_without_inertia_about_its_axis_makes_m1_degenerate() {
        // The last link a point mass on its own axis, no rotor inertia: M is
        // singular in the direction of that joint.
        let mut rng = SplitMix(0x5EED_0006);
        let mut spec = random_chain(&mut rng, 3);
        let last = spec.links.last_mut().unwrap();
        last.com = last.axis.map(|v| 0.2 * v);
        last.inertia = [[0.0; 3]; 3];
        spec.motors.iter_mut().for_each(|m| m.rotor_inertia = 0.0);
        let bounds = theory_bounds(&spec, &point_boxes(&spec));
        assert_eq!(bounds.m1_method, BoundMethod::Degenerate);
        assert_eq!(bounds.m1, 0.0);
        let arm = concrete_arm(&spec, &point_boxes(&spec), &mut |r| r.0);
        let (lambda_min, lambda_max) = eigenvalue_range(&mass_matrix::<f64>(&arm, &[0.1, 0.2, 0.3]));
        assert!(lambda_min <= 1e-12 * lambda_max, "λ_min {lambda_min}");
    }

    #[test]
    fn armature_alone_is_the_floor_of_m1() {
        let mut rng = SplitMix(0x5EED_0007);
        for n in 1..=7 {
            let spec = random_chain(&mut rng, n);
            let bounds = theory_bounds(&spec, &point_boxes(&spec));
            let smallest = spec.motors.iter().map(|m| m.rotor_inertia * m.gear_ratio * m.gear_ratio).fold(f64::INFINITY, f64::min);
            assert_eq!(bounds.m1_armature, smallest);
            assert!(bounds.m1 >= smallest);
            assert_eq!(bounds.m1_method == BoundMethod::Degenerate, bounds.m1 == 0.0);
        }
    }

    #[test]
    fn widening_the_box_never_tightens_a_bound() {
        let mut rng = SplitMix(0x5EED_0008);
        for case in 0..60 {
            let n = 1 + case % 7;
            let spec = random_chain(&mut rng, n);
            let narrow = relative_boxes(&spec, &mut || if rng.coin(0.3) { 0.0 } else { rng.range(0.0, 0.3) });
            let mut widen = |(lo, hi): (f64, f64)| {
                let span = (hi - lo).max(0.1 * hi.abs());
                (
                    lo - if rng.coin(0.5) { rng.range(0.0, 0.5) * span } else { 0.0 },
                    hi + if rng.coin(0.5) { rng.range(0.0, 0.5) * span } else { 0.0 },
                )
            };
            let wide: Vec<JointBox> = narrow
                .iter()
                .map(|b| JointBox {
                    mass: widen(b.mass),
                    com_scale: widen(b.com_scale),
                    inertia_scale: widen(b.inertia_scale),
                    length_scale: widen(b.length_scale),
                    rotor_inertia: widen(b.rotor_inertia),
                })
                .map(|b| JointBox {
                    mass: (b.mass.0.max(0.0), b.mass.1),
                    rotor_inertia: (b.rotor_inertia.0.max(0.0), b.rotor_inertia.1),
                    ..b
                })
                .collect();
            let (tight, loose) = (theory_bounds(&spec, &narrow), theory_bounds(&spec, &wide));
            let slack = |v: f64| 1e-12 * v.abs();
            assert!(loose.m2 >= tight.m2 - slack(tight.m2), "m2 {} < {}", loose.m2, tight.m2);
            assert!(loose.c_bar >= tight.c_bar - slack(tight.c_bar), "c̄ {} < {}", loose.c_bar, tight.c_bar);
            assert!(loose.g_bar >= tight.g_bar - slack(tight.g_bar), "ḡ {} < {}", loose.g_bar, tight.g_bar);
            assert!(loose.m1 <= tight.m1 + 1e-6 * tight.m1, "m1 {} > {}", loose.m1, tight.m1);
            // A point of the box: its own bounds lie inside the box's.
            let point = concrete_arm(&spec, &narrow, &mut |r| rng.range(r.0, r.1));
            let mut at_point = spec.clone();
            let mut point_box = Vec::new();
            for ((link, motor), p) in at_point.links.iter_mut().zip(at_point.motors.iter_mut()).zip(&point.links) {
                link.translation = p.translation;
                link.com = p.com;
                link.inertia = p.inertia;
                link.mass = p.mass;
                motor.rotor_inertia = p.armature / (motor.gear_ratio * motor.gear_ratio);
                point_box.push(point_boxes(&ArmSpec { links: vec![link.clone()], motors: vec![*motor], ..spec.clone() })[0]);
            }
            let inner = theory_bounds(&at_point, &point_box);
            assert!(
                inner.m2 <= tight.m2 * (1.0 + 1e-12)
                    && inner.c_bar <= tight.c_bar * (1.0 + 1e-12)
                    && inner.g_bar <= tight.g_bar * (1.0 + 1e-12)
            );
            assert!(inner.m1 >= tight.m1 * (1.0 - 1e-6));
        }
    }
}
