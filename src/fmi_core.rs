//! The one FMI core behind the FMI 2.0 and FMI 3.0 layers, independent of the FMI version and
//! of the model:
//!
//! - [`Status`], the status codes both versions share (0–4; `Pending` is FMI 2 only);
//! - the logger: [`LogSink`], the categories and the [`LogFilter`], and the rule of which
//!   message reaches the host ([`Instance::report`]);
//! - [`Version`]: what a version contributes, its state table as data;
//! - [`Instance`]: the lifecycle (state checks, transitions, the error states, the experiment's
//!   checks, the step's checks), the FMU-state envelope, written once; each version adds its
//!   own calls in an `impl` of `Instance<ItsVersion, S>`;
//! - the C-ABI helpers both `extern "C"` layers use: the panic guard [`guard`], [`slice()`],
//!   [`slice_mut`], [`string`], [`c_string`], [`panic_message`].
//!
//! The serialized FMU-state envelope: magic (8 bytes), envelope format (`u32`), state code
//! (`u8`), the experiment's stop time (`f64`, NaN when none was defined), payload length
//! (`u64`), the model's payload bytes, CRC-32 (IEEE) of everything before it. All numbers
//! little-endian.

use crate::fmi2::{InstantiateArgs, Slave, SlaveError};
use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::fmt;
use std::panic::{AssertUnwindSafe, catch_unwind};

/// `fmi2Status` / `fmi3Status` as a Rust enum; `as i32` gives the C value (the same in both).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(i32)]
pub enum Status {
    /// `fmiXOK`
    Ok = 0,
    /// `fmiXWarning`
    Warning = 1,
    /// `fmiXDiscard`
    Discard = 2,
    /// `fmiXError`
    Error = 3,
    /// `fmiXFatal`
    Fatal = 4,
    /// `fmi2Pending` (FMI 2 only; never returned: steps are synchronous)
    Pending = 5,
}

/// `s` as a C string for the host (an interior NUL, which C cannot carry, becomes U+FFFD).
pub fn c_string(s: &str) -> CString {
    CString::new(s.replace('\0', "\u{FFFD}")).unwrap_or_default()
}

/// The text of a caught panic's payload (logged to the host instead of unwinding into it).
pub fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic payload".to_string()
    }
}

