//! The FMI 3.0 Co-Simulation state machine (FMI 3.0 §4.2.x, without event mode, intermediate
//! update or configuration mode, which this layer does not declare) as a table: which call is
//! allowed in which state.

use super::variables::Access;
crate::fmi_core::phases! {
    /// States of a Co-Simulation instance after `fmi3InstantiateCoSimulation`.
    Phase {
        /// After instantiation / `fmi3Reset`.
        Instantiated = "Instantiated",
        /// Between `fmi3EnterInitializationMode` and `fmi3ExitInitializationMode`.
        InitializationMode = "Initialization Mode",
        /// Ready for `fmi3DoStep` (also after a step that returned `fmi3Discard`).
        StepMode = "Step Mode",
        /// After `fmi3Terminate`.
        Terminated = "Terminated",
        /// A call returned `fmi3Error`.
        Error = "Error",
        /// A call returned `fmi3Fatal`.
        Fatal = "Fatal",
    }
}

crate::fmi_core::calls! {
    /// The FMI 3.0 functions that take an instance.
    Call("fmi3") {
        /// `fmi3InstantiateCoSimulation` (no instance yet: named in its log lines, never in the
        /// table).
        InstantiateCoSimulation [Instantiate], SetDebugLogging [SetDebugLogging],
        FreeInstance [FreeInstance], EnterInitializationMode, ExitInitializationMode,
        EnterEventMode, Terminate [Terminate], Reset [Reset], Get(a: Access) = a.get_name(),
        Set(a: Access) = a.set_name(), GetNumberOfVariableDependencies, GetVariableDependencies,
        GetFmuState [GetFmuState] = "fmi3GetFMUState", SetFmuState [SetFmuState] = "fmi3SetFMUState",
        FreeFmuState [FreeFmuState] = "fmi3FreeFMUState",
        SerializedFmuStateSize [SerializedFmuStateSize] = "fmi3SerializedFMUStateSize",
        SerializeFmuState [SerializeFmuState] = "fmi3SerializeFMUState",
        DeserializeFmuState [DeserializeFmuState] = "fmi3DeserializeFMUState",
        GetDirectionalDerivative, GetAdjointDerivative, EnterConfigurationMode,
        ExitConfigurationMode, GetIntervalDecimal, GetIntervalFraction, GetShiftDecimal,
        GetShiftFraction, SetIntervalDecimal, SetIntervalFraction, SetShiftDecimal,
        SetShiftFraction, EvaluateDiscreteStates, UpdateDiscreteStates, EnterContinuousTimeMode,
        CompletedIntegratorStep, SetTime, SetContinuousStates, GetContinuousStateDerivatives,
        GetEventIndicators, GetContinuousStates, GetNominalsOfContinuousStates,
        GetNumberOfEventIndicators, GetNumberOfContinuousStates, EnterStepMode,
        GetOutputDerivatives, DoStep [DoStep], ActivateModelPartition,
    }
}

use Phase as P;
const INST: u16 = P::Instantiated.bit();
const INIT: u16 = P::InitializationMode.bit();
const STEP: u16 = P::StepMode.bit();
const TERM: u16 = P::Terminated.bit();
const ERR: u16 = P::Error.bit();
const FATAL: u16 = P::Fatal.bit();
/// Every state but `Fatal`.
const LIVE: u16 = INST | INIT | STEP | TERM | ERR;

/// Why a function is never allowed in this FMU (it belongs to an interface or a mode the FMU
/// does not declare); `None` for the functions of the table.
fn absent(call: Call) -> Option<&'static str> {
    use Call::*;
    Some(match call {
        EnterEventMode | UpdateDiscreteStates | EvaluateDiscreteStates | EnterStepMode => {
            "the FMU has no Event Mode (hasEventMode = false; fmi3InstantiateCoSimulation refuses eventModeUsed = fmi3True, and fmi3ExitInitializationMode enters Step Mode directly)"
        }
        EnterConfigurationMode | ExitConfigurationMode => {
            "the FMU has no structural parameters, so no Configuration or Reconfiguration Mode"
        }
        GetIntervalDecimal | GetIntervalFraction | GetShiftDecimal | GetShiftFraction
        | SetIntervalDecimal | SetIntervalFraction | SetShiftDecimal | SetShiftFraction => {
            "the FMU declares no clocks"
        }
        EnterContinuousTimeMode
        | CompletedIntegratorStep
        | SetTime
        | SetContinuousStates
        | GetContinuousStateDerivatives
        | GetEventIndicators
        | GetContinuousStates
        | GetNominalsOfContinuousStates
        | GetNumberOfEventIndicators
        | GetNumberOfContinuousStates => {
            "a Model Exchange function: the FMU implements Co-Simulation only"
        }
        ActivateModelPartition => {
            "a Scheduled Execution function: the FMU implements Co-Simulation only"
        }
        _ => return None,
    })
}

