//! shearguard: windshear (micro-downburst) escape for a Boeing 737-800 on final approach.
//!
//! This umbrella crate is the library's one public face: it re-exports the workspace's crates
//! under their module names (`shearguard::sim`, `shearguard::daemon`, ...) and adds the
//! one-process [`demo`] and the [`bench`] workloads; the binary (`src/main.rs`, `src/cli/`) is
//! the command line.
//!
//! # Layout
//! One-way layers, bottom first (the full map, with what each may import and how data flows for
//! a campaign, a training run and the daemon, is `ARCHITECTURE.md`, checked by
//! `tests/integration/layers.rs`), in five crates:
//! - `shearguard-core` (pure): [`units`], [`frames`], [`fsutil`], [`host`], [`stats`] → [`wind`] → [`sim`]
//!   → [`approach`] → [`contract`] → [`scenario`];
//! - `shearguard-link`: [`link`] (MAVLink, async transports);
//! - `shearguard-guidance`: [`sensor`] → [`episode`] → [`format`] → [`onnx_runtime`] →
//!   [`control`] (and [`optimize`] for the optimal bound);
//! - `shearguard-learning`: [`env`] → [`learn`], [`training`] → [`eval`] → [`distill`]
//!   ([`plot`] for figures);
//! - `shearguard-endpoints`: [`daemon`], [`vehicle`];
//!
//! then [`demo`] → [`bench`] → the CLI (the binary).
//!
//! Everything is SI inside (m, s, kg, N, rad); other units exist only at the edges and are
//! suffixed.

pub use shearguard_core::{
    approach, contract, frames, fsutil, host, scenario, sim, stats, units, wind,
};
pub use shearguard_endpoints::{daemon, vehicle};
pub use shearguard_guidance::{control, episode, format, onnx_runtime, optimize, sensor};
pub use shearguard_learning::{distill, env, eval, learn, plot, training};
pub use shearguard_link as link;

pub mod bench;
pub mod demo;
