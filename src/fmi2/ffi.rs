//! The FMI 2.0 C ABI. The functions are declared with the C types of the standard's headers
//! from the `libc` crate (`size_t`, `unsigned int`, `int`, `char`).
//!
//! `fmi2_table!` is the table of the FMI 2.0 CS functions: per row the C name, the generic
//! function's name, the C signature and the code, which converts the raw arguments and calls
//! the safe [`Instance`] through the core's panic guard ([`crate::fmi_core::guard`]: no panic
//! unwinds into the host). [`generic`] holds the table's functions, generic over the
//! [`Slave`] type, so that tests can drive them with a model of their own; `export_fmi2!`
//! defines the `#[no_mangle] extern "C"` functions for the exported model.

use super::instance::Instance;
use super::slave::{InstantiateArgs, Slave};
use super::state::{Call, Fmi2};
use super::types::{CallbackFunctions, CallbackLogger, FMI2_CO_SIMULATION, Status, status_kind};
use crate::fmi_core::{self, LogSink, c_string, guard, slice_mut, string};
use std::ffi::{CString, c_char, c_int, c_void};

/// `fmi2Component`
pub type Component = *mut c_void;
/// `fmi2FMUstate`
pub type FmuStatePtr = *mut c_void;

/// The host's logger, called as `logger(env, instanceName, status, category, "%s", message)`.
struct HostLogger {
    logger: Option<CallbackLogger>,
    env: *mut c_void,
    name: CString,
}

// SAFETY: the standard requires the host to call one instance from one thread at a time; the
// environment pointer is only handed back to the host's own callback.
unsafe impl Send for HostLogger {}

impl LogSink for HostLogger {
    fn log(&self, status: Status, category: &str, message: &str) {
        let Some(logger) = self.logger else { return };
        let (category, message) = (c_string(category), c_string(message));
        // SAFETY: the host gave this callback for this purpose; all strings are valid
        // NUL-terminated C strings that outlive the call; the message goes through "%s".
        unsafe {
            let name = self.name.as_ptr();
            logger(
                self.env,
                name,
                status as c_int,
                category.as_ptr(),
                c"%s".as_ptr(),
                message.as_ptr(),
            )
        }
    }
}

/// What an `fmi2Component` points to (the core's box).
pub type InstanceBox<S> = crate::fmi_core::InstanceBox<Fmi2, S>;

/// `fmi2Instantiate`: NULL (the reason logged) for an empty name, another `fmuType` than
/// `fmi2CoSimulation`, a NULL `fmuGUID` or a `fmuResourceLocation` that is no local file URI.
///
/// # Safety
/// Arguments as the standard defines them (NULL allowed where checked).
unsafe fn instantiate<S: Slave>(
    instance_name: *const c_char,
    fmu_type: c_int,
    guid: *const c_char,
    resource_location: *const c_char,
    functions: *const CallbackFunctions,
    logging_on: c_int,
) -> Component {
    if functions.is_null() {
        return std::ptr::null_mut();
    }
    // SAFETY: non-NULL, points to the host's callback struct; strings from the host.
    let (cb, name) = unsafe { (*functions, string(instance_name)) };
    let sink = HostLogger {
        logger: cb.logger,
        env: cb.component_environment,
        name: c_string(name.as_deref().unwrap_or("")),
    };
    let prepare = || -> Result<InstantiateArgs, String> {
        let name = name
            .filter(|n| !n.is_empty())
            .ok_or("instanceName is NULL or empty")?;
        if fmu_type != FMI2_CO_SIMULATION {
            return Err(format!(
                "fmuType = {fmu_type}: this FMU supports only fmi2CoSimulation (1)"
            ));
        }
        // SAFETY: strings from the host.
        let guid = unsafe { string(guid) }.ok_or("fmuGUID is NULL")?;
        // SAFETY: strings from the host.
        let resource_dir = match unsafe { string(resource_location) } {
            Some(uri) if !uri.is_empty() => {
                Some(super::uri::resource_path(&uri).map_err(|e| e.to_string())?)
            }
            _ => None,
        };
        let interface = super::slave::Interface::Fmi2;
        Ok(InstantiateArgs {
            instance_name: name,
            guid,
            resource_dir,
            interface,
        })
    };
    fmi_core::instantiate::<Fmi2, S, _>(sink, logging_on != 0, prepare, |_| {})
}

/// `fmi2Get{Real,Boolean}Status` of kind `want`: `get`'s value; other kinds are not available.
///
/// # Safety
/// Standard arguments.
unsafe fn status<S: Slave, T>(
    c: Component,
    call: Call,
    kind: c_int,
    want: c_int,
    v: *mut T,
    get: impl FnOnce(&mut Instance<S>) -> Result<T, Status>,
) -> c_int {
    // SAFETY: standard arguments.
    unsafe {
        guard::<Fmi2, S>(c, call, |b| {
            if kind != want {
                return Ok(b.inst.status_unavailable(call, kind));
            }
            let out = slice_mut(v, 1, call, "value")?;
            Ok(fmi_core::put(&mut out[0], get(&mut b.inst)))
        })
    }
}

