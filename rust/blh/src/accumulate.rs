//! Streaming, mergeable ensemble statistics: an ensemble of any size is reduced
//! to per-time moments of its histories and moments plus quantile sketches of per-sample
//! scalars, never holding n x T arrays.
//!
//! Determinism: samples are grouped in fixed index blocks `[k B, (k + 1) B)`. A block is
//! accumulated sample by sample in index order (whatever threads simulated it), and blocks
//! are merged by [`TreeReducer`] in a fixed pairwise tree that depends only on the number
//! of blocks. So for a given block size the result is bit-identical for any thread count,
//! any grouping of blocks into tasks and any worker count or completion order. Counts and
//! sketches are integers and merge exactly in any order.

use crate::ensemble::{Ensemble, SampleSummary, summarize_sample};
use crate::error::{BlhError, Result};
use crate::fit::FitOptions;
use std::ops::Range;
use std::sync::atomic::AtomicBool;

/// Count, mean, sum of squared deviations (Welford; Chan's update to merge), min and max.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Moments {
    /// values folded
    pub count: u64,
    /// their mean
    pub mean: f64,
    /// sum of squared deviations from the mean (Welford's M2)
    pub m2: f64,
    /// smallest value (+inf when empty)
    pub min: f64,
    /// largest value (-inf when empty)
    pub max: f64,
}

impl Default for Moments {
    fn default() -> Self {
        Self {
            count: 0,
            mean: 0.0,
            m2: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        }
    }
}

impl Moments {
    #[inline]
    /// Folds one value in (Welford's update).
    pub fn add(&mut self, x: f64) {
        self.count += 1;
        let delta = x - self.mean;
        self.mean += delta / self.count as f64;
        self.m2 += delta * (x - self.mean);
        self.min = self.min.min(x);
        self.max = self.max.max(x);
    }

    /// Chan et al.'s pairwise update: `self` becomes the moments of both sets.
    pub fn merge(&mut self, other: &Moments) {
        if other.count == 0 {
            return;
        }
        if self.count == 0 {
            *self = *other;
            return;
        }
        let (na, nb) = (self.count as f64, other.count as f64);
        let n = na + nb;
        let delta = other.mean - self.mean;
        self.mean += delta * (nb / n);
        self.m2 += other.m2 + delta * delta * (na * nb / n);
        self.count += other.count;
        self.min = self.min.min(other.min);
        self.max = self.max.max(other.max);
    }

    /// Unbiased variance (NaN below two values).
    pub fn variance(&self) -> f64 {
        if self.count < 2 {
            f64::NAN
        } else {
            self.m2 / (self.count - 1) as f64
        }
    }
}

/// The integer type of a sketch's counts: `u64` for the sketches an accumulator keeps and
/// merges, `u32` for the x(t) sketches a thread counts into within one block (half the
/// memory to walk; a block counts at most its length per key, checked where it starts).
pub trait Count:
    Copy
    + Default
    + PartialEq
    + std::fmt::Debug
    + std::ops::AddAssign
    + Into<u64>
    + Send
    + Sync
    + 'static
{
    /// one value counted
    const ONE: Self;
}

impl Count for u32 {
    const ONE: Self = 1;
}

impl Count for u64 {
    const ONE: Self = 1;
}

/// Counts on consecutive integer keys starting at `offset`, grown on demand.
#[derive(Debug, Clone, Default, PartialEq)]
struct DenseStore<C = u64> {
    offset: i64,
    counts: Vec<C>,
}

impl<C: Count> DenseStore<C> {
    /// Grows (with zero counts) to cover keys `lo..hi`.
    fn cover(&mut self, lo: i64, hi: i64) {
        if self.counts.is_empty() {
            self.offset = lo;
        } else if lo < self.offset {
            self.counts.splice(
                0..0,
                std::iter::repeat_n(C::default(), (self.offset - lo) as usize),
            );
            self.offset = lo;
        }
        let len = (hi - self.offset) as usize;
        if len > self.counts.len() {
            self.counts.resize(len, C::default());
        }
    }

    fn add(&mut self, key: i64) {
        self.cover(key, key + 1);
        self.counts[(key - self.offset) as usize] += C::ONE;
    }

    /// One count at each key of `keys`, all within `lo..=hi` (the caller's bounds): the
    /// store grows once, to the bounds it would reach one key at a time.
    fn add_keys(&mut self, keys: &[i64], (lo, hi): (i64, i64)) {
        if keys.is_empty() {
            return;
        }
        debug_assert!(keys.iter().all(|k| (lo..=hi).contains(k)));
        self.cover(lo, hi + 1);
        for &k in keys {
            self.counts[(k - self.offset) as usize] += C::ONE;
        }
    }

    fn merge<D: Count>(&mut self, other: &DenseStore<D>)
    where
        C: From<D>,
    {
        if other.counts.is_empty() {
            return;
        }
        self.cover(other.offset, other.offset + other.counts.len() as i64);
        let start = (other.offset - self.offset) as usize;
        for (a, &b) in self.counts[start..start + other.counts.len()]
            .iter_mut()
            .zip(&other.counts)
        {
            *a += C::from(b);
        }
    }

    fn total(&self) -> u64 {
        self.counts.iter().map(|&c| c.into()).sum()
    }
}

/// Values whose keys [`QuantileSketch`] computes together (`log_keys` vectorizes across them).
const KEY_CHUNK: usize = 64;

/// A chunk's keys, whether each was decided, and the keys split by sign: set up once per
/// call, not once per chunk (zeroing them was a memset a chunk).
struct KeyScratch {
    keys: [i64; KEY_CHUNK],
    decided: [bool; KEY_CHUNK],
    positive: [i64; KEY_CHUNK],
    negative: [i64; KEY_CHUNK],
}

