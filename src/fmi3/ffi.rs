//! The FMI 3.0 C ABI. The functions are declared with the C types of the standard's headers
//! (`fmi3ValueReference` is `uint32_t`, sizes `size_t`, `fmi3Boolean` a one-byte `bool`, taken
//! as `u8` and checked so that no byte the host passes can be an invalid Rust `bool`).
//!
//! `fmi3_table!` is the table of the FMI 3.0 functions this FMU serves: per row the C name,
//! the generic function's name, the C signature and the code, which converts the raw arguments
//! and calls the safe [`Instance`] through the core's panic guard
//! ([`crate::fmi_core::guard`]: no panic unwinds into the host). [`generic`] holds the table's
//! functions, generic over the [`Model`] type; `export_fmi3!` defines every function of
//! fmi3Functions.h as `#[no_mangle] extern "C"` for the exported model, those of undeclared
//! modes and interfaces refused with the reason.

use super::instance::Instance;
use super::model::Model;
use super::state::{Call, Fmi3};
use super::types::{LogMessageCallback, Status};
use super::variables::Access;
use crate::fmi_core::{self, LogSink, c_string, guard, slice, slice_mut, string};
use crate::fmi2::InstantiateArgs;
use std::ffi::{CString, c_char, c_int, c_void};

/// `fmi3Instance`
pub type InstancePtr = *mut c_void;
/// `fmi3FMUState`
pub type FmuStatePtr = *mut c_void;

/// The host's `logMessage` callback with its `instanceEnvironment`.
struct HostLogger {
    log: Option<LogMessageCallback>,
    env: *mut c_void,
}

// SAFETY: the standard requires the host to call one instance from one thread at a time; the
// environment pointer is only handed back to the host's own callback.
unsafe impl Send for HostLogger {}

impl LogSink for HostLogger {
    fn log(&self, status: Status, category: &str, message: &str) {
        if let Some(log) = self.log {
            let (category, message) = (c_string(category), c_string(message));
            // SAFETY: the host gave this callback for this purpose; both strings are valid
            // NUL-terminated C strings that outlive the call.
            unsafe {
                log(
                    self.env,
                    status as c_int,
                    category.as_ptr(),
                    message.as_ptr(),
                )
            }
        }
    }
}

/// What an `fmi3Instance` points to (the core's box).
pub type InstanceBox<S> = crate::fmi_core::InstanceBox<Fmi3, S>;

/// `fmi3InstantiateCoSimulation`. `eventModeUsed = fmi3True` and required intermediate
/// variables are refused (the FMU declares neither event mode nor intermediate update);
/// `earlyReturnAllowed` is accepted either way (the FMU never returns early);
/// `intermediateUpdate` may be NULL and is never called.
///
/// # Safety
/// Arguments as the standard defines them (NULL allowed where checked).
#[allow(clippy::too_many_arguments)]
unsafe fn instantiate<S: Model>(
    instance_name: *const c_char,
    token: *const c_char,
    resource_path: *const c_char,
    logging_on: u8,
    event_mode_used: u8,
    early_return_allowed: u8,
    required: *const u32,
    n_required: usize,
    env: *mut c_void,
    log: Option<LogMessageCallback>,
) -> InstancePtr {
    let prepare = || -> Result<InstantiateArgs, String> {
        // SAFETY: strings from the host.
        // FMI 3.0: at least one character that is not a white space
        let name = unsafe { string(instance_name) }
            .filter(|n| !n.trim().is_empty())
            .ok_or("instanceName is NULL, empty or only white space")?;
        if event_mode_used != 0 {
            return Err("eventModeUsed = fmi3True, but the FMU has no event mode (hasEventMode = false in modelDescription.xml)".into());
        }
        if n_required > 0 {
            // SAFETY: the host passes n_required references.
            let vrs = unsafe { slice(required, n_required, "", "") }
                .map_or_else(|_| "NULL".to_string(), |v| format!("{v:?}"));
            return Err(format!(
                "nRequiredIntermediateVariables = {n_required} (value references {vrs}), but the FMU provides no intermediate update (providesIntermediateUpdate = false)"
            ));
        }
        // SAFETY: strings from the host.
        let guid = unsafe { string(token) }.ok_or("instantiationToken is NULL")?;
        // SAFETY: strings from the host.
        let resource_dir = unsafe { string(resource_path) }
            .filter(|p| !p.is_empty())
            .map(std::path::PathBuf::from);
        let interface = crate::fmi2::slave::Interface::Fmi3;
        Ok(InstantiateArgs {
            instance_name: name,
            guid,
            resource_dir,
            interface,
        })
    };
    let early = |inst: &Instance<S>| {
        if early_return_allowed != 0 {
            inst.debug("logEvents", || {
                "earlyReturnAllowed = fmi3True: accepted; fmi3DoStep never returns early (mightReturnEarlyFromDoStep = false)".into()
            });
        }
    };
    let sink = HostLogger { log, env };
    fmi_core::instantiate::<Fmi3, S, _>(sink, logging_on != 0, prepare, early)
}

