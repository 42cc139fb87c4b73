//! The n-link chain as an [`ArmKind`]: joint vectors of capacity
//! [`MAX_JOINTS`], the dynamics of `super::dynamics` (Featherstone's RNEA
//! and CRBA, Cholesky for q̈), friction and motors per joint.

use super::dynamics::Kinematics;
use super::{ChainArm, JointVec, MAX_JOINTS};
use crate::numeric::{MatN, Real, VecN};
use crate::plant::kind::{ArmKind, ArmModel, Element};

/// The n-link serial chain (n ≤ [`MAX_JOINTS`] at run time).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Chain;

impl ArmKind for Chain {
    const ENTRIES: usize = MAX_JOINTS;
    const INLINE_RK4_STAGES: bool = false;
    type V<T: Real> = VecN<T, MAX_JOINTS>;
    type M<T: Real> = MatN<T, MAX_JOINTS>;
    type Each<X: Element> = [X; MAX_JOINTS];
    type Params<T: Real> = ChainArm<T>;
    #[inline(always)]
    fn each<X: Element>(f: impl FnMut(usize) -> X) -> [X; MAX_JOINTS] {
        crate::numeric::build_array(f)
    }
}

impl<T: Real> ArmModel<T, Chain> for ChainArm<T> {
    type Configuration = Kinematics<T>;
    #[inline(always)]
    fn map<U: Real>(&self, f: impl Fn(T) -> U + Copy) -> ChainArm<U> {
        ChainArm::map(self, f)
    }
    #[inline(always)]
    fn configuration(&self, q: JointVec<T>) -> Kinematics<T> {
        self.kinematics(&q)
    }
    #[inline(always)]
    fn configuration_near(&self, _sin_d: JointVec<T>, _cos_d: JointVec<T>, q: JointVec<T>, _e: JointVec<T>) -> Kinematics<T> {
        self.kinematics(&q)
    }
    #[inline(always)]
    fn mass_matrix(&self, at: &Kinematics<T>) -> MatN<T, MAX_JOINTS> {
        ChainArm::mass_matrix(self, at)
    }
    #[inline(always)]
    fn inertial_torque(
        &self,
        at: &Kinematics<T>,
        _m: &MatN<T, MAX_JOINTS>,
        qd: JointVec<T>,
        v: JointVec<T>,
        a: JointVec<T>,
    ) -> JointVec<T> {
        self.inverse_dynamics(at, &qd, &v, &a)
    }
    #[inline(always)]
    fn link_acceleration(
        &self,
        inv_vs: Option<T>,
        at: &Kinematics<T>,
        m: &MatN<T, MAX_JOINTS>,
        qd: JointVec<T>,
        current: JointVec<T>,
        torque_disturbance: JointVec<T>,
    ) -> JointVec<T> {
        let drive = self.motors.torque_constant.mul_elem(current) - self.friction(qd, inv_vs) - torque_disturbance;
        m.solve_spd(self.n, &(drive - self.bias(at, &qd)))
    }
    #[inline(always)]
    fn friction(&self, qd: JointVec<T>, inv_vs: Option<T>) -> JointVec<T> {
        let viscous = self.motors.viscous.mul_elem(qd);
        match inv_vs {
            Some(k) => {
                viscous
                    + VecN::from_fn(
                        #[inline(always)]
                        |j| self.motors.coulomb[j] * (qd[j] * k).tanh(),
                    )
            }
            None => viscous,
        }
    }
    #[inline(always)]
    fn inductance(&self) -> JointVec<T> {
        self.motors.inductance
    }
    #[inline(always)]
    fn resistance(&self) -> JointVec<T> {
        self.motors.resistance
    }
    #[inline(always)]
    fn torque_constant(&self) -> JointVec<T> {
        self.motors.torque_constant
    }
}
