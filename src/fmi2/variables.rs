//! What the generic layer must know about a model variable to apply the standard's access rules
//! (which variable may be set in which state). The full descriptions (units, start values, XML)
//! are the model's business.

use std::fmt;

/// `causality` attribute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Causality {
    /// Independent parameter.
    Parameter,
    /// Computed from parameters.
    CalculatedParameter,
    /// Set by the host.
    Input,
    /// Computed by the FMU.
    Output,
    /// Internal.
    Local,
    /// The independent variable (time); not used in CS FMUs here.
    Independent,
}

/// `variability` attribute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Variability {
    /// Never changes.
    Constant,
    /// Fixed after initialization.
    Fixed,
    /// Changes only at communication points when the host sets it.
    Tunable,
    /// Changes only at discrete instants.
    Discrete,
    /// Changes continuously.
    Continuous,
}

/// `initial` attribute.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Initial {
    /// The start value is used as is.
    Exact,
    /// The start value is a guess.
    Approx,
    /// Computed during initialization.
    Calculated,
}

/// Base type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VarType {
    /// `fmi2Real`
    Real,
    /// `fmi2Integer`
    Integer,
    /// `fmi2Boolean`
    Boolean,
    /// `fmi2String`
    String,
}

macro_rules! names {
    ($t:ty { $($v:ident => $s:literal),* $(,)? }) => {
        impl $t {
            /// The attribute value as written in modelDescription.xml.
            pub fn as_str(self) -> &'static str { match self { $(Self::$v => $s),* } }
        }
        impl fmt::Display for $t {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result { f.write_str(self.as_str()) }
        }
    };
}
names!(Causality { Parameter => "parameter", CalculatedParameter => "calculatedParameter",
    Input => "input", Output => "output", Local => "local", Independent => "independent" });
names!(Variability { Constant => "constant", Fixed => "fixed", Tunable => "tunable",
    Discrete => "discrete", Continuous => "continuous" });
names!(Initial { Exact => "exact", Approx => "approx", Calculated => "calculated" });
names!(VarType { Real => "Real", Integer => "Integer", Boolean => "Boolean", String => "String" });

/// The access-relevant facts about one variable.
#[derive(Debug, Clone, PartialEq)]
pub struct VariableInfo {
    /// Structured name, e.g. `port[1].v`.
    pub name: String,
    /// Value reference (unique within its type).
    pub vr: u32,
    /// Base type.
    pub ty: VarType,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// Initial, where the standard allows one.
    pub initial: Option<Initial>,
}

impl VariableInfo {
    /// The standard's rule (FMI 2.0.4 §4.2.4, footnotes of the state table) for `fmi2SetXXX` in
    /// state `phase`.
    pub fn settable_in(&self, phase: super::Phase) -> bool {
        use super::Phase;
        if self.variability == Variability::Constant {
            return false;
        }
        let exact_or_approx = matches!(self.initial, Some(Initial::Exact | Initial::Approx));
        match phase {
            Phase::Instantiated => exact_or_approx || self.causality == Causality::Input,
            Phase::InitializationMode => {
                self.initial == Some(Initial::Exact) || self.causality == Causality::Input
            }
            Phase::StepComplete => {
                self.causality == Causality::Input
                    || (self.causality == Causality::Parameter
                        && self.variability == Variability::Tunable)
            }
            _ => false,
        }
    }
}
