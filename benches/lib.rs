//! Criterion benchmarks of the blh core live in `core.rs` (`cargo bench` at the root).
