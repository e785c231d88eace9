//! The lattice a time-marching simulation runs: the flat lattice ([`AeroModel`], modal or
//! station form) or the deforming one ([`DeformingLattice`]), with the calls the event clock
//! and the state snapshots share.

use super::deforming::DeformingLattice;
use super::{AeroError, AeroModel};

/// The running vortex lattice (`aero.lattice`).
#[derive(Debug)]
pub enum UnsteadyLattice {
    /// Rings and wake in the undeformed plane (`"flat"`).
    Flat(AeroModel),
    /// Rings on the deformed plate, wake shed from the moving trailing edge (`"deforming"`).
    Deforming(DeformingLattice),
}

impl Clone for UnsteadyLattice {
    fn clone(&self) -> Self {
        match self {
            UnsteadyLattice::Flat(m) => UnsteadyLattice::Flat(m.clone()),
            UnsteadyLattice::Deforming(m) => UnsteadyLattice::Deforming(m.clone()),
        }
    }
    /// Into the existing lattice's buffers when both are of one kind.
    fn clone_from(&mut self, source: &Self) {
        match (self, source) {
            (UnsteadyLattice::Flat(a), UnsteadyLattice::Flat(b)) => a.clone_from(b),
            (UnsteadyLattice::Deforming(a), UnsteadyLattice::Deforming(b)) => a.clone_from(b),
            (this, source) => *this = source.clone(),
        }
    }
}

impl UnsteadyLattice {
    /// The lattice step Δt = Δx/U, s.
    pub fn time_step(&self) -> f64 {
        match self {
            UnsteadyLattice::Flat(m) => m.time_step(),
            UnsteadyLattice::Deforming(m) => m.time_step(),
        }
    }

    /// Change U (m/s, finite, > 0), keeping the shed wake.
    pub fn set_speed(&mut self, speed: f64) -> Result<(), AeroError> {
        match self {
            UnsteadyLattice::Flat(m) => m.set_speed(speed),
            UnsteadyLattice::Deforming(m) => m.set_speed(speed),
        }
    }

    /// Lift of the last update, N.
    pub fn lift(&self) -> f64 {
        match self {
            UnsteadyLattice::Flat(m) => m.lift(),
            UnsteadyLattice::Deforming(m) => m.lift(),
        }
    }

    /// Length of [`UnsteadyLattice::state`].
    pub fn state_len(&self) -> usize {
        match self {
            UnsteadyLattice::Flat(m) => m.state_len(),
            UnsteadyLattice::Deforming(m) => m.state_len(),
        }
    }

    /// The aerodynamic memory (see [`AeroModel::state`], [`DeformingLattice::state`]).
    pub fn state(&self) -> Vec<f64> {
        match self {
            UnsteadyLattice::Flat(m) => m.state(),
            UnsteadyLattice::Deforming(m) => m.state(),
        }
    }

    /// Restore a state of [`UnsteadyLattice::state`] of the same lattice.
    pub fn set_state(&mut self, s: &[f64]) -> Result<(), AeroError> {
        match self {
            UnsteadyLattice::Flat(m) => m.set_state(s),
            UnsteadyLattice::Deforming(m) => m.set_state(s),
        }
    }
}