/// `fmi3InstantiateModelExchange` / `fmi3InstantiateScheduledExecution`: NULL, with the
/// reason logged through `log`.
///
/// # Safety
/// `log` NULL or the host's callback.
unsafe fn instantiate_refused(
    function: &'static str,
    env: *mut c_void,
    log: Option<LogMessageCallback>,
) -> InstancePtr {
    let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        HostLogger { log, env }.log(
            Status::Error,
            "logStatusError",
            &format!(
                "{function}: the FMU implements Co-Simulation only (no <ModelExchange> or <ScheduledExecution> in modelDescription.xml); use fmi3InstantiateCoSimulation"
            ),
        )
    }));
    std::ptr::null_mut()
}

/// `fmi3ExitInitializationMode`, `fmi3Terminate`, `fmi3Reset`, and the functions of the modes
/// and interfaces the FMU does not declare (event mode, configuration mode, clocks, Model
/// Exchange, Scheduled Execution): `fmi3Error` with the reason logged.
///
/// # Safety
/// Standard arguments.
pub unsafe fn simple<S: Model>(c: InstancePtr, call: Call) -> c_int {
    // SAFETY: standard arguments.
    unsafe {
        guard::<Fmi3, S>(c, call, |b| {
            Ok(match call {
                Call::ExitInitializationMode => b.inst.exit_initialization_mode(),
                Call::Terminate => b.inst.terminate(),
                Call::Reset => b.inst.reset(),
                _ => b.inst.refuse(call),
            })
        })
    }
}

/// `fmi3Get/Set{T}` of a type no variable has (`Float32`, `Int8`, `UInt8`, `Int16`, `UInt16`,
/// `UInt32`, `UInt64`, `Binary`, `Clock`): `fmi3OK` for an empty call, else `fmi3Error` naming
/// the first value reference.
///
/// # Safety
/// Standard arguments.
pub unsafe fn unserved<S: Model>(
    c: InstancePtr,
    call: Call,
    vr: *const u32,
    nvr: usize,
    nv: usize,
) -> c_int {
    let access = match call {
        Call::Get(a) | Call::Set(a) => a,
        _ => Access::Binary,
    };
    // SAFETY: standard arguments.
    unsafe {
        guard::<Fmi3, S>(c, call, |b| {
            let vrs = slice(vr, nvr, call, "valueReferences")?;
            Ok(b.inst.unserved(call, access, vrs, nv))
        })
    }
}

/// `fmi3GetVariableDependencies`: the dependencies written into the four arrays of `n`.
///
/// # Safety
/// Standard arguments.
unsafe fn dependencies<S: Model>(
    c: InstancePtr,
    dependent: u32,
    e: *mut usize,
    iv: *mut u32,
    ie: *mut usize,
    k: *mut c_int,
    n: usize,
) -> c_int {
    let call = Call::GetVariableDependencies;
    // SAFETY: standard arguments.
    unsafe {
        guard::<Fmi3, S>(c, call, |b| {
            let e = slice_mut(e, n, call, "elementIndicesOfDependent")?;
            let iv = slice_mut(iv, n, call, "independents")?;
            let ie = slice_mut(ie, n, call, "elementIndicesOfIndependents")?;
            let k = slice_mut(k, n, call, "dependencyKinds")?;
            let r = b.inst.dependencies(dependent, n).map(|d| {
                for (j, d) in d.iter().enumerate() {
                    (e[j], iv[j], ie[j], k[j]) =
                        (d.element, d.independent, d.independent_element, d.kind);
                }
            });
            Ok(fmi_core::put(&mut (), r))
        })
    }
}