impl KeyScratch {
    fn new() -> Self {
        Self {
            keys: [0; KEY_CHUNK],
            decided: [false; KEY_CHUNK],
            positive: [0; KEY_CHUNK],
            negative: [0; KEY_CHUNK],
        }
    }
}

/// A DDSketch-style quantile sketch (Masson, Rim & Lee, VLDB 2019) with relative accuracy
/// `alpha`: |x| is binned by `ceil(log_gamma |x|)`, `gamma = (1 + alpha) / (1 - alpha)`,
/// positives and negatives apart, |x| < `min_value` in a zero bin. Every quantile it
/// returns is within `alpha |x_q|` of the exact order statistic `x_q` at rank
/// `floor(q (n - 1))` (within `min_value` for |x_q| < `min_value`). Merging adds integer
/// counts, so it is exact and independent of the order.
///
/// Counts are `u64` unless the sketch is made with [`Self::counting_in`].
#[derive(Debug, Clone, PartialEq)]
pub struct QuantileSketch<C = u64> {
    alpha: f64,
    min_value: f64,
    ln_gamma: f64,
    positive: DenseStore<C>,
    negative: DenseStore<C>,
    zero: u64,
    /// non-finite values are counted here and never binned
    pub non_finite: u64,
}

impl QuantileSketch {
    /// Default relative accuracy of the quantiles (0.5 %).
    pub const DEFAULT_ALPHA: f64 = 0.005;
    /// Default smallest magnitude told apart from zero.
    pub const DEFAULT_MIN_VALUE: f64 = 1e-12;

    /// An empty sketch of relative accuracy `alpha` in (0, 1) that lumps magnitudes below
    /// `min_value` > 0 with zero.
    ///
    /// # Errors
    /// [`BlhError::InvalidParameter`] naming `alpha` or `min_value`.
    pub fn new(alpha: f64, min_value: f64) -> Result<Self> {
        crate::error::check("alpha", alpha, |a| a > 0.0 && a < 0.5, "in (0, 0.5)")?;
        crate::error::positive("min_value", min_value)?;
        let gamma = (1.0 + alpha) / (1.0 - alpha);
        Ok(Self::empty(alpha, min_value, gamma.ln()))
    }
}

impl<C: Count> QuantileSketch<C> {
    fn empty(alpha: f64, min_value: f64, ln_gamma: f64) -> Self {
        Self {
            alpha,
            min_value,
            ln_gamma,
            positive: DenseStore::default(),
            negative: DenseStore::default(),
            zero: 0,
            non_finite: 0,
        }
    }

    /// An empty sketch of the same accuracy and minimum, counting in `D`.
    pub fn counting_in<D: Count>(&self) -> QuantileSketch<D> {
        QuantileSketch::empty(self.alpha, self.min_value, self.ln_gamma)
    }

    /// The relative accuracy of the quantiles.
    pub fn alpha(&self) -> f64 {
        self.alpha
    }

    #[inline]
    fn key(&self, magnitude: f64) -> i64 {
        crate::log_keys::exact_key(magnitude, self.ln_gamma)
    }

    /// Representative value of a key: within alpha of every value binned there.
    #[inline]
    fn value(&self, key: i64) -> f64 {
        let gamma = self.ln_gamma.exp();
        2.0 * (key as f64 * self.ln_gamma).exp() / (1.0 + gamma)
    }

    /// Counts a non-finite or near-zero value in its own bin; any other value's sign
    /// (true: positive) and key (`known`, when the caller has it already), for the caller
    /// to count in that store.
    #[inline]
    fn bin(&mut self, x: f64, known: Option<i64>) -> Option<(bool, i64)> {
        if !x.is_finite() {
            self.non_finite += 1;
            None
        } else if x.abs() < self.min_value {
            self.zero += 1;
            None
        } else {
            Some((x > 0.0, known.unwrap_or_else(|| self.key(x.abs()))))
        }
    }

    /// Folds one value in (a magnitude below the sketch's minimum counts in its zero bucket).
    pub fn add(&mut self, x: f64) {
        match self.bin(x, None) {
            Some((true, k)) => self.positive.add(k),
            Some((false, k)) => self.negative.add(k),
            None => {}
        }
    }

    /// Folds values in, exactly as [`Self::add`] on each (counts are integers, so the
    /// order leaves no trace); the stores grow once per chunk of values, not once per key,
    /// and a chunk's keys are computed together (`log_keys`: `ln` itself only where a
    /// quotient is within rounding of a bin edge).
    pub fn add_all(&mut self, values: impl IntoIterator<Item = f64>) {
        let mut values = values.into_iter();
        let mut chunk = [0.0; KEY_CHUNK];
        let mut scratch = KeyScratch::new();
        loop {
            let mut taken = 0;
            for (slot, x) in chunk.iter_mut().zip(values.by_ref()) {
                *slot = x;
                taken += 1;
            }
            self.add_chunk(&chunk[..taken], &mut scratch);
            if taken < KEY_CHUNK {
                return;
            }
        }
    }

    /// [`Self::add_all`] of a slice, without copying it chunk by chunk.
    pub fn add_slice(&mut self, values: &[f64]) {
        let mut scratch = KeyScratch::new();
        for chunk in values.chunks(KEY_CHUNK) {
            self.add_chunk(chunk, &mut scratch);
        }
    }

