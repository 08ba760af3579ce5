//! Run-time choice of the kernels compiled for AVX2. They do the same IEEE operations
//! in the same order as the baseline build (FMA is never enabled and nothing is
//! reassociated), so the choice changes the speed, never the bits.

use std::sync::atomic::{AtomicBool, Ordering};

static BASELINE_ONLY: AtomicBool = AtomicBool::new(false);

/// Whether the AVX2 kernels are used: the processor has AVX2 and
/// [`force_baseline`] is off.
#[inline]
pub fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        !BASELINE_ONLY.load(Ordering::Relaxed) && std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Use the baseline kernels even where AVX2 is available (to check that both give the
/// same bits, or to measure the difference).
pub fn force_baseline(on: bool) {
    BASELINE_ONLY.store(on, Ordering::Relaxed);
}

#[cfg(test)]
pub(crate) mod tests {
    /// Held by the unit tests that switch [`super::force_baseline`], so that one test's
    /// switch does not land inside another's run.
    pub(crate) static TOGGLE: std::sync::Mutex<()> = std::sync::Mutex::new(());
}
