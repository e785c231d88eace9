//! The interface a model implements to be served through the FMI 2.0 CS API. The model knows
//! nothing of C; the generic [`Instance`](super::Instance) enforces the state machine and the
//! variable access rules before calling it.

use super::types::Status;
use super::variables::{VarType, VariableInfo};
use std::path::PathBuf;

/// The API an instance is created through: the one version-dependent fact a model needs at
/// instantiation (which identity token of its description to expect).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Interface {
    /// FMI 2.0 (`fmi2Instantiate`, `fmuGUID`).
    #[default]
    Fmi2,
    /// FMI 3.0 (`fmi3InstantiateCoSimulation`, `instantiationToken`).
    Fmi3,
}

/// What `fmi2Instantiate` (or `fmi3InstantiateCoSimulation`) hands to the model.
#[derive(Debug, Clone)]
pub struct InstantiateArgs {
    /// `instanceName` (copied).
    pub instance_name: String,
    /// `fmuGUID` (FMI 2) or `instantiationToken` (FMI 3) as given by the host.
    pub guid: String,
    /// The resources directory: FMI 2's `fmuResourceLocation` URI converted to a path, or FMI
    /// 3's `resourcePath`, if one was given.
    pub resource_dir: Option<PathBuf>,
    /// The API the instance is created through.
    pub interface: Interface,
}

/// A model error, with the status it maps to.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SlaveError {
    /// A value outside its valid range (→ `fmi2Error`).
    #[error("{name} = {value}: expected {expected}")]
    InvalidValue {
        /// Variable or argument name.
        name: String,
        /// The value as given.
        value: String,
        /// The valid range.
        expected: String,
    },
    /// The step could not be completed; the state at the last good time is kept and can be
    /// queried (→ `fmi2Discard`).
    #[error("{message}")]
    Discard {
        /// What happened, with the numbers.
        message: String,
    },
    /// The model cannot go on (→ `fmi2Error`).
    #[error("{message}")]
    Failed {
        /// What happened, with the numbers.
        message: String,
    },
}

impl SlaveError {
    /// The FMI status this error is reported with.
    pub fn status(&self) -> Status {
        match self {
            SlaveError::Discard { .. } => Status::Discard,
            _ => Status::Error,
        }
    }
}

/// A co-simulation model. `Send` so that an instance may move between host threads; no shared
/// mutable state between instances is assumed or allowed.
pub trait Slave: Sized + Send + 'static {
    /// A complete copy of the model's state (`fmi2GetFMUstate`).
    type Snapshot: Clone + Send + 'static;

    /// Create the model, checking the GUID and reading resources. The message of the error is
    /// logged; the host gets NULL.
    fn instantiate(args: &InstantiateArgs) -> Result<Self, SlaveError>;
    /// The variable with this type and value reference.
    fn variable(&self, ty: VarType, vr: u32) -> Option<&VariableInfo>;
    /// `fmi2SetupExperiment` (start time, optional tolerance and stop time).
    fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Result<(), SlaveError>;
    /// `fmi2EnterInitializationMode`.
    fn enter_initialization(&mut self) -> Result<(), SlaveError>;
    /// `fmi2ExitInitializationMode`: build the model from the fixed parameters.
    fn exit_initialization(&mut self) -> Result<(), SlaveError>;
    /// Current simulation time.
    fn time(&self) -> f64;
    /// Advance from `time()` to exactly `t + h` (`t` already checked against `time()`).
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), SlaveError>;
    /// Back to the freshly instantiated state.
    fn reset(&mut self) -> Result<(), SlaveError>;

    /// Read a Real (the reference is known to exist).
    fn get_real(&mut self, vr: u32) -> Result<f64, SlaveError>;
    /// Write a Real (access rules already checked; the model validates the value).
    fn set_real(&mut self, vr: u32, value: f64) -> Result<(), SlaveError>;
    /// Read an Integer.
    fn get_integer(&mut self, vr: u32) -> Result<i32, SlaveError>;
    /// Write an Integer.
    fn set_integer(&mut self, vr: u32, value: i32) -> Result<(), SlaveError>;
    /// Read a Boolean.
    fn get_boolean(&mut self, vr: u32) -> Result<bool, SlaveError>;
    /// Write a Boolean.
    fn set_boolean(&mut self, vr: u32, value: bool) -> Result<(), SlaveError>;
    /// Read a String.
    fn get_string(&mut self, vr: u32) -> Result<String, SlaveError>;
    /// Write a String.
    fn set_string(&mut self, vr: u32, value: &str) -> Result<(), SlaveError>;

    /// Copy the state.
    fn snapshot(&self) -> Self::Snapshot;
    /// Restore a copy.
    fn restore(&mut self, s: &Self::Snapshot) -> Result<(), SlaveError>;
    /// Plain bytes of a snapshot, restorable in another process by [`Slave::deserialize`]; they
    /// must identify the model and version.
    fn serialize(&self, s: &Self::Snapshot) -> Vec<u8>;
    /// Inverse of [`Slave::serialize`]; rejects bytes of another model or version.
    fn deserialize(&self, bytes: &[u8]) -> Result<Self::Snapshot, SlaveError>;

    /// Highest order of input derivatives `fmi2SetRealInputDerivatives` takes (0: none;
    /// modelDescription.xml declares `canInterpolateInputs` true exactly when it is above 0).
    fn max_input_derivative_order(&self) -> i32 {
        0
    }
    /// `maxOutputDerivativeOrder` of modelDescription.xml (0: none).
    fn max_output_derivative_order(&self) -> i32 {
        0
    }
    /// Set the `order`-th time derivative (1 ≤ order ≤ [`Slave::max_input_derivative_order`],
    /// checked, as is that `vr` is a continuous Real input and the value finite) of an input at
    /// the current time.
    fn set_real_input_derivative(
        &mut self,
        vr: u32,
        order: i32,
        _value: f64,
    ) -> Result<(), SlaveError> {
        Err(SlaveError::InvalidValue {
            name: format!("order of vr {vr}"),
            value: order.to_string(),
            expected: "no input derivatives (canInterpolateInputs = false)".into(),
        })
    }
    /// The `order`-th time derivative (1 ≤ order ≤ [`Slave::max_output_derivative_order`],
    /// checked, as is that `vr` is a continuous Real output) of an output at the current time.
    fn get_real_output_derivative(&mut self, vr: u32, order: i32) -> Result<f64, SlaveError> {
        Err(SlaveError::InvalidValue {
            name: format!("order of vr {vr}"),
            value: order.to_string(),
            expected: "no output derivatives (maxOutputDerivativeOrder = 0)".into(),
        })
    }

    /// Debug messages collected since the last call (logged under `logEvents` when on).
    fn drain_events(&mut self) -> Vec<String> {
        Vec::new()
    }
}