/// `fmi3DoStep`: `eventHandlingNeeded`, `terminateSimulation` and `earlyReturn` are always
/// fmi3False; `lastSuccessfulTime` is the FMU's time after the call.
///
/// # Safety
/// Standard arguments.
unsafe fn step<S: Model>(
    c: InstancePtr,
    t: f64,
    h: f64,
    flags: [*mut u8; 3],
    last: *mut f64,
) -> c_int {
    let call = Call::DoStep;
    let names = ["eventHandlingNeeded", "terminateSimulation", "earlyReturn"];
    // SAFETY: standard arguments.
    unsafe {
        guard::<Fmi3, S>(c, call, |b| {
            let mut out = Vec::with_capacity(3);
            for (p, name) in flags.into_iter().zip(names) {
                out.push(slice_mut(p, 1, call, name)?);
            }
            let last = slice_mut(last, 1, call, "lastSuccessfulTime")?;
            let (st, t_last) = b.inst.do_step(t, h);
            out.iter_mut().for_each(|o| o[0] = 0);
            last[0] = t_last;
            Ok(st)
        })
    }
}

/// For [`generic::get_boolean`]: `fmi3Boolean` bytes 0 or 1.
fn c_booleans(_: &mut Vec<CString>, vals: Vec<bool>, out: &mut [u8]) {
    out.iter_mut().zip(vals).for_each(|(o, v)| *o = u8::from(v));
}

