//! The ranges of the command line's numeric options, checked before a model is built or memory
//! is allocated. A value outside its range is an error of one line that names the option, the
//! value and the range; so are requests whose size (samples, speeds, list entries, integration
//! steps) would not fit, computed from the options before anything is allocated.

use crate::analysis::run::{
    HISTORY_BUDGET_BYTES, MAX_RUN_SAMPLES, RunError, check_history, default_sample_interval,
    history_channels,
};
use crate::spec::ModelDefinition;

/// A closed (or, with `lo_open`, left-open) interval of an option's values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// What the value is ("flow speed", "time", …).
    pub what: &'static str,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound (included).
    pub hi: f64,
    /// The lower bound itself is excluded.
    pub lo_open: bool,
    /// Zero is allowed besides the interval (e.g. still air below the slowest flow).
    pub or_zero: bool,
    /// Unit, e.g. "m/s" (empty for ratios).
    pub unit: &'static str,
}

/// Flow speeds U, m/s: 0 (still air) or 0.001 to 100 (the vortex lattice is incompressible:
/// Mach 0.3 is about 100 m/s; below 1 mm/s the aerodynamic step Δx/U is days long, and speeds
/// near the smallest normal numbers make the march spin).
pub const SPEED: Range = Range {
    what: "flow speed",
    lo: 1e-3,
    hi: 100.0,
    lo_open: false,
    or_zero: true,
    unit: "m/s",
};

/// Lowest speed of the flutter analysis, m/s: 0.1 to 100 (the aerodynamic step Δx/U grows
/// without bound as U → 0).
pub const FLUTTER_SPEED: Range = Range {
    what: "flow speed",
    lo: 0.1,
    hi: 100.0,
    lo_open: false,
    or_zero: false,
    unit: "m/s",
};

/// Simulated durations and analysis windows, s: above 0, at most 100 000 (about a day; a
/// steady limit cycle takes tens of seconds, a DC run of 6 R·C₀ a few hundred).
pub const TIME: Range = Range {
    what: "time",
    lo: 0.0,
    hi: 1e5,
    lo_open: true,
    or_zero: false,
    unit: "s",
};

/// Sampling intervals of histories, s: 1 µs to 1 s.
pub const SAMPLE: Range = Range {
    what: "sampling interval",
    lo: 1e-6,
    hi: 1.0,
    lo_open: false,
    or_zero: false,
    unit: "s",
};

/// Bisection tolerance of the flutter speed, m/s: 1e-6 to 10.
pub const FLUTTER_TOLERANCE: Range = Range {
    what: "speed tolerance",
    lo: 1e-6,
    hi: 10.0,
    lo_open: false,
    or_zero: false,
    unit: "m/s",
};

/// Relative amplitude change that counts as steady: above 0, at most 1.
pub const RELATIVE_TOLERANCE: Range = Range {
    what: "relative change",
    lo: 0.0,
    hi: 1.0,
    lo_open: true,
    or_zero: false,
    unit: "",
};

/// Re-seed amplitude of the sweep, w/L: 0 to 0.1.
pub const SEED: Range = Range {
    what: "tip deflection ratio w/L",
    lo: 0.0,
    hi: 0.1,
    lo_open: false,
    or_zero: false,
    unit: "",
};

/// Shaker force amplitudes F₀, N: 0 to 1000.
pub const FORCE: Range = Range {
    what: "force amplitude",
    lo: 0.0,
    hi: 1000.0,
    lo_open: false,
    or_zero: false,
    unit: "N",
};

/// Load resistances, Ω: 1 to 1e12.
pub const RESISTANCE: Range = Range {
    what: "resistance",
    lo: 1.0,
    hi: 1e12,
    lo_open: false,
    or_zero: false,
    unit: "Ω",
};

/// Storage capacitance C₀ of the DC bridge, F: 1 nF to 1 F.
pub const CAPACITANCE: Range = Range {
    what: "capacitance",
    lo: 1e-9,
    hi: 1.0,
    lo_open: false,
    or_zero: false,
    unit: "F",
};

/// Length of a DC run in time constants R·C₀: above 0, at most 100.
pub const SETTLE: Range = Range {
    what: "number of time constants",
    lo: 0.0,
    hi: 100.0,
    lo_open: true,
    or_zero: false,
    unit: "",
};

