//! The C ABI: the only file of the crate with `unsafe` code. The exported functions are declared
//! with the C types of the standard's headers from the `libc` crate (`size_t`, `unsigned int`,
//! `int`, `char`).
//!
//! [`generic`] holds one `unsafe fn` per FMI 2.0 CS function, generic over the [`Slave`] type:
//! it checks and converts the raw arguments, catches every panic (none unwinds into the host),
//! and calls the safe [`Instance`]. The `#[no_mangle] extern "C"` functions at the bottom
//! instantiate them for the exported model; tests can drive the generic functions with a model
//! of their own.

use super::instance::{Fmi2Error, FmuState, Instance};
use super::logging::LogSink;
use super::slave::{InstantiateArgs, Slave};
use super::state::Call;
use super::types::{CallbackFunctions, CallbackLogger, FMI2_CO_SIMULATION, Status, status_kind};
use crate::fmi_common::{c_string, panic_message};
use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};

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
        if let Some(logger) = self.logger {
            let category = c_string(if category.is_empty() {
                "logEvents"
            } else {
                category
            });
            let message = c_string(message);
            // SAFETY: the host gave this callback for this purpose; all strings are valid
            // NUL-terminated C strings that outlive the call; the message goes through "%s".
            unsafe {
                logger(
                    self.env,
                    self.name.as_ptr(),
                    status as c_int,
                    category.as_ptr(),
                    c"%s".as_ptr(),
                    message.as_ptr(),
                )
            }
        }
    }
}

/// What an `fmi2Component` points to.
pub struct InstanceBox<S: Slave> {
    inst: Instance<S>,
    strings: Vec<CString>,
}

fn ret(s: Status) -> c_int {
    s as c_int
}

/// Generic implementations, one per FMI function.
pub mod generic {
    use super::*;

    /// Run `f` on the instance behind `c`, catching panics (logged, reported as `fmi2Error`).
    ///
    /// # Safety
    /// `c` must be NULL or a pointer returned by [`instantiate`] for the same `S` and not freed.
    unsafe fn with<S: Slave>(
        c: Component,
        call: Call,
        f: impl FnOnce(&mut InstanceBox<S>) -> Result<Status, Fmi2Error>,
    ) -> c_int {
        if c.is_null() {
            return ret(Status::Error);
        }
        // SAFETY: guaranteed by the caller (the host passes back what fmi2Instantiate returned).
        let b = unsafe { &mut *(c as *mut InstanceBox<S>) };
        // The state table comes first: a call that is not allowed now is an illegal call
        // sequence whatever its arguments, and changes nothing (a NULL array checked first
        // moved the instance to the error state).
        let r = catch_unwind(AssertUnwindSafe(|| match b.inst.check(call) {
            Err(e) => b.inst.fail(e),
            Ok(()) => match f(b) {
                Ok(s) => s,
                Err(e) => b.inst.fail(e),
            },
        }));
        match r {
            Ok(s) => ret(s),
            Err(p) => {
                let message = panic_message(p.as_ref());
                let r = catch_unwind(AssertUnwindSafe(|| {
                    b.inst.fail(Fmi2Error::Panic {
                        function: call.name(),
                        message,
                    })
                }));
                ret(r.unwrap_or(Status::Fatal))
            }
        }
    }

