//! Unit-level checks of the sampler and of the f64 and f32 math libraries
//! (kept out of the library crate so that `cargo test` compiles the library
//! once).

use rled::sampling::{permute_index, philox4x32, ArmStream};
use rled::soft_math::{self, single, soft_cos, soft_exp, soft_sin, soft_tanh};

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

/// Error of an f32 result in f32 ulps of the f64 reference (absolute, in
/// units of f32's epsilon, where the reference is below `tiny`).
fn ulps32(a: f32, reference: f64, tiny: f64) -> f64 {
    let scale = if reference.abs() > tiny { reference.abs() } else { 1.0 };
    (a as f64 - reference).abs() / (scale * f32::EPSILON as f64)
}

#[test]
fn f32_split_of_half_pi_is_exact_in_its_leading_part_and_sums_to_half_pi() {
    // n·PIO2_1 must be exact for |n| < 2^16: at most 24 − 16 = 8 significant bits.
    assert_eq!(single::PIO2_1.to_bits() & ((1 << 16) - 1), 0);
    let sum = single::PIO2_1 as f64 + single::PIO2_2 as f64 + single::PIO2_3 as f64;
    assert!((sum - std::f64::consts::FRAC_PI_2).abs() < 1e-14, "{sum}");
    assert!((single::TWO_OVER_PI as f64 - std::f64::consts::FRAC_2_PI).abs() < f32::EPSILON as f64);
    // And the f64 split, to f64's precision beyond π/2 itself.
    let sum64 = soft_math::PIO2_1 + soft_math::PIO2_2 + soft_math::PIO2_3;
    assert!((sum64 - std::f64::consts::FRAC_PI_2).abs() <= f64::EPSILON);
}

#[test]
fn f32_sin_and_cos_agree_with_the_f64_reference_to_a_few_ulps() {
    let mut worst: f64 = 0.0;
    let mut x: f32 = -2000.0;
    while x < 2000.0 {
        let (s, c) = single::soft_sin_cos(x);
        let (rs, rc) = (x as f64).sin_cos();
        worst = worst.max(ulps32(s, rs, 1e-2)).max(ulps32(c, rc, 1e-2));
        assert_eq!((single::soft_sin(x), single::soft_cos(x)), (s, c));
        x += 0.012_345_6;
    }
    assert!(worst < 4.0, "worst error {worst} f32 ulps");
    assert_eq!(single::soft_sin(0.0), 0.0);
    assert_eq!(single::soft_cos(0.0), 1.0);
}

#[test]
fn f32_exp_and_tanh_agree_with_the_f64_reference() {
    let mut worst: f64 = 0.0;
    let mut x: f32 = -87.0;
    while x < 88.0 {
        worst = worst.max(ulps32(single::soft_exp(x), (x as f64).exp(), 0.0));
        x += 0.0731;
    }
    assert!(worst < 3.0, "exp: worst error {worst} f32 ulps");
    let mut x: f32 = -20.0;
    while x < 20.0 {
        let err = (single::soft_tanh(x) as f64 - (x as f64).tanh()).abs();
        assert!(err < 3.0 * f32::EPSILON as f64, "tanh({x}): error {err}");
        x += 0.0173;
    }
    assert_eq!(single::soft_exp(0.0), 1.0);
    assert_eq!(single::soft_exp(-1e6), 0.0);
    assert!(single::soft_exp(1e6).is_finite());
}

/// ldexp by float arithmetic against 2^k built from integer exponent bits,
/// over the normal range and at the ends exp reaches (subnormal, near overflow).
#[test]
fn ldexp_is_exact_scaling_by_powers_of_two() {
    for k in -1022i32..=1023 {
        let two_k = f64::from_bits(((k + 1023) as u64) << 52);
        assert_eq!(soft_math::ldexp(1.5, k as f64), 1.5 * two_k, "k = {k}");
        assert_eq!(soft_math::ldexp(-0.75, k as f64), -0.75 * two_k, "k = {k}");
    }
    assert_eq!(soft_math::ldexp(1.0, -1074.0), f64::from_bits(1));
    assert_eq!(soft_math::ldexp(0.99, 1024.0), 0.99 * 2.0 * f64::from_bits(2046 << 52));
    for k in -126i32..=127 {
        let two_k = f32::from_bits(((k + 127) as u32) << 23);
        assert_eq!(single::ldexp(1.5, k as f32), 1.5 * two_k, "k = {k}");
    }
    assert_eq!(single::ldexp(1.0, -149.0), f32::from_bits(1));
}
