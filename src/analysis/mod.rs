//! Analysis on top of the coupled system: time-domain runs and their summaries, signal
//! processing, linear flutter.

pub mod flutter;
pub mod run;
pub mod signal;