/// A version's states from rows `Variant = "the standard's name",`: the enum, its names
/// (`Display`), its one-byte codes (the row's index, stable: serialized FMU states) and its bit
/// in the masks of the state table.
macro_rules! phases {
    ($(#[$m:meta])* $E:ident { $($(#[$vm:meta])* $v:ident = $n:literal,)* }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $E { $($(#[$vm])* $v,)* }
        impl $E {
            /// Every state, in the order of the codes.
            pub const ALL: &'static [$E] = &[$($E::$v),*];
            /// The standard's name of the state.
            pub fn name(self) -> &'static str { match self { $($E::$v => $n),* } }
            /// Stable one-byte code (serialized FMU states).
            pub fn code(self) -> u8 { self as u8 }
            /// Inverse of [`Self::code`].
            pub fn from_code(c: u8) -> Option<$E> { Self::ALL.get(c as usize).copied() }
            const fn bit(self) -> u16 { 1 << (self as u16) }
        }
        impl std::fmt::Display for $E {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result { f.write_str(self.name()) }
        }
    };
}
pub(crate) use phases;

/// A version's functions from a list of `Variant` (`Variant(a: T)` for one with data), each
/// followed by `[Common]` if it is that call of the core and by `= "C name"` (an expression
/// of `a` for one with data) unless its C name is the prefix and the variant: the enum, its C
/// names and the version's call for each of the core's [`Common`] calls.
macro_rules! calls {
    ($(#[$m:meta])* $E:ident($p:literal) {
        $($(#[$vm:meta])* $v:ident $(($a:ident: $t:ty))? $([$c:ident])? $(= $n:expr)?),* $(,)?
    }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[allow(missing_docs)]
        pub enum $E { $($(#[$vm])* $v $(($t))?,)* }
        impl $E {
            /// The C function name.
            pub fn name(self) -> &'static str {
                match self {
                    $($E::$v $(($a))? => $crate::fmi_core::first!($($n,)? concat!($p, stringify!($v))),)*
                }
            }
            /// The version's call that is the core's `c`.
            pub fn common(c: $crate::fmi_core::Common) -> $E {
                match c { $($($crate::fmi_core::Common::$c => $E::$v,)?)* }
            }
        }
        impl From<$E> for &'static str {
            fn from(c: $E) -> Self { c.name() }
        }
    };
}
pub(crate) use calls;

/// The first of one or two expressions (for `calls!`: a row's C name, else the default).
macro_rules! first {
    ($x:expr $(, $y:expr)?) => {
        $x
    };
}
pub(crate) use first;

/// The `extern "C"` functions of a version from one table, rows `cName generic(args) -> ret =>
/// body;`: with `generic`, each row a generic `unsafe fn` of that name (`S` the model type
/// bounded by `$bound`, `body` its code); with `export` (in scope: `S`, the module of those
/// functions as `g`), each row a `#[no_mangle]` C function calling `g::generic::<S>`.
macro_rules! c_table {
    (generic $bound:path; $($c:ident $g:ident($($a:ident: $t:ty),*) -> $r:ty => $body:expr;)*) => {$(
        #[doc = concat!("`", stringify!($c), "` for the model `S`.\n\n# Safety\nThe arguments as the standard defines them.")]
        #[allow(clippy::too_many_arguments)]
        pub unsafe fn $g<S: $bound>($($a: $t),*) -> $r { unsafe { $body } }
    )*};
    (export; $($c:ident $g:ident($($a:ident: $t:ty),*) -> $r:ty => $body:expr;)*) => {$(
        #[doc = concat!("`", stringify!($c), "`")]
        #[unsafe(no_mangle)]
        #[allow(clippy::too_many_arguments)]
        pub unsafe extern "C" fn $c($($a: $t),*) -> $r { unsafe { g::$g::<S>($($a),*) } }
    )*};
}
pub(crate) use c_table;

/// Categories declared in `<LogCategories>` (the same names are standard in both versions).
pub const CATEGORIES: &[(&str, &str)] = &[
    (
        "logEvents",
        "Model events: rebuilds, parameter changes, state restores",
    ),
    ("logCalls", "Every FMI function call with its arguments"),
    ("logStatusWarning", "Calls that returned the status Warning"),
    ("logStatusDiscard", "Calls that returned the status Discard"),
    ("logStatusError", "Calls that returned the status Error"),
    ("logStatusFatal", "Calls that returned the status Fatal"),
];

/// The category a status is logged under.
pub fn category_of(status: Status) -> &'static str {
    match status {
        Status::Warning => "logStatusWarning",
        Status::Discard => "logStatusDiscard",
        Status::Error => "logStatusError",
        Status::Fatal => "logStatusFatal",
        Status::Ok | Status::Pending => "logEvents",
    }
}

/// Where log lines go (the host's callback, wrapped in the C layer; a collecting sink in tests).
pub trait LogSink: Send {
    /// Emit one message (never called with an empty category).
    fn log(&self, status: Status, category: &str, message: &str);
}

/// Drops everything (the host gave no logger).
pub struct NullSink;
impl LogSink for NullSink {
    fn log(&self, _: Status, _: &str, _: &str) {}
}

/// Debug-logging switches: `loggingOn` of instantiation, then `fmiXSetDebugLogging`.
#[derive(Debug, Clone)]
pub struct LogFilter {
    on: bool,
    enabled: [bool; CATEGORIES.len()],
}

impl LogFilter {
    /// `loggingOn` from instantiation: all categories on or off.
    pub fn new(on: bool) -> Self {
        LogFilter {
            on,
            enabled: [true; CATEGORIES.len()],
        }
    }
    /// `fmiXSetDebugLogging`: an empty list means every category. Unknown names are an error
    /// naming them.
    pub fn set(&mut self, on: bool, categories: &[String]) -> Result<(), String> {
        let mut enabled = [categories.is_empty(); CATEGORIES.len()];
        for c in categories {
            let i = CATEGORIES
                .iter()
                .position(|(n, _)| n == c)
                .ok_or_else(|| c.clone())?;
            enabled[i] = true;
        }
        self.on = on;
        if on {
            self.enabled = enabled;
        } else if !categories.is_empty() {
            for (e, x) in self.enabled.iter_mut().zip(enabled) {
                if x {
                    *e = false;
                }
            }
        }
        Ok(())
    }
    /// Whether debug logging is on and `category` enabled.
    pub fn category_on(&self, category: &str) -> bool {
        self.on
            && CATEGORIES
                .iter()
                .position(|(n, _)| *n == category)
                .is_some_and(|i| self.enabled[i])
    }
}

/// Magic, format version, state code, stop time, payload length: the bytes before the payload.
pub const STATE_HEADER: usize = 8 + 4 + 1 + 8 + 8;

/// What an envelope holds besides the model's payload: the instance's state code and the stop
/// time of the experiment (part of the FMU state: a restored state steps up to the stop time
/// it was taken with).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sealed {
    /// The state code.
    pub code: u8,
    /// The stop time, if one was defined.
    pub stop: Option<f64>,
}

/// One version's envelope: its magic and format number.
#[derive(Debug, Clone, Copy)]
pub struct StateEnvelope {
    /// The first eight bytes.
    pub magic: &'static [u8; 8],
    /// The envelope format after the magic.
    pub format: u32,
}

impl StateEnvelope {
    /// The envelope around `payload` with the state code and stop time of `h`.
    pub fn seal(&self, h: Sealed, payload: &[u8]) -> Vec<u8> {
        let mut b = Vec::with_capacity(STATE_HEADER + payload.len() + 4);
        b.extend_from_slice(self.magic);
        b.extend_from_slice(&self.format.to_le_bytes());
        b.push(h.code);
        b.extend_from_slice(&h.stop.unwrap_or(f64::NAN).to_le_bytes());
        b.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        b.extend_from_slice(payload);
        let crc = crc32fast::hash(&b);
        b.extend_from_slice(&crc.to_le_bytes());
        b
    }

    /// The state code, stop time and payload of `bytes`, or what the bytes should have been
    /// (`origin`: the function that writes them, named when the magic is wrong).
    pub fn open<'a>(&self, bytes: &'a [u8], origin: &str) -> Result<(Sealed, &'a [u8]), String> {
        if bytes.len() < STATE_HEADER + 4 || &bytes[..self.magic.len()] != self.magic {
            return Err(format!("bytes written by {origin} of this FMU"));
        }
        let format = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        if format != self.format {
            return Err(format!(
                "envelope format {}, not {format} (another FMU version)",
                self.format
            ));
        }
        let len = u64::from_le_bytes(bytes[21..29].try_into().expect("8 bytes"));
        if len != (bytes.len() - STATE_HEADER - 4) as u64 {
            return Err(format!(
                "a payload of {len} bytes as its header says, not {} (truncated or extended)",
                bytes.len() - STATE_HEADER - 4
            ));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 4);
        let crc = u32::from_le_bytes(tail.try_into().expect("4 bytes"));
        let computed = crc32fast::hash(body);
        if crc != computed {
            return Err(format!(
                "a checksum that matches the bytes (stored CRC-32 {crc:08x}, computed {computed:08x}: the bytes were changed)"
            ));
        }
        let stop = f64::from_le_bytes(bytes[13..21].try_into().expect("8 bytes"));
        if !(stop.is_nan() || stop.is_finite()) {
            return Err(format!(
                "a stop time that is finite or NaN (none defined), not {stop}"
            ));
        }
        let stop = (!stop.is_nan()).then_some(stop);
        Ok((
            Sealed {
                code: bytes[12],
                stop,
            },
            &body[STATE_HEADER..],
        ))
    }
}

/// The calls the core handles itself, in each version's terms ([`Version::call`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)]
pub enum Common {
    Instantiate,
    SetDebugLogging,
    FreeInstance,
    Terminate,
    Reset,
    DoStep,
    GetFmuState,
    SetFmuState,
    FreeFmuState,
    SerializedFmuStateSize,
    SerializeFmuState,
    DeserializeFmuState,
}

/// What one FMI version gives the core: its states, its calls and its state table (as data,
/// [`Version::allowed`]), its names and its envelope.
pub trait Version: Sized + 'static {
    /// The states of the version's Co-Simulation state machine.
    type Phase: Copy + Eq + fmt::Display + fmt::Debug + Send + 'static;
    /// The functions that take an instance.
    type Call: Copy + Eq + fmt::Debug;
    /// The states after instantiation (and `fmiXReset`), after `fmiXTerminate`, after a call
    /// that returned `fmiXError` and after one that returned `fmiXFatal`.
    const STATES: [Self::Phase; 4];
    /// Every state, in the order of their one-byte codes (serialized FMU states).
    const PHASES: &'static [Self::Phase];
    /// The states a serialized FMU state may restore into (never the fatal one).
    const RESTORABLE: &'static [Self::Phase];
    /// The serialized FMU state's magic and format.
    const ENVELOPE: StateEnvelope;
    /// The function that gives the stop time (named when a step passes it).
    const STOP_ORIGIN: &'static str;
    /// The C name of the FMU-state argument (`FMUstate`, `FMUState`).
    const STATE_ARG: &'static str;
    /// The C names of the value-reference array, the value array and one of its strings.
    const ARGS: [&'static str; 3];
    /// `call` in the version's terms.
    fn call(call: Common) -> Self::Call;
    /// The C function name of a call.
    fn name(call: Self::Call) -> &'static str;
    /// The state table: whether `call` is allowed in `phase`.
    fn allowed(call: Self::Call, phase: Self::Phase) -> bool;
    /// Why a call refused in `phase` is refused, if there is more to say than the state.
    fn refusal(_call: Self::Call, _phase: Self::Phase) -> Option<&'static str> {
        None
    }
    /// Stable one-byte code of a state (its index in [`Version::PHASES`]).
    fn code(phase: Self::Phase) -> u8 {
        Self::PHASES.iter().position(|p| *p == phase).unwrap_or(0) as u8
    }
    /// Inverse of [`Version::code`].
    fn from_code(code: u8) -> Option<Self::Phase> {
        Self::PHASES.get(code as usize).copied()
    }
}

