//! Arbitrary arrays (NaN, inf, duplicates, constants), orders, bases and policies into the
//! fit: it must return Ok or a typed error, never panic, and Ok results must be finite.
#![no_main]
use blh::*;
use libfuzzer_sys::fuzz_target;

fn f64s(bytes: &[u8]) -> Vec<f64> {
    bytes.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().unwrap())).collect()
}

fuzz_target!(|data: &[u8]| {
    if data.len() < 4 {
        return;
    }
    let (head, rest) = data.split_at(4);
    let order_x = (head[0] % 12) as usize;
    let order_v = (head[1] % 12) as usize;
    let basis = if head[2] & 1 == 0 { Basis::Chebyshev } else { Basis::Power };
    let rank_policy = if head[2] & 2 == 0 { RankPolicy::Error } else { RankPolicy::MinNorm };
    let mut values = f64s(rest);
    // small-integer mode: many duplicates and exact constants
    if head[3] & 1 == 1 {
        values.iter_mut().for_each(|v| *v = (v.to_bits() % 5) as f64);
    }
    let n = values.len() / 3;
    let (x, tail) = values.split_at(n);
    let (v, r) = tail.split_at(n);
    let opts = FitOptions { order_x, order_v, basis, rank_policy, ..Default::default() };
    if let Ok(fit) = fit_surface(x, v, &r[..n], &opts) {
        assert!(fit.coefficients.iter().all(|c| c.is_finite()), "non-finite coefficients");
        assert!(fit.nmse.is_finite() && fit.eps.is_finite());
        let _ = fit.power_series();
        let _ = fit.predict(x[0], v[0]);
    }
});
