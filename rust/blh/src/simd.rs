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

/// Whether CPUID names a processor that runs AVX2's 256-bit arithmetic as two 128-bit
/// halves: AMD's Zen and Zen+ (family 17h, models below 30h) and Hygon's Dhyana (family
/// 18h), whose floating-point units are 128 bits wide. A virtual machine may present such
/// a signature (QEMU's generic "EPYC" model is family 17h model 01h) over a newer host
/// with full-width units, so this reads the signature, not the hardware. Read once (CPUID
/// is slow in a virtual machine).
pub fn has_split_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        static SPLIT: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
        *SPLIT.get_or_init(|| {
            use std::arch::x86_64::__cpuid;
            // SAFETY: CPUID leaves 0 and 1 exist on every x86-64 processor. (Newer Rust
            // releases declare the intrinsic safe; the crate builds on older ones too.)
            #[allow(unused_unsafe)]
            let (vendor, signature) = unsafe { (__cpuid(0), __cpuid(1).eax) };
            let mut name = [0u8; 12];
            for (part, reg) in name
                .chunks_exact_mut(4)
                .zip([vendor.ebx, vendor.edx, vendor.ecx])
            {
                part.copy_from_slice(&reg.to_le_bytes());
            }
            splits_avx2(&name, signature)
        })
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// [`has_split_avx2`] from the vendor string (CPUID leaf 0) and the processor signature
/// (leaf 1, EAX: stepping, model, family, extended model, extended family).
fn splits_avx2(vendor: &[u8; 12], signature: u32) -> bool {
    let base_family = (signature >> 8) & 0xf;
    let family = base_family
        + if base_family == 0xf {
            (signature >> 20) & 0xff
        } else {
            0
        };
    let model = ((signature >> 4) & 0xf) | (((signature >> 16) & 0xf) << 4);
    match vendor {
        b"AuthenticAMD" => family == 0x17 && model < 0x30,
        b"HygonGenuine" => family == 0x18,
        _ => false,
    }
}

/// Use the baseline kernels even where AVX2 is available (to check that both give the
/// same bits, or to measure the difference).
pub fn force_baseline(on: bool) {
    BASELINE_ONLY.store(on, Ordering::Relaxed);
}

#[cfg(test)]
pub(crate) mod tests {
    /// Published signatures: EPYC 7601 (Zen), Ryzen 7 2700X (Zen+), EPYC 7742 (Zen 2),
    /// EPYC 7763 (Zen 3), Hygon C86 7185 (Dhyana), Xeon Platinum 8180 (Skylake-SP).
    #[test]
    fn split_avx2_is_zen_and_zen_plus_and_dhyana() {
        let cases: [(&[u8; 12], u32, bool); 6] = [
            (b"AuthenticAMD", 0x0080_0F12, true),
            (b"AuthenticAMD", 0x0080_0F82, true),
            (b"AuthenticAMD", 0x0083_0F10, false),
            (b"AuthenticAMD", 0x00A0_0F11, false),
            (b"HygonGenuine", 0x0090_0F01, true),
            (b"GenuineIntel", 0x0005_0654, false),
        ];
        for (vendor, signature, split) in cases {
            assert_eq!(
                super::splits_avx2(vendor, signature),
                split,
                "{signature:#x}"
            );
        }
    }

    /// Held by the unit tests that switch [`super::force_baseline`], so that one test's
    /// switch does not land inside another's run.
    pub(crate) static TOGGLE: std::sync::Mutex<()> = std::sync::Mutex::new(());
}