/// Most entries of a list option (forces, speeds, resistances).
pub const MAX_LIST: usize = 1000;

/// Most stations of the printed mode shapes.
pub const MAX_POINTS: usize = 10_001;

/// Most speeds of a sweep (upward leg).
pub const MAX_SWEEP_POINTS: usize = 10_000;

/// Most integration steps of one command (structural RK4 steps or aerodynamic steps, whichever
/// are more), estimated from the durations, `simulation.max_time_step` and the flow speed.
pub const MAX_STEPS: f64 = 1e9;

/// A number as the help texts write it: 1e5, 0.001, 22.
pub fn num(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-3..1e5).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// A count as the error messages write it: 12000, 3.80e13.
pub fn count(v: f64) -> String {
    if v.abs() < 1e6 {
        format!("{v:.0}")
    } else {
        format!("{v:.2e}")
    }
}

impl Range {
    /// "a time in (0, 1e5] s" ("0 or a flow speed in …" with `or_zero`).
    pub fn expected(&self) -> String {
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        format!(
            "{}a {} in {}{}, {}]{unit}",
            if self.or_zero { "0 or " } else { "" },
            self.what,
            if self.lo_open { "(" } else { "[" },
            num(self.lo),
            num(self.hi)
        )
    }

    /// The value is in the range.
    pub fn contains(&self, v: f64) -> bool {
        if self.or_zero && v == 0.0 {
            return true;
        }
        v.is_finite()
            && (if self.lo_open {
                v > self.lo
            } else {
                v >= self.lo
            })
            && v <= self.hi
    }

    /// `v` (−0 as 0), or the error "OPTION VALUE: expected …".
    pub fn check(&self, option: &str, v: f64) -> Result<f64, String> {
        if self.contains(v) {
            Ok(v + 0.0)
        } else {
            Err(format!("{option} {}: expected {}", num(v), self.expected()))
        }
    }

    /// [`Range::check`] of an optional value.
    pub fn check_opt(&self, option: &str, v: Option<f64>) -> Result<Option<f64>, String> {
        v.map(|v| self.check(option, v)).transpose()
    }
}

/// The sampling interval a run of `def` uses: `sample` or the model's default.
pub fn sample_interval(def: &ModelDefinition, sample: Option<f64>) -> f64 {
    sample.unwrap_or_else(|| default_sample_interval(def.shaker.frequency))
}

/// Describe the sampling of an error message: "--sample 0.001 s" or "the default sampling of
/// 0.001 s".
fn sampling(sample: Option<f64>, dt: f64) -> String {
    match sample {
        Some(_) => format!("--sample {} s", num(dt)),
        None => format!("the default sampling of {} s", num(dt)),
    }
}

/// Check that a run of `duration` seconds sampled every `dt` seconds (`sample`: the option, if
/// given) keeps at most `keep` seconds in memory; `what` names the options that set `keep`
/// ("--window 4 s"). Errors name the options and values.
pub fn check_run(
    def: &ModelDefinition,
    duration_option: &str,
    duration: f64,
    sample: Option<f64>,
    keep: (f64, &str),
) -> Result<(), String> {
    let dt = sample_interval(def, sample);
    if !SAMPLE.contains(dt) {
        return Err(format!(
            "shaker.frequency = {} Hz: the default sampling of 40 samples per period is {} s, \
expected {}",
            num(def.shaker.frequency),
            num(dt),
            SAMPLE.expected()
        ));
    }
    let samples = (duration / dt).round();
    if samples.is_nan() || samples > MAX_RUN_SAMPLES as f64 {
        return Err(format!(
            "{duration_option} {} s at {} is {} samples, more than {}: shorten the duration or \
lengthen the sampling interval",
            num(duration),
            sampling(sample, dt),
            count(samples),
            count(MAX_RUN_SAMPLES as f64)
        ));
    }
    let channels = history_channels(def.modes.count, def.effective_ports().len());
    match check_history(keep.0, dt, channels) {
        Ok(_) => Ok(()),
        Err(RunError::TooLarge { samples, mib, .. }) => Err(format!(
            "{}: keeping {} s of history at {} is {} samples of {channels} channels \
({mib:.0} MiB), more than the {} MiB budget: shorten the window or lengthen the sampling \
interval",
            keep.1,
            num(keep.0),
            sampling(sample, dt),
            count(samples),
            HISTORY_BUDGET_BYTES >> 20
        )),
        Err(e) => Err(format!("{}: {e}", keep.1)),
    }
}

