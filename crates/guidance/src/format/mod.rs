//! The file formats, below both their writers and their readers.
//!
//! - The policy file (`policies/*.onnx`), written by `learn` (training, export), read by the
//!   `onnx` controller, the daemon and `shearguard policy`:
//!   - [`obs`]: the observation layouts and the action map (the file's `observation_layout` /
//!     `action_layout` metadata, the action bounds);
//!   - [`policy`]: the deterministic MLP exactly as the file's graph computes it, and the policy
//!     error;
//!   - [`history`]: the observation history a policy may stack (its `observation_history`
//!     metadata) and the stack its runners carry through an escape;
//!   - [`onnx`]: the ONNX encoding, its metadata (layouts, bounds, provenance), parsing back.
//! - [`sop`]: the SOP file (`shearguard-sop/1`), written by `distill`, flown by the SOP follower
//!   (`control::sop`), shown by the daemon.
//!
//! Nothing here imports a controller, the environment, learning, evaluation or distillation.

pub mod history;
pub mod obs;
pub mod onnx;
pub mod policy;
pub mod sop;
