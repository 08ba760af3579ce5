//! The stop operator S_rho\[x\] on a sampled record: an elastic-perfectly-plastic element of
//! unit stiffness and yield displacement rho. From rest S = 0; S follows the increments of
//! x and is clipped to [-rho, rho] (the play operator is x - S). The BLH element's z is
//! S_{x_y}\[x\]. See docs/theory/memory.md.
//!
//! A record holds x and v only at its samples, so the operator is evaluated on the cubic
//! Hermite interpolant of (x, v) between samples, with every interior turning point
//! (v = 0) located. Between turning points x is monotone, and there one clip of the
//! increment is exact, so the result is exact for the interpolant. Evaluating on the
//! samples alone would miss the turning points between them and offset S by about
//! w^2 X dt^2 / 8.

use crate::error::{BlhError, Result};

/// The path of x through a record: its value at every sample and at every turning point
/// of the Hermite interpolant in between, in time order. `sample_end[i]` is the index in
/// `values` of sample i.
#[derive(Debug, Clone, PartialEq)]
pub struct TurningPath {
    /// x at the samples and at the interior turning points
    pub values: Vec<f64>,
    /// index of sample i in `values`
    pub sample_index: Vec<usize>,
}

impl TurningPath {
    /// Builds the path of the interpolant through `(x_i, v_i)` at the uniform step `dt`.
    ///
    /// # Errors
    /// [`BlhError::InvalidInput`] when the arrays differ in length, are empty or hold
    /// non-finite values, or `dt` is not positive and finite.
    pub fn new(x: &[f64], v: &[f64], dt: f64) -> Result<Self> {
        if x.len() != v.len() || x.is_empty() {
            return Err(BlhError::InvalidInput {
                name: "v",
                reason: format!(
                    "x and v must be non-empty and of one length (got {} and {})",
                    x.len(),
                    v.len()
                ),
            });
        }
        if !(dt > 0.0 && dt.is_finite()) {
            return Err(BlhError::InvalidParameter {
                name: "dt",
                value: dt,
                allowed: "> 0 and finite (the sampling step of the record) [s]",
            });
        }
        if !(crate::error::all_finite(x) && crate::error::all_finite(v)) {
            return Err(BlhError::InvalidInput {
                name: "x",
                reason: "x and v must be finite".into(),
            });
        }
        let mut values = Vec::with_capacity(x.len() + x.len() / 8);
        let mut sample_index = Vec::with_capacity(x.len());
        values.push(x[0]);
        sample_index.push(0);
        for i in 0..x.len() - 1 {
            for xe in interior_extrema(x[i], v[i], x[i + 1], v[i + 1], dt)
                .into_iter()
                .flatten()
            {
                values.push(xe);
            }
            values.push(x[i + 1]);
            sample_index.push(values.len() - 1);
        }
        Ok(Self {
            values,
            sample_index,
        })
    }

    /// Number of samples of the record.
    pub fn n_samples(&self) -> usize {
        self.sample_index.len()
    }

    /// S_rho along the record at its samples, written to `out` (length [`Self::n_samples`]),
    /// from the initial state `s0` (0 for a record from rest). Returns whether the operator
    /// saturated (|S| reached rho) anywhere on the path.
    ///
    /// # Panics
    /// If `out` has the wrong length, or `rho` is negative or NaN.
    pub fn stop(&self, rho: f64, s0: f64, out: &mut [f64]) -> bool {
        let [saturated] = self.stops([rho], [s0], [out]);
        saturated
    }

    /// S from rest for each threshold of `rho`, threshold k into column k of `out`
    /// (column-major, [`Self::n_samples`] rows): four at a time with [`Self::stops`], the
    /// rest one by one. Returns whether each saturated.
    ///
    /// # Panics
    /// As [`Self::stop`], and if `out` is not `rho.len()` columns.
    pub fn stop_columns(&self, rho: &[f64], out: &mut [f64]) -> Vec<bool> {
        let n = self.n_samples();
        assert_eq!(out.len(), n * rho.len(), "one column per threshold");
        let mut saturated = Vec::with_capacity(rho.len());
        let mut groups = out.chunks_exact_mut(4 * n);
        let mut thresholds = rho.chunks_exact(4);
        for (group, rho) in (&mut groups).zip(&mut thresholds) {
            let mut columns = group.chunks_exact_mut(n);
            let out: [&mut [f64]; 4] = std::array::from_fn(|_| columns.next().expect("4 columns"));
            let rho: [f64; 4] = rho.try_into().expect("chunks_exact");
            saturated.extend(self.stops(rho, [0.0; 4], out));
        }
        for (column, &rho) in groups
            .into_remainder()
            .chunks_exact_mut(n)
            .zip(thresholds.remainder())
        {
            saturated.push(self.stop(rho, 0.0, column));
        }
        saturated
    }

