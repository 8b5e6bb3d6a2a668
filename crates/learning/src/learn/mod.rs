//! Learning: the training network ([`nn`]), PPO and AR-PPO ([`ppo`]), the behaviour-cloning warm
//! start from the optimal bound ([`bc`]) and its DAgger
//! refinement ([`dagger`]), with the teacher planned in the run's action space ([`teacher`]), and the export of a trained agent to the policy file's
//! network ([`export`]).
//!
//! The policy file itself lives below this layer, in [`shearguard_guidance::format`] (re-exported here):
//! - [`policy`]: the deterministic MLP policy ([`policy::PolicyNet`]): in-graph observation
//!   normalisation, tanh hidden layers, clipped canonical action mapped to physical units.
//! - [`onnx`]: the policy file (`policies/*.onnx`): export, metadata, and parsing back.

pub mod bc;
pub mod dagger;
pub mod export;
pub mod nn;
pub mod ppo;
pub mod teacher;
#[cfg(test)]
mod tests;
