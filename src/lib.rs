//! Whole-stack tests and benchmarks of dome-sim live in `tests/` and `benches/`.