    /// [`Self::stop`] for L thresholds side by side, lane l from `s0[l]` into `out[l]`:
    /// the operations of L calls of [`Self::stop`], so the same bits. A stop is a serial
    /// chain of clips, one per path point; L independent chains keep the pipelines busy
    /// where one leaves them waiting on each clip.
    ///
    /// # Panics
    /// As [`Self::stop`], for any lane.
    #[inline]
    pub fn stops<const L: usize>(
        &self,
        rho: [f64; L],
        s0: [f64; L],
        out: [&mut [f64]; L],
    ) -> [bool; L] {
        for o in &out {
            assert_eq!(o.len(), self.n_samples(), "one output per sample");
        }
        assert!(
            rho.iter().all(|r| *r >= 0.0),
            "thresholds {rho:?} must be >= 0"
        );
        // f64::clamp(-r, r), its bounds checked once above rather than at every clip
        let clamp = |t: f64, r: f64| {
            let t = if t < -r { -r } else { t };
            if t > r { r } else { t }
        };
        let mut s: [f64; L] = std::array::from_fn(|l| clamp(s0[l], rho[l]));
        let mut saturated: [bool; L] = std::array::from_fn(|l| s[l].abs() >= rho[l]);
        let mut prev = self.values[0];
        let mut next_sample = 0;
        for (j, &xj) in self.values.iter().enumerate() {
            for l in 0..L {
                let trial = s[l] + (xj - prev);
                s[l] = clamp(trial, rho[l]);
                saturated[l] |= trial.abs() >= rho[l];
            }
            prev = xj;
            if self.sample_index[next_sample] == j {
                for l in 0..L {
                    out[l][next_sample] = s[l];
                }
                next_sample += 1;
            }
        }
        saturated
    }
}

