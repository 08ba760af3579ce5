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