    /// A slice from a C array; `n = 0` gives an empty slice whatever the pointer.
    ///
    /// # Safety
    /// A non-NULL `p` must point to `n` valid elements.
    unsafe fn slice<'a, T>(
        p: *const T,
        n: usize,
        call: Call,
        argument: &'static str,
    ) -> Result<&'a [T], Fmi2Error> {
        if n == 0 {
            Ok(&[])
        } else if p.is_null() {
            Err(Fmi2Error::NullArgument {
                function: call.name(),
                argument,
                count: n,
            })
        } else {
            // SAFETY: guaranteed by the caller.
            Ok(unsafe { std::slice::from_raw_parts(p, n) })
        }
    }

    /// # Safety
    /// As [`slice`], writable.
    unsafe fn slice_mut<'a, T>(
        p: *mut T,
        n: usize,
        call: Call,
        argument: &'static str,
    ) -> Result<&'a mut [T], Fmi2Error> {
        if n == 0 {
            Ok(&mut [])
        } else if p.is_null() {
            Err(Fmi2Error::NullArgument {
                function: call.name(),
                argument,
                count: n,
            })
        } else {
            // SAFETY: guaranteed by the caller.
            Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
        }
    }

    /// # Safety
    /// `p` NULL or a NUL-terminated string.
    unsafe fn string(p: *const c_char) -> Option<String> {
        if p.is_null() {
            None
        } else {
            // SAFETY: guaranteed by the caller.
            Some(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
        }
    }

    /// `fmi2Instantiate`.
    ///
    /// # Safety
    /// Arguments as the standard defines them (NULL allowed where checked).
    pub unsafe fn instantiate<S: Slave>(
        instance_name: *const c_char,
        fmu_type: c_int,
        guid: *const c_char,
        resource_location: *const c_char,
        functions: *const CallbackFunctions,
        _visible: c_int,
        logging_on: c_int,
    ) -> Component {
        let r = catch_unwind(AssertUnwindSafe(|| {
            if functions.is_null() {
                return std::ptr::null_mut();
            }
            // SAFETY: non-NULL, points to the host's callback struct.
            let cb = unsafe { *functions };
            // SAFETY: strings from the host.
            let name = unsafe { string(instance_name) };
            let sink = HostLogger {
                logger: cb.logger,
                env: cb.component_environment,
                name: c_string(name.as_deref().unwrap_or("")),
            };
            let fail = |msg: String| {
                sink.log(Status::Error, "logStatusError", &msg);
                std::ptr::null_mut()
            };
            let Some(name) = name.filter(|n| !n.is_empty()) else {
                return fail("fmi2Instantiate: instanceName is NULL or empty".into());
            };
            if fmu_type != FMI2_CO_SIMULATION {
                return fail(format!(
                    "fmi2Instantiate: fmuType = {fmu_type}: this FMU supports only fmi2CoSimulation (1)"
                ));
            }
            // SAFETY: strings from the host.
            let Some(guid) = (unsafe { string(guid) }) else {
                return fail("fmi2Instantiate: fmuGUID is NULL".into());
            };
            // SAFETY: strings from the host.
            let resource_dir = match unsafe { string(resource_location) } {
                None => None,
                Some(uri) if uri.is_empty() => None,
                Some(uri) => match super::super::uri::resource_path(&uri) {
                    Ok(p) => Some(p),
                    Err(e) => return fail(format!("fmi2Instantiate: {e}")),
                },
            };
            let args = InstantiateArgs {
                instance_name: name,
                guid,
                resource_dir,
                interface: super::super::slave::Interface::Fmi2,
            };
            match Instance::<S>::instantiate(args, logging_on != 0, Box::new(sink)) {
                Some(inst) => Box::into_raw(Box::new(InstanceBox {
                    inst,
                    strings: Vec::new(),
                })) as Component,
                None => std::ptr::null_mut(),
            }
        }));
        r.unwrap_or(std::ptr::null_mut())
    }

    /// `fmi2FreeInstance`.
    ///
    /// # Safety
    /// `c` NULL or from [`instantiate`]; not used afterwards.
    pub unsafe fn free_instance<S: Slave>(c: Component) {
        if c.is_null() {
            return;
        }
        let _ = catch_unwind(AssertUnwindSafe(|| {
            // SAFETY: from instantiate, and the host does not use it again.
            let mut b = unsafe { Box::from_raw(c as *mut InstanceBox<S>) };
            let _ = b.inst.check_free();
            drop(b);
        }));
    }

    /// `fmi2SetDebugLogging`.
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn set_debug_logging<S: Slave>(
        c: Component,
        on: c_int,
        n: usize,
        categories: *const *const c_char,
    ) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            with::<S>(c, Call::SetDebugLogging, |b| {
                let cats = slice(categories, n, Call::SetDebugLogging, "categories")?;
                let mut names = Vec::with_capacity(n);
                for &p in cats {
                    names.push(string(p).ok_or(Fmi2Error::NullArgument {
                        function: Call::SetDebugLogging.name(),
                        argument: "categories[i]",
                        count: n,
                    })?);
                }
                Ok(b.inst.set_debug_logging(on != 0, &names))
            })
        }
    }

    /// `fmi2SetupExperiment`.
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn setup_experiment<S: Slave>(
        c: Component,
        tol_defined: c_int,
        tol: f64,
        start: f64,
        stop_defined: c_int,
        stop: f64,
    ) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            with::<S>(c, Call::SetupExperiment, |b| {
                Ok(b.inst.setup_experiment(
                    (tol_defined != 0).then_some(tol),
                    start,
                    (stop_defined != 0).then_some(stop),
                ))
            })
        }
    }

    /// `fmi2EnterInitializationMode`, `fmi2ExitInitializationMode`, `fmi2Terminate`,
    /// `fmi2Reset`, `fmi2CancelStep`.
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn simple<S: Slave>(c: Component, call: Call) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            with::<S>(c, call, |b| {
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

    /// `fmi2Get{Real,Integer}`: value arrays whose C type is the instance's own.
    ///
    /// # Safety
    /// Standard arguments.
    unsafe fn get_values<S: Slave, T>(
        c: Component,
        call: Call,
        vr: *const u32,
        n: usize,
        v: *mut T,
        get: impl FnOnce(&mut Instance<S>, &[u32], &mut [T]) -> Status,
    ) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            with::<S>(c, call, |b| {
                let vrs = slice(vr, n, call, "vr")?;
                let out = slice_mut(v, n, call, "value")?;
                Ok(get(&mut b.inst, vrs, out))
            })
        }
    }

    /// `fmi2Set{Real,Integer}`: value arrays whose C type is the instance's own.
    ///
    /// # Safety
    /// Standard arguments.
    unsafe fn set_values<S: Slave, T>(
        c: Component,
        call: Call,
        vr: *const u32,
        n: usize,
        v: *const T,
        set: impl FnOnce(&mut Instance<S>, &[u32], &[T]) -> Status,
    ) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            with::<S>(c, call, |b| {
                let vrs = slice(vr, n, call, "vr")?;
                let vals = slice(v, n, call, "value")?;
                Ok(set(&mut b.inst, vrs, vals))
            })
        }
    }

    /// `fmi2GetReal`.
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn get_real<S: Slave>(c: Component, vr: *const u32, n: usize, v: *mut f64) -> c_int {
        // SAFETY: standard arguments.
        unsafe { get_values::<S, f64>(c, Call::GetReal, vr, n, v, |i, r, o| i.get_real(r, o)) }
    }

    /// `fmi2GetInteger`.
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn get_integer<S: Slave>(
        c: Component,
        vr: *const u32,
        n: usize,
        v: *mut c_int,
    ) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            get_values::<S, c_int>(c, Call::GetInteger, vr, n, v, |i, r, o| i.get_integer(r, o))
        }
    }

    /// `fmi2GetBoolean`.
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn get_boolean<S: Slave>(
        c: Component,
        vr: *const u32,
        n: usize,
        v: *mut c_int,
    ) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            with::<S>(c, Call::GetBoolean, |b| {
                let vrs = slice(vr, n, Call::GetBoolean, "vr")?;
                let out = slice_mut(v, n, Call::GetBoolean, "value")?;
                let mut tmp = vec![false; n];
                let st = b.inst.get_boolean(vrs, &mut tmp);
                for (o, t) in out.iter_mut().zip(tmp) {
                    *o = t as c_int;
                }
                Ok(st)
            })
        }
    }

    /// `fmi2GetString`: the strings stay valid until the next call on this instance.
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn get_string<S: Slave>(
        c: Component,
        vr: *const u32,
        n: usize,
        v: *mut *const c_char,
    ) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            with::<S>(c, Call::GetString, |b| {
                let vrs = slice(vr, n, Call::GetString, "vr")?;
                let out = slice_mut(v, n, Call::GetString, "value")?;
                let mut tmp = vec![String::new(); n];
                let st = b.inst.get_string(vrs, &mut tmp);
                b.strings = tmp.iter().map(|s| c_string(s)).collect();
                for (o, s) in out.iter_mut().zip(&b.strings) {
                    *o = s.as_ptr();
                }
                Ok(st)
            })
        }
    }

    /// `fmi2SetReal`.
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn set_real<S: Slave>(
        c: Component,
        vr: *const u32,
        n: usize,
        v: *const f64,
    ) -> c_int {
        // SAFETY: standard arguments.
        unsafe { set_values::<S, f64>(c, Call::SetReal, vr, n, v, |i, r, x| i.set_real(r, x)) }
    }

    /// `fmi2SetInteger`.
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn set_integer<S: Slave>(
        c: Component,
        vr: *const u32,
        n: usize,
        v: *const c_int,
    ) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            set_values::<S, c_int>(c, Call::SetInteger, vr, n, v, |i, r, x| i.set_integer(r, x))
        }
    }

    /// `fmi2SetBoolean`.
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn set_boolean<S: Slave>(
        c: Component,
        vr: *const u32,
        n: usize,
        v: *const c_int,
    ) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            with::<S>(c, Call::SetBoolean, |b| {
                let vrs = slice(vr, n, Call::SetBoolean, "vr")?;
                let vals = slice(v, n, Call::SetBoolean, "value")?;
                Ok(b.inst.set_boolean_c(vrs, vals))
            })
        }
    }

    /// `fmi2SetString`.
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn set_string<S: Slave>(
        c: Component,
        vr: *const u32,
        n: usize,
        v: *const *const c_char,
    ) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            with::<S>(c, Call::SetString, |b| {
                let vrs = slice(vr, n, Call::SetString, "vr")?;
                let ptrs = slice(v, n, Call::SetString, "value")?;
                let mut vals = Vec::with_capacity(n);
                for &p in ptrs {
                    vals.push(string(p).ok_or(Fmi2Error::NullArgument {
                        function: Call::SetString.name(),
                        argument: "value[i]",
                        count: n,
                    })?);
                }
                let refs: Vec<&str> = vals.iter().map(String::as_str).collect();
                Ok(b.inst.set_string(vrs, &refs))
            })
        }
    }

    /// `fmi2DoStep`.
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn do_step<S: Slave>(c: Component, t: f64, h: f64, _no_set_prior: c_int) -> c_int {
        // SAFETY: standard arguments.
        unsafe { with::<S>(c, Call::DoStep, |b| Ok(b.inst.do_step(t, h))) }
    }

    /// `fmi2GetFMUstate`: a new state, or overwrites `*state` if it is non-NULL.
    ///
    /// # Safety
    /// `state` points to NULL or to a state from this function / [`de_serialize_fmu_state`].
    pub unsafe fn get_fmu_state<S: Slave>(c: Component, state: *mut FmuStatePtr) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            with::<S>(c, Call::GetFmuState, |b| {
                if state.is_null() {
                    return Err(Fmi2Error::NullArgument {
                        function: Call::GetFmuState.name(),
                        argument: "FMUstate",
                        count: 1,
                    });
                }
                match b.inst.get_fmu_state() {
                    Ok(s) => {
                        if (*state).is_null() {
                            *state = Box::into_raw(Box::new(s)) as FmuStatePtr;
                        } else {
                            *(*state as *mut FmuState<S>) = s;
                        }
                        Ok(Status::Ok)
                    }
                    Err(st) => Ok(st),
                }
            })
        }
    }

    /// # Safety
    /// `s` NULL or a state pointer of this FMU.
    unsafe fn state_ref<'a, S: Slave>(
        s: FmuStatePtr,
        call: Call,
    ) -> Result<&'a mut FmuState<S>, Fmi2Error> {
        if s.is_null() {
            Err(Fmi2Error::NullArgument {
                function: call.name(),
                argument: "FMUstate",
                count: 1,
            })
        } else {
            // SAFETY: guaranteed by the caller.
            Ok(unsafe { &mut *(s as *mut FmuState<S>) })
        }
    }

    /// `fmi2SetFMUstate`.
    ///
    /// # Safety
    /// `state` a state pointer of this FMU.
    pub unsafe fn set_fmu_state<S: Slave>(c: Component, state: FmuStatePtr) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            with::<S>(c, Call::SetFmuState, |b| {
                let s = state_ref::<S>(state, Call::SetFmuState)?;
                Ok(b.inst.set_fmu_state(s))
            })
        }
    }

    /// `fmi2FreeFMUstate`: frees `*state` and sets it to NULL.
    ///
    /// # Safety
    /// `state` NULL or pointing to NULL or to a state pointer of this FMU.
    pub unsafe fn free_fmu_state<S: Slave>(c: Component, state: *mut FmuStatePtr) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            with::<S>(c, Call::FreeFmuState, |b| {
                let st = b.inst.check_free_fmu_state();
                if st == Status::Ok && !state.is_null() && !(*state).is_null() {
                    drop(Box::from_raw(*state as *mut FmuState<S>));
                    *state = std::ptr::null_mut();
                }
                Ok(st)
            })
        }
    }

    /// `fmi2SerializedFMUstateSize`.
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn serialized_fmu_state_size<S: Slave>(
        c: Component,
        state: FmuStatePtr,
        size: *mut usize,
    ) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            with::<S>(c, Call::SerializedFmuStateSize, |b| {
                let s = state_ref::<S>(state, Call::SerializedFmuStateSize)?;
                let out = slice_mut(size, 1, Call::SerializedFmuStateSize, "size")?;
                match b.inst.serialized_size(s) {
                    Ok(n) => {
                        out[0] = n;
                        Ok(Status::Ok)
                    }
                    Err(st) => Ok(st),
                }
            })
        }
    }

    /// `fmi2SerializeFMUstate`.
    ///
    /// # Safety
    /// `bytes` has room for `size` bytes.
    pub unsafe fn serialize_fmu_state<S: Slave>(
        c: Component,
        state: FmuStatePtr,
        bytes: *mut u8,
        size: usize,
    ) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            with::<S>(c, Call::SerializeFmuState, |b| {
                let s = state_ref::<S>(state, Call::SerializeFmuState)?;
                let buf = slice_mut(bytes, size, Call::SerializeFmuState, "serializedState")?;
                Ok(b.inst.serialize(s, buf))
            })
        }
    }

    /// `fmi2DeSerializeFMUstate`: a new state, or overwrites `*state` if non-NULL.
    ///
    /// # Safety
    /// `bytes` holds `size` bytes; `state` as in [`get_fmu_state`].
    pub unsafe fn de_serialize_fmu_state<S: Slave>(
        c: Component,
        bytes: *const u8,
        size: usize,
        state: *mut FmuStatePtr,
    ) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            with::<S>(c, Call::DeSerializeFmuState, |b| {
                let data = slice(bytes, size, Call::DeSerializeFmuState, "serializedState")?;
                if state.is_null() {
                    return Err(Fmi2Error::NullArgument {
                        function: Call::DeSerializeFmuState.name(),
                        argument: "FMUstate",
                        count: 1,
                    });
                }
                match b.inst.deserialize(data) {
                    Ok(s) => {
                        if (*state).is_null() {
                            *state = Box::into_raw(Box::new(s)) as FmuStatePtr;
                        } else {
                            *(*state as *mut FmuState<S>) = s;
                        }
                        Ok(Status::Ok)
                    }
                    Err(st) => Ok(st),
                }
            })
        }
    }

    /// `fmi2SetRealInputDerivatives`.
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn set_real_input_derivatives<S: Slave>(
        c: Component,
        vr: *const u32,
        n: usize,
        order: *const c_int,
        v: *const f64,
    ) -> c_int {
        let call = Call::SetRealInputDerivatives;
        // SAFETY: standard arguments.
        unsafe {
            with::<S>(c, call, |b| {
                let vrs = slice(vr, n, call, "vr")?;
                let orders = slice(order, n, call, "order")?;
                let vals = slice(v, n, call, "value")?;
                Ok(b.inst.set_real_input_derivatives(vrs, orders, vals))
            })
        }
    }

    /// `fmi2GetRealOutputDerivatives`.
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn get_real_output_derivatives<S: Slave>(
        c: Component,
        vr: *const u32,
        n: usize,
        order: *const c_int,
        v: *mut f64,
    ) -> c_int {
        let call = Call::GetRealOutputDerivatives;
        // SAFETY: standard arguments.
        unsafe {
            with::<S>(c, call, |b| {
                let vrs = slice(vr, n, call, "vr")?;
                let orders = slice(order, n, call, "order")?;
                let out = slice_mut(v, n, call, "value")?;
                Ok(b.inst.get_real_output_derivatives(vrs, orders, out))
            })
        }
    }

    /// A declared-false capability (directional derivatives).
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn unsupported<S: Slave>(c: Component, call: Call, reason: &'static str) -> c_int {
        // SAFETY: standard arguments.
        unsafe { with::<S>(c, call, |b| Ok(b.inst.unsupported(call, reason))) }
    }

    /// `fmi2GetStatus`, `fmi2GetIntegerStatus`, `fmi2GetStringStatus` (never available).
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn status_unavailable<S: Slave>(c: Component, call: Call, kind: c_int) -> c_int {
        // SAFETY: standard arguments.
        unsafe { with::<S>(c, call, |b| Ok(b.inst.status_unavailable(call, kind))) }
    }

    /// `fmi2GetRealStatus`.
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn get_real_status<S: Slave>(c: Component, kind: c_int, v: *mut f64) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            with::<S>(c, Call::GetRealStatus, |b| {
                if kind != status_kind::LAST_SUCCESSFUL_TIME {
                    return Ok(b.inst.status_unavailable(Call::GetRealStatus, kind));
                }
                let out = slice_mut(v, 1, Call::GetRealStatus, "value")?;
                match b.inst.last_successful_time() {
                    Ok(t) => {
                        out[0] = t;
                        Ok(Status::Ok)
                    }
                    Err(st) => Ok(st),
                }
            })
        }
    }

    /// `fmi2GetBooleanStatus`.
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn get_boolean_status<S: Slave>(c: Component, kind: c_int, v: *mut c_int) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            with::<S>(c, Call::GetBooleanStatus, |b| {
                if kind != status_kind::TERMINATED {
                    return Ok(b.inst.status_unavailable(Call::GetBooleanStatus, kind));
                }
                let out = slice_mut(v, 1, Call::GetBooleanStatus, "value")?;
                match b.inst.terminated_status() {
                    Ok(t) => {
                        out[0] = t as c_int;
                        Ok(Status::Ok)
                    }
                    Err(st) => Ok(st),
                }
            })
        }
    }
}