/// Errors of the generic layers; every message names the function and the values.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FmiError {
    /// A call not allowed in the current state (changes nothing).
    #[error("{function}: illegal call sequence (state {state}){}", reason.map(|r| format!(": {r}")).unwrap_or_default())]
    IllegalCall {
        /// The function.
        function: &'static str,
        /// The state it was called in.
        state: String,
        /// Why, beyond the state (a mode the FMU does not declare, the error state's way out).
        reason: Option<&'static str>,
    },
    /// A NULL pointer where data was required.
    #[error("{function}: argument {argument} is NULL (n = {count})")]
    NullArgument {
        /// The function.
        function: &'static str,
        /// The argument.
        argument: &'static str,
        /// The element count given with it.
        count: usize,
    },
    /// No variable served by this function has the value reference.
    #[error("{function}: unknown value reference {vr} for type {ty}{}", what.as_ref().map(|w| format!(" ({w})")).unwrap_or_default())]
    UnknownReference {
        /// The function.
        function: &'static str,
        /// The value reference.
        vr: u32,
        /// The type of the call.
        ty: String,
        /// What the reference is, when it names a variable of another type.
        what: Option<String>,
    },
    /// `nValues` is not the sum of the element counts of the value references.
    #[error(
        "{function}: nValues = {n_values} but the {n_vrs} value reference(s) have {expected} element(s) in total ({detail})"
    )]
    CountMismatch {
        /// The function.
        function: &'static str,
        /// `nValues` as given.
        n_values: usize,
        /// `nValueReferences`.
        n_vrs: usize,
        /// The sum of the element counts.
        expected: usize,
        /// Per value reference: name and count.
        detail: String,
    },
    /// Setting a variable the standard forbids to set now.
    #[error(
        "{function}: variable {name} (vr {vr}, causality {causality}, variability {variability}) cannot be set in state {state}"
    )]
    NotSettable {
        /// The function.
        function: &'static str,
        /// Variable name.
        name: String,
        /// Value reference.
        vr: u32,
        /// Its causality.
        causality: &'static str,
        /// Its variability.
        variability: &'static str,
        /// The current state.
        state: String,
    },
    /// An argument outside its range.
    #[error("{function}: {name} = {value}: expected {expected}")]
    InvalidArgument {
        /// The function.
        function: &'static str,
        /// The argument.
        name: &'static str,
        /// The value.
        value: String,
        /// The valid range.
        expected: String,
    },
    /// `currentCommunicationPoint` is not the FMU's time.
    #[error(
        "{function}: currentCommunicationPoint = {got:e} s but the FMU is at t = {expected:e} s (difference {diff:e} s)"
    )]
    TimeMismatch {
        /// The step function.
        function: &'static str,
        /// Given.
        got: f64,
        /// The FMU's time.
        expected: f64,
        /// got − expected.
        diff: f64,
    },
    /// A step would compute past the experiment's stop time.
    #[error(
        "{function}: currentCommunicationPoint + communicationStepSize = {t:e} + {h:e} = {end:e} s is past stopTime = {stop:e} s ({origin})"
    )]
    PastStopTime {
        /// The step function.
        function: &'static str,
        /// The function that gave the stop time.
        origin: &'static str,
        /// currentCommunicationPoint.
        t: f64,
        /// communicationStepSize.
        h: f64,
        /// t + h.
        end: f64,
        /// The stop time.
        stop: f64,
    },
    /// A capability the FMU does not declare.
    #[error("{function}: not supported: {reason}")]
    Unsupported {
        /// The function.
        function: &'static str,
        /// Why.
        reason: &'static str,
    },
    /// The model rejected the call.
    #[error("{function}: {source}")]
    Model {
        /// The function.
        function: &'static str,
        /// The model's error.
        source: SlaveError,
    },
    /// A panic was caught at the C boundary.
    #[error("{function}: internal error (panic): {message}")]
    Panic {
        /// The function.
        function: &'static str,
        /// The panic payload.
        message: String,
    },
}

impl FmiError {
    /// The status returned for this error.
    pub fn status(&self) -> Status {
        match self {
            FmiError::Model { source, .. } => source.status(),
            _ => Status::Error,
        }
    }
}

/// The model's error `source` in function `function`.
pub fn model_err(function: &'static str) -> impl FnOnce(SlaveError) -> FmiError {
    move |source| FmiError::Model { function, source }
}

/// An FMU state (`fmi2FMUstate`, `fmi3FMUState`): the machine state, the experiment's stop
/// time and the model's snapshot.
pub struct FmuState<V: Version, S: Slave> {
    phase: V::Phase,
    stop: Option<f64>,
    snapshot: S::Snapshot,
    bytes: Option<Vec<u8>>,
}

/// Relative tolerance of the time checks of a step (round-off of host clocks).
const TIME_TOLERANCE: f64 = 1e-9;

/// One instance of either version around a model `S`. Entirely safe code; the C layers
/// convert pointers and call these methods.
pub struct Instance<V: Version, S: Slave> {
    pub(crate) name: String,
    pub(crate) phase: V::Phase,
    sink: Box<dyn LogSink>,
    filter: LogFilter,
    /// The experiment's stop time (stopTimeDefined = true).
    pub(crate) stop: Option<f64>,
    pub(crate) slave: S,
}

impl<V: Version, S: Slave> Instance<V, S> {
    /// Instantiation after the C layer has checked the arguments and converted the strings.
    /// On failure the reason has been logged through `sink`.
    pub fn instantiate(
        args: InstantiateArgs,
        logging_on: bool,
        sink: Box<dyn LogSink>,
    ) -> Option<Self> {
        let f = V::name(V::call(Common::Instantiate));
        match S::instantiate(&args) {
            Ok(slave) => {
                let mut inst = Instance {
                    name: args.instance_name,
                    phase: V::STATES[0],
                    sink,
                    filter: LogFilter::new(logging_on),
                    stop: None,
                    slave,
                };
                inst.debug("logCalls", || format!("{f}: OK"));
                inst.flush_events();
                Some(inst)
            }
            Err(e) => {
                sink.log(Status::Error, "logStatusError", &format!("{f}: {e}"));
                None
            }
        }
    }

    /// The copied `instanceName`.
    pub fn name(&self) -> &str {
        &self.name
    }
    /// The state.
    pub fn phase(&self) -> V::Phase {
        self.phase
    }
    /// The model (read-only).
    pub fn slave(&self) -> &S {
        &self.slave
    }

    /// Log a debug message of `category` if the filter lets it pass.
    pub fn debug(&self, category: &str, msg: impl FnOnce() -> String) {
        if self.filter.category_on(category) {
            self.sink.log(Status::Ok, category, &msg());
        }
    }

    pub(crate) fn flush_events(&mut self) {
        for e in self.slave.drain_events() {
            if self.filter.category_on("logEvents") {
                self.sink.log(Status::Ok, "logEvents", &e);
            }
        }
    }

