//! Transcendental functions written so that the compiler vectorises them: no branches, no libm
//! calls, only multiplies, adds, a divide, min/max and selects.

/// Inputs beyond ±this give tanh = ±1 to float precision; the rational form is fitted inside it.
const TANH_CLAMP: f32 = 7.905_311;
/// Below this |x|, tanh(x) = x to float precision.
const TANH_TINY: f32 = 0.0004;

/// tanh(x) as the minimax rational x·P(x²)/Q(x²) (degrees 13/6) that Eigen uses for floats,
/// within a few ulp of the exact value over the whole float range.
#[inline(always)]
pub fn tanh(a: f32) -> f32 {
    let x = a.clamp(-TANH_CLAMP, TANH_CLAMP);
    let x2 = x * x;
    let mut p = -2.760_768_5e-16_f32;
    p = p * x2 + 2.000_188e-13;
    p = p * x2 + -8.604_672e-11;
    p = p * x2 + 5.122_297e-8;
    p = p * x2 + 1.485_722_4e-5;
    p = p * x2 + 6.372_619_3e-4;
    p = p * x2 + 4.893_524_6e-3;
    p *= x;
    let mut q = 1.198_258_4e-6_f32;
    q = q * x2 + 1.185_347_1e-4;
    q = q * x2 + 2.268_434_6e-3;
    q = q * x2 + 4.893_525e-3;
    let y = p / q;
    if a.abs() < TANH_TINY {
        a
    } else {
        y
    }
}

/// Applies [`tanh`] to every element in place, with the widest vector instructions the CPU has
/// (chosen at run time; every path computes the same bits, since no multiply-add is fused).
pub fn tanh_in_place(v: &mut [f32]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports AVX-512F, checked just above.
            return unsafe { tanh_in_place_avx512(v) };
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2, checked just above.
            return unsafe { tanh_in_place_avx2(v) };
        }
    }
    tanh_loop(v)
}

#[inline(always)]
fn tanh_loop(v: &mut [f32]) {
    for x in v.iter_mut() {
        *x = tanh(*x);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn tanh_in_place_avx512(v: &mut [f32]) {
    tanh_loop(v)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn tanh_in_place_avx2(v: &mut [f32]) {
    tanh_loop(v)
}

/// ReLU in place.
pub fn relu_in_place(v: &mut [f32]) {
    for x in v.iter_mut() {
        *x = x.max(0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tanh_is_within_a_few_ulp_everywhere() {
        let mut worst = 0.0f64;
        let mut x = -20.0f32;
        while x <= 20.0 {
            let exact = (x as f64).tanh();
            let err = (tanh(x) as f64 - exact).abs();
            worst = worst.max(err / exact.abs().max(1e-6));
            x += 1.0e-3;
        }
        assert!(worst < 1e-6, "worst relative error {worst}");
        for &x in &[0.0f32, 1e-8, -1e-5, 3e-4, 1e3, -1e3, f32::MAX, f32::MIN] {
            let exact = (x as f64).tanh();
            assert!(
                (tanh(x) as f64 - exact).abs() <= 1e-6 * exact.abs().max(1e-6),
                "tanh({x})"
            );
        }
    }
}
