//! The FMI 2.0 Co-Simulation state machine (standard §4.2.4) as a table: which call is allowed in
//! which state.

crate::fmi_core::phases! {
    /// States of a Co-Simulation slave after `fmi2Instantiate` (the standard's `startAndEnd` is
    /// "no instance", so it has no value here).
    Phase {
        /// After `fmi2Instantiate` / `fmi2Reset`.
        Instantiated = "instantiated",
        /// Between `fmi2EnterInitializationMode` and `fmi2ExitInitializationMode`.
        InitializationMode = "initializationMode",
        /// `slaveInitialized` / step complete: ready for `fmi2DoStep`.
        StepComplete = "stepComplete",
        /// An asynchronous step is running (never entered: steps are synchronous).
        StepInProgress = "stepInProgress",
        /// The last `fmi2DoStep` returned `fmi2Discard`.
        StepFailed = "stepFailed",
        /// The last step was cancelled (never entered).
        StepCanceled = "stepCanceled",
        /// After `fmi2Terminate`.
        Terminated = "terminated",
        /// A call returned `fmi2Error`.
        Error = "error",
        /// A call returned `fmi2Fatal`.
        Fatal = "fatal",
    }
}

crate::fmi_core::calls! {
    /// The FMI 2.0 CS functions that take an instance.
    Call("fmi2") {
        /// `fmi2Instantiate` (no instance yet: named in its log lines, never in the table).
        Instantiate [Instantiate], SetDebugLogging [SetDebugLogging], FreeInstance [FreeInstance],
        SetupExperiment, EnterInitializationMode, ExitInitializationMode, Terminate [Terminate],
        Reset [Reset], GetReal, GetInteger, GetBoolean, GetString, SetReal, SetInteger, SetBoolean,
        SetString, GetFmuState [GetFmuState] = "fmi2GetFMUstate",
        SetFmuState [SetFmuState] = "fmi2SetFMUstate", FreeFmuState [FreeFmuState] = "fmi2FreeFMUstate",
        SerializedFmuStateSize [SerializedFmuStateSize] = "fmi2SerializedFMUstateSize",
        SerializeFmuState [SerializeFmuState] = "fmi2SerializeFMUstate",
        DeSerializeFmuState [DeserializeFmuState] = "fmi2DeSerializeFMUstate",
        GetDirectionalDerivative, SetRealInputDerivatives, GetRealOutputDerivatives, DoStep [DoStep],
        CancelStep, GetStatus, GetRealStatus, GetIntegerStatus, GetBooleanStatus, GetStringStatus,
    }
}

use Phase as P;
const INST: u16 = P::Instantiated.bit();
const INIT: u16 = P::InitializationMode.bit();
const DONE: u16 = P::StepComplete.bit();
const PROG: u16 = P::StepInProgress.bit();
const FAIL: u16 = P::StepFailed.bit();
const CANC: u16 = P::StepCanceled.bit();
const TERM: u16 = P::Terminated.bit();
const ERR: u16 = P::Error.bit();
const FATAL: u16 = P::Fatal.bit();

/// The standard's table (FMI 2.0.4, §4.2.4): the states in which each call is allowed.
/// `fmi2FreeInstance` is also accepted in `fatal` so that the host can always release memory.
///
/// The error states by the book:
/// - `error`: the table's column (functions marked 7 there: "always, but retrieved values are
///   usable for debugging only"), and §2.1.3 (Status Returned by Functions), `fmi2Error`: "it
///   can be tried to restart the simulation from a formerly stored FMU state by calling
///   `fmi2SetFMUstate` ... It is also possible to reset the instance of the FMU by calling
///   `fmi2Reset`." Allowed: `fmi2SetDebugLogging`, `fmi2FreeInstance`, `fmi2Reset`, the
///   getters (values for debugging), the FMU-state functions, `fmi2GetDirectionalDerivative`,
///   `fmi2GetRealOutputDerivatives`; not `fmi2Terminate`, the setters, `fmi2DoStep` or the
///   status queries.
/// - `fatal`: §2.1.3, `fmi2Fatal`: "It is not possible to call any other function for any of
///   the FMU instances" (the table's column is empty). Only `fmi2FreeInstance` is accepted.
pub const ALLOWED: &[(Call, u16)] = &[
    (
        Call::SetDebugLogging,
        INST | INIT | DONE | PROG | FAIL | CANC | TERM | ERR,
    ),
    (
        Call::FreeInstance,
        INST | INIT | DONE | FAIL | CANC | TERM | ERR | FATAL,
    ),
    (Call::SetupExperiment, INST),
    (Call::EnterInitializationMode, INST),
    (Call::ExitInitializationMode, INIT),
    (Call::Terminate, DONE | FAIL),
    (Call::Reset, INST | INIT | DONE | FAIL | CANC | TERM | ERR),
    (Call::GetReal, INIT | DONE | FAIL | CANC | TERM | ERR),
    (Call::GetInteger, INIT | DONE | FAIL | CANC | TERM | ERR),
    (Call::GetBoolean, INIT | DONE | FAIL | CANC | TERM | ERR),
    (Call::GetString, INIT | DONE | FAIL | CANC | TERM | ERR),
    (Call::SetReal, INST | INIT | DONE),
    (Call::SetInteger, INST | INIT | DONE),
    (Call::SetBoolean, INST | INIT | DONE),
    (Call::SetString, INST | INIT | DONE),
    (
        Call::GetFmuState,
        INST | INIT | DONE | FAIL | CANC | TERM | ERR,
    ),
    (
        Call::SetFmuState,
        INST | INIT | DONE | FAIL | CANC | TERM | ERR,
    ),
    (
        Call::FreeFmuState,
        INST | INIT | DONE | FAIL | CANC | TERM | ERR,
    ),
    (
        Call::SerializedFmuStateSize,
        INST | INIT | DONE | FAIL | CANC | TERM | ERR,
    ),
    (
        Call::SerializeFmuState,
        INST | INIT | DONE | FAIL | CANC | TERM | ERR,
    ),
    (
        Call::DeSerializeFmuState,
        INST | INIT | DONE | FAIL | CANC | TERM | ERR,
    ),
    (
        Call::GetDirectionalDerivative,
        INIT | DONE | FAIL | CANC | TERM | ERR,
    ),
    (Call::SetRealInputDerivatives, INST | INIT | DONE),
    (
        Call::GetRealOutputDerivatives,
        DONE | FAIL | CANC | TERM | ERR,
    ),
    (Call::DoStep, DONE),
    (Call::CancelStep, PROG),
    (Call::GetStatus, DONE | PROG | FAIL | TERM),
    (Call::GetRealStatus, DONE | PROG | FAIL | TERM),
    (Call::GetIntegerStatus, DONE | PROG | FAIL | TERM),
    (Call::GetBooleanStatus, DONE | PROG | FAIL | TERM),
    (Call::GetStringStatus, DONE | PROG | FAIL | TERM),
];