    /// Log a message of a non-OK `status` by the standards' rule:
    /// - FMI 2.0.4 §2.1.5 (function `logger`): "`logger` should only be called for log
    ///   categories that were enabled by a call to `fmi2SetDebugLogging` or via `loggingOn =
    ///   fmi2True` in `fmi2Instantiate`"; §2.1.3 (`fmi2Discard`): shown "if the FMU was called
    ///   in debug mode (`loggingOn = fmi2True`). Otherwise, `logger` should not show a
    ///   message"; for `fmi2Error` and `fmi2Fatal` §2.1.3 states that "function `logger` was
    ///   called in the FMU";
    /// - FMI 3.0 §2.2.4 (Status Returned by Functions): `logMessage` is called "respecting the
    ///   current logging settings".
    ///
    /// So Warning and Discard messages need logging on and their category enabled; Error and
    /// Fatal are always logged, so that the host learns why the instance is lost.
    pub fn report(&self, status: Status, message: &str) {
        let category = category_of(status);
        if matches!(status, Status::Error | Status::Fatal) || self.filter.category_on(category) {
            self.sink.log(status, category, message);
        }
    }

    /// Log `err` and move to the state the standard prescribes; returns the status to hand
    /// back. An illegal call sequence leaves the state as it was (it did nothing).
    pub fn fail(&mut self, err: FmiError) -> Status {
        let status = err.status();
        self.report(status, &err.to_string());
        match (&err, status) {
            (FmiError::IllegalCall { .. }, _) => {}
            (_, Status::Error) => self.phase = V::STATES[2],
            (_, Status::Fatal) => self.phase = V::STATES[3],
            _ => {}
        }
        status
    }

    /// Flush the model's events, then `Ok` or the failure of `r`.
    pub fn finish(&mut self, r: Result<(), FmiError>) -> Status {
        self.flush_events();
        match r {
            Ok(()) => Status::Ok,
            Err(e) => self.fail(e),
        }
    }

    /// `Ok` when `call` is allowed now.
    pub fn check(&self, call: V::Call) -> Result<(), FmiError> {
        if V::allowed(call, self.phase) {
            Ok(())
        } else {
            Err(FmiError::IllegalCall {
                function: V::name(call),
                state: self.phase.to_string(),
                reason: V::refusal(call, self.phase),
            })
        }
    }

    /// `check`, then `f`, then [`Instance::finish`].
    pub fn run(
        &mut self,
        call: V::Call,
        f: impl FnOnce(&mut Self) -> Result<(), FmiError>,
    ) -> Status {
        let r = self.check(call).and_then(|()| f(self));
        self.finish(r)
    }

    /// `fmiXSetDebugLogging`.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> Status {
        let call = V::call(Common::SetDebugLogging);
        self.run(call, |i| {
            i.filter
                .set(on, categories)
                .map_err(|c| FmiError::InvalidArgument {
                    function: V::name(call),
                    name: "categories",
                    value: format!("\"{c}\""),
                    expected: format!(
                        "one of {}",
                        CATEGORIES
                            .iter()
                            .map(|(n, _)| *n)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                })
        })
    }

    /// `fmiXFreeInstance` check (the C layer frees).
    pub fn check_free(&mut self) -> Status {
        let call = V::call(Common::FreeInstance);
        self.debug("logCalls", || V::name(call).to_string());
        match self.check(call) {
            Ok(()) => Status::Ok,
            Err(e) => self.fail(e),
        }
    }

    /// The experiment (FMI 2's `fmi2SetupExperiment`, FMI 3's `fmi3EnterInitializationMode`):
    /// finite start, stop ≥ start, tolerance > 0, then the model's; remembers the stop time.
    pub fn experiment(
        &mut self,
        function: &'static str,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Result<(), FmiError> {
        let bad = |name, value: f64, expected: String| FmiError::InvalidArgument {
            function,
            name,
            value: value.to_string(),
            expected,
        };
        if !start.is_finite() {
            return Err(bad("startTime", start, "a finite number".into()));
        }
        if let Some(stop) = stop
            && !(stop.is_finite() && stop >= start)
        {
            return Err(bad(
                "stopTime",
                stop,
                format!("a finite number ≥ startTime = {start}"),
            ));
        }
        if let Some(tol) = tolerance
            && !(tol.is_finite() && tol > 0.0)
        {
            return Err(bad("tolerance", tol, "a finite number > 0".into()));
        }
        self.slave
            .setup_experiment(tolerance, start, stop)
            .map_err(model_err(function))?;
        self.stop = stop;
        Ok(())
    }

    /// `call`, then the model's `act`; on success into state `to`.
    pub fn transition(
        &mut self,
        call: V::Call,
        to: V::Phase,
        act: impl FnOnce(&mut S) -> Result<(), SlaveError>,
    ) -> Status {
        self.debug("logCalls", || V::name(call).to_string());
        let st = self.run(call, |i| {
            act(&mut i.slave).map_err(model_err(V::name(call)))
        });
        if st == Status::Ok {
            self.phase = to;
        }
        st
    }

    /// `fmiXTerminate`.
    pub fn terminate(&mut self) -> Status {
        self.transition(V::call(Common::Terminate), V::STATES[1], |_| Ok(()))
    }

    /// `fmiXReset` (also forgets the experiment's stop time).
    pub fn reset(&mut self) -> Status {
        let st = self.transition(V::call(Common::Reset), V::STATES[0], |s| s.reset());
        if st == Status::Ok {
            self.stop = None;
        }
        st
    }

    /// A capability that is declared absent in modelDescription.xml.
    pub fn unsupported(&mut self, call: V::Call, reason: &'static str) -> Status {
        if let Err(e) = self.check(call) {
            return self.fail(e);
        }
        self.fail(FmiError::Unsupported {
            function: V::name(call),
            reason,
        })
    }

    /// The checks of a step before the model runs it (the state table is checked by the
    /// caller): h > 0, t the FMU's time (tolerance 1e-9·max(1, |t|)) and t + h not past a
    /// defined stop time (relative tolerance 1e-9: a host clock's round-off, t + h a few ulps
    /// past stopTime, is no step past it). FMI 2.0.4 §2.1.6 and FMI 3.0 §2.3.2: "if the
    /// environment tries to compute past stopTime the FMU has to return `fmiXError`".
    pub fn step_checks(&self, t: f64, h: f64) -> Result<(), FmiError> {
        let function = V::name(V::call(Common::DoStep));
        if !(h.is_finite() && h > 0.0) {
            return Err(FmiError::InvalidArgument {
                function,
                name: "communicationStepSize",
                value: h.to_string(),
                expected: "a finite number > 0".into(),
            });
        }
        let now = self.slave.time();
        if !t.is_finite() || (t - now).abs() > TIME_TOLERANCE * now.abs().max(1.0) {
            return Err(FmiError::TimeMismatch {
                function,
                got: t,
                expected: now,
                diff: t - now,
            });
        }
        if let Some(stop) = self.stop {
            let end = t + h;
            if end - stop > TIME_TOLERANCE * stop.abs().max(h) {
                return Err(FmiError::PastStopTime {
                    function,
                    origin: V::STOP_ORIGIN,
                    t,
                    h,
                    end,
                    stop,
                });
            }
        }
        Ok(())
    }

