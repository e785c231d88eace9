//! Log categories and the sink through which an instance reports (the host's
//! `fmi2CallbackLogger`, wrapped in the C layer; a collecting sink in tests).

use super::types::Status;

/// Categories declared in `<LogCategories>`.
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

/// Where log lines go.
pub trait LogSink: Send {
    /// Emit one message (never called with an empty category).
    fn log(&self, status: Status, category: &str, message: &str);
}

/// Drops everything (the host gave no logger).
pub struct NullSink;
impl LogSink for NullSink {
    fn log(&self, _: Status, _: &str, _: &str) {}
}

/// Debug-logging switches set by `fmi2SetDebugLogging`.
#[derive(Debug, Clone)]
pub struct LogFilter {
    on: bool,
    enabled: [bool; CATEGORIES.len()],
}

impl LogFilter {
    /// `loggingOn` from `fmi2Instantiate`: all categories on or off.
    pub fn new(on: bool) -> Self {
        LogFilter {
            on,
            enabled: [true; CATEGORIES.len()],
        }
    }
    /// `fmi2SetDebugLogging`: an empty list means every category. Unknown names are an error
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
    /// Whether debug logging is on and `category` enabled, whatever the status.
    pub fn category_on(&self, category: &str) -> bool {
        self.on
            && CATEGORIES
                .iter()
                .position(|(n, _)| *n == category)
                .is_some_and(|i| self.enabled[i])
    }
    /// Whether a debug message of `category` goes out. Messages for non-OK statuses always go
    /// out (the host must learn why a call failed).
    pub fn passes(&self, status: Status, category: &str) -> bool {
        if !matches!(status, Status::Ok | Status::Pending) {
            return true;
        }
        self.category_on(category)
    }
}