/// Define the 34 `#[no_mangle] extern "C"` FMI 2.0 CS functions for one slave type. Used once,
/// below, for the exported model.
macro_rules! export_fmi2 {
    ($S:ty) => {
        const _: () = {
            // the C types of fmi2TypesPlatform.h / fmi2FunctionTypes.h: fmi2ValueReference is
            // unsigned int, array lengths are size_t (libc's aliases, so the generic functions'
            // u32 / usize take them as they are)
            use libc::{c_char, c_int, c_uint, size_t};
            use $crate::fmi2::ffi::{Component, FmuStatePtr, generic as g};
            use $crate::fmi2::state::Call;
            use $crate::fmi2::types::CallbackFunctions;
            type S = $S;
            const NO_DIRECTIONAL: &str =
                "providesDirectionalDerivative is false in modelDescription.xml";

            /// `fmi2GetTypesPlatform`
            #[unsafe(no_mangle)]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
                c"default".as_ptr()
            }
            /// `fmi2GetVersion`
            #[unsafe(no_mangle)]
            pub extern "C" fn fmi2GetVersion() -> *const c_char {
                c"2.0".as_ptr()
            }
            /// `fmi2SetDebugLogging`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: Component,
                on: c_int,
                n: size_t,
                cats: *const *const c_char,
            ) -> c_int {
                unsafe { g::set_debug_logging::<S>(c, on, n, cats) }
            }
            /// `fmi2Instantiate`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Instantiate(
                name: *const c_char,
                ty: c_int,
                guid: *const c_char,
                res: *const c_char,
                f: *const CallbackFunctions,
                visible: c_int,
                logging: c_int,
            ) -> Component {
                unsafe { g::instantiate::<S>(name, ty, guid, res, f, visible, logging) }
            }
            /// `fmi2FreeInstance`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2FreeInstance(c: Component) {
                unsafe { g::free_instance::<S>(c) }
            }
            /// `fmi2SetupExperiment`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: Component,
                td: c_int,
                tol: f64,
                start: f64,
                sd: c_int,
                stop: f64,
            ) -> c_int {
                unsafe { g::setup_experiment::<S>(c, td, tol, start, sd, stop) }
            }
            /// `fmi2EnterInitializationMode`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Component) -> c_int {
                unsafe { g::simple::<S>(c, Call::EnterInitializationMode) }
            }
            /// `fmi2ExitInitializationMode`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Component) -> c_int {
                unsafe { g::simple::<S>(c, Call::ExitInitializationMode) }
            }
            /// `fmi2Terminate`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Terminate(c: Component) -> c_int {
                unsafe { g::simple::<S>(c, Call::Terminate) }
            }
            /// `fmi2Reset`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2Reset(c: Component) -> c_int {
                unsafe { g::simple::<S>(c, Call::Reset) }
            }
            /// `fmi2GetReal`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetReal(
                c: Component,
                vr: *const c_uint,
                n: size_t,
                v: *mut f64,
            ) -> c_int {
                unsafe { g::get_real::<S>(c, vr, n, v) }
            }
            /// `fmi2GetInteger`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: Component,
                vr: *const c_uint,
                n: size_t,
                v: *mut c_int,
            ) -> c_int {
                unsafe { g::get_integer::<S>(c, vr, n, v) }
            }
            /// `fmi2GetBoolean`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: Component,
                vr: *const c_uint,
                n: size_t,
                v: *mut c_int,
            ) -> c_int {
                unsafe { g::get_boolean::<S>(c, vr, n, v) }
            }
            /// `fmi2GetString`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetString(
                c: Component,
                vr: *const c_uint,
                n: size_t,
                v: *mut *const c_char,
            ) -> c_int {
                unsafe { g::get_string::<S>(c, vr, n, v) }
            }
            /// `fmi2SetReal`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetReal(
                c: Component,
                vr: *const c_uint,
                n: size_t,
                v: *const f64,
            ) -> c_int {
                unsafe { g::set_real::<S>(c, vr, n, v) }
            }
            /// `fmi2SetInteger`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: Component,
                vr: *const c_uint,
                n: size_t,
                v: *const c_int,
            ) -> c_int {
                unsafe { g::set_integer::<S>(c, vr, n, v) }
            }
            /// `fmi2SetBoolean`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: Component,
                vr: *const c_uint,
                n: size_t,
                v: *const c_int,
            ) -> c_int {
                unsafe { g::set_boolean::<S>(c, vr, n, v) }
            }
            /// `fmi2SetString`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetString(
                c: Component,
                vr: *const c_uint,
                n: size_t,
                v: *const *const c_char,
            ) -> c_int {
                unsafe { g::set_string::<S>(c, vr, n, v) }
            }
            /// `fmi2GetFMUstate`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetFMUstate(c: Component, s: *mut FmuStatePtr) -> c_int {
                unsafe { g::get_fmu_state::<S>(c, s) }
            }
            /// `fmi2SetFMUstate`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetFMUstate(c: Component, s: FmuStatePtr) -> c_int {
                unsafe { g::set_fmu_state::<S>(c, s) }
            }
            /// `fmi2FreeFMUstate`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2FreeFMUstate(c: Component, s: *mut FmuStatePtr) -> c_int {
                unsafe { g::free_fmu_state::<S>(c, s) }
            }
            /// `fmi2SerializedFMUstateSize`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: Component,
                s: FmuStatePtr,
                n: *mut size_t,
            ) -> c_int {
                unsafe { g::serialized_fmu_state_size::<S>(c, s, n) }
            }
            /// `fmi2SerializeFMUstate`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: Component,
                s: FmuStatePtr,
                b: *mut u8,
                n: size_t,
            ) -> c_int {
                unsafe { g::serialize_fmu_state::<S>(c, s, b, n) }
            }
            /// `fmi2DeSerializeFMUstate`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: Component,
                b: *const u8,
                n: size_t,
                s: *mut FmuStatePtr,
            ) -> c_int {
                unsafe { g::de_serialize_fmu_state::<S>(c, b, n, s) }
            }
            /// `fmi2GetDirectionalDerivative` (not provided)
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: Component,
                _u: *const c_uint,
                _nu: size_t,
                _k: *const c_uint,
                _nk: size_t,
                _dk: *const f64,
                _du: *mut f64,
            ) -> c_int {
                unsafe { g::unsupported::<S>(c, Call::GetDirectionalDerivative, NO_DIRECTIONAL) }
            }
            /// `fmi2SetRealInputDerivatives`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: Component,
                vr: *const c_uint,
                n: size_t,
                o: *const c_int,
                v: *const f64,
            ) -> c_int {
                unsafe { g::set_real_input_derivatives::<S>(c, vr, n, o, v) }
            }
            /// `fmi2GetRealOutputDerivatives`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: Component,
                vr: *const c_uint,
                n: size_t,
                o: *const c_int,
                v: *mut f64,
            ) -> c_int {
                unsafe { g::get_real_output_derivatives::<S>(c, vr, n, o, v) }
            }
            /// `fmi2DoStep`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2DoStep(c: Component, t: f64, h: f64, nsp: c_int) -> c_int {
                unsafe { g::do_step::<S>(c, t, h, nsp) }
            }
            /// `fmi2CancelStep`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2CancelStep(c: Component) -> c_int {
                unsafe { g::simple::<S>(c, Call::CancelStep) }
            }
            /// `fmi2GetStatus`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetStatus(
                c: Component,
                k: c_int,
                _v: *mut c_int,
            ) -> c_int {
                unsafe { g::status_unavailable::<S>(c, Call::GetStatus, k) }
            }
            /// `fmi2GetRealStatus`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetRealStatus(
                c: Component,
                k: c_int,
                v: *mut f64,
            ) -> c_int {
                unsafe { g::get_real_status::<S>(c, k, v) }
            }
            /// `fmi2GetIntegerStatus`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: Component,
                k: c_int,
                _v: *mut c_int,
            ) -> c_int {
                unsafe { g::status_unavailable::<S>(c, Call::GetIntegerStatus, k) }
            }
            /// `fmi2GetBooleanStatus`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: Component,
                k: c_int,
                v: *mut c_int,
            ) -> c_int {
                unsafe { g::get_boolean_status::<S>(c, k, v) }
            }
            /// `fmi2GetStringStatus`
            #[unsafe(no_mangle)]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: Component,
                k: c_int,
                _v: *mut *const c_char,
            ) -> c_int {
                unsafe { g::status_unavailable::<S>(c, Call::GetStringStatus, k) }
            }
        };
    };
}
pub(crate) use export_fmi2;
