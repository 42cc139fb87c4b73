//! Vectors and matrices over the joints of an n-link arm, with a fixed
//! capacity `N` and the arm's joint count n ≤ N at run time.
//!
//! Entries past n are padding. The chain's dynamics fill them so that they
//! stay exactly zero through the closed loop (an identity block in M, zero
//! torque, current and voltage), so that the operations here may run over all
//! N entries: adding `+0.0` to a sum changes none of its bits, and a norm or a
//! dot product over the padded vector is the one over its first n entries.
//! The paper's two-link arm keeps its own [`super::V2`] and closed form.

use super::real::{Real, M2, V2};
use std::fmt::Debug;
use std::mem::MaybeUninit;
use std::ops::{Add, Index, IndexMut, Neg, Sub};

/// `[f(0), …, f(N − 1)]`, by a plain loop, always inlined.
///
/// The step loop's bodies are generic, and compiled with a SIMD path's
/// instructions only where they are inlined into its `#[target_feature]`
/// function (`sim::engine`). `std::array::from_fn` and `[T; N]::map` go
/// through helpers (`try_from_fn`, `try_map`) that are not always inlined:
/// there, every lane operation becomes an out-of-line call of its
/// intrinsic (measured: docs/benchmarks.md, "n-link arms in the step loop").
/// Use this, and [`map_array`], in code the step loop runs.
#[inline(always)]
pub(crate) fn build_array<T: Copy, const N: usize>(mut f: impl FnMut(usize) -> T) -> [T; N] {
    let mut out = [MaybeUninit::<T>::uninit(); N];
    let mut i = 0;
    while i < N {
        out[i].write(f(i));
        i += 1;
    }
    // SAFETY: every element was written above, and [MaybeUninit<T>; N] has
    // the layout of [T; N].
    unsafe { (&out as *const [MaybeUninit<T>; N] as *const [T; N]).read() }
}

/// `[f(a[0]), …, f(a[N − 1])]` (see [`build_array`]).
#[inline(always)]
pub(crate) fn map_array<T: Copy, U: Copy, const N: usize>(a: &[T; N], mut f: impl FnMut(T) -> U) -> [U; N] {
    build_array(
        #[inline(always)]
        |i| f(a[i]),
    )
}

/// What the controllers and the step loop ask of a vector over the joints:
/// [`V2`] for the paper's arm, [`VecN`] for an n-link chain. The sums run in
/// index order, so that `V2`'s (x·x' + y·y') and a padded `VecN`'s agree.
pub trait JointVector<T: Real>:
    Copy + Debug + Send + Sync + 'static + Add<Output = Self> + Sub<Output = Self> + Neg<Output = Self>
{
    /// Every entry `v`.
    fn splat(v: T) -> Self;
    /// The zero vector.
    #[inline(always)]
    fn zero() -> Self {
        Self::splat(T::zero())
    }
    /// Entry i from `f(i)`.
    fn from_fn(f: impl FnMut(usize) -> T) -> Self;
    /// Entry i.
    fn get(&self, i: usize) -> T;
    /// Σ aᵢ bᵢ.
    fn dot(self, o: Self) -> T;
    /// ‖v‖².
    #[inline(always)]
    fn norm_squared(self) -> T {
        self.dot(self)
    }
    /// Euclidean norm, with derivative 0 at the origin (model.md §3).
    #[inline(always)]
    fn norm(self) -> T {
        self.norm_squared().norm_sqrt()
    }
    /// s·v.
    fn scale(self, s: T) -> Self;
    /// Component-wise product.
    fn mul_elem(self, o: Self) -> Self;
    /// Component-wise quotient.
    fn div_elem(self, o: Self) -> Self;
    /// maxᵢ |vᵢ|.
    fn abs_max(self) -> T;
}

/// A matrix over the joints, as the controllers use one: M(q) times a vector.
pub trait JointMatrix<T: Real, V>: Copy + Debug + Send + Sync + 'static {
    /// self · v.
    fn mul_vec(&self, v: V) -> V;
}

