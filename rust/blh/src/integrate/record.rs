//! What a simulation returns: the record on the output grid, its events and summary.

use crate::model::EventKind;

/// One regime switch located inside a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event {
    /// time \[s\]
    pub t: f64,
    /// displacement at the event \[m\]
    pub x: f64,
    /// velocity at the event \[m/s\]
    pub v: f64,
    /// internal variable at the event \[m\]
    pub z: f64,
    /// the switch
    pub kind: EventKind,
}

/// Scalar summaries of a record (on the output grid unless said otherwise).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Summary {
    /// RMS displacement over the output samples \[m\]
    pub x_rms: f64,
    /// RMS velocity \[m/s\]
    pub v_rms: f64,
    /// RMS restoring force \[N\]
    pub r_rms: f64,
    /// max |x| over the output samples and the event points (the turning points in
    /// yield are events, so the true peak is not missed between samples)
    pub peak_x: f64,
    /// elastic-to-yielding switches
    pub n_yield_events: usize,
    /// every located regime switch
    pub n_events: usize,
    /// input work of the load, integral of f v dt \[J\], at the end of the record
    pub input_work: f64,
    /// viscous dissipation \[J\]
    pub viscous_energy: f64,
    /// hysteretic dissipation \[J\]
    pub hysteretic_energy: f64,
    /// kinetic energy at the end \[J\]
    pub kinetic_energy: f64,
    /// energy stored in the element at the end \[J\]
    pub stored_energy: f64,
    /// internal RK4 steps taken
    pub n_steps: usize,
}

impl Summary {
    /// Input work minus everything it went into; zero up to integration error.
    pub fn energy_residual(&self) -> f64 {
        self.input_work
            - self.kinetic_energy
            - self.stored_energy
            - self.viscous_energy
            - self.hysteretic_energy
    }
}

/// A simulated response on the output grid (under [`RecordArrays::FitInputs`](super::RecordArrays::FitInputs) only x, v
/// and r are filled; the other arrays are empty).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Record {
    /// output times \[s\]
    pub t: Vec<f64>,
    /// displacement \[m\]
    pub x: Vec<f64>,
    /// velocity [m/s]
    pub v: Vec<f64>,
    /// acceleration [m/s^2]
    pub a: Vec<f64>,
    /// restoring force r = f - m a \[N\]
    pub r: Vec<f64>,
    /// load \[N\]
    pub f: Vec<f64>,
    /// internal variable (BLH: elastic deformation) \[m\]
    pub z: Vec<f64>,
    /// regime code at each sample (BLH: 0 elastic, +1 / -1 yielding)
    pub regime: Vec<i8>,
    /// cumulative input work \[J\]
    pub input_work: Vec<f64>,
    /// cumulative viscous dissipation \[J\]
    pub viscous_energy: Vec<f64>,
    /// cumulative hysteretic dissipation \[J\]
    pub hysteretic_energy: Vec<f64>,
    /// every located regime switch, in time order
    pub events: Vec<Event>,
    /// scalars of the record
    pub summary: Summary,
}

/// Root mean square of a sequence (0 for an empty one).
pub fn rms(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    (values.iter().map(|v| v * v).sum::<f64>() / values.len() as f64).sqrt()
}

/// [`rms`] of several histories of one length in one pass: each sum runs in [`rms`]'s
/// order (the same bits), and the sums, each a chain of dependent additions, run side by
/// side. Histories of different lengths are taken one at a time.
pub fn rms_of<const N: usize>(histories: [&[f64]; N]) -> [f64; N] {
    let n = histories.first().map_or(0, |h| h.len());
    if n == 0 || histories.iter().any(|h| h.len() != n) {
        return histories.map(rms);
    }
    let mut sums = [0.0; N];
    for k in 0..n {
        for (s, h) in sums.iter_mut().zip(&histories) {
            *s += h[k] * h[k];
        }
    }
    sums.map(|s| (s / n as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One pass over several histories gives each one's own RMS, bit for bit.
    #[test]
    fn rms_of_equals_rms_of_each() {
        let a: Vec<f64> = (0..501).map(|i| (i as f64 * 0.37).sin() * 1e-3).collect();
        let b: Vec<f64> = (0..501).map(|i| (i as f64 * 0.11).cos() + 2.0).collect();
        let c: Vec<f64> = (0..501).map(|i| 1e6 / (1.0 + i as f64)).collect();
        let got = rms_of([&a, &b, &c]);
        assert_eq!(
            got.map(f64::to_bits),
            [rms(&a), rms(&b), rms(&c)].map(f64::to_bits)
        );
        // unequal lengths and empty histories are taken one at a time
        assert_eq!(rms_of([&a[..7], &b]), [rms(&a[..7]), rms(&b)]);
        assert_eq!(rms_of::<2>([&[], &[]]), [0.0, 0.0]);
    }
}