/// For [`generic::get_boolean`]: `fmi2Boolean`s.
fn c_booleans(_: &mut Vec<CString>, vals: Vec<bool>, out: &mut [c_int]) {
    out.iter_mut().zip(vals).for_each(|(o, v)| *o = v as c_int);
}

/// The FMI 2.0 CS functions that take an instance or create one, rows `cName generic(C
/// signature) -> c_int => code;`, for `c_table!` in mode `generic Slave` or `export`.
macro_rules! fmi2_table {
    ($($mode:tt)*) => { $crate::fmi_core::c_table! { $($mode)*;
        fmi2Instantiate instantiate(name: *const c_char, ty: c_int, guid: *const c_char, res: *const c_char, f: *const CallbackFunctions, _visible: c_int, logging: c_int) -> Component => super::instantiate::<S>(name, ty, guid, res, f, logging);
        fmi2SetupExperiment setup_experiment(c: Component, tol_defined: c_int, tol: f64, start: f64, stop_defined: c_int, stop: f64) -> c_int => guard::<Fmi2, S>(c, Call::SetupExperiment, |b| Ok(b.inst.setup_experiment((tol_defined != 0).then_some(tol), start, (stop_defined != 0).then_some(stop))));
        fmi2EnterInitializationMode enter_initialization_mode(c: Component) -> c_int => simple::<S>(c, Call::EnterInitializationMode);
        fmi2ExitInitializationMode exit_initialization_mode(c: Component) -> c_int => simple::<S>(c, Call::ExitInitializationMode);
        fmi2Terminate terminate(c: Component) -> c_int => simple::<S>(c, Call::Terminate);
        fmi2Reset reset(c: Component) -> c_int => simple::<S>(c, Call::Reset);
        fmi2GetReal get_real(c: Component, vr: *const c_uint, n: size_t, v: *mut f64) -> c_int => fmi_core::get_values(c, Call::GetReal, vr, n, v, n, |i: &mut Instance<S>, r, o| i.get_real(r, o));
        fmi2GetInteger get_integer(c: Component, vr: *const c_uint, n: size_t, v: *mut c_int) -> c_int => fmi_core::get_values(c, Call::GetInteger, vr, n, v, n, |i: &mut Instance<S>, r, o| i.get_integer(r, o));
        fmi2GetBoolean get_boolean(c: Component, vr: *const c_uint, n: size_t, v: *mut c_int) -> c_int => fmi_core::get_mapped(c, Call::GetBoolean, vr, n, v, n, |i: &mut Instance<S>, r, o| i.get_boolean(r, o), c_booleans);
        fmi2GetString get_string(c: Component, vr: *const c_uint, n: size_t, v: *mut *const c_char) -> c_int => fmi_core::get_mapped(c, Call::GetString, vr, n, v, n, |i: &mut Instance<S>, r, o| i.get_string(r, o), fmi_core::put_strings);
        fmi2SetReal set_real(c: Component, vr: *const c_uint, n: size_t, v: *const f64) -> c_int => fmi_core::set_values(c, Call::SetReal, vr, n, v, n, |i: &mut Instance<S>, r, x| i.set_real(r, x));
        fmi2SetInteger set_integer(c: Component, vr: *const c_uint, n: size_t, v: *const c_int) -> c_int => fmi_core::set_values(c, Call::SetInteger, vr, n, v, n, |i: &mut Instance<S>, r, x| i.set_integer(r, x));
        fmi2SetBoolean set_boolean(c: Component, vr: *const c_uint, n: size_t, v: *const c_int) -> c_int => fmi_core::set_values(c, Call::SetBoolean, vr, n, v, n, |i: &mut Instance<S>, r, x| i.set_boolean_c(r, x));
        fmi2SetString set_string(c: Component, vr: *const c_uint, n: size_t, v: *const *const c_char) -> c_int => fmi_core::set_strings(c, Call::SetString, vr, n, v, n, |i: &mut Instance<S>, r, x| i.set_string(r, x));
        fmi2GetDirectionalDerivative get_directional_derivative(c: Component, _u: *const c_uint, _nu: size_t, _k: *const c_uint, _nk: size_t, _dk: *const f64, _du: *mut f64) -> c_int => fmi_core::unsupported::<Fmi2, S>(c, Call::GetDirectionalDerivative, "providesDirectionalDerivative is false in modelDescription.xml");
        fmi2SetRealInputDerivatives set_real_input_derivatives(c: Component, vr: *const c_uint, n: size_t, o: *const c_int, v: *const f64) -> c_int => guard::<Fmi2, S>(c, Call::SetRealInputDerivatives, |b| Ok(b.inst.set_real_input_derivatives(slice(vr, n, Call::SetRealInputDerivatives, "vr")?, slice(o, n, Call::SetRealInputDerivatives, "order")?, slice(v, n, Call::SetRealInputDerivatives, "value")?)));
        fmi2GetRealOutputDerivatives get_real_output_derivatives(c: Component, vr: *const c_uint, n: size_t, o: *const c_int, v: *mut f64) -> c_int => guard::<Fmi2, S>(c, Call::GetRealOutputDerivatives, |b| Ok(b.inst.get_real_output_derivatives(slice(vr, n, Call::GetRealOutputDerivatives, "vr")?, slice(o, n, Call::GetRealOutputDerivatives, "order")?, slice_mut(v, n, Call::GetRealOutputDerivatives, "value")?)));
        fmi2DoStep do_step(c: Component, t: f64, h: f64, _no_set_prior: c_int) -> c_int => guard::<Fmi2, S>(c, Call::DoStep, |b| Ok(b.inst.do_step(t, h)));
        fmi2CancelStep cancel_step(c: Component) -> c_int => simple::<S>(c, Call::CancelStep);
        fmi2GetStatus get_status(c: Component, k: c_int, _v: *mut c_int) -> c_int => guard::<Fmi2, S>(c, Call::GetStatus, |b| Ok(b.inst.status_unavailable(Call::GetStatus, k)));
        fmi2GetRealStatus get_real_status(c: Component, k: c_int, v: *mut f64) -> c_int => status(c, Call::GetRealStatus, k, status_kind::LAST_SUCCESSFUL_TIME, v, |i: &mut Instance<S>| i.last_successful_time());
        fmi2GetIntegerStatus get_integer_status(c: Component, k: c_int, _v: *mut c_int) -> c_int => guard::<Fmi2, S>(c, Call::GetIntegerStatus, |b| Ok(b.inst.status_unavailable(Call::GetIntegerStatus, k)));
        fmi2GetBooleanStatus get_boolean_status(c: Component, k: c_int, v: *mut c_int) -> c_int => status(c, Call::GetBooleanStatus, k, status_kind::TERMINATED, v, |i: &mut Instance<S>| i.terminated_status().map(c_int::from));
        fmi2GetStringStatus get_string_status(c: Component, k: c_int, _v: *mut *const c_char) -> c_int => guard::<Fmi2, S>(c, Call::GetStringStatus, |b| Ok(b.inst.status_unavailable(Call::GetStringStatus, k)));
    } };
}
pub(crate) use fmi2_table;

