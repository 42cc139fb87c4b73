//! The plant: a planar two-link revolute arm in a vertical plane with point
//! masses at the link tips (Craig 1986), driven by permanent-magnet DC motors
//! (model.md §1, paper eq. 8, 9, 62).
//!
//! Every function here has a twin of the same name in `shaders/model.wgsl`.

use super::kind::{ArmKind, ArmModel, Element};
use crate::numeric::{JointVector, Real, M2, V2};

/// Number of joints (the paper's two-link arm).
pub(crate) const N_JOINTS: usize = 2;

/// The arm-parameter table, in model.md §1 order: the order of
/// [`PARAM_NAMES`], of the `p_<name>` Arrow columns and of the sampler's
/// draws, so a new row goes where its column and its draw may go. Each row:
/// `name: "unit", Sign, Scale, "doc"`, where `Sign` is what validation asks
/// of the value and `Scale` whether `[sampling].scale` scales it (gravity is
/// a property of the site, not of the arm, and keeps its nominal value).
///
/// The table is an x-macro: `arm_parameters!(then)` calls `then!` with the
/// rows, so the arm ([`ArmParams`], [`PARAMS`]) here and the scenario
/// reader's `RawParams` are generated from the same rows.
macro_rules! arm_parameters {
    ($then:ident) => {
        $then! {
            l1: "m", Positive, Scaled, "length of link 1";
            l2: "m", Positive, Scaled, "length of link 2";
            m1: "kg", Positive, Scaled, "tip mass of link 1";
            m2: "kg", Positive, Scaled, "tip mass of link 2";
            fd1: "N·m·s/rad", NonNegative, Scaled, "viscous friction of joint 1";
            fd2: "N·m·s/rad", NonNegative, Scaled, "viscous friction of joint 2";
            fs1: "N·m", NonNegative, Scaled, "smooth Coulomb friction level of joint 1";
            fs2: "N·m", NonNegative, Scaled, "smooth Coulomb friction level of joint 2";
            g: "m/s²", NonNegative, Fixed, "gravity";
            L1: "H", Positive, Scaled, "armature inductance of motor 1";
            L2: "H", Positive, Scaled, "armature inductance of motor 2";
            R1: "Ω", Positive, Scaled, "armature resistance of motor 1";
            R2: "Ω", Positive, Scaled, "armature resistance of motor 2";
            K1: "N·m/A", Positive, Scaled, "torque constant = back-EMF constant of motor 1";
            K2: "N·m/A", Positive, Scaled, "torque constant = back-EMF constant of motor 2";
        }
    };
}
pub(crate) use arm_parameters;

/// What validation asks of a parameter's value (and of a range's lower bound).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Sign {
    Positive,
    NonNegative,
}

/// Whether `[sampling].scale` scales a parameter's range.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Scale {
    Scaled,
    /// Its sampled range is its nominal value unless `[sampling.ranges]` names it.
    Fixed,
}

/// One row of the arm-parameter table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct ParamInfo {
    pub name: &'static str,
    pub unit: &'static str,
    pub sign: Sign,
    pub scale: Scale,
    pub doc: &'static str,
}

