//! shearguard-endpoints: the MAVLink endpoints. The onboard advisory/command daemon
//! ([`daemon`]) and the simulator endpoint ([`vehicle`]: the built-in ArduPilot-style vehicle
//! and the 737 as ArduPilot SITL's JSON physics). Built alone (`-p shearguard-endpoints`) it
//! links no learning, optimiser, plotting or tokio test utilities.

pub mod daemon;
pub mod vehicle;