impl<T: Real> JointVector<T> for V2<T> {
    #[inline(always)]
    fn splat(v: T) -> Self {
        V2::splat(v)
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> T) -> Self {
        let x = f(0);
        V2::new(x, f(1))
    }
    #[inline(always)]
    fn get(&self, i: usize) -> T {
        if i == 0 {
            self.x
        } else {
            self.y
        }
    }
    #[inline(always)]
    fn dot(self, o: Self) -> T {
        V2::dot(self, o)
    }
    #[inline(always)]
    fn scale(self, s: T) -> Self {
        V2::scale(self, s)
    }
    #[inline(always)]
    fn mul_elem(self, o: Self) -> Self {
        V2::mul_elem(self, o)
    }
    #[inline(always)]
    fn div_elem(self, o: Self) -> Self {
        V2::div_elem(self, o)
    }
    #[inline(always)]
    fn abs_max(self) -> T {
        V2::abs_max(self)
    }
}

impl<T: Real> JointMatrix<T, V2<T>> for M2<T> {
    #[inline(always)]
    fn mul_vec(&self, v: V2<T>) -> V2<T> {
        M2::mul_vec(self, v)
    }
}

impl<T: Real, const N: usize> JointVector<T> for VecN<T, N> {
    #[inline(always)]
    fn splat(v: T) -> Self {
        VecN::splat(v)
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> T) -> Self {
        VecN::from_fn(f)
    }
    #[inline(always)]
    fn get(&self, i: usize) -> T {
        self.0[i]
    }
    #[inline(always)]
    fn dot(self, o: Self) -> T {
        VecN::dot(self, o)
    }
    #[inline(always)]
    fn scale(self, s: T) -> Self {
        VecN::scale(self, s)
    }
    #[inline(always)]
    fn mul_elem(self, o: Self) -> Self {
        VecN::mul_elem(self, o)
    }
    #[inline(always)]
    fn div_elem(self, o: Self) -> Self {
        VecN::div_elem(self, o)
    }
    #[inline(always)]
    fn abs_max(self) -> T {
        VecN::abs_max(self)
    }
}

impl<T: Real, const N: usize> JointMatrix<T, VecN<T, N>> for MatN<T, N> {
    #[inline(always)]
    fn mul_vec(&self, v: VecN<T, N>) -> VecN<T, N> {
        MatN::mul_vec(self, v)
    }
}

/// A vector of `N` entries, one per joint (padding past the arm's n).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VecN<T, const N: usize>(pub [T; N]);

/// An `N`×`N` matrix stored by rows (padding past the arm's n).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MatN<T, const N: usize>(pub [[T; N]; N]);

impl<T: Real, const N: usize> VecN<T, N> {
    /// Every entry `v`.
    #[inline(always)]
    pub fn splat(v: T) -> Self {
        Self([v; N])
    }
    /// The zero vector.
    #[inline(always)]
    pub fn zero() -> Self {
        Self::splat(T::zero())
    }
    /// Entry i from `f(i)`.
    #[inline(always)]
    pub fn from_fn(f: impl FnMut(usize) -> T) -> Self {
        Self(build_array(f))
    }
    /// Σ aᵢ bᵢ, summed in index order.
    #[inline(always)]
    pub fn dot(self, o: Self) -> T {
        let mut s = self.0[0] * o.0[0];
        for i in 1..N {
            s += self.0[i] * o.0[i];
        }
        s
    }
    /// ‖v‖².
    #[inline(always)]
    pub fn norm_squared(self) -> T {
        self.dot(self)
    }
    /// Euclidean norm, with derivative 0 at the origin (model.md §3).
    #[inline(always)]
    pub fn norm(self) -> T {
        self.norm_squared().norm_sqrt()
    }
    /// s·v.
    #[inline(always)]
    pub fn scale(self, s: T) -> Self {
        Self(map_array(
            &self.0,
            #[inline(always)]
            |v| v * s,
        ))
    }
    /// Component-wise product (a diagonal matrix times a vector).
    #[inline(always)]
    pub fn mul_elem(self, o: Self) -> Self {
        Self::from_fn(
            #[inline(always)]
            |i| self.0[i] * o.0[i],
        )
    }
    /// Component-wise quotient; the padding of `o` must be non-zero.
    #[inline(always)]
    pub fn div_elem(self, o: Self) -> Self {
        Self::from_fn(
            #[inline(always)]
            |i| self.0[i] / o.0[i],
        )
    }
    /// `f` applied to every entry (e.g. a precision conversion).
    #[inline(always)]
    pub fn map<U: Real>(self, f: impl Fn(T) -> U) -> VecN<U, N> {
        VecN(map_array(&self.0, f))
    }
    /// maxᵢ |vᵢ|, the ∞-norm.
    #[inline(always)]
    pub fn abs_max(self) -> T {
        let mut m = self.0[0].abs();
        for i in 1..N {
            m = m.max(self.0[i].abs());
        }
        m
    }
}