    /// At most [`KEY_CHUNK`] values: their keys together, then each store's counts, the
    /// keys' bounds taken along.
    fn add_chunk(&mut self, chunk: &[f64], scratch: &mut KeyScratch) {
        let KeyScratch {
            keys,
            decided,
            positive,
            negative,
        } = scratch;
        crate::log_keys::keys_of(chunk, self.ln_gamma, keys, decided);
        let (mut n_pos, mut n_neg) = (0, 0);
        let widen = |(lo, hi): (i64, i64), k: i64| (lo.min(k), hi.max(k));
        let (mut bounds_pos, mut bounds_neg) = ((i64::MAX, i64::MIN), (i64::MAX, i64::MIN));
        for ((&x, &key), &ok) in chunk.iter().zip(keys.iter()).zip(decided.iter()) {
            match self.bin(x, ok.then_some(key)) {
                Some((true, k)) => {
                    positive[n_pos] = k;
                    n_pos += 1;
                    bounds_pos = widen(bounds_pos, k);
                }
                Some((false, k)) => {
                    negative[n_neg] = k;
                    n_neg += 1;
                    bounds_neg = widen(bounds_neg, k);
                }
                None => {}
            }
        }
        self.positive.add_keys(&positive[..n_pos], bounds_pos);
        self.negative.add_keys(&negative[..n_neg], bounds_neg);
    }

    /// Values folded so far.
    pub fn count(&self) -> u64 {
        self.positive.total() + self.negative.total() + self.zero
    }

    /// Adds another sketch's counts (exact: integer counts add).
    ///
    /// # Errors
    /// [`BlhError::InvalidInput`] when the sketches differ in accuracy or minimum.
    pub fn merge<D: Count>(&mut self, other: &QuantileSketch<D>) -> Result<()>
    where
        C: From<D>,
    {
        if other.alpha != self.alpha || other.min_value != self.min_value {
            return Err(BlhError::InvalidInput {
                name: "sketch",
                reason: "sketches with different alpha or min_value cannot be merged".into(),
            });
        }
        self.positive.merge(&other.positive);
        self.negative.merge(&other.negative);
        self.zero += other.zero;
        self.non_finite += other.non_finite;
        Ok(())
    }

    /// The q-quantile (q in [0, 1]) of the finite values; NaN if there are none.
    pub fn quantile(&self, q: f64) -> Result<f64> {
        crate::error::check("q", q, |q| (0.0..=1.0).contains(&q), "in [0, 1]")?;
        let n = self.count();
        if n == 0 {
            return Ok(f64::NAN);
        }
        let rank = (q * (n - 1) as f64).floor() as u64;
        let mut seen = 0u64;
        // most negative first: negative keys from the largest magnitude down
        for (i, &c) in self.negative.counts.iter().enumerate().rev() {
            seen += c.into();
            if seen > rank {
                return Ok(-self.value(self.negative.offset + i as i64));
            }
        }
        seen += self.zero;
        if seen > rank {
            return Ok(0.0);
        }
        for (i, &c) in self.positive.counts.iter().enumerate() {
            seen += c.into();
            if seen > rank {
                return Ok(self.value(self.positive.offset + i as i64));
            }
        }
        Ok(f64::NAN)
    }
}

/// Which per-sample scalars the accumulator keeps (moments and a sketch each).
pub const SCALAR_NAMES: [&str; 5] = ["x_rms", "peak_x", "hysteretic_energy", "input_work", "eps"];

/// Options of an accumulated ensemble run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AccumulatorOptions {
    /// relative accuracy of the quantile sketches
    pub alpha: f64,
    /// magnitudes below it fall in the sketches' zero bin
    pub min_value: f64,
    /// keep a quantile sketch of x(t) at every output time (percentile bands)
    pub history_bands: bool,
}

impl Default for AccumulatorOptions {
    fn default() -> Self {
        Self {
            alpha: QuantileSketch::DEFAULT_ALPHA,
            min_value: QuantileSketch::DEFAULT_MIN_VALUE,
            history_bands: true,
        }
    }
}

/// A sample's histories x(t) \[m\] and r(t) \[N\] on the output grid.
pub type Histories<'a> = (&'a [f64], &'a [f64]);

/// Mergeable statistics of an ensemble (or of one block of it).
#[derive(Debug, Clone, PartialEq)]
pub struct EnsembleAccumulator {
    /// samples seen, and how many ended with each status code 0..=3
    pub n_samples: u64,
    /// samples ending with each status code 0..=3
    pub status_counts: [u64; 4],
    /// per output time: moments of x(t) and r(t) over the samples whose record exists
    pub x: Vec<Moments>,
    /// moments of r(t), per output time
    pub r: Vec<Moments>,
    /// per output time: quantile sketch of x(t) (empty unless `history_bands`)
    pub x_bands: Vec<QuantileSketch>,
    /// [`SCALAR_NAMES`], then the physical coefficients a_mn (row-major) when fitted
    pub scalar_names: Vec<String>,
    /// moments of each scalar of `scalar_names`
    pub scalars: Vec<Moments>,
    /// quantile sketch of each scalar of `scalar_names`
    pub scalar_sketches: Vec<QuantileSketch>,
}

impl EnsembleAccumulator {
    /// An empty accumulator for records of `n_times` output samples, with the scalars of
    /// `fit`'s coefficients when the samples are fitted.
    ///
    /// # Errors
    /// Invalid sketch options.
    pub fn new(
        n_times: usize,
        fit: Option<&FitOptions>,
        options: &AccumulatorOptions,
    ) -> Result<Self> {
        let sketch = QuantileSketch::new(options.alpha, options.min_value)?;
        let mut scalar_names: Vec<String> = SCALAR_NAMES.iter().map(|s| s.to_string()).collect();
        if let Some(f) = fit {
            for m in 0..=f.order_x {
                for k in 0..=f.order_v {
                    scalar_names.push(format!("a{m}{k}"));
                }
            }
        } else {
            scalar_names.retain(|s| s != "eps");
        }
        let ns = scalar_names.len();
        Ok(Self {
            n_samples: 0,
            status_counts: [0; 4],
            x: vec![Moments::default(); n_times],
            r: vec![Moments::default(); n_times],
            x_bands: if options.history_bands {
                vec![sketch.clone(); n_times]
            } else {
                Vec::new()
            },
            scalar_names,
            scalars: vec![Moments::default(); ns],
            scalar_sketches: vec![sketch; ns],
        })
    }

