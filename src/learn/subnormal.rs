//! Subnormal floats on the CPU learner's threads (`train.flush_subnormals`).
//!
//! Distributional (C51) critics put softmax probabilities below 1.2e-38 (the subnormal range) on
//! atoms far from the value, so their cross-entropy gradient and the backward matrix products run
//! on subnormal operands, and Adam's second moments of gradients that stay near zero decay there
//! too; on Intel cores every arithmetic operation with a subnormal operand or result takes a
//! microcode assist of about a hundred cycles. With the flag on, the
//! threads that run the CPU learner treat subnormal inputs as zero and flush subnormal results to
//! zero (x86-64: MXCSR's DAZ and FTZ bits; AArch64: FPCR's FZ bit); values that small change no
//! update measurably (a parameter step of `m / (√v + ε)` with ε = 1e-8 does not see them). The mode
//! is per thread; [`set_learner_threads`] sets it on the calling thread and on every thread of
//! rayon's global pool, where the CPU learner's matrix products and per-row loops run.
//! BENCHMARKS.md, "Subnormal floats", has the measurement.

/// Sets (`on`) or clears flush-to-zero and denormals-are-zero on the calling thread; a no-op on
/// other architectures.
pub fn set_this_thread(on: bool) {
    #[cfg(target_arch = "x86_64")]
    {
        const FTZ_DAZ: u32 = (1 << 15) | (1 << 6);
        let mut csr: u32 = 0;
        // SAFETY: stmxcsr/ldmxcsr read and write this thread's SSE control register only; the
        // bits changed select how subnormal floats are treated, nothing else.
        unsafe {
            std::arch::asm!("stmxcsr [{}]", in(reg) &mut csr, options(nostack, preserves_flags));
            csr = if on { csr | FTZ_DAZ } else { csr & !FTZ_DAZ };
            std::arch::asm!("ldmxcsr [{}]", in(reg) &csr, options(nostack, preserves_flags));
        }
    }
    #[cfg(target_arch = "aarch64")]
    {
        const FZ: u64 = 1 << 24;
        let mut fpcr: u64;
        // SAFETY: reads and writes this thread's floating-point control register; FZ selects
        // flush-to-zero, nothing else.
        unsafe {
            std::arch::asm!("mrs {}, fpcr", out(reg) fpcr, options(nomem, nostack));
            fpcr = if on { fpcr | FZ } else { fpcr & !FZ };
            std::arch::asm!("msr fpcr, {}", in(reg) fpcr, options(nomem, nostack));
        }
    }
    #[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
    let _ = on;
}

/// [`set_this_thread`] on the calling thread and on every thread of rayon's global pool.
pub fn set_learner_threads(on: bool) {
    set_this_thread(on);
    rayon::broadcast(|_| set_this_thread(on));
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::hint::black_box;

    fn halved_smallest_normal() -> f32 {
        black_box(f32::MIN_POSITIVE) * black_box(0.5)
    }

    #[test]
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    fn flushing_turns_subnormal_results_into_zero_and_clearing_restores_them() {
        std::thread::spawn(|| {
            assert!(
                halved_smallest_normal() > 0.0,
                "subnormals exist by default"
            );
            set_this_thread(true);
            assert_eq!(halved_smallest_normal(), 0.0);
            set_this_thread(false);
            assert!(halved_smallest_normal() > 0.0);
        })
        .join()
        .unwrap();
    }

    #[test]
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    fn the_pool_threads_follow_the_setting() {
        let flushed = |on| {
            std::thread::spawn(move || {
                set_learner_threads(on);
                rayon::broadcast(|_| halved_smallest_normal() == 0.0)
            })
            .join()
            .unwrap()
        };
        assert!(flushed(true).iter().all(|&z| z));
        assert!(flushed(false).iter().all(|&z| !z));
    }
}
