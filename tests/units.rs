//! Unit-level checks of the sampler and of the f64 math library (kept out
//! of the library crate so that `cargo test` compiles the library once).

use rled::sampling::{permute_index, philox4x32, ArmStream};
use rled::soft_math::{soft_cos, soft_exp, soft_sin, soft_tanh};

/// Known-answer vectors of Philox4x32-10 from the Random123 distribution.
#[test]
fn philox_matches_random123_known_answers() {
    assert_eq!(philox4x32([0, 0, 0, 0], [0, 0]), [0x6627e8d5, 0xe169c58d, 0xbc57ac4c, 0x9b00dbd8]);
    assert_eq!(philox4x32([u32::MAX; 4], [u32::MAX; 2]), [0x408f276d, 0x41c83b0e, 0xa20bc7c6, 0x6d5451fd]);
    assert_eq!(
        philox4x32([0x243f6a88, 0x85a308d3, 0x13198a2e, 0x03707344], [0xa4093822, 0x299f31d0]),
        [0xd16cfe09, 0x94fdcceb, 0x5001e420, 0x24126ea1]
    );
}

#[test]
fn permutation_is_a_bijection() {
    for n in [1u64, 2, 3, 7, 16, 100, 1000] {
        let mut seen = vec![false; n as usize];
        for i in 0..n {
            let j = permute_index(i, n, 42, 3) as usize;
            assert!(!seen[j], "n = {n}: {j} hit twice");
            seen[j] = true;
        }
    }
}

#[test]
fn uniform_draws_are_in_the_unit_interval_and_look_uniform() {
    let s = ArmStream::new(7, 123);
    let n = 20000;
    let mut mean = 0.0;
    for d in 0..n {
        let u = s.uniform(d);
        assert!((0.0..1.0).contains(&u));
        mean += u / n as f64;
    }
    // Standard error of the mean is 1/sqrt(12 n) ≈ 0.002.
    assert!((mean - 0.5).abs() < 0.01, "mean {mean}");
}

fn ulps(a: f64, b: f64) -> f64 {
    ((a - b) / (b.abs().max(f64::MIN_POSITIVE) * f64::EPSILON)).abs()
}

#[test]
fn sin_and_cos_agree_with_libm_to_about_an_ulp() {
    let mut worst: f64 = 0.0;
    let mut x: f64 = -2000.0;
    while x < 2000.0 {
        let (s, c) = x.sin_cos();
        // Relative error where the value is not tiny; absolute near zeros.
        worst = worst.max(if s.abs() > 1e-3 { ulps(soft_sin(x), s) } else { (soft_sin(x) - s).abs() / f64::EPSILON });
        worst = worst.max(if c.abs() > 1e-3 { ulps(soft_cos(x), c) } else { (soft_cos(x) - c).abs() / f64::EPSILON });
        x += 0.012_345_6;
    }
    assert!(worst < 4.0, "worst error {worst} ulps");
    assert_eq!(soft_sin(0.0), 0.0);
    assert_eq!(soft_cos(0.0), 1.0);
}

#[test]
fn exp_and_tanh_agree_with_libm() {
    let mut x: f64 = -700.0;
    while x < 700.0 {
        // fdlibm's exp is < 1 ulp; ours lacks only its subnormal handling.
        assert!(ulps(soft_exp(x), x.exp()) < 3.0, "exp({x}) = {} vs {}", soft_exp(x), x.exp());
        x += 0.731;
    }
    let mut x: f64 = -30.0;
    while x < 30.0 {
        assert!((soft_tanh(x) - x.tanh()).abs() < 4.0 * f64::EPSILON, "tanh({x})");
        x += 0.0173;
    }
    assert_eq!(soft_exp(0.0), 1.0);
    assert_eq!(soft_exp(-1e6), 0.0);
}