/// The table's functions, generic over the model type, and `fmi2FreeInstance`.
pub mod generic {
    use super::*;
    use crate::fmi_core::slice;
    use libc::{c_uint, size_t};

    fmi2_table!(generic Slave);

    /// `fmi2EnterInitializationMode`, `fmi2ExitInitializationMode`, `fmi2Terminate`, `fmi2Reset`,
    /// `fmi2CancelStep`.
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn simple<S: Slave>(c: Component, call: Call) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            guard::<Fmi2, S>(c, call, |b| {
                Ok(match call {
                    Call::EnterInitializationMode => b.inst.enter_initialization_mode(),
                    Call::ExitInitializationMode => b.inst.exit_initialization_mode(),
                    Call::Terminate => b.inst.terminate(),
                    Call::Reset => b.inst.reset(),
                    _ => b.inst.unsupported(call, "steps are synchronous"),
                })
            })
        }
    }

    /// `fmi2FreeInstance`.
    ///
    /// # Safety
    /// `c` NULL or from [`instantiate`]; not used afterwards.
    pub unsafe fn free_instance<S: Slave>(c: Component) {
        // SAFETY: guaranteed by the caller.
        unsafe { crate::fmi_core::free_instance::<Fmi2, S>(c) }
    }
}

/// Define the 34 `#[no_mangle] extern "C"` FMI 2.0 CS functions for one slave type. Used once,
/// in `crate::fmu`, for the exported model.
macro_rules! export_fmi2 {
    ($S:ty) => {
        const _: () = {
            // the C types of fmi2TypesPlatform.h / fmi2FunctionTypes.h: fmi2ValueReference is
            // unsigned int, array lengths are size_t (libc's aliases, so the generic functions'
            // u32 / usize take them as they are)
            use libc::{c_char, c_int, c_uint, size_t};
            use $crate::fmi2::ffi::{Component, generic as g};
            use $crate::fmi2::types::CallbackFunctions;
            type S = $S;

            /// `fmi2GetTypesPlatform`
            #[unsafe(no_mangle)]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
                c"default".as_ptr()
            }
            $crate::fmi2::ffi::fmi2_table!(export);
            $crate::fmi_core::common_fns! { $crate::fmi2::state::Fmi2, c_int;
                fmi2GetVersion = c"2.0", fmi2SetDebugLogging, fmi2FreeInstance, fmi2GetFMUstate,
                fmi2SetFMUstate, fmi2FreeFMUstate, fmi2SerializedFMUstateSize,
                fmi2SerializeFMUstate, fmi2DeSerializeFMUstate
            }
        };
    };
}
pub(crate) use export_fmi2;
