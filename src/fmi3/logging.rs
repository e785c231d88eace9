//! The sink through which an FMI 3 instance reports (the host's `fmi3LogMessageCallback`,
//! wrapped in the C layer; a collecting sink in tests). Categories and the debug filter are the
//! FMI 2 layer's ([`crate::fmi2::logging`]): the same names are standard in both versions.

use super::types::Status;
pub use crate::fmi2::logging::{CATEGORIES, LogFilter};

/// The category a status is logged under.
pub fn category_of(status: Status) -> &'static str {
    match status {
        Status::Warning => "logStatusWarning",
        Status::Discard => "logStatusDiscard",
        Status::Error => "logStatusError",
        Status::Fatal => "logStatusFatal",
        Status::Ok => "logEvents",
    }
}

/// Where log lines go.
pub trait LogSink: Send {
    /// Emit one message (never called with an empty category).
    fn log(&self, status: Status, category: &str, message: &str);
}

/// Drops everything (the host gave no callback).
pub struct NullSink;
impl LogSink for NullSink {
    fn log(&self, _: Status, _: &str, _: &str) {}
}
