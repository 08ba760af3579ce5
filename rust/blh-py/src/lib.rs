//! `blh_rs._core`: thin pyo3 bindings of the `blh` crate, split by domain. Inputs are
//! read at the typed boundary (`boundary`), heavy work runs detached in chunks so Ctrl-C
//! is seen (`detach`), results are gathered into columns (`columns`), and Rust errors
//! become `blh_rs.exceptions` in one place (`errors`). This file only registers.

mod accumulate;
mod boundary;
mod chain;
mod columns;
mod detach;
mod ensemble;
mod errors;
mod fit;
mod laws;
mod predict;
mod simulate;
mod statistics;

use blh::Named;
use pyo3::prelude::*;

/// Forget the cached thread pools in a forked child (their threads were not copied).
#[pyfunction]
fn _after_fork_in_child() {
    blh::parallel::after_fork_in_child();
}

/// The canonical names of a named enum, in table order.
fn names<T: Named>() -> Vec<&'static str> {
    T::canonical_names()
}

/// Native core of blh_rs (see the `blh` Rust crate).
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("RNG_ALGORITHM", blh::sampling::RNG_ALGORITHM)?;
    m.add("GIT_COMMIT", env!("BLH_GIT_COMMIT"))?;
    m.add("MAX_ORDER", blh::fit::MAX_ORDER)?;
    m.add("MAX_MODE_STEP", blh::chain::MAX_MODE_STEP)?;
    m.add("K0", blh::K0)?;
    m.add(
        "MEMORY_LIMIT_BYTES",
        blh::ensemble::MEMORY_LIMIT_BYTES as u64,
    )?;
    m.add("SUMMARY_NAMES", columns::SUMMARY_NAMES.to_vec())?;
    m.add("STATUS_NAMES", blh::ensemble::status::NAMES.to_vec())?;
    m.add("PARAMETER_NAMES", names::<blh::Parameter>())?;
    m.add(
        "PARAMETER_ALIASES",
        <blh::Parameter as Named>::NAMES
            .iter()
            .filter(|(n, p)| *n != p.name())
            .map(|(n, p)| (*n, p.name()))
            .collect::<Vec<_>>(),
    )?;
    m.add(
        "PAPER_CASES",
        blh::ensemble::PAPER_CASES
            .iter()
            .map(|(k, ps)| (*k, ps.iter().map(|p| p.name()).collect::<Vec<_>>()))
            .collect::<Vec<_>>(),
    )?;
    m.add("PAPER_CV", blh::ensemble::PAPER_CV)?;
    m.add("PAPER_LOWER_FRACTION", blh::ensemble::PAPER_LOWER_FRACTION)?;
    m.add("MODEL_CLASSES", names::<blh::model_class::ModelClass>())?;
    m.add("BASES", names::<blh::Basis>())?;
    m.add("FORMS", names::<blh::Form>())?;
    m.add("RANK_POLICIES", names::<blh::RankPolicy>())?;
    m.add("SWEEP_PHASES", names::<blh::SweepPhase>())?;
    m.add("TRUNCATION_METHODS", names::<blh::TruncationMethod>())?;
    m.add_function(wrap_pyfunction!(simulate::validate_params, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::validate_load, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::distribution_moments, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::evaluate_load, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(fit::fit_surface, m)?)?;
    m.add_function(wrap_pyfunction!(fit::fit_batch, m)?)?;
    m.add_function(wrap_pyfunction!(fit::surface_form, m)?)?;
    m.add_function(wrap_pyfunction!(fit::evaluate_surface, m)?)?;
    m.add_function(wrap_pyfunction!(ensemble::sample_parameters, m)?)?;
    m.add_function(wrap_pyfunction!(ensemble::run_ensemble, m)?)?;
    m.add_function(wrap_pyfunction!(accumulate::accumulate_block, m)?)?;
    m.add_function(wrap_pyfunction!(accumulate::accumulator_result, m)?)?;
    m.add_class::<accumulate::BlockReducer>()?;
    m.add_class::<accumulate::HistoryMoments>()?;
    m.add_function(wrap_pyfunction!(statistics::column_percentiles, m)?)?;
    m.add_function(wrap_pyfunction!(statistics::gaussian_kde, m)?)?;
    m.add_function(wrap_pyfunction!(statistics::truncated_normal_quantiles, m)?)?;
    m.add_function(wrap_pyfunction!(predict::simulate_surfaces, m)?)?;
    m.add_function(wrap_pyfunction!(chain::simulate_chain, m)?)?;
    m.add_function(wrap_pyfunction!(chain::run_chain_ensemble, m)?)?;
    m.add_function(wrap_pyfunction!(predict::simulate_laws, m)?)?;
    m.add_function(wrap_pyfunction!(laws::fit_law, m)?)?;
    m.add_function(wrap_pyfunction!(laws::fit_law_batch, m)?)?;
    m.add_function(wrap_pyfunction!(laws::threshold_grid, m)?)?;
    m.add_function(wrap_pyfunction!(laws::parameter_names, m)?)?;
    m.add_function(wrap_pyfunction!(laws::select_n_stops, m)?)?;
    m.add_function(wrap_pyfunction!(laws::select_stop_ridge, m)?)?;
    m.add_function(wrap_pyfunction!(laws::element_force, m)?)?;
    m.add_function(wrap_pyfunction!(laws::bouc_wen_equivalent, m)?)?;
    m.add_function(wrap_pyfunction!(_after_fork_in_child, m)?)?;
    Ok(())
}
