//! Evaluation: flying controllers through scenarios, the Miele/Bulirsch abort-landing benchmark,
//! derivative-free optimisation (CMA-ES).
pub mod episode;
pub mod miele;
pub mod optimize;
