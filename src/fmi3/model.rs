//! The interface a model implements to be served through the FMI 3.0 CS API: the one
//! [`Slave`] implementation that serves FMI 2 as well, plus the FMI 3 view of its variables.
//! The FMI 3 layer reads and writes each array element through the slave's scalar accessors.

use super::variables::VariableInfo;
use crate::fmi2::Slave;

/// One dependency of an output (`fmi3GetVariableDependencies`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Dependency {
    /// Element of the dependent (1-based; 0 for a scalar).
    pub element: usize,
    /// Value reference of the independent.
    pub independent: u32,
    /// Element of the independent (1-based; 0 for a scalar).
    pub independent_element: usize,
    /// `fmi3DependencyKind` ([`super::types::dependency_kind`]).
    pub kind: i32,
}

/// A model served through FMI 3.
pub trait Model: Slave {
    /// The FMI 3 variable with value reference `vr`.
    fn variable3(&self, vr: u32) -> Option<&VariableInfo>;
    /// Every FMI 3 variable (the independent variable included), in `<ModelVariables>` order.
    fn variables3(&self) -> Vec<&VariableInfo>;
    /// Undo the last [`Slave::do_step`], which returned `Discard`: back to the state before
    /// that call, so that `fmi3Discard` leaves the FMU as it was. The model's `do_step` saves
    /// what a step changes before it marches.
    fn step_rollback(&mut self) -> Result<(), crate::fmi2::SlaveError>;
    /// The dependencies of an output per element (the same as `<ModelStructure><Output
    /// dependencies>`, refined to elements); `None` for a variable that is no output.
    fn dependencies3(&self, vr: u32) -> Option<Vec<Dependency>>;
}