    /// `fmiXGetFMUstate`.
    pub fn get_fmu_state(&mut self) -> Result<FmuState<V, S>, Status> {
        let call = V::call(Common::GetFmuState);
        self.debug("logCalls", || V::name(call).into());
        match self.check(call) {
            Ok(()) => Ok(FmuState {
                phase: self.phase,
                stop: self.stop,
                snapshot: self.slave.snapshot(),
                bytes: None,
            }),
            Err(e) => Err(self.fail(e)),
        }
    }

    /// `fmiXSetFMUstate`: the model's snapshot, the state and the stop time it was taken in.
    pub fn set_fmu_state(&mut self, s: &FmuState<V, S>) -> Status {
        let call = V::call(Common::SetFmuState);
        self.debug("logCalls", || {
            format!("{} (state {})", V::name(call), s.phase)
        });
        let st = self.run(call, |i| {
            i.slave
                .restore(&s.snapshot)
                .map_err(model_err(V::name(call)))
        });
        if st == Status::Ok {
            self.phase = s.phase;
            self.stop = s.stop;
        }
        st
    }

    /// `fmiXFreeFMUstate` check.
    pub fn check_free_fmu_state(&mut self) -> Status {
        match self.check(V::call(Common::FreeFmuState)) {
            Ok(()) => Status::Ok,
            Err(e) => self.fail(e),
        }
    }

    /// The envelope of [`StateEnvelope`] around the model's bytes.
    fn bytes_of<'a>(&self, s: &'a mut FmuState<V, S>) -> &'a [u8] {
        s.bytes.get_or_insert_with(|| {
            let payload = self.slave.serialize(&s.snapshot);
            V::ENVELOPE.seal(
                Sealed {
                    code: V::code(s.phase),
                    stop: s.stop,
                },
                &payload,
            )
        })
    }

    /// `fmiXSerializedFMUstateSize`.
    pub fn serialized_size(&mut self, s: &mut FmuState<V, S>) -> Result<usize, Status> {
        match self.check(V::call(Common::SerializedFmuStateSize)) {
            Ok(()) => Ok(self.bytes_of(s).len()),
            Err(e) => Err(self.fail(e)),
        }
    }

    /// `fmiXSerializeFMUstate` into `buf` (exactly the serialized size).
    pub fn serialize(&mut self, s: &mut FmuState<V, S>, buf: &mut [u8]) -> Status {
        let call = V::call(Common::SerializeFmuState);
        if let Err(e) = self.check(call) {
            return self.fail(e);
        }
        let n = buf.len();
        let bytes = self.bytes_of(s);
        if bytes.len() != n {
            let len = bytes.len();
            let size = V::name(V::call(Common::SerializedFmuStateSize));
            return self.fail(FmiError::InvalidArgument {
                function: V::name(call),
                name: "size",
                value: n.to_string(),
                expected: format!("{len} ({size})"),
            });
        }
        buf.copy_from_slice(bytes);
        Status::Ok
    }

    /// `fmiXDeSerializeFMUstate`: the envelope checked field by field, the state code one of
    /// [`Version::RESTORABLE`], then the model's bytes.
    pub fn deserialize(&mut self, bytes: &[u8]) -> Result<FmuState<V, S>, Status> {
        let call = V::call(Common::DeserializeFmuState);
        let f = V::name(call);
        let r = self.check(call).and_then(|()| {
            let bad = |what: &str| FmiError::Model {
                function: f,
                source: SlaveError::InvalidValue {
                    name: "serializedState".into(),
                    value: format!("{} bytes", bytes.len()),
                    expected: what.to_string(),
                },
            };
            let origin = V::name(V::call(Common::SerializeFmuState));
            let (sealed, payload) = V::ENVELOPE.open(bytes, origin).map_err(|e| bad(&e))?;
            let code = sealed.code;
            let phase = V::from_code(code)
                .filter(|p| V::RESTORABLE.contains(p))
                .ok_or_else(|| {
                    let names: Vec<String> = V::RESTORABLE.iter().map(|p| p.to_string()).collect();
                    bad(&format!(
                        "a state code of one of {} (not {code})",
                        names.join(", ")
                    ))
                })?;
            let snapshot = self.slave.deserialize(payload).map_err(model_err(f))?;
            Ok(FmuState {
                phase,
                stop: sealed.stop,
                snapshot,
                bytes: Some(bytes.to_vec()),
            })
        });
        self.flush_events();
        r.map_err(|e| self.fail(e))
    }
}

/// What an `fmi2Component` / `fmi3Instance` points to: the instance and the strings handed
/// to the host (valid until the next call).
pub struct InstanceBox<V: Version, S: Slave> {
    /// The instance.
    pub inst: Instance<V, S>,
    /// Strings the host may still read.
    pub strings: Vec<CString>,
}

/// The panic guard of every C function that takes an instance: run `f` on the instance behind
/// `c`, the state table checked first (a call not allowed now is an illegal call sequence
/// whatever its arguments, and changes nothing), every panic caught (logged, reported as
/// `fmiXError`; `fmiXFatal` if even that panics): none unwinds into the host.
///
/// # Safety
/// `c` must be NULL or a pointer to an [`InstanceBox<V, S>`] the same layer created and has
/// not freed.
pub unsafe fn guard<V: Version, S: Slave>(
    c: *mut c_void,
    call: V::Call,
    f: impl FnOnce(&mut InstanceBox<V, S>) -> Result<Status, FmiError>,
) -> c_int {
    if c.is_null() {
        return Status::Error as c_int;
    }
    // SAFETY: guaranteed by the caller (the host passes back what instantiation returned).
    let b = unsafe { &mut *(c as *mut InstanceBox<V, S>) };
    let r = catch_unwind(AssertUnwindSafe(|| match b.inst.check(call) {
        Err(e) => b.inst.fail(e),
        Ok(()) => match f(b) {
            Ok(s) => s,
            Err(e) => b.inst.fail(e),
        },
    }));
    let st = match r {
        Ok(s) => s,
        Err(p) => {
            let message = panic_message(p.as_ref());
            let r = catch_unwind(AssertUnwindSafe(|| {
                b.inst.fail(FmiError::Panic {
                    function: V::name(call),
                    message,
                })
            }));
            r.unwrap_or(Status::Fatal)
        }
    };
    st as c_int
}

/// A slice from a C array; `n = 0` gives an empty slice whatever the pointer. `function`: the
/// call (or its name) a NULL pointer is reported for.
///
/// # Safety
/// A non-NULL `p` must point to `n` valid elements.
pub unsafe fn slice<'a, T>(
    p: *const T,
    n: usize,
    function: impl Into<&'static str>,
    argument: &'static str,
) -> Result<&'a [T], FmiError> {
    if n == 0 {
        Ok(&[])
    } else if p.is_null() {
        Err(FmiError::NullArgument {
            function: function.into(),
            argument,
            count: n,
        })
    } else {
        // SAFETY: guaranteed by the caller.
        Ok(unsafe { std::slice::from_raw_parts(p, n) })
    }
}

/// As [`slice()`], writable.
///
/// # Safety
/// As [`slice()`].
pub unsafe fn slice_mut<'a, T>(
    p: *mut T,
    n: usize,
    function: impl Into<&'static str>,
    argument: &'static str,
) -> Result<&'a mut [T], FmiError> {
    if n == 0 {
        Ok(&mut [])
    } else if p.is_null() {
        Err(FmiError::NullArgument {
            function: function.into(),
            argument,
            count: n,
        })
    } else {
        // SAFETY: guaranteed by the caller.
        Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
    }
}