    /// The scalars of one sample in [`Self::scalar_names`] order (None: no record).
    pub fn sample_scalars(&self, s: &SampleSummary) -> Option<Vec<f64>> {
        let m = s.summary?;
        let mut out = vec![m.x_rms, m.peak_x, m.hysteretic_energy, m.input_work];
        if self.scalar_names.len() > 4 && self.scalar_names[4] == "eps" {
            match &s.fit {
                Some(f) => {
                    out.push(f.eps);
                    match f.surface.power_series() {
                        Ok(a) => out.extend(a),
                        Err(_) => {
                            out.extend(std::iter::repeat_n(f64::NAN, self.scalar_names.len() - 5))
                        }
                    }
                }
                None => out.extend(std::iter::repeat_n(f64::NAN, self.scalar_names.len() - 4)),
            }
        }
        Some(out)
    }

    /// Adds one sample; its histories x(t), r(t) (when it has a record) feed the
    /// per-time statistics. Returns the sample's scalars as added.
    pub fn add(&mut self, s: &SampleSummary, history: Option<Histories<'_>>) -> Option<Vec<f64>> {
        self.add_batch(&[(s, history)]).pop().flatten()
    }

    /// Adds samples in order, exactly as [`Self::add`] on each in turn; returns their
    /// scalars. The x(t) sketches take the batch one output time at a time, so each
    /// sketch's counts stay in cache while its values go in (their counts are integers,
    /// so the order of insertion leaves no trace).
    pub fn add_batch(
        &mut self,
        batch: &[(&SampleSummary, Option<Histories<'_>>)],
    ) -> Vec<Option<Vec<f64>>> {
        let (histories, forces): (Vec<&[f64]>, Vec<&[f64]>) = batch
            .iter()
            .filter_map(|(_, h)| h.filter(|h| self.on_grid(h)))
            .unzip();
        fold_histories(&mut self.x, &histories);
        fold_histories(&mut self.r, &forces);
        add_bands(&mut self.x_bands, &histories);
        batch.iter().map(|(s, _)| self.add_scalars(s)).collect()
    }

    /// Whether the histories enter the per-time statistics: only on the accumulator's grid.
    fn on_grid(&self, (x, r): &Histories<'_>) -> bool {
        x.len() == self.x.len() && r.len() == self.r.len()
    }

    /// The sample's count, status and scalars (everything but its histories).
    fn add_scalars(&mut self, s: &SampleSummary) -> Option<Vec<f64>> {
        self.n_samples += 1;
        self.status_counts[usize::from(s.status.code())] += 1;
        let values = self.sample_scalars(s)?;
        for ((m, sk), &v) in self
            .scalars
            .iter_mut()
            .zip(self.scalar_sketches.iter_mut())
            .zip(&values)
        {
            if v.is_finite() {
                m.add(v);
            }
            sk.add(v);
        }
        Some(values)
    }

    /// `self` becomes the statistics of both (`self`'s samples first).
    pub fn merge(&mut self, other: &EnsembleAccumulator) -> Result<()> {
        if other.x.len() != self.x.len()
            || other.scalar_names != self.scalar_names
            || other.x_bands.len() != self.x_bands.len()
        {
            return Err(incompatible());
        }
        self.n_samples += other.n_samples;
        for (a, b) in self.status_counts.iter_mut().zip(other.status_counts) {
            *a += b;
        }
        for (a, b) in self
            .x
            .iter_mut()
            .zip(&other.x)
            .chain(self.r.iter_mut().zip(&other.r))
            .chain(self.scalars.iter_mut().zip(&other.scalars))
        {
            a.merge(b);
        }
        merge_sketches(
            (&mut self.x_bands, &mut self.scalar_sketches),
            (&other.x_bands, &other.scalar_sketches),
        )
    }
}

/// The x(t) histories into the per-time sketches, one output time at a time.
fn add_bands<C: Count>(sketches: &mut [QuantileSketch<C>], histories: &[&[f64]]) {
    let mut column = Vec::with_capacity(histories.len());
    for (i, sk) in sketches.iter_mut().enumerate() {
        column.clear();
        column.extend(histories.iter().map(|x| x[i]));
        sk.add_slice(&column);
    }
}

/// Folds each history in turn into the per-time moments, exactly as [`Moments::add`] on
/// every (time, value) pair, sample by sample.
fn fold_histories(moments: &mut [Moments], histories: &[&[f64]]) {
    if histories.is_empty() {
        return;
    }
    match MomentColumns::take(moments) {
        Some(mut columns) => {
            histories.iter().for_each(|h| columns.fold(h));
            columns.put(moments);
        }
        None => {
            for history in histories {
                for (m, &x) in moments.iter_mut().zip(history.iter()) {
                    m.add(x);
                }
            }
        }
    }
}

/// Per-time moments taken apart into one array per field, so that a history updates
/// every time in vector arithmetic (as `[Moments]` the compiler gathered them two at a
/// time); for times that have all seen the same count, as an accumulator's always have.
struct MomentColumns {
    count: u64,
    /// mean, m2, min and max of each time
    fields: [Vec<f64>; 4],
}

impl MomentColumns {
    /// The moments of `n_times` times that have seen no value.
    fn empty(n_times: usize) -> Self {
        let m = Moments::default();
        Self {
            count: 0,
            fields: [m.mean, m.m2, m.min, m.max].map(|v| vec![v; n_times]),
        }
    }

    /// None when the times' counts differ.
    fn take(moments: &[Moments]) -> Option<Self> {
        let count = moments.first().map_or(0, |m| m.count);
        if moments.iter().any(|m| m.count != count) {
            return None;
        }
        let field = |f: fn(&Moments) -> f64| moments.iter().map(f).collect::<Vec<f64>>();
        Some(Self {
            count,
            fields: [
                field(|m| m.mean),
                field(|m| m.m2),
                field(|m| m.min),
                field(|m| m.max),
            ],
        })
    }

    /// `moments` (those it was taken from) become the columns' moments.
    fn put(&self, moments: &mut [Moments]) {
        let [mean, m2, min, max] = &self.fields;
        for (i, m) in moments.iter_mut().enumerate() {
            *m = Moments {
                count: self.count,
                mean: mean[i],
                m2: m2[i],
                min: min[i],
                max: max[i],
            };
        }
    }

    /// One history (a value per time) folded in: [`Moments::add`] at every time, compiled
    /// for AVX2 where the processor has it (no FMA: both builds round alike).
    fn fold(&mut self, history: &[f64]) {
        #[inline(always)]
        fn fold_lanes(fields: &mut [Vec<f64>; 4], history: &[f64], count: f64) {
            let [mean, m2, min, max] = fields;
            let n = mean.len();
            let (m2, min, max) = (&mut m2[..n], &mut min[..n], &mut max[..n]);
            for ((((x, mean), m2), min), max) in history[..n]
                .iter()
                .zip(mean.iter_mut())
                .zip(m2.iter_mut())
                .zip(min.iter_mut())
                .zip(max.iter_mut())
            {
                let delta = x - *mean;
                *mean += delta / count;
                *m2 += delta * (x - *mean);
                *min = min.min(*x);
                *max = max.max(*x);
            }
        }
        self.count += 1;
        let count = self.count as f64;
        #[cfg(target_arch = "x86_64")]
        {
            #[target_feature(enable = "avx2")]
            fn fold_avx2(fields: &mut [Vec<f64>; 4], history: &[f64], count: f64) {
                fold_lanes(fields, history, count)
            }
            if crate::simd::has_avx2() {
                // SAFETY: the processor supports AVX2 (checked just above).
                return unsafe { fold_avx2(&mut self.fields, history, count) };
            }
        }
        fold_lanes(&mut self.fields, history, count)
    }
}

fn incompatible() -> BlhError {
    BlhError::InvalidInput {
        name: "accumulator",
        reason: "accumulators of different ensembles (grid, fit or options) cannot be merged"
            .into(),
    }
}

/// Adds the x(t) and scalar sketches `from` to `into` (integer counts: exact, in any order).
fn merge_sketches<C: Count>(
    into: (&mut [QuantileSketch], &mut [QuantileSketch]),
    from: (&[QuantileSketch<C>], &[QuantileSketch]),
) -> Result<()>
where
    u64: From<C>,
{
    if into.0.len() != from.0.len() || into.1.len() != from.1.len() {
        return Err(incompatible());
    }
    for (a, b) in into.0.iter_mut().zip(from.0) {
        a.merge(b)?;
    }
    for (a, b) in into.1.iter_mut().zip(from.1) {
        a.merge::<u64>(b)?;
    }
    Ok(())
}

/// Merges block accumulators in a fixed pairwise tree over block indices: blocks may be
/// offered in any order; they are reduced in index order, like a binary counter (two
/// subtrees of equal size merge as soon as both exist), and [`finish`](Self::finish)
/// folds what remains from the right. The tree depends only on the number of blocks.
///
/// Only the moments need the tree (their sums round); the quantile sketches add integer
/// counts, exact in any order, so they are taken out of each block as it arrives and
/// merged at once into one set. The waiting subtrees then hold no sketches: the sketches
/// of x(t) are most of an accumulator's memory.
#[derive(Debug, Default)]
pub struct TreeReducer {
    stack: Vec<(u32, EnsembleAccumulator)>,
    pending: std::collections::BTreeMap<usize, EnsembleAccumulator>,
    next: usize,
    /// the merged x(t) and scalar sketches of every block offered so far
    sketches: Option<(Vec<QuantileSketch>, Vec<QuantileSketch>)>,
}

impl TreeReducer {
    /// An empty reducer.
    pub fn new() -> Self {
        Self::default()
    }

    /// Offers block `index` (0-based, each index once).
    pub fn push(&mut self, index: usize, mut block: EnsembleAccumulator) -> Result<()> {
        if index < self.next || self.pending.contains_key(&index) {
            return Err(BlhError::InvalidInput {
                name: "index",
                reason: format!("block {index} was offered twice"),
            });
        }
        let bands = std::mem::take(&mut block.x_bands);
        let scalars = std::mem::take(&mut block.scalar_sketches);
        match self.sketches.as_mut() {
            None => self.sketches = Some((bands, scalars)),
            Some((all_bands, all_scalars)) => {
                merge_sketches((all_bands, all_scalars), (&bands, &scalars))?
            }
        }
        self.pending.insert(index, block);
        while let Some(block) = self.pending.remove(&self.next) {
            self.next += 1;
            let (mut level, mut acc) = (0u32, block);
            while self.stack.last().is_some_and(|(l, _)| *l == level) {
                let (_, mut left) = self.stack.pop().expect("checked");
                left.merge(&acc)?;
                acc = left;
                level += 1;
            }
            self.stack.push((level, acc));
        }
        Ok(())
    }

    /// Blocks waiting for an earlier one.
    pub fn n_pending(&self) -> usize {
        self.pending.len()
    }

    /// The merged statistics; every block 0..n must have been offered.
    pub fn finish(mut self) -> Result<Option<EnsembleAccumulator>> {
        if let Some((&first, _)) = self.pending.iter().next() {
            return Err(BlhError::InvalidInput {
                name: "blocks",
                reason: format!("block {} is missing (block {first} was offered)", self.next),
            });
        }
        let Some((_, mut acc)) = self.stack.pop() else {
            return Ok(None);
        };
        while let Some((_, mut left)) = self.stack.pop() {
            left.merge(&acc)?;
            acc = left;
        }
        (acc.x_bands, acc.scalar_sketches) = self.sketches.take().expect("a block was offered");
        Ok(Some(acc))
    }
}

/// Per-sample output of a block, for writing to disk: parameters, status and the
/// accumulator's scalars (row-major n x n_scalars, NaN where there is no value).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BlockSamples {
    /// each sample's parameters (m, x_y, k1, k2, c1, c2)
    pub params: Vec<[f64; 6]>,
    /// each sample's status code
    pub status: Vec<u8>,
    /// the accumulator's scalars, row-major n x n_scalars
    pub scalars: Vec<f64>,
}

/// Samples per sub-block: a block is accumulated as fixed sub-blocks of this many samples
/// (each in index order, in parallel), merged by a [`TreeReducer`] in index order.
pub const SUB_BLOCK: usize = 512;

/// Accumulates samples `range` of `ensemble` as one block on `n_threads` threads (0: all
/// cores). The block is cut into fixed sub-blocks of [`SUB_BLOCK`] samples that run and
/// accumulate in parallel and merge in a fixed tree, so the result depends on the block
/// alone, never on the threads. Memory: one sub-block's accumulator per thread, the
/// merged sketches, and the moments waiting in the tree.
pub fn accumulate_block(
    ensemble: &Ensemble<'_>,
    range: Range<usize>,
    fit: Option<&FitOptions>,
    options: &AccumulatorOptions,
    n_threads: usize,
    cancel: Option<&AtomicBool>,
    keep_samples: bool,
) -> Result<(EnsembleAccumulator, Option<BlockSamples>)> {
    ensemble.check_range(&range)?;
    // a thread's x(t) sketches count at most the block's length per key
    let run = if u32::try_from(range.len()).is_ok() {
        accumulate_block_counting::<u32>
    } else {
        accumulate_block_counting::<u64>
    };
    run(
        ensemble,
        range,
        fit,
        options,
        n_threads,
        cancel,
        keep_samples,
    )
}

/// [`accumulate_block`] with each thread's x(t) sketches counting in `C`.
fn accumulate_block_counting<C: Count>(
    ensemble: &Ensemble<'_>,
    range: Range<usize>,
    fit: Option<&FitOptions>,
    options: &AccumulatorOptions,
    n_threads: usize,
    cancel: Option<&AtomicBool>,
    keep_samples: bool,
) -> Result<(EnsembleAccumulator, Option<BlockSamples>)>
where
    u64: From<C>,
{
    use rayon::prelude::*;
    let n_times = ensemble.grid().n_times();
    let empty = EnsembleAccumulator::new(n_times, fit, options)?;
    let subs: Vec<Range<usize>> = range
        .clone()
        .step_by(SUB_BLOCK)
        .map(|a| a..(a + SUB_BLOCK).min(range.end))
        .collect();
    // each thread takes the next sub-block as it frees up and hands its accumulator to the
    // reducer, which merges the moments in the fixed tree, whatever the order of arrival.
    // The x(t) sketches count into one set per thread, taken from a pool for each
    // sub-block and merged at the end: they add integer counts, exact in any grouping, and
    // a set spans thousands of keys per store (|x| from min_value up), so a fresh set per
    // sub-block spent its time zeroing and merging stores. Within the block a set needs
    // no more than u32 counts: half the memory its increments walk
    let reducer = std::sync::Mutex::new(TreeReducer::new());
    let band_sets: std::sync::Mutex<Vec<Vec<QuantileSketch<C>>>> =
        std::sync::Mutex::new(Vec::new());
    let fresh_set =
        || -> Vec<QuantileSketch<C>> { empty.x_bands.iter().map(|s| s.counting_in()).collect() };
    let poisoned = || BlhError::Internal("the block reducer was poisoned".into());
    let samples = crate::parallel::with_threads(n_threads, || {
        subs.par_iter()
            .enumerate()
            .map(|(i, sub)| {
                let pooled = band_sets.lock().map_err(|_| poisoned())?.pop();
                let mut bands = pooled.unwrap_or_else(fresh_set);
                let (acc, samples) = accumulate_sub_block(
                    ensemble,
                    sub.clone(),
                    fit,
                    &empty,
                    &mut bands,
                    cancel,
                    keep_samples,
                )?;
                band_sets.lock().map_err(|_| poisoned())?.push(bands);
                reducer.lock().map_err(|_| poisoned())?.push(i, acc)?;
                Ok(samples)
            })
            .collect::<Result<Vec<Option<BlockSamples>>>>()
    })??;
    let out = keep_samples.then(|| {
        let mut out = BlockSamples::default();
        for s in samples.into_iter().flatten() {
            out.params.extend(s.params);
            out.status.extend(s.status);
            out.scalars.extend(s.scalars);
        }
        out
    });
    let reducer = reducer.into_inner().map_err(|_| poisoned())?;
    let mut acc = reducer.finish()?.unwrap_or(empty);
    for set in band_sets.into_inner().map_err(|_| poisoned())? {
        merge_sketches((&mut acc.x_bands, &mut []), (&set, &[]))?;
    }
    Ok((acc, out))
}

/// Samples whose histories enter the x(t) sketches together (see
/// [`EnsembleAccumulator::add_batch`]): a whole sub-block, so that each sketch's counts are
/// fetched once per sub-block (a sketch's stores span thousands of keys, and the values of
/// one output time across samples land in a few of their cache lines). Their x(t) take
/// about 2 MB per thread; 64 at a time took 2 % to 4 % longer.
const HISTORY_BATCH: usize = SUB_BLOCK;

/// One sub-block, sample by sample in index order on the calling thread; its x(t)
/// sketches count into `bands` (the accumulator returned has empty ones).
fn accumulate_sub_block<C: Count>(
    ensemble: &Ensemble<'_>,
    range: Range<usize>,
    fit: Option<&FitOptions>,
    empty: &EnsembleAccumulator,
    bands: &mut [QuantileSketch<C>],
    cancel: Option<&AtomicBool>,
    keep_samples: bool,
) -> Result<(EnsembleAccumulator, Option<BlockSamples>)> {
    use std::panic::{AssertUnwindSafe, catch_unwind};
    let mut acc = empty.clone();
    let mut out = keep_samples.then(BlockSamples::default);
    // each group's histories enter the moments as soon as it is simulated (its records
    // are still in cache), and only x(t) waits for the batch of the sketches
    let mut x_moments = MomentColumns::empty(acc.x.len());
    let mut r_moments = MomentColumns::empty(acc.r.len());
    let mut pending: Vec<(SampleSummary, Option<Vec<f64>>)> =
        Vec::with_capacity(HISTORY_BATCH + crate::LANES);
    let mut groups = crate::ensemble::lane_groups(range).peekable();
    while let Some(group) = groups.next() {
        if cancel.is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed)) {
            return Err(BlhError::Cancelled);
        }
        let summaries: Vec<_> = catch_unwind(AssertUnwindSafe(|| {
            ensemble
                .run_samples(group)
                .into_iter()
                .map(|run| summarize_sample(run, fit, true))
                .collect()
        }))
        .map_err(|p| BlhError::Internal(crate::parallel::panic_message(&*p)))?;
        for mut s in summaries {
            let record = s.record.take().filter(|rec| acc.on_grid(&(&rec.x, &rec.r)));
            if let Some(rec) = &record {
                x_moments.fold(&rec.x);
                r_moments.fold(&rec.r);
            }
            pending.push((s, record.map(|rec| rec.x)));
        }
        if pending.len() < HISTORY_BATCH && groups.peek().is_some() {
            continue;
        }
        let histories: Vec<&[f64]> = pending.iter().filter_map(|(_, x)| x.as_deref()).collect();
        add_bands(bands, &histories);
        for (s, _) in &pending {
            let scalars = acc.add_scalars(s);
            if let Some(out) = out.as_mut() {
                out.params.push(s.params.to_array());
                out.status.push(s.status.code());
                match scalars {
                    Some(v) => out.scalars.extend(v),
                    None => out
                        .scalars
                        .extend(std::iter::repeat_n(f64::NAN, acc.scalar_names.len())),
                }
            }
        }
        pending.clear();
    }
    x_moments.put(&mut acc.x);
    r_moments.put(&mut acc.r);
    Ok((acc, out))
}

