//! shearguard-core: the pure numeric core of shearguard (no tokio, no sockets).
//!
//! Foundation ([`units`], [`frames`], [`fsutil`], [`host`]) → [`wind`] → [`sim`] →
//! [`approach`] → [`contract`] (what a controller sees and returns, the warning) → [`scenario`].
//! Everything is SI inside (m, s, kg, N, rad) with the unit and frame in the names. The layer
//! map of the whole workspace is `ARCHITECTURE.md`.

pub mod approach;
pub mod contract;
pub mod frames;
pub mod fsutil;
pub mod host;
pub mod scenario;
pub mod sim;
pub mod stats;
pub mod units;
pub mod wind;
