//! The cores' measured floating-point peak, for the flop bound of `benches/compare.py`:
//! every core at once runs independent chains of fused multiply-adds, 256 bits wide
//! (AVX2 + FMA) and then 128 bits wide, and the best of five rounds is printed as one JSON
//! line (GFLOP/s of all cores together; an FMA counts 2 flops a double).
//!
//! A processor that runs 256-bit arithmetic as two 128-bit halves (AMD Zen and Zen+)
//! shows the same rate for both widths: its peak is half the nominal AVX2-FMA figure
//! (2 FMA pipes x 4 doubles x 2 flops a cycle). A shared VM also runs below its nominal
//! clock at times; the measured peak holds for the run it was measured in.
//!
//! `cargo run --release -p blh-benches --example peak_flops`
use std::sync::Barrier;
use std::time::Instant;

/// independent accumulators: more than FMA latency x pipes on every x86 core so far (5 x 2
/// on Zen), fewer than the 16 vector registers
const CHAINS: usize = 12;
const ITERATIONS: u64 = 40_000_000;
const ROUNDS: usize = 5;

#[cfg(target_arch = "x86_64")]
mod kernels {
    use super::{CHAINS, ITERATIONS};
    use std::arch::x86_64::*;

    /// # Safety
    /// The processor must support AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn fma_256() {
        let (m, c) = (_mm256_set1_pd(0.999_999_9), _mm256_set1_pd(1e-9));
        let mut acc = [_mm256_set1_pd(1.0); CHAINS];
        for _ in 0..ITERATIONS {
            for a in &mut acc {
                *a = _mm256_fmadd_pd(*a, m, c);
            }
        }
        // observed, so that no chain is optimized away
        std::hint::black_box(acc);
    }

    /// # Safety
    /// The processor must support AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub unsafe fn fma_128() {
        let (m, c) = (_mm_set1_pd(0.999_999_9), _mm_set1_pd(1e-9));
        let mut acc = [_mm_set1_pd(1.0); CHAINS];
        for _ in 0..ITERATIONS {
            for a in &mut acc {
                *a = _mm_fmadd_pd(*a, m, c);
            }
        }
        std::hint::black_box(acc);
    }
}

/// GFLOP/s of `threads` cores running `kernel` at once (the slowest core's time counts).
fn all_cores(threads: usize, doubles: usize, kernel: fn()) -> f64 {
    let barrier = Barrier::new(threads + 1);
    let seconds = std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    barrier.wait();
                    kernel()
                })
            })
            .collect();
        barrier.wait();
        let start = Instant::now();
        for w in workers {
            w.join().expect("a peak kernel panicked");
        }
        start.elapsed().as_secs_f64()
    });
    let flops = threads as f64 * (ITERATIONS * CHAINS as u64 * doubles as u64 * 2) as f64;
    flops / seconds / 1e9
}

fn main() {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    #[cfg(target_arch = "x86_64")]
    if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
        // SAFETY: AVX2 and FMA were detected just above.
        let wide: fn() = || unsafe { kernels::fma_256() };
        // SAFETY: as above.
        let narrow: fn() = || unsafe { kernels::fma_128() };
        let best = |kernel, doubles| {
            (0..ROUNDS)
                .map(|_| all_cores(threads, doubles, kernel))
                .fold(0.0, f64::max)
        };
        let (gflops_256, gflops_128) = (best(wide, 4), best(narrow, 2));
        println!(
            "{{\"threads\": {threads}, \"fma_256_gflops\": {gflops_256:.3}, \"fma_128_gflops\": {gflops_128:.3}}}"
        );
        return;
    }
    println!("{{\"threads\": {threads}, \"fma_256_gflops\": null, \"fma_128_gflops\": null}}");
}