/// Accumulates samples `range` in fixed blocks of `block_size` (block k covers
/// `[range.start + k B, ...)`) merged by [`TreeReducer`].
pub fn accumulate(
    ensemble: &Ensemble<'_>,
    range: Range<usize>,
    block_size: usize,
    fit: Option<&FitOptions>,
    options: &AccumulatorOptions,
    n_threads: usize,
    cancel: Option<&AtomicBool>,
) -> Result<EnsembleAccumulator> {
    if block_size == 0 {
        return Err(BlhError::InvalidParameter {
            name: "block_size",
            value: 0.0,
            allowed: "an integer >= 1",
        });
    }
    let mut reducer = TreeReducer::new();
    for (k, a) in range.clone().step_by(block_size).enumerate() {
        let b = (a + block_size).min(range.end);
        let (acc, _) = accumulate_block(ensemble, a..b, fit, options, n_threads, cancel, false)?;
        reducer.push(k, acc)?;
    }
    match reducer.finish()? {
        Some(acc) => Ok(acc),
        None => EnsembleAccumulator::new(ensemble.grid().n_times(), fit, options),
    }
}

// ---- serialization (a small little-endian format, so accumulators travel between
// processes and machines as bytes; f64 bits are kept exactly)

const MAGIC: &[u8; 8] = b"BLHACC01";

