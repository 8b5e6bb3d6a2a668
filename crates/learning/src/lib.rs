//! shearguard-learning: the learning and distillation stack. The RL environment ([`env`]),
//! PPO / AR-PPO and the behaviour-cloning warm start ([`learn`]), training runs with their files
//! ([`training`]), evaluation campaigns and the Miele benchmark ([`eval`]), W-MSSA / CART /
//! PrefixSpan distillation into SOPs ([`distill`]) and figures ([`plot`]).

pub mod distill;
pub mod env;
pub mod eval;
pub mod learn;
pub mod plot;
pub mod training;