/// A string from the host (lossy UTF-8), `None` for NULL.
///
/// # Safety
/// `p` NULL or a NUL-terminated string.
pub unsafe fn string(p: *const c_char) -> Option<String> {
    if p.is_null() {
        None
    } else {
        // SAFETY: guaranteed by the caller.
        Some(unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
    }
}

/// `fmiXFreeInstance`: the instance behind `c` checked (a call in the table), then freed
/// whatever the check says; a panic never leaves.
///
/// # Safety
/// `c` NULL or from the same layer's instantiation; not used afterwards.
pub unsafe fn free_instance<V: Version, S: Slave>(c: *mut c_void) {
    if c.is_null() {
        return;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: from instantiation, and the host does not use it again.
        let mut b = unsafe { Box::from_raw(c as *mut InstanceBox<V, S>) };
        let _ = b.inst.check_free();
        drop(b);
    }));
}

/// The `n` strings of a C array of strings (`function`, `argument` or `element`: named when
/// the array or one of its elements is NULL).
///
/// # Safety
/// A non-NULL `p` points to `n` pointers, each NULL or a NUL-terminated string.
pub unsafe fn strings(
    p: *const *const c_char,
    n: usize,
    function: &'static str,
    [argument, element]: [&'static str; 2],
) -> Result<Vec<String>, FmiError> {
    // SAFETY: guaranteed by the caller.
    let ptrs = unsafe { slice(p, n, function, argument) }?;
    ptrs.iter()
        // SAFETY: guaranteed by the caller.
        .map(|&q| unsafe { string(q) })
        .collect::<Option<Vec<String>>>()
        .ok_or(FmiError::NullArgument {
            function,
            argument: element,
            count: n,
        })
}

/// `fmiXSetDebugLogging`.
///
/// # Safety
/// `c` as in [`guard`]; `categories` as in [`strings`].
pub unsafe fn set_debug_logging<V: Version, S: Slave>(
    c: *mut c_void,
    on: bool,
    n: usize,
    categories: *const *const c_char,
) -> c_int {
    let call = V::call(Common::SetDebugLogging);
    // SAFETY: standard arguments.
    unsafe {
        guard::<V, S>(c, call, |b| {
            let names = strings(
                categories,
                n,
                V::name(call),
                ["categories", "categories[i]"],
            )?;
            Ok(b.inst.set_debug_logging(on, &names))
        })
    }
}

/// The instantiation functions' frame: `prepare` checks and converts the host's arguments (its
/// message is logged through `sink`, prefixed with the function), the model is instantiated
/// and `after` sees the new instance. NULL on every failure, a caught panic included.
pub fn instantiate<V: Version, S: Slave, L: LogSink + 'static>(
    sink: L,
    logging_on: bool,
    prepare: impl FnOnce() -> Result<InstantiateArgs, String>,
    after: impl FnOnce(&Instance<V, S>),
) -> *mut c_void {
    let f = V::name(V::call(Common::Instantiate));
    let r = catch_unwind(AssertUnwindSafe(|| match prepare() {
        Err(m) => {
            sink.log(Status::Error, "logStatusError", &format!("{f}: {m}"));
            std::ptr::null_mut()
        }
        Ok(args) => match Instance::<V, S>::instantiate(args, logging_on, Box::new(sink)) {
            Some(inst) => {
                after(&inst);
                let strings = Vec::new();
                Box::into_raw(Box::new(InstanceBox { inst, strings })) as *mut c_void
            }
            None => std::ptr::null_mut(),
        },
    }));
    r.unwrap_or(std::ptr::null_mut())
}

/// The status of `r`, its value written to `out` first.
pub fn put<T>(out: &mut T, r: Result<T, Status>) -> Status {
    r.map(|v| *out = v).err().unwrap_or(Status::Ok)
}

/// `fmiXGet{T}` of C values of the model's own type: the value references (`nvr`) and the
/// values (`nv`) as slices, then `get`.
///
/// # Safety
/// `c` as in [`guard`]; the arrays as in [`slice()`].
#[allow(clippy::too_many_arguments)]
pub unsafe fn get_values<V: Version, S: Slave, T>(
    c: *mut c_void,
    call: V::Call,
    vr: *const u32,
    nvr: usize,
    v: *mut T,
    nv: usize,
    get: impl FnOnce(&mut Instance<V, S>, &[u32], &mut [T]) -> Status,
) -> c_int {
    let ([vrs, values, ..], f) = (V::ARGS, V::name(call));
    // SAFETY: guaranteed by the caller.
    unsafe {
        guard::<V, S>(c, call, |b| {
            let vrs = slice(vr, nvr, f, vrs)?;
            Ok(get(&mut b.inst, vrs, slice_mut(v, nv, f, values)?))
        })
    }
}

/// `fmiXGet{T}` of values the C side holds in another type `C` (booleans, strings): the
/// model's values, then `out` writes them into the host's array (strings it keeps in the box
/// until the next call).
///
/// # Safety
/// As [`get_values`].
#[allow(clippy::too_many_arguments)]
pub unsafe fn get_mapped<V: Version, S: Slave, T: Clone + Default, C>(
    c: *mut c_void,
    call: V::Call,
    vr: *const u32,
    nvr: usize,
    v: *mut C,
    nv: usize,
    get: impl FnOnce(&mut Instance<V, S>, &[u32], &mut [T]) -> Status,
    out: impl FnOnce(&mut Vec<CString>, Vec<T>, &mut [C]),
) -> c_int {
    let ([vrs, values, ..], f) = (V::ARGS, V::name(call));
    // SAFETY: guaranteed by the caller.
    unsafe {
        guard::<V, S>(c, call, |b| {
            let vrs = slice(vr, nvr, f, vrs)?;
            let dst = slice_mut(v, nv, f, values)?;
            let mut tmp = vec![T::default(); nv];
            let st = get(&mut b.inst, vrs, &mut tmp);
            out(&mut b.strings, tmp, dst);
            Ok(st)
        })
    }
}

/// For [`get_mapped`]: the strings kept as C strings, their pointers written out.
pub fn put_strings(keep: &mut Vec<CString>, vals: Vec<String>, out: &mut [*const c_char]) {
    *keep = vals.iter().map(|s| c_string(s)).collect();
    for (o, s) in out.iter_mut().zip(keep.iter()) {
        *o = s.as_ptr();
    }
}

/// `fmiXSet{T}` of C values of the model's own type, as [`get_values`].
///
/// # Safety
/// As [`get_values`].
#[allow(clippy::too_many_arguments)]
pub unsafe fn set_values<V: Version, S: Slave, T>(
    c: *mut c_void,
    call: V::Call,
    vr: *const u32,
    nvr: usize,
    v: *const T,
    nv: usize,
    set: impl FnOnce(&mut Instance<V, S>, &[u32], &[T]) -> Status,
) -> c_int {
    let ([vrs, values, ..], f) = (V::ARGS, V::name(call));
    // SAFETY: guaranteed by the caller.
    unsafe {
        guard::<V, S>(c, call, |b| {
            let vrs = slice(vr, nvr, f, vrs)?;
            Ok(set(&mut b.inst, vrs, slice(v, nv, f, values)?))
        })
    }
}