struct Writer(Vec<u8>);

impl Writer {
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    fn moments(&mut self, m: &Moments) {
        self.u64(m.count);
        for v in [m.mean, m.m2, m.min, m.max] {
            self.f64(v);
        }
    }
    /// A run of counts (a store spans thousands): one bounds check, then a plain copy loop.
    fn counts(&mut self, counts: &[u64]) {
        let start = self.0.len();
        self.0.resize(start + 8 * counts.len(), 0);
        for (out, c) in self.0[start..].chunks_exact_mut(8).zip(counts) {
            out.copy_from_slice(&c.to_le_bytes());
        }
    }
    fn sketch(&mut self, s: &QuantileSketch) {
        self.f64(s.alpha);
        self.f64(s.min_value);
        self.u64(s.zero);
        self.u64(s.non_finite);
        for store in [&s.positive, &s.negative] {
            self.u64(store.offset as u64);
            self.u64(store.counts.len() as u64);
            self.counts(&store.counts);
        }
    }
}

struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn u64(&mut self) -> Result<u64> {
        if self.0.len() < 8 {
            return Err(corrupt());
        }
        let (head, rest) = self.0.split_at(8);
        self.0 = rest;
        Ok(u64::from_le_bytes(head.try_into().expect("8 bytes")))
    }
    fn f64(&mut self) -> Result<f64> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn len(&mut self, max: usize) -> Result<usize> {
        let n = self.u64()? as usize;
        if n > max { Err(corrupt()) } else { Ok(n) }
    }
    fn moments(&mut self) -> Result<Moments> {
        Ok(Moments {
            count: self.u64()?,
            mean: self.f64()?,
            m2: self.f64()?,
            min: self.f64()?,
            max: self.f64()?,
        })
    }
    fn sketch(&mut self) -> Result<QuantileSketch> {
        let (alpha, min_value) = (self.f64()?, self.f64()?);
        let mut s = QuantileSketch::new(alpha, min_value).map_err(|_| corrupt())?;
        s.zero = self.u64()?;
        s.non_finite = self.u64()?;
        for i in 0..2 {
            let offset = self.u64()? as i64;
            let n = self.len(self.0.len() / 8)?;
            let (bytes, rest) = self.0.split_at(8 * n);
            self.0 = rest;
            let counts: Vec<u64> = bytes
                .chunks_exact(8)
                .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")))
                .collect();
            let store = DenseStore { offset, counts };
            if i == 0 {
                s.positive = store
            } else {
                s.negative = store
            }
        }
        Ok(s)
    }
}

