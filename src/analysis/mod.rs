//! Analysis on top of the coupled system: time-domain runs and their summaries, signal
//! processing, linear flutter from the coupled discrete-time eigenvalues, flow-speed sweeps with
//! continuation (docs/model.md §10–§11).

pub mod flutter;
pub mod hysteresis;
pub mod run;
pub mod signal;
pub mod study;
pub mod sweep;