/// FMI 3.0 for the [core](crate::fmi_core): its states, calls and table.
pub struct Fmi3;

impl crate::fmi_core::Version for Fmi3 {
    type Phase = Phase;
    type Call = Call;
    const STATES: [Phase; 4] = [P::Instantiated, P::Terminated, P::Error, P::Fatal];
    const PHASES: &'static [Phase] = Phase::ALL;
    /// Never `Fatal`.
    const RESTORABLE: &'static [Phase] = Phase::ALL.split_at(5).0;
    /// Serialized FMU states: the core's envelope with this version's magic and format.
    const ENVELOPE: crate::fmi_core::StateEnvelope = crate::fmi_core::StateEnvelope {
        magic: b"FMI3CS\x00\x01",
        format: 2,
    };
    const STOP_ORIGIN: &'static str = "fmi3EnterInitializationMode";
    const STATE_ARG: &'static str = "FMUState";
    const ARGS: [&'static str; 3] = ["valueReferences", "values", "values[i]"];
    fn call(call: crate::fmi_core::Common) -> Call {
        Call::common(call)
    }
    fn name(call: Call) -> &'static str {
        call.name()
    }
    fn allowed(call: Call, phase: Phase) -> bool {
        call.allowed_in(phase)
    }
    fn refusal(call: Call, phase: Phase) -> Option<&'static str> {
        call.absent_reason()
            .or((phase == Phase::Error).then_some(AFTER_ERROR))
    }
}

/// Why a call is refused after `fmi3Error` (logged with the illegal call).
pub const AFTER_ERROR: &str = "after fmi3Error the FMU is in Terminated (FMI 3.0 §2.3.1): fmi3Reset, fmi3SetFMUState or fmi3FreeInstance go on";

impl Call {
    /// The states in which the call is allowed (FMI 3.0, the Co-Simulation state machine and
    /// the function tables of §2.2 and §4.2). `fmi3FreeInstance` is accepted in every state so
    /// that the host can always release memory; the functions of undeclared modes and
    /// interfaces in none.
    ///
    /// The error states by the book:
    /// - `fmi3Error`: FMI 3.0 §2.3.1 (Super State FMU State Settable): "If any function called
    ///   in super state FMU State Settable returns fmi3Error, the FMU enters state
    ///   Terminated", and §2.2.4 (Status Returned by Functions): "it is possible to restore a
    ///   previously retrieved FMU state by calling fmi3SetFMUState. Otherwise fmi3FreeInstance
    ///   or fmi3Reset must be called." So [`Phase::Error`] allows exactly the calls of
    ///   Terminated (§2.3.8: the getters, whose values serve debugging only, and the FMU-state
    ///   functions), `fmi3Terminate` not among them (§2.3.4: it leaves the Initialized super
    ///   state).
    /// - `fmi3Fatal`: §2.2.4: "The importer must not call any other function for any instance
    ///   of the FMU." Only `fmi3FreeInstance` is accepted, to release the memory.
    pub fn mask(self) -> u16 {
        use Call::*;
        if absent(self).is_some() {
            return 0;
        }
        match self {
            SetDebugLogging => LIVE,
            FreeInstance => LIVE | FATAL,
            EnterInitializationMode => INST,
            ExitInitializationMode => INIT,
            Terminate => STEP,
            Reset => LIVE,
            // Instantiated too: the standard's table of that state lists fmi3Get{VariableType}
            // for the start values (and whatever was set since instantiation)
            Get(_) => INST | INIT | STEP | TERM | ERR,
            Set(_) => INST | INIT | STEP,
            GetNumberOfVariableDependencies | GetVariableDependencies => LIVE,
            GetFmuState
            | SetFmuState
            | FreeFmuState
            | SerializedFmuStateSize
            | SerializeFmuState
            | DeserializeFmuState => LIVE,
            GetDirectionalDerivative | GetAdjointDerivative => INIT | STEP | TERM | ERR,
            GetOutputDerivatives => STEP | TERM | ERR,
            DoStep => STEP,
            _ => 0,
        }
    }