/// The FMI 3.0 functions the FMU serves, rows `cName generic(C signature) -> type => code;`,
/// for `c_table!` in mode `generic Model` or `export`.
macro_rules! fmi3_table {
    ($($mode:tt)*) => { $crate::fmi_core::c_table! { $($mode)*;
        fmi3InstantiateModelExchange instantiate_model_exchange(_name: *const c_char, _token: *const c_char, _res: *const c_char, _visible: u8, _logging: u8, env: *mut c_void, log: Option<LogMessageCallback>) -> I => instantiate_refused("fmi3InstantiateModelExchange", env, log);
        fmi3InstantiateCoSimulation instantiate_co_simulation(name: *const c_char, token: *const c_char, res: *const c_char, _visible: u8, logging: u8, event_mode_used: u8, early_return_allowed: u8, required: *const Vr, n_required: size_t, env: *mut c_void, log: Option<LogMessageCallback>, _intermediate_update: *const c_void) -> I => instantiate::<S>(name, token, res, logging, event_mode_used, early_return_allowed, required, n_required, env, log);
        fmi3InstantiateScheduledExecution instantiate_scheduled_execution(_name: *const c_char, _token: *const c_char, _res: *const c_char, _visible: u8, _logging: u8, env: *mut c_void, log: Option<LogMessageCallback>, _clock_update: *const c_void, _lock_preemption: *const c_void, _unlock_preemption: *const c_void) -> I => instantiate_refused("fmi3InstantiateScheduledExecution", env, log);
        fmi3EnterInitializationMode enter_initialization_mode(c: I, tol_defined: u8, tol: f64, start: f64, stop_defined: u8, stop: f64) -> c_int => guard::<Fmi3, S>(c, Call::EnterInitializationMode, |b| Ok(b.inst.enter_initialization_mode((tol_defined != 0).then_some(tol), start, (stop_defined != 0).then_some(stop))));
        fmi3ExitInitializationMode exit_initialization_mode(c: I) -> c_int => simple::<S>(c, Call::ExitInitializationMode);
        fmi3Terminate terminate(c: I) -> c_int => simple::<S>(c, Call::Terminate);
        fmi3Reset reset(c: I) -> c_int => simple::<S>(c, Call::Reset);
        fmi3GetFloat64 get_float64(c: I, vr: *const Vr, nvr: size_t, v: *mut f64, nv: size_t) -> c_int => fmi_core::get_values(c, Call::Get(Access::Float64), vr, nvr, v, nv, |i: &mut Instance<S>, r, o| i.get_float64(r, o));
        fmi3SetFloat64 set_float64(c: I, vr: *const Vr, nvr: size_t, v: *const f64, nv: size_t) -> c_int => fmi_core::set_values(c, Call::Set(Access::Float64), vr, nvr, v, nv, |i: &mut Instance<S>, r, x| i.set_float64(r, x));
        fmi3GetInt32 get_int32(c: I, vr: *const Vr, nvr: size_t, v: *mut i32, nv: size_t) -> c_int => fmi_core::get_values(c, Call::Get(Access::Int32), vr, nvr, v, nv, |i: &mut Instance<S>, r, o| i.get_int32(r, o));
        fmi3SetInt32 set_int32(c: I, vr: *const Vr, nvr: size_t, v: *const i32, nv: size_t) -> c_int => fmi_core::set_values(c, Call::Set(Access::Int32), vr, nvr, v, nv, |i: &mut Instance<S>, r, x| i.set_int32(r, x));
        fmi3GetInt64 get_int64(c: I, vr: *const Vr, nvr: size_t, v: *mut i64, nv: size_t) -> c_int => fmi_core::get_values(c, Call::Get(Access::Int64), vr, nvr, v, nv, |i: &mut Instance<S>, r, o| i.get_int64(r, o));
        fmi3SetInt64 set_int64(c: I, vr: *const Vr, nvr: size_t, v: *const i64, nv: size_t) -> c_int => fmi_core::set_values(c, Call::Set(Access::Int64), vr, nvr, v, nv, |i: &mut Instance<S>, r, x| i.set_int64(r, x));
        fmi3GetBoolean get_boolean(c: I, vr: *const Vr, nvr: size_t, v: *mut u8, nv: size_t) -> c_int => fmi_core::get_mapped(c, Call::Get(Access::Boolean), vr, nvr, v, nv, |i: &mut Instance<S>, r, o| i.get_boolean(r, o), c_booleans);
        fmi3SetBoolean set_boolean(c: I, vr: *const Vr, nvr: size_t, v: *const u8, nv: size_t) -> c_int => fmi_core::set_values(c, Call::Set(Access::Boolean), vr, nvr, v, nv, |i: &mut Instance<S>, r, x| i.set_boolean_c(r, x));
        fmi3GetString get_string(c: I, vr: *const Vr, nvr: size_t, v: *mut *const c_char, nv: size_t) -> c_int => fmi_core::get_mapped(c, Call::Get(Access::String), vr, nvr, v, nv, |i: &mut Instance<S>, r, o| i.get_string(r, o), fmi_core::put_strings);
        fmi3SetString set_string(c: I, vr: *const Vr, nvr: size_t, v: *const *const c_char, nv: size_t) -> c_int => fmi_core::set_strings(c, Call::Set(Access::String), vr, nvr, v, nv, |i: &mut Instance<S>, r, x| i.set_string(r, x));
        fmi3GetBinary get_binary(c: I, vr: *const Vr, nvr: size_t, _sizes: *mut size_t, _v: *mut *const u8, nv: size_t) -> c_int => unserved::<S>(c, Call::Get(Access::Binary), vr, nvr, nv);
        fmi3SetBinary set_binary(c: I, vr: *const Vr, nvr: size_t, _sizes: *const size_t, _v: *const *const u8, nv: size_t) -> c_int => unserved::<S>(c, Call::Set(Access::Binary), vr, nvr, nv);
        fmi3GetClock get_clock(c: I, vr: *const Vr, nvr: size_t, _v: *mut u8) -> c_int => unserved::<S>(c, Call::Get(Access::Clock), vr, nvr, nvr);
        fmi3SetClock set_clock(c: I, vr: *const Vr, nvr: size_t, _v: *const u8) -> c_int => unserved::<S>(c, Call::Set(Access::Clock), vr, nvr, nvr);
        fmi3GetNumberOfVariableDependencies get_number_of_variable_dependencies(c: I, vr: Vr, n: *mut size_t) -> c_int => guard::<Fmi3, S>(c, Call::GetNumberOfVariableDependencies, |b| Ok(fmi_core::put(&mut slice_mut(n, 1, Call::GetNumberOfVariableDependencies, "nDependencies")?[0], b.inst.number_of_dependencies(vr))));
        fmi3GetVariableDependencies get_variable_dependencies(c: I, dependent: Vr, element_of_dependent: *mut size_t, independents: *mut Vr, element_of_independents: *mut size_t, kinds: *mut c_int, n: size_t) -> c_int => dependencies::<S>(c, dependent, element_of_dependent, independents, element_of_independents, kinds, n);
        fmi3GetDirectionalDerivative get_directional_derivative(c: I, _unknowns: *const Vr, _n_unknowns: size_t, _knowns: *const Vr, _n_knowns: size_t, _seed: *const f64, _n_seed: size_t, _sensitivity: *mut f64, _n_sensitivity: size_t) -> c_int => fmi_core::unsupported::<Fmi3, S>(c, Call::GetDirectionalDerivative, "providesDirectionalDerivatives is false in modelDescription.xml");
        fmi3GetAdjointDerivative get_adjoint_derivative(c: I, _unknowns: *const Vr, _n_unknowns: size_t, _knowns: *const Vr, _n_knowns: size_t, _seed: *const f64, _n_seed: size_t, _sensitivity: *mut f64, _n_sensitivity: size_t) -> c_int => fmi_core::unsupported::<Fmi3, S>(c, Call::GetAdjointDerivative, "providesAdjointDerivatives is false in modelDescription.xml");
        fmi3GetOutputDerivatives get_output_derivatives(c: I, vr: *const Vr, nvr: size_t, orders: *const i32, v: *mut f64, nv: size_t) -> c_int => guard::<Fmi3, S>(c, Call::GetOutputDerivatives, |b| Ok(b.inst.get_output_derivatives(slice(vr, nvr, Call::GetOutputDerivatives, "valueReferences")?, slice(orders, nvr, Call::GetOutputDerivatives, "orders")?, slice_mut(v, nv, Call::GetOutputDerivatives, "values")?)));
        fmi3DoStep do_step(c: I, t: f64, h: f64, _no_set_prior: u8, event_handling_needed: *mut u8, terminate_simulation: *mut u8, early_return: *mut u8, last_successful_time: *mut f64) -> c_int => step::<S>(c, t, h, [event_handling_needed, terminate_simulation, early_return], last_successful_time);
    } };
}
pub(crate) use fmi3_table;

