//! Test-only crate: the parity of `mac_rl`'s fused trainer with candle lives in
//! `tests/trainer_parity.rs`.
//!
//! Why a crate of its own: the parity test needs `mac-rl`'s `candle` feature. As a test of
//! `mac-rl` it had to run as `cargo test -p mac-rl --features candle`, a second build with another
//! feature set that recompiled every dev-dependency and test binary. As a workspace member its
//! feature is unified into `cargo test --workspace`, which builds candle once beside the rest.
//! Users of `mac-rl` are not affected: its default build holds no candle.
//!
//! Limitations: nothing here is public API; the crate is `publish = false`.
