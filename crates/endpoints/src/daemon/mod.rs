//! The advisory daemon's pure core (no tokio, no I/O): the validated configuration
//! ([`config`]), the advisory text and its STATUSTEXT / NAMED_VALUE_FLOAT encoding
//! ([`advisory`]), direct commands ([`direct`]), the command protocol of our own component
//! ([`command_protocol`]: COMMAND_ACK), the autopilot's RC conventions ([`conventions`]), the freshness of telemetry ([`staleness`]) and
//! the per-tick decision ([`guidance`]: telemetry → observation → detector → controller →
//! advisories and, in command mode, a command). The service loop ([`service`]: tokio, the
//! only async part here) and the systemd notifications ([`notify`]) drive it over the links of
//! [`shearguard_link::transport`].

pub mod advisory;
pub mod cli;
pub mod command_protocol;
pub mod config;
pub mod conventions;
pub mod direct;
pub mod gate;
pub mod guidance;
pub mod handback;
pub mod log;
pub mod notify;
pub mod params;
pub mod pipeline;
pub mod reload;
pub mod replay;
pub mod sequence;
pub mod service;
pub mod staleness;
pub mod streams;

pub use config::{Config, ConfigError, Mode};
pub use guidance::{Guidance, GuidanceOutput, GuidanceState};
