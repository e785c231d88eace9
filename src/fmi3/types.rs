//! The FMI 3.0 C types as Rust sees them (fmi3PlatformTypes.h, fmi3FunctionTypes.h).

use std::ffi::{c_char, c_int, c_void};

/// `fmi3Status` as a Rust enum; `as i32` gives the C value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(i32)]
pub enum Status {
    /// `fmi3OK`
    Ok = 0,
    /// `fmi3Warning`
    Warning = 1,
    /// `fmi3Discard`
    Discard = 2,
    /// `fmi3Error`
    Error = 3,
    /// `fmi3Fatal`
    Fatal = 4,
}

impl Status {
    /// The name used in the standard (`fmi3OK`, …).
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "fmi3OK",
            Status::Warning => "fmi3Warning",
            Status::Discard => "fmi3Discard",
            Status::Error => "fmi3Error",
            Status::Fatal => "fmi3Fatal",
        }
    }
    /// The same status in the FMI 2 layer's terms (the codes 0–4 agree).
    pub fn from_fmi2(s: crate::fmi2::Status) -> Status {
        use crate::fmi2::Status as S2;
        match s {
            S2::Ok | S2::Pending => Status::Ok,
            S2::Warning => Status::Warning,
            S2::Discard => Status::Discard,
            S2::Error => Status::Error,
            S2::Fatal => Status::Fatal,
        }
    }
}

/// `fmi3LogMessageCallback`: `void (*)(instanceEnvironment, status, category, message)`.
pub type LogMessageCallback = unsafe extern "C" fn(
    instance_environment: *mut c_void,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
);

/// `fmi3DependencyKind` values (`fmi3GetVariableDependencies`).
pub mod dependency_kind {
    use std::ffi::c_int;
    /// `fmi3Independent`
    pub const INDEPENDENT: c_int = 0;
    /// `fmi3Constant`
    pub const CONSTANT: c_int = 1;
    /// `fmi3Fixed`
    pub const FIXED: c_int = 2;
    /// `fmi3Tunable`
    pub const TUNABLE: c_int = 3;
    /// `fmi3Discrete`
    pub const DISCRETE: c_int = 4;
    /// `fmi3Dependent`
    pub const DEPENDENT: c_int = 5;
}