    /// Why the call is never allowed here, for the functions of undeclared modes.
    pub fn absent_reason(self) -> Option<&'static str> {
        absent(self)
    }

    /// Whether the call is allowed in `phase`.
    pub fn allowed_in(self, phase: Phase) -> bool {
        self.mask() & phase.bit() != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every call: after fmi3Error as in Terminated (FMI 3.0 §2.3.1), after fmi3Fatal only
    /// fmi3FreeInstance (§2.2.4), written out here from the standard's text.
    #[test]
    fn the_error_states_follow_the_standard() {
        let after_error = [
            Call::SetDebugLogging,
            Call::FreeInstance,
            Call::Reset,
            Call::Get(Access::Float64),
            Call::Get(Access::Boolean),
            Call::GetNumberOfVariableDependencies,
            Call::GetVariableDependencies,
            Call::GetFmuState,
            Call::SetFmuState,
            Call::FreeFmuState,
            Call::SerializedFmuStateSize,
            Call::SerializeFmuState,
            Call::DeserializeFmuState,
            Call::GetDirectionalDerivative,
            Call::GetAdjointDerivative,
            Call::GetOutputDerivatives,
        ];
        for c in after_error {
            assert!(c.allowed_in(Phase::Error), "{c:?} after fmi3Error");
        }
        let refused = [
            Call::Terminate,
            Call::DoStep,
            Call::EnterInitializationMode,
            Call::ExitInitializationMode,
            Call::Set(Access::Float64),
        ];
        for c in refused {
            assert!(!c.allowed_in(Phase::Error), "{c:?} after fmi3Error");
        }
        for c in after_error.into_iter().chain(refused) {
            assert_eq!(
                c.allowed_in(Phase::Error),
                c.allowed_in(Phase::Terminated),
                "{c:?}: after fmi3Error as in Terminated"
            );
            assert_eq!(
                c.allowed_in(Phase::Fatal),
                c == Call::FreeInstance,
                "{c:?} after fmi3Fatal"
            );
        }
    }

    #[test]
    fn table_matches_the_standard_samples() {
        assert!(Call::DoStep.allowed_in(Phase::StepMode));
        assert!(!Call::DoStep.allowed_in(Phase::Instantiated));
        assert!(!Call::DoStep.allowed_in(Phase::Terminated));
        assert!(Call::Get(Access::Float64).allowed_in(Phase::Instantiated));
        assert!(!Call::Get(Access::Float64).allowed_in(Phase::Fatal));
        assert!(Call::Get(Access::Float64).allowed_in(Phase::Error));
        assert!(Call::Set(Access::Float64).allowed_in(Phase::Instantiated));
        assert!(!Call::Set(Access::Float64).allowed_in(Phase::Terminated));
        assert!(Call::Reset.allowed_in(Phase::Error));
        assert!(!Call::Reset.allowed_in(Phase::Fatal));
        assert!(Call::FreeInstance.allowed_in(Phase::Fatal));
        assert!(!Call::Terminate.allowed_in(Phase::Instantiated));
        for c in [
            Call::EnterEventMode,
            Call::EnterStepMode,
            Call::SetTime,
            Call::ActivateModelPartition,
        ] {
            for p in 0..6 {
                assert!(!c.allowed_in(Phase::from_code(p).unwrap()), "{c:?}");
            }
            assert!(c.absent_reason().is_some());
        }
        for c in 0u8..6 {
            assert_eq!(Phase::from_code(c).unwrap().code(), c);
        }
        assert!(Phase::from_code(6).is_none());
    }
}
