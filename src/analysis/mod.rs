//! Analysis on top of the coupled system: time-domain runs and their summaries, signal
//! processing.

pub mod run;
pub mod signal;