/// The table's functions, generic over the model type.
pub mod generic {
    use super::InstancePtr as I;
    use super::*;
    use libc::size_t;
    type Vr = u32;

    fmi3_table!(generic Model);
}

/// The `#[no_mangle]` functions of the modes and interfaces the FMU does not declare, each
/// refused with the reason ([`simple`]), and the `fmi3Get/Set{T}` of the numeric types no
/// variable has ([`unserved`]); for `export_fmi3!`, whose names it uses.
macro_rules! refused_fns {
    ($($name:ident($($arg:ident: $t:ty),*) => $call:ident;)* ; $($get:ident, $set:ident, $access:ident: $ty:ty;)*) => {
        $(
            #[doc = concat!("`", stringify!($name), "` (refused with the reason: its mode or interface is not declared)")]
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn $name(c: I, $($arg: $t),*) -> c_int {
                unsafe { $crate::fmi3::ffi::simple::<S>(c, Call::$call) }
            }
        )*
        $(
            #[doc = concat!("`", stringify!($get), "` (no variable has this type)")]
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn $get(c: I, vr: *const Vr, nvr: size_t, _v: *mut $ty, nv: size_t) -> c_int {
                unsafe { $crate::fmi3::ffi::unserved::<S>(c, Call::Get(Access::$access), vr, nvr, nv) }
            }
            #[doc = concat!("`", stringify!($set), "` (no variable has this type)")]
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn $set(c: I, vr: *const Vr, nvr: size_t, _v: *const $ty, nv: size_t) -> c_int {
                unsafe { $crate::fmi3::ffi::unserved::<S>(c, Call::Set(Access::$access), vr, nvr, nv) }
            }
        )*
    };
}
pub(crate) use refused_fns;