macro_rules! define_arm_params {
    ($($name:ident: $unit:literal, $sign:ident, $scale:ident, $doc:literal;)*) => {
        /// Physical parameters of one arm (SI units, model.md §1).
        #[allow(non_snake_case)]
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct ArmParams<T> {
            $(#[doc = concat!("The ", $doc, " \\[", $unit, "\\].")] pub $name: T,)*
        }

        /// The rows of the arm-parameter table, in column order.
        pub(crate) const PARAMS: [ParamInfo; [$(stringify!($name)),*].len()] = [
            $(ParamInfo { name: stringify!($name), unit: $unit, sign: Sign::$sign, scale: Scale::$scale, doc: $doc }),*
        ];

        /// Names of the physical parameters in table order; the Arrow columns
        /// are `p_<name>` and the scenario keys are these names.
        pub const PARAM_NAMES: [&str; N_PARAMS] = [$(stringify!($name)),*];

        impl<T: Real> ArmParams<T> {
            /// Values in [`PARAM_NAMES`] order.
            pub fn to_array(&self) -> [T; N_PARAMS] {
                [$(self.$name),*]
            }

            /// Inverse of [`Self::to_array`].
            #[allow(non_snake_case)]
            pub fn from_array(a: [T; N_PARAMS]) -> Self {
                let [$($name),*] = a;
                Self { $($name),* }
            }
        }
    };
}
arm_parameters!(define_arm_params);

/// Number of physical parameters (15, model.md §1).
pub const N_PARAMS: usize = PARAMS.len();

impl<T: Real> ArmParams<T> {
    /// The same parameters with every value converted by `f` (a change of precision).
    #[inline(always)]
    pub fn map<U: Real>(&self, f: impl Fn(T) -> U) -> ArmParams<U> {
        // Not `[T; N]::map`: see `numeric::build_array`.
        ArmParams::from_array(crate::numeric::map_array(&self.to_array(), f))
    }

    /// (L1, L2), the armature inductances \[H\].
    #[inline(always)]
    pub fn inductance(&self) -> V2<T> {
        V2::new(self.L1, self.L2)
    }
    /// (R1, R2), the armature resistances \[Ω\].
    #[inline(always)]
    pub fn resistance(&self) -> V2<T> {
        V2::new(self.R1, self.R2)
    }
    /// (K1, K2), the torque constants [N·m/A].
    #[inline(always)]
    pub fn torque_constant(&self) -> V2<T> {
        V2::new(self.K1, self.K2)
    }
}

impl ArmParams<f64> {
    /// The paper's arm (eq. 63–64), frictionless in the Coulomb sense.
    pub fn paper_nominal() -> Self {
        Self {
            l1: 1.0,
            l2: 1.0,
            m1: 1.0,
            m2: 1.0,
            fd1: 0.1,
            fd2: 0.1,
            fs1: 0.0,
            fs2: 0.0,
            g: 9.81,
            L1: 0.01,
            L2: 0.01,
            R1: 1.0,
            R2: 1.0,
            K1: 1.0,
            K2: 1.0,
        }
    }
}

/// Arm state x = (q1, q2, q̇1, q̇2, I1, I2) (model.md §1).
#[derive(Clone, Copy, Debug)]
pub struct State<T: Real, K: ArmKind = PaperArm> {
    /// Link positions \[rad\].
    pub q: K::V<T>,
    /// Link velocities [rad/s].
    pub qd: K::V<T>,
    /// Armature currents \[A\].
    pub i: K::V<T>,
}

impl<T: Real + PartialEq, K: ArmKind> PartialEq for State<T, K>
where
    K::V<T>: PartialEq,
{
    fn eq(&self, other: &Self) -> bool {
        self.q == other.q && self.qd == other.qd && self.i == other.i
    }
}

impl<T: Real, K: ArmKind> State<T, K> {
    /// self + h·d, component by component (an RK4 stage, model.md §8).
    #[inline(always)]
    pub fn axpy(&self, h: T, d: &State<T, K>) -> State<T, K> {
        State { q: self.q + d.q.scale(h), qd: self.qd + d.qd.scale(h), i: self.i + d.i.scale(h) }
    }
}

impl<T: Real> State<T> {
    /// (q1, q2, q̇1, q̇2, I1, I2): the state as a flat array.
    pub fn to_array(&self) -> [T; 6] {
        [self.q.x, self.q.y, self.qd.x, self.qd.y, self.i.x, self.i.y]
    }
}

/// Inertia matrix M(q) (model.md §1).
#[inline(always)]
pub fn mass_matrix<T: Real>(p: &ArmParams<T>, q: V2<T>) -> M2<T> {
    mass_matrix_at_cos(p, Trig::of(q).c2)
}

/// The trigonometry of a configuration q that M, Vm and G need: one sin/cos
/// pair per joint angle, and cos(q1 + q2) = cos q1 cos q2 − sin q1 sin q2 by
/// angle addition (no third reduction), computed once for all three.
#[derive(Clone, Copy, Debug)]
pub struct Trig<T> {
    pub c1: T,
    pub c2: T,
    pub s2: T,
    pub c12: T,
}

impl<T: Real> Trig<T> {
    #[inline(always)]
    pub(crate) fn of(q: V2<T>) -> Self {
        let (s1, c1) = q.x.sin_cos();
        let (s2, c2) = q.y.sin_cos();
        Trig { c1, c2, s2, c12: c1 * c2 - s1 * s2 }
    }

    /// The trigonometry of q = q_d − e from that of q_d (shared by every arm,
    /// in the trajectory's [`crate::plant::Reference`]) and short
    /// polynomials in the small e: sin q = sin q_d cos e − cos q_d sin e,
    /// cos q = cos q_d cos e + sin q_d sin e. For |e| ≤ 1/16 the Taylor
    /// remainders are below 10⁻¹⁹ relative, so this is a few ulp from the
    /// direct evaluation at a quarter of its cost. A lane with a larger |e|
    /// takes the direct sin/cos of q — per lane, so that its bits do not
    /// depend on the other arms of its group — and the group pays for both
    /// only while some lane needs it.
    #[inline(always)]
    pub(crate) fn near(sin_d: V2<T>, cos_d: V2<T>, q: V2<T>, e: V2<T>) -> Self {
        let (s1, c1) = sin_cos_near(sin_d.x, cos_d.x, q.x, e.x);
        let (s2, c2) = sin_cos_near(sin_d.y, cos_d.y, q.y, e.y);
        Trig { c1, c2, s2, c12: c1 * c2 - s1 * s2 }
    }
}

/// sin and cos of q = q_d − e (see [`Trig::near`]).
#[inline(always)]
fn sin_cos_near<T: Real>(sin_d: T, cos_d: T, q: T, e: T) -> (T, T) {
    let c = T::from_f64;
    let z = e * e;
    let sin_e = e * (T::one() + z * (c(-1.0 / 6.0) + z * (c(1.0 / 120.0) + z * (c(-1.0 / 5040.0) + z * c(1.0 / 362_880.0)))));
    let cos_e = T::one() + z * (c(-0.5) + z * (c(1.0 / 24.0) + z * (c(-1.0 / 720.0) + z * c(1.0 / 40_320.0))));
    let s = sin_d * cos_e - cos_d * sin_e;
    let co = cos_d * cos_e + sin_d * sin_e;
    let small = c(1.0 / 16.0) - e.abs();
    if small.all_pos() {
        return (s, co);
    }
    let (s_direct, c_direct) = q.sin_cos();
    (small.select_pos(s, s_direct), small.select_pos(co, c_direct))
}

/// M, Vm and G at one configuration, from its [`Trig`].
#[inline(always)]
pub(crate) fn coriolis_matrix_trig<T: Real>(p: &ArmParams<T>, trig: &Trig<T>, qd: V2<T>) -> M2<T> {
    let h = p.m2 * p.l1 * p.l2 * trig.s2;
    M2::new(-h * qd.y, -h * (qd.x + qd.y), h * qd.x, T::zero())
}

/// G(q) from its [`Trig`].
#[inline(always)]
pub(crate) fn gravity_trig<T: Real>(p: &ArmParams<T>, trig: &Trig<T>) -> V2<T> {
    let g2 = p.m2 * p.l2 * p.g * trig.c12;
    V2::new(g2 + (p.m1 + p.m2) * p.l1 * p.g * trig.c1, g2)
}

/// M as a function of cos q2 alone (it depends on q only through it).
#[inline(always)]
pub(crate) fn mass_matrix_at_cos<T: Real>(p: &ArmParams<T>, c2: T) -> M2<T> {
    let m22 = p.l2 * p.l2 * p.m2;
    let l1l2m2c2 = p.l1 * p.l2 * p.m2 * c2;
    let m12 = m22 + l1l2m2c2;
    let m11 = m22 + l1l2m2c2 + l1l2m2c2 + p.l1 * p.l1 * (p.m1 + p.m2);
    M2::new(m11, m12, m12, m22)
}

/// Centripetal/Coriolis matrix Vm(q, q̇), chosen so that Ṁ − 2Vm is
/// skew-symmetric (eq. 13).
#[inline(always)]
pub fn coriolis_matrix<T: Real>(p: &ArmParams<T>, q: V2<T>, qd: V2<T>) -> M2<T> {
    coriolis_matrix_trig(p, &Trig::of(q), qd)
}

/// Gravity vector G(q).
#[inline(always)]
pub fn gravity<T: Real>(p: &ArmParams<T>, q: V2<T>) -> V2<T> {
    gravity_trig(p, &Trig::of(q))
}

/// Friction F(q̇): viscous plus smooth Coulomb. `inv_vs` is 1/v_s, v_s the
/// smoothing velocity, or None where every Coulomb level of the run is zero:
/// the tanh terms are then skipped, which changes nothing (they would add
/// fs·tanh = 0) but their cost.
#[inline(always)]
pub(crate) fn friction<T: Real>(p: &ArmParams<T>, qd: V2<T>, inv_vs: Option<T>) -> V2<T> {
    let viscous = V2::new(p.fd1 * qd.x, p.fd2 * qd.y);
    match inv_vs {
        Some(k) => viscous + V2::new(p.fs1 * (qd.x * k).tanh(), p.fs2 * (qd.y * k).tanh()),
        None => viscous,
    }
}

/// Link acceleration from eq. (8): q̈ = M⁻¹ (K I − Vm q̇ − G − F − T_L).
#[inline(always)]
pub fn link_acceleration<T: Real>(
    p: &ArmParams<T>,
    inv_vs: Option<T>,
    q: V2<T>,
    qd: V2<T>,
    current: V2<T>,
    torque_disturbance: V2<T>,
) -> V2<T> {
    let trig = Trig::of(q);
    link_acceleration_trig(p, inv_vs, &trig, &mass_matrix_at_cos(p, trig.c2), qd, current, torque_disturbance)
}

/// [`link_acceleration`] with the configuration's [`Trig`] and M given.
#[inline(always)]
pub(crate) fn link_acceleration_trig<T: Real>(
    p: &ArmParams<T>,
    inv_vs: Option<T>,
    trig: &Trig<T>,
    m: &M2<T>,
    qd: V2<T>,
    current: V2<T>,
    torque_disturbance: V2<T>,
) -> V2<T> {
    let vm = coriolis_matrix_trig(p, trig, qd);
    let rhs = p.torque_constant().mul_elem(current) - vm.mul_vec(qd) - gravity_trig(p, trig) - friction(p, qd, inv_vs) - torque_disturbance;
    m.solve(rhs)
}

/// Time derivative of the state under terminal voltages `u_e` (eq. 8, 62);
/// `inv_inductance` is 1/L per joint (the step loop computes it once per arm).
#[inline(always)]
pub fn plant_derivative<T: Real>(
    p: &ArmParams<T>,
    inv_vs: Option<T>,
    inv_inductance: V2<T>,
    x: &State<T>,
    u_e: V2<T>,
    torque_disturbance: V2<T>,
    voltage_disturbance: V2<T>,
) -> State<T> {
    plant_derivative_trig(p, inv_vs, inv_inductance, &Trig::of(x.q), x, u_e, torque_disturbance, voltage_disturbance)
}

/// [`plant_derivative`] with the [`Trig`] of x.q given.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn plant_derivative_trig<T: Real>(
    p: &ArmParams<T>,
    inv_vs: Option<T>,
    inv_inductance: V2<T>,
    trig: &Trig<T>,
    x: &State<T>,
    u_e: V2<T>,
    torque_disturbance: V2<T>,
    voltage_disturbance: V2<T>,
) -> State<T> {
    let qdd = link_acceleration_trig(p, inv_vs, trig, &mass_matrix_at_cos(p, trig.c2), x.qd, x.i, torque_disturbance);
    State { q: x.qd, qd: qdd, i: current_rate(p, inv_inductance, x.i, x.qd, u_e, voltage_disturbance) }
}

