//! Planning benchmarks (placeholder until the learning core lands).
fn main() {}
