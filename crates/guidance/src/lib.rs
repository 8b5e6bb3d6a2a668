//! shearguard-guidance: what flies the aircraft. The sensor model ([`sensor`]), one episode
//! ([`episode`]), the policy and SOP file formats ([`format`]), ONNX Runtime
//! ([`onnx_runtime`]), the controllers and the run-time assurance monitor ([`control`]).
//!
//! The optimal bound (`control::optimal`) and its CMA-ES (`optimize`) are behind the `bound`
//! feature (on by default): the onboard daemon is built without them.

pub mod control;
pub mod episode;
pub mod format;
pub mod onnx_runtime;
#[cfg(feature = "bound")]
pub mod optimize;
pub mod sensor;