impl<T, const N: usize> Index<usize> for VecN<T, N> {
    type Output = T;
    #[inline(always)]
    fn index(&self, i: usize) -> &T {
        &self.0[i]
    }
}
impl<T, const N: usize> IndexMut<usize> for VecN<T, N> {
    #[inline(always)]
    fn index_mut(&mut self, i: usize) -> &mut T {
        &mut self.0[i]
    }
}
impl<T: Real, const N: usize> Add for VecN<T, N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Self::from_fn(
            #[inline(always)]
            |i| self.0[i] + o.0[i],
        )
    }
}
impl<T: Real, const N: usize> Sub for VecN<T, N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Self::from_fn(
            #[inline(always)]
            |i| self.0[i] - o.0[i],
        )
    }
}
impl<T: Real, const N: usize> Neg for VecN<T, N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Self(map_array(
            &self.0,
            #[inline(always)]
            |v| -v,
        ))
    }
}

impl<T: Real, const N: usize> MatN<T, N> {
    /// The zero matrix.
    #[inline(always)]
    pub fn zero() -> Self {
        Self([[T::zero(); N]; N])
    }
    /// The identity.
    #[inline(always)]
    pub fn identity() -> Self {
        let mut m = Self::zero();
        for i in 0..N {
            m.0[i][i] = T::one();
        }
        m
    }
    /// The product self · v.
    #[inline(always)]
    pub fn mul_vec(&self, v: VecN<T, N>) -> VecN<T, N> {
        VecN::from_fn(
            #[inline(always)]
            |i| VecN(self.0[i]).dot(v),
        )
    }
    /// The transpose.
    #[inline(always)]
    pub fn transpose(&self) -> Self {
        Self(build_array(
            #[inline(always)]
            |i| {
                build_array(
                    #[inline(always)]
                    |j| self.0[j][i],
                )
            },
        ))
    }
    /// `f` applied to every entry.
    #[inline(always)]
    pub fn map<U: Real>(&self, f: impl Fn(T) -> U) -> MatN<U, N> {
        MatN(map_array(
            &self.0,
            #[inline(always)]
            |row| map_array(&row, &f),
        ))
    }
    /// The solution x of self · x = b, where the leading n×n block of self
    /// is symmetric positive definite (an arm's M(q)): by the LDLᵀ
    /// factorization (Golub & Van Loan, *Matrix Computations*, 4th ed.,
    /// Alg. 4.1.2; no square root), reading only the lower triangle, then
    /// forward and back substitution. Entries of x past n are 0; the rows and
    /// columns past n are not read.
    // Index loops: the triangular recurrences read as the textbook's.
    #[allow(clippy::needless_range_loop)]
    #[inline(always)]
    pub fn solve_spd(&self, n: usize, b: &VecN<T, N>) -> VecN<T, N> {
        // lower[i][k] = L_ik for k < i; scaled[i][k] = L_ik D_k.
        let mut lower = [[T::zero(); N]; N];
        let mut scaled = [[T::zero(); N]; N];
        let mut inv_pivot = [T::zero(); N];
        for j in 0..n {
            for i in j..n {
                let mut s = self.0[i][j];
                for k in 0..j {
                    s = (-scaled[i][k]).mul_add(lower[j][k], s);
                }
                if i == j {
                    inv_pivot[j] = T::one() / s;
                } else {
                    scaled[i][j] = s;
                    lower[i][j] = s * inv_pivot[j];
                }
            }
        }
        // L y = b, then z = D⁻¹ y, then Lᵀ x = z.
        let mut x = VecN::zero();
        for i in 0..n {
            let mut s = b.0[i];
            for k in 0..i {
                s = (-lower[i][k]).mul_add(x.0[k], s);
            }
            x.0[i] = s;
        }
        for i in 0..n {
            x.0[i] *= inv_pivot[i];
        }
        for i in (0..n).rev() {
            let mut s = x.0[i];
            for k in i + 1..n {
                s = (-lower[k][i]).mul_add(x.0[k], s);
            }
            x.0[i] = s;
        }
        x
    }
}
