//! What the generic FMI 3 layer must know about a variable: its FMI 3 type, its array elements
//! (each one a scalar of the model's [`Slave`](crate::fmi2::Slave)) and the access rules.

pub use crate::fmi2::{Causality, Initial, Variability};
use std::fmt;

/// The FMI 3 type of a variable, as far as this layer serves it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VarType3 {
    /// `<Float64>`, elements are the model's Reals.
    Float64,
    /// `<Int32>`, elements are the model's Integers.
    Int32,
    /// `<Enumeration>` (accessed with `fmi3Get/SetInt64`), elements are the model's Integers.
    Enumeration,
    /// `<Boolean>`, elements are the model's Booleans.
    Boolean,
    /// `<String>`, elements are the model's Strings.
    String,
}

impl VarType3 {
    /// The element name in modelDescription.xml.
    pub fn as_str(self) -> &'static str {
        match self {
            VarType3::Float64 => "Float64",
            VarType3::Int32 => "Int32",
            VarType3::Enumeration => "Enumeration",
            VarType3::Boolean => "Boolean",
            VarType3::String => "String",
        }
    }
}

impl fmt::Display for VarType3 {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

macro_rules! access {
    ($($v:ident),*) => {
        /// The type of an `fmi3Get{VariableType}` / `fmi3Set{VariableType}` function.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[allow(missing_docs)]
        pub enum Access { $($v),* }
        impl Access {
            /// `Float64`, `Int32`, … as in the function names.
            pub fn as_str(self) -> &'static str { match self { $(Access::$v => stringify!($v)),* } }
            /// `fmi3Get{VariableType}`.
            pub fn get_name(self) -> &'static str {
                match self { $(Access::$v => concat!("fmi3Get", stringify!($v))),* }
            }
            /// `fmi3Set{VariableType}`.
            pub fn set_name(self) -> &'static str {
                match self { $(Access::$v => concat!("fmi3Set", stringify!($v))),* }
            }
        }
    };
}
access!(
    Float32, Float64, Int8, UInt8, Int16, UInt16, Int32, UInt32, Int64, UInt64, Boolean, String,
    Binary, Clock
);

impl Access {
    /// Whether variables of type `ty` are read and written with this function (FMI 3.0
    /// §2.2.6.2: enumerations with `fmi3Get/SetInt64`).
    pub fn serves(self, ty: VarType3) -> bool {
        matches!(
            (self, ty),
            (Access::Float64, VarType3::Float64)
                | (Access::Int32, VarType3::Int32)
                | (Access::Int64, VarType3::Enumeration)
                | (Access::Boolean, VarType3::Boolean)
                | (Access::String, VarType3::String)
        )
    }
}

impl fmt::Display for Access {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The access-relevant facts about one FMI 3 variable.
#[derive(Debug, Clone, PartialEq)]
pub struct VariableInfo {
    /// Name, e.g. `port.v`.
    pub name: String,
    /// Value reference (unique across all types).
    pub vr: u32,
    /// Type.
    pub ty: VarType3,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// Initial, where the standard allows one.
    pub initial: Option<Initial>,
    /// The model's value references (of the [`Slave`](crate::fmi2::Slave) type matching `ty`)
    /// of the elements, row-major; one for a scalar.
    pub elements: Vec<u32>,
    /// `<Dimension start>` sizes; empty for a scalar.
    pub dimensions: Vec<usize>,
}

impl VariableInfo {
    /// Whether the variable has `<Dimension>`s.
    pub fn is_array(&self) -> bool {
        !self.dimensions.is_empty()
    }

    /// The standard's rule (FMI 3.0 §2.3.x, the Co-Simulation state tables) for
    /// `fmi3Set{VariableType}` in state `phase`: before initialization the variables with a
    /// start value (initial exact or approx) and inputs; in initialization mode those with
    /// initial exact and inputs; in step mode inputs and tunable parameters.
    pub fn settable_in(&self, phase: super::Phase) -> bool {
        use super::Phase;
        if self.variability == Variability::Constant {
            return false;
        }
        let input = self.causality == Causality::Input;
        match phase {
            Phase::Instantiated => {
                input || matches!(self.initial, Some(Initial::Exact | Initial::Approx))
            }
            Phase::InitializationMode => input || self.initial == Some(Initial::Exact),
            Phase::StepMode => {
                input
                    || (self.causality == Causality::Parameter
                        && self.variability == Variability::Tunable)
            }
            _ => false,
        }
    }
}