/// İ from eq. (62), L İ = u_E − R I − K q̇ − T_E, with 1/L given.
#[inline(always)]
pub(crate) fn current_rate<T: Real>(
    p: &ArmParams<T>,
    inv_inductance: V2<T>,
    current: V2<T>,
    qd: V2<T>,
    u_e: V2<T>,
    voltage_disturbance: V2<T>,
) -> V2<T> {
    super::kind::current_rate::<T, PaperArm>(p, inv_inductance, current, qd, u_e, voltage_disturbance)
}

/// Mechanical energy ½ q̇ᵀ M q̇ + potential (zero at q1 = q2 = 0 heights).
pub fn mechanical_energy<T: Real>(p: &ArmParams<T>, x: &State<T>) -> T {
    let m = mass_matrix(p, x.q);
    let kinetic = x.qd.dot(m.mul_vec(x.qd)) * T::from_f64(0.5);
    kinetic + potential_energy(p, x.q)
}

/// Potential energy of the two tip masses; G(q) is its gradient.
pub fn potential_energy<T: Real>(p: &ArmParams<T>, q: V2<T>) -> T {
    let y1 = p.l1 * q.x.sin();
    let y2 = y1 + p.l2 * (q.x + q.y).sin();
    p.g * (p.m1 * y1 + p.m2 * y2)
}

