//! Evaluation: campaigns of controllers over suites ([`campaign`]), their figures, and the
//! Miele/Bulirsch abort-landing benchmark ([`miele`]). Flying one episode ([`shearguard_guidance::episode`])
//! and the CMA-ES optimiser ([`shearguard_guidance::optimize`]) sit in lower layers (the optimal-bound
//! controller needs them) and are re-exported here.
pub mod alerts;
pub mod campaign;
pub mod figures;
pub mod miele;