fn corrupt() -> BlhError {
    BlhError::InvalidInput {
        name: "accumulator",
        reason: "the bytes are not a blh accumulator (truncated or corrupt)".into(),
    }
}

impl EnsembleAccumulator {
    /// The accumulator as bytes (versioned, little-endian), to send between processes.
    pub fn to_bytes(&self) -> Vec<u8> {
        // sized once: the bands make it megabytes, and growing by doubling would hold
        // up to twice that while copying
        let sketch_len =
            |s: &QuantileSketch| 8 * (8 + s.positive.counts.len() + s.negative.counts.len());
        let len = MAGIC.len()
            + 8 * 8 // n_samples, 4 status counts and three lengths
            + 40 * (self.x.len() + self.r.len())
            + self.x_bands.iter().map(sketch_len).sum::<usize>()
            + self
                .scalar_names
                .iter()
                .zip(&self.scalar_sketches)
                .map(|(name, s)| 8 + name.len() + 40 + sketch_len(s))
                .sum::<usize>();
        let mut w = Writer(Vec::with_capacity(len));
        w.0.extend_from_slice(MAGIC);
        w.u64(self.n_samples);
        for c in self.status_counts {
            w.u64(c);
        }
        w.u64(self.x.len() as u64);
        for m in self.x.iter().chain(&self.r) {
            w.moments(m);
        }
        w.u64(self.x_bands.len() as u64);
        for s in &self.x_bands {
            w.sketch(s);
        }
        w.u64(self.scalar_names.len() as u64);
        for (name, (m, s)) in self
            .scalar_names
            .iter()
            .zip(self.scalars.iter().zip(&self.scalar_sketches))
        {
            w.u64(name.len() as u64);
            w.0.extend_from_slice(name.as_bytes());
            w.moments(m);
            w.sketch(s);
        }
        debug_assert_eq!(w.0.len(), len, "the size computed up front");
        w.0
    }

