//! Controllers. For now: scripted controls — hold the trim, a timed control table from a CSV,
//! or "TOGA + pitch-attitude hold" from the warning time (the shape of the recovery procedure,
//! without its stick-shaker logic). The full `Controller` contract, the PID baseline, the
//! recovery procedure, the pilot model and the optimal bound arrive with the baselines issue.

pub mod scripted;