/// Turning points strictly inside (0, dt) of the cubic Hermite interpolant through
/// (x0, v0) at 0 and (x1, v1) at dt: the values of x where its derivative vanishes.
fn interior_extrema(x0: f64, v0: f64, x1: f64, v1: f64, dt: f64) -> [Option<f64>; 2] {
    // x(s) = x0 + v0 dt s + (3 d - (2 v0 + v1) dt) s^2 + ((v0 + v1) dt - 2 d) s^3, s in [0, 1]
    let d = x1 - x0;
    let c1 = v0 * dt;
    let c2 = 3.0 * d - (2.0 * v0 + v1) * dt;
    let c3 = (v0 + v1) * dt - 2.0 * d;
    let value = |s: f64| x0 + s * (c1 + s * (c2 + s * c3));
    // x'(s) / dt = 3 c3 s^2 + 2 c2 s + c1 = 0
    let (qa, qb, qc) = (3.0 * c3, 2.0 * c2, c1);
    let mut out = [None, None];
    let scale = qa.abs().max(qb.abs()).max(qc.abs());
    if scale == 0.0 {
        return out;
    }
    let inside = |s: f64| s > 0.0 && s < 1.0;
    if qa.abs() <= 1e-12 * scale {
        if qb != 0.0 {
            let s = -qc / qb;
            if inside(s) {
                out[0] = Some(value(s));
            }
        }
        return out;
    }
    let disc = qb * qb - 4.0 * qa * qc;
    if disc <= 0.0 {
        return out; // no sign change of x' (a double root does not turn the path)
    }
    // the numerically stable pair of roots
    let sign = if qb >= 0.0 { 1.0 } else { -1.0 };
    let q = -0.5 * (qb + sign * disc.sqrt());
    let mut roots = [q / qa, if q != 0.0 { qc / q } else { f64::NAN }];
    if roots[0] > roots[1] {
        roots.swap(0, 1);
    }
    let mut k = 0;
    for s in roots {
        if inside(s) {
            out[k] = Some(value(s));
            k += 1;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Four stops side by side are four stops alone, bit for bit and in their saturation,
    /// and each is the plain recursion with `f64::clamp`.
    #[test]
    fn stops_side_by_side_are_stops_alone() {
        let dt = 0.05;
        let t: Vec<f64> = (0..300).map(|i| i as f64 * dt).collect();
        let x: Vec<f64> = t
            .iter()
            .map(|t| (1.3 * t).sin() + 0.4 * (3.1 * t).cos())
            .collect();
        let v: Vec<f64> = t
            .iter()
            .map(|t| 1.3 * (1.3 * t).cos() - 1.24 * (3.1 * t).sin())
            .collect();
        let path = TurningPath::new(&x, &v, dt).unwrap();
        let plain = |rho: f64, s0: f64| -> (Vec<u64>, bool) {
            let (mut s, mut saturated) = (s0.clamp(-rho, rho), s0.abs() >= rho);
            let (mut prev, mut out) = (path.values[0], Vec::new());
            for (j, &xj) in path.values.iter().enumerate() {
                let trial = s + (xj - prev);
                s = trial.clamp(-rho, rho);
                saturated |= trial.abs() >= rho;
                prev = xj;
                if path.sample_index.contains(&j) {
                    out.push(s.to_bits());
                }
            }
            (out, saturated)
        };
        let rho = [0.0, 0.3, 0.9, 5.0];
        let s0 = [0.1, -0.2, 2.0, -0.0];
        let mut cols = vec![vec![0.0; x.len()]; 4];
        let [c0, c1, c2, c3] = &mut cols[..] else {
            unreachable!()
        };
        let saturated = path.stops(rho, s0, [c0, c1, c2, c3]);
        for l in 0..4 {
            let bits: Vec<u64> = cols[l].iter().map(|s| s.to_bits()).collect();
            assert_eq!((bits, saturated[l]), plain(rho[l], s0[l]), "lane {l}");
        }
        assert_eq!(saturated, [true, true, true, false]);
    }

    /// On a record sampled so coarsely that its peaks fall between samples, the
    /// interpolant's turning points are found: S of a sine matches the closed form.
    #[test]
    fn stop_of_a_sine_sees_peaks_between_samples() {
        let (w, amp, dt) = (2.0 * std::f64::consts::PI, 1.0, 0.07);
        let n = 200;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * dt).collect();
        let x: Vec<f64> = t.iter().map(|t| amp * (w * t).sin()).collect();
        let v: Vec<f64> = t.iter().map(|t| amp * w * (w * t).cos()).collect();
        let path = TurningPath::new(&x, &v, dt).unwrap();
        let rho = 0.4;
        let mut s = vec![0.0; n];
        assert!(path.stop(rho, 0.0, &mut s));
        // closed form: after the first peak, S = rho - (peak - x) on the way down, clipped
        for i in 0..n {
            let ti = t[i];
            let phase = (w * ti) % (2.0 * std::f64::consts::PI);
            let expected = if ti * w < std::f64::consts::FRAC_PI_2 {
                x[i].min(rho)
            } else if (std::f64::consts::FRAC_PI_2..1.5 * std::f64::consts::PI).contains(&phase) {
                (rho - (amp - x[i])).max(-rho)
            } else {
                (-rho + (x[i] + amp)).min(rho)
            };
            // the Hermite interpolant's peak is within O(dt^4) of the true one
            assert!(
                (s[i] - expected).abs() < 2e-3,
                "i {i}: {} vs {expected}",
                s[i]
            );
        }
    }

    #[test]
    fn stop_never_saturates_below_its_threshold() {
        let x = [0.0, 0.1, 0.2, 0.1, -0.1];
        let v = [1.0, 1.0, 0.0, -1.0, -1.0];
        let path = TurningPath::new(&x, &v, 0.1).unwrap();
        let mut s = [0.0; 5];
        assert!(!path.stop(1.0, 0.0, &mut s));
        for (a, b) in s.iter().zip(&x) {
            assert!((a - b).abs() < 1e-15);
        }
    }
}