/// Check the integration work of `seconds` of simulated time at flow speeds up to `speed`:
/// structural RK4 steps of at most `simulation.max_time_step` and aerodynamic steps Δx/U,
/// at most [`MAX_STEPS`] of either. `what` names the options that set `seconds`.
pub fn check_steps(
    def: &ModelDefinition,
    seconds: f64,
    speed: f64,
    what: &str,
) -> Result<(), String> {
    let h = def.simulation.max_time_step;
    let rk4 = seconds / h;
    let aero = if speed > 0.0 {
        seconds * speed * def.aero.chordwise as f64 / def.substrate.length
    } else {
        0.0
    };
    let steps = rk4.max(aero);
    if steps <= MAX_STEPS {
        return Ok(());
    }
    let why = if rk4 >= aero {
        format!(
            "{} structural steps of simulation.max_time_step = {} s",
            count(rk4),
            num(h)
        )
    } else {
        format!(
            "{} aerodynamic steps at {} m/s with aero.chordwise = {}",
            count(aero),
            num(speed),
            def.aero.chordwise
        )
    };
    Err(format!(
        "{what}: {} s of simulated time is {why}, more than {}",
        num(seconds),
        count(MAX_STEPS)
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_name_the_option_value_and_bounds() {
        assert_eq!(SPEED.check("--u", 3.0), Ok(3.0));
        assert_eq!(
            SPEED.check("--u", f64::NAN).unwrap_err(),
            "--u NaN: expected 0 or a flow speed in [0.001, 100] m/s"
        );
        assert!(SPEED.check("--u", 0.0).is_ok() && SPEED.check("--u", -0.0).is_ok());
        assert!(SPEED.check("--u", 1e-308).is_err());
        assert_eq!(
            TIME.check("--duration", 0.0).unwrap_err(),
            "--duration 0: expected a time in (0, 1e5] s"
        );
        assert!(TIME.check("--duration", 1e5).is_ok());
        assert!(TIME.check("--duration", f64::INFINITY).is_err());
        assert!(SAMPLE.check("--sample", 1e-12).is_err());
        assert_eq!(
            RELATIVE_TOLERANCE.check("--tolerance", 2.0).unwrap_err(),
            "--tolerance 2: expected a relative change in (0, 1]"
        );
    }

    #[test]
    fn sizes_are_checked_before_a_run() {
        let def = ModelDefinition::default_model();
        assert!(check_run(&def, "--duration", 10.0, None, (8.0, "--window 4 s")).is_ok());
        let e = check_run(&def, "--duration", 10.0, Some(1e-6), (8.0, "--window 4 s")).unwrap_err();
        assert!(
            e.starts_with("--window 4 s: keeping 8 s of history at --sample 1e-6 s"),
            "{e}"
        );
        let e = check_run(&def, "--duration", 1e5, Some(1e-6), (8.0, "--window")).unwrap_err();
        assert!(
            e.starts_with("--duration 1e5 s at --sample 1e-6 s is 1.00e11 samples"),
            "{e}"
        );
        let mut fast = def.clone();
        fast.shaker.frequency = 1e5;
        let e = check_run(&fast, "--duration", 1.0, None, (0.1, "--window")).unwrap_err();
        assert!(
            e.starts_with("shaker.frequency = 1e5 Hz: the default sampling"),
            "{e}"
        );
        assert!(check_steps(&def, 10.0, 20.0, "--duration 10 s").is_ok());
        let mut fine = def.clone();
        fine.aero.chordwise = 400;
        let e = check_steps(&fine, 1e5, 100.0, "--duration 1e5 s").unwrap_err();
        assert!(e.contains("aerodynamic steps at 100 m/s"), "{e}");
        fine.simulation.max_time_step = 1e-6;
        let e = check_steps(&fine, 1e4, 0.0, "--duration 1e4 s").unwrap_err();
        assert!(e.contains("1.00e10 structural steps"), "{e}");
    }
}
