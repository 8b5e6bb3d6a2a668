//! Evaluation: flying controllers through scenarios, the Miele/Bulirsch abort-landing benchmark,
//! derivative-free optimisation (CMA-ES).
pub mod campaign;
pub mod episode;
pub mod figures;
pub mod miele;
pub mod optimize;