/// FMI 2.0 for the [core](crate::fmi_core): its states, calls and table.
pub struct Fmi2;

impl crate::fmi_core::Version for Fmi2 {
    type Phase = Phase;
    type Call = Call;
    const STATES: [Phase; 4] = [P::Instantiated, P::Terminated, P::Error, P::Fatal];
    const PHASES: &'static [Phase] = Phase::ALL;
    const RESTORABLE: &'static [Phase] = &super::instance::RESTORABLE;
    /// Serialized FMU states: the core's envelope with this version's magic and format.
    const ENVELOPE: crate::fmi_core::StateEnvelope = crate::fmi_core::StateEnvelope {
        magic: b"FMI2CS\x00\x01",
        format: 3,
    };
    const STOP_ORIGIN: &'static str = "fmi2SetupExperiment";
    const STATE_ARG: &'static str = "FMUstate";
    const ARGS: [&'static str; 3] = ["vr", "value", "value[i]"];
    fn call(call: crate::fmi_core::Common) -> Call {
        Call::common(call)
    }
    fn name(call: Call) -> &'static str {
        call.name()
    }
    fn allowed(call: Call, phase: Phase) -> bool {
        call.allowed_in(phase)
    }
}

impl Call {
    /// Whether the call is allowed in `phase`.
    pub fn allowed_in(self, phase: Phase) -> bool {
        ALLOWED
            .iter()
            .find(|(c, _)| *c == self)
            .is_some_and(|(_, mask)| mask & phase.bit() != 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_call_has_a_row() {
        let calls = [
            Call::SetDebugLogging,
            Call::DoStep,
            Call::GetStringStatus,
            Call::CancelStep,
        ];
        for c in calls {
            assert!(ALLOWED.iter().any(|(x, _)| *x == c), "{c:?}");
        }
        assert_eq!(ALLOWED.len(), 31);
    }

    /// The error and fatal columns of FMI 2.0.4 §4.2.4, written out here from the standard.
    #[test]
    fn the_error_states_follow_the_standard() {
        let error_column = [
            Call::SetDebugLogging,
            Call::FreeInstance,
            Call::Reset,
            Call::GetReal,
            Call::GetInteger,
            Call::GetBoolean,
            Call::GetString,
            Call::GetFmuState,
            Call::SetFmuState,
            Call::FreeFmuState,
            Call::SerializedFmuStateSize,
            Call::SerializeFmuState,
            Call::DeSerializeFmuState,
            Call::GetDirectionalDerivative,
            Call::GetRealOutputDerivatives,
        ];
        for (c, _) in ALLOWED {
            assert_eq!(
                c.allowed_in(Phase::Error),
                error_column.contains(c),
                "{c:?} in state error"
            );
            assert_eq!(
                c.allowed_in(Phase::Fatal),
                *c == Call::FreeInstance,
                "{c:?} in state fatal"
            );
        }
    }

    #[test]
    fn table_matches_standard_samples() {
        assert!(Call::DoStep.allowed_in(Phase::StepComplete));
        assert!(!Call::DoStep.allowed_in(Phase::Instantiated));
        assert!(!Call::GetReal.allowed_in(Phase::Instantiated));
        assert!(Call::SetReal.allowed_in(Phase::Instantiated));
        assert!(!Call::SetReal.allowed_in(Phase::Terminated));
        assert!(Call::Reset.allowed_in(Phase::Error));
        assert!(!Call::Terminate.allowed_in(Phase::Instantiated));
        for c in [0u8, 3, 8] {
            assert_eq!(Phase::from_code(c).unwrap().code(), c);
        }
        assert!(Phase::from_code(9).is_none());
    }
}