/// The paper's two-link arm, in closed form (this module).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct PaperArm;

impl ArmKind for PaperArm {
    const ENTRIES: usize = 2;
    const INLINE_RK4_STAGES: bool = true;
    type V<T: Real> = V2<T>;
    type M<T: Real> = M2<T>;
    type Each<X: Element> = [X; 2];
    type Params<T: Real> = ArmParams<T>;
    #[inline(always)]
    fn each<X: Element>(mut f: impl FnMut(usize) -> X) -> [X; 2] {
        // Not std::array::from_fn: see `numeric::build_array`.
        [f(0), f(1)]
    }
    #[inline(always)]
    fn map<T: Real, U: Real>(v: V2<T>, f: impl Fn(T) -> U) -> V2<U> {
        v.map(f)
    }
}

impl<T: Real> ArmModel<T, PaperArm> for ArmParams<T> {
    type Configuration = Trig<T>;
    #[inline(always)]
    fn map<U: Real>(&self, f: impl Fn(T) -> U + Copy) -> ArmParams<U> {
        ArmParams::map(self, f)
    }
    #[inline(always)]
    fn configuration(&self, q: V2<T>) -> Trig<T> {
        Trig::of(q)
    }
    #[inline(always)]
    fn configuration_near(&self, sin_d: V2<T>, cos_d: V2<T>, q: V2<T>, e: V2<T>) -> Trig<T> {
        Trig::near(sin_d, cos_d, q, e)
    }
    #[inline(always)]
    fn mass_matrix(&self, at: &Trig<T>) -> M2<T> {
        mass_matrix_at_cos(self, at.c2)
    }
    #[inline(always)]
    fn inertial_torque(&self, at: &Trig<T>, m: &M2<T>, qd: V2<T>, v: V2<T>, a: V2<T>) -> V2<T> {
        m.mul_vec(a) + coriolis_matrix_trig(self, at, qd).mul_vec(v) + gravity_trig(self, at)
    }
    #[inline(always)]
    fn link_acceleration(&self, inv_vs: Option<T>, at: &Trig<T>, m: &M2<T>, qd: V2<T>, current: V2<T>, torque_disturbance: V2<T>) -> V2<T> {
        link_acceleration_trig(self, inv_vs, at, m, qd, current, torque_disturbance)
    }
    #[inline(always)]
    fn friction(&self, qd: V2<T>, inv_vs: Option<T>) -> V2<T> {
        friction(self, qd, inv_vs)
    }
    #[inline(always)]
    fn inductance(&self) -> V2<T> {
        ArmParams::inductance(self)
    }
    #[inline(always)]
    fn resistance(&self) -> V2<T> {
        ArmParams::resistance(self)
    }
    #[inline(always)]
    fn torque_constant(&self) -> V2<T> {
        ArmParams::torque_constant(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cases() -> Vec<(f64, f64)> {
        // (q_d, e): q_d over several turns, e across ±1/16 and beyond.
        (0..4000).map(|i| (-7.0 + 14.0 * ((i * 7919) % 4000) as f64 / 4000.0, -0.2 + 0.4 * i as f64 / 3999.0)).collect()
    }

    /// Trig::near is the direct trigonometry of q = q_d − e to a few ulp
    /// where |e| < 1/16, and exactly the direct one beyond.
    #[test]
    fn trigonometry_near_the_trajectory_is_the_direct_one() {
        let (mut near_cases, mut far_cases) = (0, 0);
        for (qd, e) in cases() {
            let q = V2::new(qd - e, 0.5 * qd - e);
            let d = V2::new(qd, 0.5 * qd);
            let ((s1, c1), (s2, c2)) = (Real::sin_cos(d.x), Real::sin_cos(d.y));
            let near = Trig::near(V2::new(s1, s2), V2::new(c1, c2), q, V2::splat(e));
            let direct = Trig::of(q);
            let pairs = [(near.c1, direct.c1), (near.c2, direct.c2), (near.s2, direct.s2), (near.c12, direct.c12)];
            if e.abs() < 1.0 / 16.0 {
                near_cases += 1;
                for (a, b) in pairs {
                    assert!((a - b).abs() <= 6.0 * f64::EPSILON, "q_d = {qd}, e = {e}: {a} against {b}");
                }
            } else {
                far_cases += 1;
                for (a, b) in pairs {
                    assert_eq!(a.to_bits(), b.to_bits(), "q_d = {qd}, e = {e}");
                }
            }
        }
        assert!(near_cases > 1000 && far_cases > 1000);
    }

    /// On every SIMD path of this CPU, a group whose lanes straddle
    /// |e| = 1/16 gives each lane the bits of its own scalar evaluation.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn trigonometry_near_the_trajectory_is_per_lane() {
        use crate::numeric::lanes::{F64x4, F64x8};
        use crate::numeric::{Lanes, SimdPath};
        /// (c1, c2, s2, c12) of each lane.
        #[inline(always)]
        fn on_lanes<L: Lanes>(qd: &[f64], e: &[f64]) -> Vec<[f64; 4]> {
            let (d, ev) = (L::from_lanes(|i| qd[i]), L::from_lanes(|i| e[i]));
            let (s, c) = d.sin_cos();
            let t = Trig::near(V2::splat(s), V2::splat(c), V2::splat(d - ev), V2::splat(ev));
            (0..L::WIDTH).map(|i| [t.c1.lane(i), t.c2.lane(i), t.s2.lane(i), t.c12.lane(i)]).collect()
        }
        #[target_feature(enable = "avx512f,avx512dq,avx2,fma")]
        fn avx512(qd: &[f64], e: &[f64]) -> Vec<[f64; 4]> {
            on_lanes::<F64x8>(qd, e)
        }
        #[target_feature(enable = "avx2,fma")]
        fn avx2(qd: &[f64], e: &[f64]) -> Vec<[f64; 4]> {
            on_lanes::<F64x4>(qd, e)
        }
        type OnLanes = unsafe fn(&[f64], &[f64]) -> Vec<[f64; 4]>;
        let all = cases();
        for (path, run) in [(SimdPath::Avx512, avx512 as OnLanes), (SimdPath::Avx2, avx2 as OnLanes)] {
            if !path.supported() {
                continue;
            }
            let width = path.widths().0;
            for chunk in all.chunks(width).filter(|c| c.len() == width) {
                let qd: Vec<f64> = chunk.iter().map(|c| c.0).collect();
                // Every other lane far from the trajectory.
                let e: Vec<f64> = chunk.iter().enumerate().map(|(i, c)| if i % 2 == 0 { c.1 * 0.1 } else { c.1 }).collect();
                // SAFETY: the CPU has the path's instructions, checked above.
                let got = unsafe { run(&qd, &e) };
                for i in 0..width {
                    let (s, c) = Real::sin_cos(qd[i]);
                    let t = Trig::near(V2::splat(s), V2::splat(c), V2::splat(qd[i] - e[i]), V2::splat(e[i]));
                    for (k, v) in [t.c1, t.c2, t.s2, t.c12].into_iter().enumerate() {
                        assert_eq!(got[i][k].to_bits(), v.to_bits(), "{path:?} lane {i}: q_d = {}, e = {}", qd[i], e[i]);
                    }
                }
            }
        }
    }
}