/// Define the `#[no_mangle] extern "C"` functions of the FMI 3.0 API (every function of
/// fmi3Functions.h) for one model type. Used once, in `crate::fmu`, for the exported model.
macro_rules! export_fmi3 {
    ($S:ty) => {
        const _: () = {
            // the C types of fmi3PlatformTypes.h: fmi3ValueReference is uint32_t, sizes are
            // size_t, fmi3Boolean / fmi3Clock one-byte bools (u8 here), fmi3Byte uint8_t,
            // fmi3Int32 / fmi3Status / fmi3DependencyKind / fmi3IntervalQualifier int
            use libc::{c_char, c_int, c_void, size_t};
            use $crate::fmi3::ffi::{InstancePtr as I, generic as g};
            use $crate::fmi3::state::Call;
            use $crate::fmi3::types::LogMessageCallback;
            use $crate::fmi3::variables::Access;
            type S = $S;
            type Vr = u32;

            $crate::fmi3::ffi::fmi3_table!(export);
            $crate::fmi_core::common_fns! { $crate::fmi3::state::Fmi3, u8;
                fmi3GetVersion = c"3.0", fmi3SetDebugLogging, fmi3FreeInstance, fmi3GetFMUState,
                fmi3SetFMUState, fmi3FreeFMUState, fmi3SerializedFMUStateSize,
                fmi3SerializeFMUState, fmi3DeserializeFMUState
            }
            $crate::fmi3::ffi::refused_fns! {
                fmi3EnterEventMode() => EnterEventMode;
                fmi3EnterStepMode() => EnterStepMode;
                fmi3EnterConfigurationMode() => EnterConfigurationMode;
                fmi3ExitConfigurationMode() => ExitConfigurationMode;
                fmi3EvaluateDiscreteStates() => EvaluateDiscreteStates;
                fmi3UpdateDiscreteStates(_discrete_states_need_update: *mut u8, _terminate_simulation: *mut u8, _nominals_changed: *mut u8, _values_changed: *mut u8, _next_event_time_defined: *mut u8, _next_event_time: *mut f64) => UpdateDiscreteStates;
                fmi3GetIntervalDecimal(_vr: *const Vr, _nvr: size_t, _v: *mut f64, _q: *mut c_int) => GetIntervalDecimal;
                fmi3GetIntervalFraction(_vr: *const Vr, _nvr: size_t, _counters: *mut u64, _resolutions: *mut u64, _q: *mut c_int) => GetIntervalFraction;
                fmi3GetShiftDecimal(_vr: *const Vr, _nvr: size_t, _v: *mut f64) => GetShiftDecimal;
                fmi3GetShiftFraction(_vr: *const Vr, _nvr: size_t, _counters: *mut u64, _resolutions: *mut u64) => GetShiftFraction;
                fmi3SetIntervalDecimal(_vr: *const Vr, _nvr: size_t, _v: *const f64) => SetIntervalDecimal;
                fmi3SetIntervalFraction(_vr: *const Vr, _nvr: size_t, _counters: *const u64, _resolutions: *const u64) => SetIntervalFraction;
                fmi3SetShiftDecimal(_vr: *const Vr, _nvr: size_t, _v: *const f64) => SetShiftDecimal;
                fmi3SetShiftFraction(_vr: *const Vr, _nvr: size_t, _counters: *const u64, _resolutions: *const u64) => SetShiftFraction;
                fmi3EnterContinuousTimeMode() => EnterContinuousTimeMode;
                fmi3CompletedIntegratorStep(_no_set_prior: u8, _enter_event_mode: *mut u8, _terminate: *mut u8) => CompletedIntegratorStep;
                fmi3SetTime(_t: f64) => SetTime;
                fmi3SetContinuousStates(_x: *const f64, _n: size_t) => SetContinuousStates;
                fmi3GetContinuousStateDerivatives(_dx: *mut f64, _n: size_t) => GetContinuousStateDerivatives;
                fmi3GetEventIndicators(_z: *mut f64, _n: size_t) => GetEventIndicators;
                fmi3GetContinuousStates(_x: *mut f64, _n: size_t) => GetContinuousStates;
                fmi3GetNominalsOfContinuousStates(_x: *mut f64, _n: size_t) => GetNominalsOfContinuousStates;
                fmi3GetNumberOfEventIndicators(_n: *mut size_t) => GetNumberOfEventIndicators;
                fmi3GetNumberOfContinuousStates(_n: *mut size_t) => GetNumberOfContinuousStates;
                fmi3ActivateModelPartition(_clock: Vr, _t: f64) => ActivateModelPartition;
                ;
                fmi3GetFloat32, fmi3SetFloat32, Float32: f32;
                fmi3GetInt8, fmi3SetInt8, Int8: i8;
                fmi3GetUInt8, fmi3SetUInt8, UInt8: u8;
                fmi3GetInt16, fmi3SetInt16, Int16: i16;
                fmi3GetUInt16, fmi3SetUInt16, UInt16: u16;
                fmi3GetUInt32, fmi3SetUInt32, UInt32: u32;
                fmi3GetUInt64, fmi3SetUInt64, UInt64: u64;
            }
        };
    };
}
pub(crate) use export_fmi3;