/// `fmiXSetString`, as [`set_values`] with the strings converted.
///
/// # Safety
/// As [`get_values`]; each string NULL (refused) or NUL-terminated.
pub unsafe fn set_strings<V: Version, S: Slave>(
    c: *mut c_void,
    call: V::Call,
    vr: *const u32,
    nvr: usize,
    v: *const *const c_char,
    nv: usize,
    set: impl FnOnce(&mut Instance<V, S>, &[u32], &[&str]) -> Status,
) -> c_int {
    let ([vrs, values, ..], f) = (V::ARGS, V::name(call));
    // SAFETY: guaranteed by the caller.
    unsafe {
        guard::<V, S>(c, call, |b| {
            let vrs = slice(vr, nvr, f, vrs)?;
            let vals = strings(v, nv, f, [values, V::ARGS[2]])?;
            let refs: Vec<&str> = vals.iter().map(String::as_str).collect();
            Ok(set(&mut b.inst, vrs, &refs))
        })
    }
}

/// A capability declared absent in modelDescription.xml: `fmiXError` with `reason`.
///
/// # Safety
/// `c` as in [`guard`].
pub unsafe fn unsupported<V: Version, S: Slave>(
    c: *mut c_void,
    call: V::Call,
    reason: &'static str,
) -> c_int {
    // SAFETY: guaranteed by the caller.
    unsafe { guard::<V, S>(c, call, |b| Ok(b.inst.unsupported(call, reason))) }
}

/// The `#[no_mangle]` functions both versions have in the same shape: `fmiXGetVersion`
/// (returning `$version`), `fmiXSetDebugLogging` (its `loggingOn` of the C type `$bool`),
/// `fmiXFreeInstance` and the six FMU-state functions, for the version `$V` and the model `S`
/// in scope.
macro_rules! common_fns {
    ($V:ty, $bool:ty; $version_fn:ident = $version:literal, $debug:ident, $free:ident,
     $get:ident, $set:ident, $free_state:ident, $size:ident, $ser:ident, $de:ident) => {
        use std::ffi::c_void as Void;
        use $crate::fmi_core::state_abi as sa;
        #[doc = concat!("`", stringify!($version_fn), "`")]
        #[unsafe(no_mangle)]
        pub extern "C" fn $version_fn() -> *const std::ffi::c_char {
            $version.as_ptr()
        }
        #[doc = concat!("`", stringify!($debug), "`")]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $debug(
            c: *mut Void,
            on: $bool,
            n: usize,
            cats: *const *const std::ffi::c_char,
        ) -> std::ffi::c_int {
            unsafe { $crate::fmi_core::set_debug_logging::<$V, S>(c, on != 0, n, cats) }
        }
        #[doc = concat!("`", stringify!($free), "`")]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $free(c: *mut Void) {
            unsafe { $crate::fmi_core::free_instance::<$V, S>(c) }
        }
        #[doc = concat!("`", stringify!($get), "`")]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $get(c: *mut Void, s: *mut *mut Void) -> std::ffi::c_int {
            unsafe { sa::get::<$V, S>(c, s) }
        }
        #[doc = concat!("`", stringify!($set), "`")]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $set(c: *mut Void, s: *mut Void) -> std::ffi::c_int {
            unsafe { sa::set::<$V, S>(c, s) }
        }
        #[doc = concat!("`", stringify!($free_state), "`")]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $free_state(c: *mut Void, s: *mut *mut Void) -> std::ffi::c_int {
            unsafe { sa::free::<$V, S>(c, s) }
        }
        #[doc = concat!("`", stringify!($size), "`")]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $size(
            c: *mut Void,
            s: *mut Void,
            n: *mut usize,
        ) -> std::ffi::c_int {
            unsafe { sa::size::<$V, S>(c, s, n) }
        }
        #[doc = concat!("`", stringify!($ser), "`")]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $ser(
            c: *mut Void,
            s: *mut Void,
            b: *mut u8,
            n: usize,
        ) -> std::ffi::c_int {
            unsafe { sa::serialize::<$V, S>(c, s, b, n) }
        }
        #[doc = concat!("`", stringify!($de), "`")]
        #[unsafe(no_mangle)]
        pub unsafe extern "C" fn $de(
            c: *mut Void,
            b: *const u8,
            n: usize,
            s: *mut *mut Void,
        ) -> std::ffi::c_int {
            unsafe { sa::deserialize::<$V, S>(c, b, n, s) }
        }
    };
}
pub(crate) use common_fns;

/// The FMU-state functions of both C ABIs (`fmiXGetFMUstate` … `fmiXDeSerializeFMUstate`),
/// written once over the version.
pub mod state_abi {
    use super::*;

