//! shearguard: windshear (micro-downburst) escape for a Boeing 737-800 on final approach.
//!
//! # Layout
//! One-way layers, bottom first (the full map, with what each may import and how data flows for
//! a campaign, a training run and the daemon, is `ARCHITECTURE.md`, checked by
//! `tests/integration/layers.rs`):
//! foundation ([`units`], [`frames`], [`fsutil`], [`host`], [`plot`], [`optimize`]) → [`wind`] →
//! [`sim`] → [`contract`] (what a controller sees and returns, the warning) → [`scenario`] →
//! [`link`] → [`sensor`] (what the daemon sees) → [`episode`] → [`format`] (the policy file,
//! the SOP file) → [`onnx_runtime`] → [`control`] → [`env`] → [`learn`], [`training`] →
//! [`eval`] → [`distill`] → [`daemon`], [`vehicle`] → [`demo`] → [`bench`], [`bench_daemon`],
//! [`bench_routing`] →
//! the CLI (the binary).
//!
//! Everything in this crate is SI inside (m, s, kg, N, rad); other units exist only at the edges
//! and are suffixed.

pub mod approach;
pub mod bench;
pub mod bench_daemon;
pub mod bench_routing;
pub mod contract;
pub mod control;
pub mod daemon;
pub mod demo;
pub mod distill;
pub mod env;
pub mod episode;
pub mod eval;
pub mod format;
pub mod frames;
pub mod fsutil;
pub mod host;
pub mod learn;
pub mod link;
pub mod onnx_runtime;
pub mod optimize;
pub mod plot;
pub mod scenario;
pub mod sensor;
pub mod sim;
pub mod training;
pub mod units;
pub mod vehicle;
pub mod wind;