    /// The accumulator [`Self::to_bytes`] wrote.
    ///
    /// # Errors
    /// [`BlhError::InvalidInput`] for bytes of another version or truncated.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self> {
        if bytes.len() < 8 || &bytes[..8] != MAGIC {
            return Err(corrupt());
        }
        let mut r = Reader(&bytes[8..]);
        let n_samples = r.u64()?;
        let mut status_counts = [0u64; 4];
        for c in &mut status_counts {
            *c = r.u64()?;
        }
        let nt = r.len(bytes.len() / 40)?;
        let x = (0..nt).map(|_| r.moments()).collect::<Result<Vec<_>>>()?;
        let rr = (0..nt).map(|_| r.moments()).collect::<Result<Vec<_>>>()?;
        let nb = r.len(bytes.len() / 48)?;
        let x_bands = (0..nb).map(|_| r.sketch()).collect::<Result<Vec<_>>>()?;
        let ns = r.len(bytes.len() / 48)?;
        let (mut scalar_names, mut scalars, mut scalar_sketches) =
            (Vec::new(), Vec::new(), Vec::new());
        for _ in 0..ns {
            let len = r.len(r.0.len())?;
            let (name, rest) = r.0.split_at(len);
            r.0 = rest;
            scalar_names.push(String::from_utf8(name.to_vec()).map_err(|_| corrupt())?);
            scalars.push(r.moments()?);
            scalar_sketches.push(r.sketch()?);
        }
        if !r.0.is_empty() {
            return Err(corrupt());
        }
        Ok(Self {
            n_samples,
            status_counts,
            x,
            r: rr,
            x_bands,
            scalar_names,
            scalars,
            scalar_sketches,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ensemble::{ParameterSource, paper_case};
    use crate::*;

    /// A thread's x(t) sketches count in u32 within a block (u64 past u32's range): the
    /// same accumulator either way, and the same sketches as the samples added one by one.
    #[test]
    fn thread_sketches_count_alike_in_u32_and_u64() {
        let load = SweptSine::paper(SweepPhase::Paper);
        let base = BlhParams::default();
        let source = ParameterSource::Random {
            base,
            random: paper_case(4, &base, TruncationMethod::InverseCdf).unwrap(),
            seed: 3,
        };
        let grid = TimeGrid::new(2.0, 0.01).unwrap();
        let ens = Ensemble::new(source, &load, grid, IntegratorOptions::default()).unwrap();
        let options = AccumulatorOptions::default();
        let range = 0..SUB_BLOCK + 100;
        let block = |wide: bool| {
            let run = if wide {
                accumulate_block_counting::<u64>
            } else {
                accumulate_block_counting::<u32>
            };
            run(&ens, range.clone(), None, &options, 2, None, false)
                .unwrap()
                .0
        };
        let (narrow, wide) = (block(false), block(true));
        assert_eq!(narrow.to_bytes(), wide.to_bytes());
        let mut lone = EnsembleAccumulator::new(grid.n_times(), None, &options).unwrap();
        let samples = ens
            .run(range.clone(), 1, None, |s| summarize_sample(s, None, true))
            .unwrap();
        for s in &samples {
            lone.add(s, s.record.as_ref().map(|r| (&r.x[..], &r.r[..])));
        }
        assert_eq!(lone.x_bands, narrow.x_bands);
        assert_eq!(lone.scalar_sketches, narrow.scalar_sketches);
        assert!(
            narrow
                .x_bands
                .iter()
                .all(|s| s.count() == range.len() as u64)
        );
    }
}