    /// A new state in `*state`, or the one `*state` points to overwritten.
    ///
    /// # Safety
    /// `state` non-NULL; `*state` NULL or a state of this layer.
    unsafe fn store<V: Version, S: Slave>(state: *mut *mut c_void, s: FmuState<V, S>) {
        // SAFETY: guaranteed by the caller.
        unsafe {
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(s)) as *mut c_void;
            } else {
                *(*state as *mut FmuState<V, S>) = s;
            }
        }
    }

    fn null_state<V: Version>(call: V::Call) -> FmiError {
        FmiError::NullArgument {
            function: V::name(call),
            argument: V::STATE_ARG,
            count: 1,
        }
    }

    /// # Safety
    /// `s` NULL or a state pointer of this layer.
    unsafe fn state_ref<'a, V: Version, S: Slave>(
        s: *mut c_void,
        call: V::Call,
    ) -> Result<&'a mut FmuState<V, S>, FmiError> {
        if s.is_null() {
            Err(null_state::<V>(call))
        } else {
            // SAFETY: guaranteed by the caller.
            Ok(unsafe { &mut *(s as *mut FmuState<V, S>) })
        }
    }

    /// The new state of `r` stored in `*state` (see [`store`]), or the failure's status.
    ///
    /// # Safety
    /// As [`store`].
    unsafe fn store_result<V: Version, S: Slave>(
        state: *mut *mut c_void,
        r: Result<FmuState<V, S>, Status>,
    ) -> Status {
        // SAFETY: guaranteed by the caller.
        r.map(|s| unsafe { store(state, s) })
            .err()
            .unwrap_or(Status::Ok)
    }

    /// `fmiXGetFMUstate`: a new state, or overwrites `*state` if it is non-NULL.
    ///
    /// # Safety
    /// `c` as in [`guard`]; `state` points to NULL or to a state of this layer.
    pub unsafe fn get<V: Version, S: Slave>(c: *mut c_void, state: *mut *mut c_void) -> c_int {
        let call = V::call(Common::GetFmuState);
        // SAFETY: standard arguments.
        unsafe {
            guard::<V, S>(c, call, |b| {
                if state.is_null() {
                    return Err(null_state::<V>(call));
                }
                Ok(store_result(state, b.inst.get_fmu_state()))
            })
        }
    }

    /// `fmiXSetFMUstate`.
    ///
    /// # Safety
    /// `c` as in [`guard`]; `state` a state pointer of this layer.
    pub unsafe fn set<V: Version, S: Slave>(c: *mut c_void, state: *mut c_void) -> c_int {
        let call = V::call(Common::SetFmuState);
        // SAFETY: standard arguments.
        unsafe {
            guard::<V, S>(c, call, |b| {
                let s = state_ref::<V, S>(state, call)?;
                Ok(b.inst.set_fmu_state(s))
            })
        }
    }

    /// `fmiXFreeFMUstate`: frees `*state` and sets it to NULL.
    ///
    /// # Safety
    /// `state` NULL or pointing to NULL or to a state pointer of this layer.
    pub unsafe fn free<V: Version, S: Slave>(c: *mut c_void, state: *mut *mut c_void) -> c_int {
        // SAFETY: standard arguments.
        unsafe {
            guard::<V, S>(c, V::call(Common::FreeFmuState), |b| {
                let st = b.inst.check_free_fmu_state();
                if st == Status::Ok && !state.is_null() && !(*state).is_null() {
                    drop(Box::from_raw(*state as *mut FmuState<V, S>));
                    *state = std::ptr::null_mut();
                }
                Ok(st)
            })
        }
    }

    /// `fmiXSerializedFMUstateSize`.
    ///
    /// # Safety
    /// Standard arguments.
    pub unsafe fn size<V: Version, S: Slave>(
        c: *mut c_void,
        state: *mut c_void,
        size: *mut usize,
    ) -> c_int {
        let call = V::call(Common::SerializedFmuStateSize);
        // SAFETY: standard arguments.
        unsafe {
            guard::<V, S>(c, call, |b| {
                let s = state_ref::<V, S>(state, call)?;
                let out = slice_mut(size, 1, V::name(call), "size")?;
                Ok(put(&mut out[0], b.inst.serialized_size(s)))
            })
        }
    }

    /// `fmiXSerializeFMUstate`.
    ///
    /// # Safety
    /// `bytes` has room for `size` bytes.
    pub unsafe fn serialize<V: Version, S: Slave>(
        c: *mut c_void,
        state: *mut c_void,
        bytes: *mut u8,
        size: usize,
    ) -> c_int {
        let call = V::call(Common::SerializeFmuState);
        // SAFETY: standard arguments.
        unsafe {
            guard::<V, S>(c, call, |b| {
                let s = state_ref::<V, S>(state, call)?;
                let buf = slice_mut(bytes, size, V::name(call), "serializedState")?;
                Ok(b.inst.serialize(s, buf))
            })
        }
    }

    /// `fmiXDeSerializeFMUstate`: a new state, or overwrites `*state` if non-NULL.
    ///
    /// # Safety
    /// `bytes` holds `size` bytes; `state` as in [`get`].
    pub unsafe fn deserialize<V: Version, S: Slave>(
        c: *mut c_void,
        bytes: *const u8,
        size: usize,
        state: *mut *mut c_void,
    ) -> c_int {
        let call = V::call(Common::DeserializeFmuState);
        // SAFETY: standard arguments.
        unsafe {
            guard::<V, S>(c, call, |b| {
                let data = slice(bytes, size, V::name(call), "serializedState")?;
                if state.is_null() {
                    return Err(null_state::<V>(call));
                }
                Ok(store_result(state, b.inst.deserialize(data)))
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const E: StateEnvelope = StateEnvelope {
        magic: b"TESTCS\x00\x01",
        format: 7,
    };

    #[test]
    fn the_envelope_has_the_documented_layout_and_opens_to_its_payload() {
        let h = Sealed {
            code: 5,
            stop: Some(2.0),
        };
        let b = E.seal(h, &[0xaa, 0xbb]);
        // Hand-built: magic, format 7 (LE u32), code 5, stop 2.0 (LE f64: 0x4000_0000_0000_0000),
        // length 2 (LE u64), payload, CRC-32.
        let mut want = b"TESTCS\x00\x01".to_vec();
        want.extend_from_slice(&[7, 0, 0, 0, 5, 0, 0, 0, 0, 0, 0, 0, 0x40]);
        want.extend_from_slice(&[2, 0, 0, 0, 0, 0, 0, 0, 0xaa, 0xbb]);
        // CRC-32 (IEEE) check value of "123456789" is cbf43926: the same function seals.
        assert_eq!(crc32fast::hash(b"123456789"), 0xcbf4_3926);
        let crc = crc32fast::hash(&want);
        want.extend_from_slice(&crc.to_le_bytes());
        assert_eq!(b, want);
        assert_eq!(E.open(&b, "w").unwrap(), (h, &[0xaa, 0xbb][..]));
        let none = Sealed {
            code: 1,
            stop: None,
        };
        let b = E.seal(none, &[]);
        assert!(f64::from_le_bytes(b[13..21].try_into().unwrap()).is_nan());
        assert_eq!(E.open(&b, "w").unwrap(), (none, &[][..]));
    }

    #[test]
    fn a_changed_byte_wrong_magic_format_or_length_is_refused_by_name() {
        let b = E.seal(
            Sealed {
                code: 1,
                stop: None,
            },
            &[1, 2, 3],
        );
        let mut c = b.clone();
        c[STATE_HEADER] ^= 1;
        assert!(E.open(&c, "w").unwrap_err().contains("checksum"));
        assert!(
            E.open(&b[..b.len() - 1], "w")
                .unwrap_err()
                .contains("payload of 3 bytes")
        );
        let other = StateEnvelope { format: 8, ..E };
        assert!(
            other
                .open(&b, "w")
                .unwrap_err()
                .contains("envelope format 8, not 7")
        );
        let mut m = b.clone();
        m[0] ^= 1;
        assert_eq!(
            E.open(&m, "wr").unwrap_err(),
            "bytes written by wr of this FMU"
        );
        assert!(E.open(&[], "w").is_err());
        // an infinite stop time, sealed with a valid checksum, is refused by name
        let inf = E.seal(
            Sealed {
                code: 1,
                stop: Some(f64::INFINITY),
            },
            &[],
        );
        assert!(E.open(&inf, "w").unwrap_err().contains("stop time"));
    }

    /// FMI 2.0.4 §2.1.5 / §2.1.3 and FMI 3.0 §2.2.4: Warning and Discard messages only with
    /// their category on, Error and Fatal always.
    #[test]
    fn the_log_filter_lets_errors_through_and_the_rest_by_category() {
        let mut f = LogFilter::new(false);
        assert!(!f.category_on("logStatusDiscard") && !f.category_on("logCalls"));
        f.set(true, &[]).unwrap();
        assert!(f.category_on("logStatusDiscard") && f.category_on("logCalls"));
        f.set(false, &["logCalls".into()]).unwrap();
        assert!(!f.category_on("logCalls"));
        f.set(true, &["logStatusWarning".into()]).unwrap();
        assert!(f.category_on("logStatusWarning") && !f.category_on("logStatusDiscard"));
        assert_eq!(f.set(true, &["nope".into()]), Err("nope".into()));
        assert_eq!(category_of(Status::Discard), "logStatusDiscard");
    }
}
