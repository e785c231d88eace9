//! Analyses built on the coupled model.

pub mod flutter;
