//! A time-domain run of the coupled model and its steady-state summary.
//!
//! The run marches the [`Simulator`] from its initial state, samples the response every
//! `sample_interval` seconds, and analyses the last `window` seconds (default: the last 40 % of
//! the run) as the steady state: amplitudes are half the peak-to-peak range, the dominant
//! frequency and the 3f/1f ratios come from [`super::signal::Spectrum`], and the modal share of
//! mode i is rms(q_i) / Σ_j rms(q_j) for the tip-normalised modes (the part of the tip motion each
//! mode carries), likewise for accelerations with q̈_i.

use super::signal::{Spectrum, amplitude, harmonic_ratio, mean, rms};
use crate::system::{EnergyLedger, SimError, Simulator};
use serde::Serialize;

/// Standard gravity, m/s², for accelerations in g.
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// Run controls.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOptions {
    /// Simulated duration, s.
    pub duration: f64,
    /// Sampling interval of the recorded histories, s (default: 1 ms, or finer so that the
    /// shaker frequency has ≥ 40 samples per period).
    pub sample_interval: Option<f64>,
    /// Length of the analysed steady-state window at the end of the run, s (default 40 % of
    /// the duration).
    pub window: Option<f64>,
}

/// Recorded histories (one entry per sample).
#[derive(Debug, Clone, Default)]
pub struct History {
    /// Sampling interval, s.
    pub dt: f64,
    /// Time, s.
    pub time: Vec<f64>,
    /// Tip deflection, m.
    pub tip_deflection: Vec<f64>,
    /// Tip velocity, m/s.
    pub tip_velocity: Vec<f64>,
    /// Tip acceleration, m/s².
    pub tip_acceleration: Vec<f64>,
    /// Modal coordinates, per mode.
    pub modal: Vec<Vec<f64>>,
    /// Modal accelerations, per mode.
    pub modal_acceleration: Vec<Vec<f64>>,
    /// Port voltages, per port.
    pub port_voltage: Vec<Vec<f64>>,
    /// Port power (built-in load + host), per port, W.
    pub port_power: Vec<Vec<f64>>,
    /// DC voltage across C₀ of bridge loads, per port, V (0 without a bridge).
    pub port_dc_voltage: Vec<Vec<f64>>,
    /// Samples recorded and since dropped from the front (a run that keeps only its last
    /// seconds, [`Recording::keep`]); the history starts `dropped`·`dt` after the run.
    pub dropped: usize,
}

/// Summary of one port.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PortReport {
    /// Port name.
    pub name: String,
    /// Half peak-to-peak voltage, V.
    pub voltage_amplitude_v: f64,
    /// RMS voltage, V.
    pub voltage_rms_v: f64,
    /// Mean electrical power into the built-in load and the host, W (for a bridge load: the
    /// DC power V_dc²/R in its load resistor).
    pub mean_power_w: f64,
    /// Mean DC voltage across C₀ of a bridge load in the window, V (0 without a bridge).
    pub dc_voltage_v: f64,
}

/// Divergence details.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Divergence {
    /// Time of divergence, s.
    pub time_s: f64,
    /// |w_tip|/L at divergence.
    pub tip_ratio: f64,
    /// What was detected.
    pub reason: String,
    /// "no bounded response" (growth without bound) or "no physical response" (the plate left
    /// the flat lattice's range, `aero.max_rotation`).
    pub kind: String,
}

/// Summary of a run (the `simulate --json` object).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct RunReport {
    /// Model name.
    pub model: String,
    /// Flow speed, m/s.
    pub flow_speed_m_s: f64,
    /// Simulated time reached, s.
    pub duration_s: f64,
    /// The response stayed within the model's range for the whole run.
    pub bounded: bool,
    /// Present when the response diverged.
    pub divergence: Option<Divergence>,
    /// The amplitude changed by less than 2 % between the last two windows.
    pub steady_state: bool,
    /// Tip amplitude w/L in the window.
    pub tip_amplitude_over_length: f64,
    /// Tip acceleration amplitude, g.
    pub tip_acceleration_amplitude_g: f64,
    /// Dominant frequency of the tip deflection, Hz.
    pub dominant_frequency_hz: f64,
    /// 3f/1f amplitude ratio of the tip deflection.
    pub displacement_harmonic_ratio: f64,
    /// 3f/1f amplitude ratio of the tip acceleration.
    pub acceleration_harmonic_ratio: f64,
    /// Modal shares of the displacement (sum 1).
    pub displacement_mode_shares: Vec<f64>,
    /// Modal shares of the acceleration (sum 1).
    pub acceleration_mode_shares: Vec<f64>,
    /// Per port.
    pub ports: Vec<PortReport>,
    /// Energy-balance residual relative to the largest energy of the run.
    pub energy_balance_residual: f64,
    /// Energy ledger at the end, J.
    pub energy: LedgerReport,
    /// The march's work since the simulator was built.
    pub march: MarchReport,
}

/// The march's work: RK4 steps and lattice updates since the simulator was built
/// ([`Simulator::time_steps`], [`Simulator::lattice_updates`]).
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct MarchReport {
    /// RK4 steps taken.
    pub rk4_steps: u64,
    /// Lattice updates (the start of the lattice not counted).
    pub lattice_updates: u64,
}

/// Serializable energy ledger, J.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct LedgerReport {
    /// Kinetic energy now.
    pub kinetic_j: f64,
    /// Strain energy now.
    pub strain_j: f64,
    /// Stored electric energy now.
    pub electric_j: f64,
    /// Dissipated by modal damping.
    pub damping_dissipated_j: f64,
    /// Dissipated in built-in loads.
    pub load_dissipated_j: f64,
    /// Delivered to the host's networks.
    pub host_delivered_j: f64,
    /// Work of the point force.
    pub force_work_j: f64,
    /// Work of the air on the plate through the vortex lattice.
    pub aero_work_j: f64,
    /// Work of the cross-flow drag (either sign: its U sin θ part can feed energy in).
    pub drag_work_j: f64,
    /// Stored energy at the start.
    pub initial_j: f64,
    /// Balance residual.
    pub residual_j: f64,
}

impl From<EnergyLedger> for LedgerReport {
    fn from(e: EnergyLedger) -> Self {
        LedgerReport {
            kinetic_j: e.kinetic,
            strain_j: e.strain,
            electric_j: e.electric,
            damping_dissipated_j: e.damping_dissipated,
            load_dissipated_j: e.load_dissipated,
            host_delivered_j: e.host_delivered,
            force_work_j: e.force_work,
            aero_work_j: e.aero_work,
            drag_work_j: e.drag_work,
            initial_j: e.initial,
            residual_j: e.residual(),
        }
    }
}

/// Errors of a run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RunError {
    /// Invalid run option.
    #[error("{name} = {value}: expected {expected}")]
    Invalid {
        name: String,
        value: f64,
        expected: String,
    },
    /// The simulator rejected an input.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The samples a run has to keep do not fit in [`HISTORY_BUDGET_BYTES`].
    #[error(
        "keeping {seconds} s of history at {dt} s sampling is {samples} samples of {channels} \
channels ({mib:.0} MiB), more than the {budget_mib} MiB history budget"
    )]
    TooLarge {
        /// Seconds of history to keep.
        seconds: f64,
        /// Sampling interval, s.
        dt: f64,
        /// Samples to keep.
        samples: f64,
        /// Recorded channels (time, tip, modal, port) plus the spectrum's work space.
        channels: usize,
        /// Memory needed, MiB.
        mib: f64,
        /// The budget, MiB.
        budget_mib: usize,
    },
    /// More samples than [`MAX_RUN_SAMPLES`].
    #[error("{duration} s at {dt} s sampling is {samples} samples, more than {limit}")]
    TooManySamples {
        /// Duration, s.
        duration: f64,
        /// Sampling interval, s.
        dt: f64,
        /// Samples the run would take.
        samples: f64,
        /// [`MAX_RUN_SAMPLES`].
        limit: usize,
    },
    /// The sample sink failed (e.g. writing a CSV file).
    #[error("{0}")]
    Sink(String),
}

/// Memory the kept histories of a run may take, bytes (2 GiB), checked before allocating.
pub const HISTORY_BUDGET_BYTES: usize = 2 << 30;

/// Most samples one run may take (10⁸: 10⁵ s at the default 1 ms).
pub const MAX_RUN_SAMPLES: usize = 100_000_000;

/// Bytes per kept sample and channel: 8 for the f64, times 5/4 for the slack of dropping old
/// samples in blocks ([`Recording::keep`]).
const BYTES_PER_VALUE: f64 = 10.0;

/// Work space of the spectrum (8× zero-padded complex FFT, rounded up to a power of two),
/// counted as channels.
const SPECTRUM_CHANNELS: usize = 32;

/// Channels of a history of `modes` modes and `ports` ports (time, tip deflection, velocity,
/// acceleration, q and q̈ per mode, voltage, power and DC voltage per port) plus the spectrum's
/// work space.
pub fn history_channels(modes: usize, ports: usize) -> usize {
    4 + 2 * modes + 3 * ports + SPECTRUM_CHANNELS
}

/// Check that `seconds` of history sampled every `dt` seconds fits in [`HISTORY_BUDGET_BYTES`]
/// for `channels` ([`history_channels`]); returns the number of samples to keep.
pub fn check_history(seconds: f64, dt: f64, channels: usize) -> Result<usize, RunError> {
    let samples = (seconds / dt).ceil() + 1.0;
    let bytes = samples * channels as f64 * BYTES_PER_VALUE;
    if !(bytes.is_finite() && bytes <= HISTORY_BUDGET_BYTES as f64) {
        return Err(RunError::TooLarge {
            seconds,
            dt,
            samples,
            channels,
            mib: bytes / (1 << 20) as f64,
            budget_mib: HISTORY_BUDGET_BYTES >> 20,
        });
    }
    Ok(samples as usize)
}

/// The default sampling interval of a model: 1 ms, or finer so that the shaker frequency has
/// ≥ 40 samples per period.
pub fn default_sample_interval(shaker_frequency: f64) -> f64 {
    let f = shaker_frequency.max(1.0);
    (1e-3_f64).min(1.0 / (40.0 * f))
}

/// A consumer of every recorded sample: called with the history and the index of the new
/// sample in it; an error ends the run with [`RunError::Sink`].
pub type SampleSink<'a> = &'a mut dyn FnMut(&History, usize) -> Result<(), String>;

/// What a run keeps in memory and where else its samples go.
#[derive(Default)]
pub struct Recording<'a> {
    /// Keep only the samples of the last `keep` seconds (`None`: every sample); older samples
    /// are dropped in blocks, so memory follows `keep`, not the duration.
    pub keep: Option<f64>,
    /// Called after every recorded sample (e.g. to stream rows to a CSV file).
    pub sink: Option<SampleSink<'a>>,
}

/// March `sim` for `opts.duration` seconds, recording histories; `progress(fraction)` is called
/// now and then. Divergence ends the run early and is reported, not returned as an error.
/// Keeps every sample; [`run_with`] keeps only the last seconds and streams samples.
pub fn run(
    sim: &mut Simulator,
    opts: &RunOptions,
    progress: impl FnMut(f64),
) -> Result<(History, Option<Divergence>), RunError> {
    run_with(sim, opts, Recording::default(), progress)
}

/// [`run`] with a [`Recording`]: the samples older than `recording.keep` seconds are dropped and
/// every sample is handed to `recording.sink`. The samples to keep are checked against
/// [`HISTORY_BUDGET_BYTES`] and the run's samples against [`MAX_RUN_SAMPLES`] before anything
/// is allocated.
pub fn run_with(
    sim: &mut Simulator,
    opts: &RunOptions,
    mut recording: Recording<'_>,
    mut progress: impl FnMut(f64),
) -> Result<(History, Option<Divergence>), RunError> {
    if !(opts.duration.is_finite() && opts.duration > 0.0) {
        return Err(RunError::Invalid {
            name: "duration".into(),
            value: opts.duration,
            expected: "a finite duration > 0 s".into(),
        });
    }
    let def = sim.model().definition().clone();
    let dt = match opts.sample_interval {
        Some(d) if d.is_finite() && d > 0.0 => d,
        Some(d) => {
            return Err(RunError::Invalid {
                name: "sample interval".into(),
                value: d,
                expected: "a finite interval > 0 s".into(),
            });
        }
        None => default_sample_interval(def.shaker.frequency),
    };
    let n = sim.model().mode_count();
    let np = sim.model().ports().len();
    let total = (opts.duration / dt).round().max(1.0);
    if total > MAX_RUN_SAMPLES as f64 {
        return Err(RunError::TooManySamples {
            duration: opts.duration,
            dt,
            samples: total,
            limit: MAX_RUN_SAMPLES,
        });
    }
    let samples = total as usize;
    let kept = match recording.keep {
        Some(k) if k.is_finite() && k > 0.0 => k.min(opts.duration),
        Some(k) => {
            return Err(RunError::Invalid {
                name: "kept history".into(),
                value: k,
                expected: "a finite time > 0 s".into(),
            });
        }
        None => opts.duration,
    };
    let keep = check_history(kept, dt, history_channels(n, np))?.min(samples + 1);
    // drop old samples in blocks of a quarter of what is kept
    let capacity = if keep > samples {
        samples + 1
    } else {
        (keep + keep / 4 + 1).min(samples + 1)
    };
    let mut h = History {
        dt,
        time: Vec::with_capacity(capacity),
        tip_deflection: Vec::with_capacity(capacity),
        tip_velocity: Vec::with_capacity(capacity),
        tip_acceleration: Vec::with_capacity(capacity),
        modal: vec![Vec::with_capacity(capacity); n],
        modal_acceleration: vec![Vec::with_capacity(capacity); n],
        port_voltage: vec![Vec::with_capacity(capacity); np],
        port_power: vec![Vec::with_capacity(capacity); np],
        port_dc_voltage: vec![Vec::with_capacity(capacity); np],
        dropped: 0,
    };
    let t0 = sim.time();
    let mut qdd = vec![0.0; n];
    let mut ports = Vec::with_capacity(np);
    let mut record = |sim: &mut Simulator, h: &mut History| -> Result<(), RunError> {
        let tip = sim.tip_and_accelerations(&mut qdd);
        sim.ports(&mut ports);
        let q = sim.modal_coordinates();
        h.time.push(sim.time());
        h.tip_deflection.push(tip.deflection);
        h.tip_velocity.push(tip.velocity);
        h.tip_acceleration.push(tip.acceleration);
        for i in 0..n {
            h.modal[i].push(q[i]);
            h.modal_acceleration[i].push(qdd[i]);
        }
        for (k, p) in ports.iter().enumerate() {
            h.port_voltage[k].push(p.voltage);
            h.port_power[k].push(p.load_power + p.host_power);
            h.port_dc_voltage[k].push(p.dc_voltage);
        }
        if let Some(sink) = recording.sink.as_mut() {
            sink(h, h.time.len() - 1).map_err(RunError::Sink)?;
        }
        if h.time.len() >= capacity {
            h.drop_front(h.time.len() - keep);
        }
        Ok(())
    };
    record(sim, &mut h)?;
    let mut divergence = None;
    let report_every = (samples / 100).max(1);
    for s in 1..=samples {
        let t = t0 + s as f64 * dt;
        match sim.advance_to(t) {
            Ok(()) => record(sim, &mut h)?,
            Err(SimError::Diverged {
                time,
                tip_ratio,
                reason,
                kind,
            }) => {
                divergence = Some(Divergence {
                    time_s: time,
                    tip_ratio,
                    reason,
                    kind: kind.to_string(),
                });
                break;
            }
            Err(e) => return Err(e.into()),
        }
        if s % report_every == 0 {
            progress(s as f64 / samples as f64);
        }
    }
    Ok((h, divergence))
}

/// Automatic steady-state detection: march in windows until the amplitude settles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadyOptions {
    /// Length of one window, s (default 3). The summary analyses the last window.
    pub window: f64,
    /// Relative change of the tip amplitude between consecutive windows below which the
    /// response counts as steady (default 0.01 = 1 %).
    pub tolerance: f64,
    /// Tip amplitude w/L below which a window whose amplitude did not grow counts as at rest
    /// (steady at zero; default 1e-5).
    pub rest_amplitude: f64,
    /// Longest simulated time, s (default 60): the march stops there, steady or not.
    pub max_duration: f64,
}

impl Default for SteadyOptions {
    fn default() -> Self {
        SteadyOptions {
            window: 3.0,
            tolerance: 0.01,
            rest_amplitude: 1e-5,
            max_duration: 60.0,
        }
    }
}

/// What [`run_steady`] found.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SteadyOutcome {
    /// The amplitude settled (or the flag came to rest) before `max_duration`.
    pub steady: bool,
    /// The tip amplitude w/L fell below `rest_amplitude`.
    pub at_rest: bool,
    /// Windows marched.
    pub windows: usize,
    /// Relative amplitude change between the last two windows (NaN with one window).
    pub last_change: f64,
}

impl History {
    /// Append `other`, dropping its first sample when it repeats this history's last time.
    fn append(&mut self, other: History) {
        let skip = match (self.time.last(), other.time.first()) {
            (Some(a), Some(b)) if (a - b).abs() <= 1e-9 * self.dt.max(other.dt) => 1,
            _ => 0,
        };
        if self.time.is_empty() {
            *self = other;
            return;
        }
        fn cat(a: &mut Vec<f64>, b: &[f64], skip: usize) {
            a.extend_from_slice(&b[skip.min(b.len())..]);
        }
        cat(&mut self.time, &other.time, skip);
        cat(&mut self.tip_deflection, &other.tip_deflection, skip);
        cat(&mut self.tip_velocity, &other.tip_velocity, skip);
        cat(&mut self.tip_acceleration, &other.tip_acceleration, skip);
        for (a, b) in self.modal.iter_mut().zip(&other.modal) {
            cat(a, b, skip);
        }
        for (a, b) in self
            .modal_acceleration
            .iter_mut()
            .zip(&other.modal_acceleration)
        {
            cat(a, b, skip);
        }
        for (a, b) in self.port_voltage.iter_mut().zip(&other.port_voltage) {
            cat(a, b, skip);
        }
        for (a, b) in self.port_power.iter_mut().zip(&other.port_power) {
            cat(a, b, skip);
        }
        for (a, b) in self.port_dc_voltage.iter_mut().zip(&other.port_dc_voltage) {
            cat(a, b, skip);
        }
    }

    /// Keep only the samples at and after time `t`.
    fn keep_from(&mut self, t: f64) {
        let k = self.time.partition_point(|&x| x < t - 1e-9 * self.dt);
        self.drop_front(k);
    }

    /// Drop the first `k` samples of every channel.
    fn drop_front(&mut self, k: usize) {
        self.dropped += k.min(self.time.len());
        let cut = |v: &mut Vec<f64>| {
            v.drain(..k.min(v.len()));
        };
        cut(&mut self.time);
        cut(&mut self.tip_deflection);
        cut(&mut self.tip_velocity);
        cut(&mut self.tip_acceleration);
        self.modal.iter_mut().for_each(cut);
        self.modal_acceleration.iter_mut().for_each(cut);
        self.port_voltage.iter_mut().for_each(cut);
        self.port_power.iter_mut().for_each(cut);
        self.port_dc_voltage.iter_mut().for_each(cut);
    }
}

/// March `sim` window by window ([`SteadyOptions::window`] seconds each) until the tip amplitude
/// of a window differs from the previous one by less than `tolerance` (relative), the amplitude
/// is below `rest_amplitude`·L and not growing, the response diverges, or `max_duration` is reached. Returns
/// the histories of the last two windows (summarise them with `window = Some(opts.window)`),
/// the divergence if any, and the outcome. `progress(fraction of max_duration)` now and then.
pub fn run_steady(
    sim: &mut Simulator,
    opts: &SteadyOptions,
    sample_interval: Option<f64>,
    progress: impl FnMut(f64),
) -> Result<(History, Option<Divergence>, SteadyOutcome), RunError> {
    run_steady_with(sim, opts, sample_interval, None, progress)
}

/// [`run_steady`] handing every sample of the march to `sink` once (the first sample of a
/// window repeats the last one of the previous window and is not handed on again). At most
/// three windows are held in memory, checked against [`HISTORY_BUDGET_BYTES`] first.
pub fn run_steady_with(
    sim: &mut Simulator,
    opts: &SteadyOptions,
    sample_interval: Option<f64>,
    mut sink: Option<SampleSink<'_>>,
    mut progress: impl FnMut(f64),
) -> Result<(History, Option<Divergence>, SteadyOutcome), RunError> {
    for (name, v) in [
        ("steady window", opts.window),
        ("steady tolerance", opts.tolerance),
        ("steady max duration", opts.max_duration),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(RunError::Invalid {
                name: name.into(),
                value: v,
                expected: "a finite value > 0".into(),
            });
        }
    }
    if !(opts.rest_amplitude.is_finite() && opts.rest_amplitude >= 0.0) {
        return Err(RunError::Invalid {
            name: "steady rest amplitude".into(),
            value: opts.rest_amplitude,
            expected: "a finite ratio ≥ 0".into(),
        });
    }
    let dt = sample_interval
        .unwrap_or_else(|| default_sample_interval(sim.model().definition().shaker.frequency));
    let channels = history_channels(sim.model().mode_count(), sim.model().ports().len());
    check_history(3.0 * opts.window.min(opts.max_duration), dt, channels)?;
    let l = sim.model().definition().substrate.length;
    let t_start = sim.time();
    let mut hist = History::default();
    let mut prev_amp: Option<f64> = None;
    let mut out = SteadyOutcome {
        steady: false,
        at_rest: false,
        windows: 0,
        last_change: f64::NAN,
    };
    loop {
        let done = sim.time() - t_start;
        let len = opts.window.min(opts.max_duration - done);
        if len <= 1e-9 * opts.window {
            break;
        }
        let t_win = sim.time();
        let first = out.windows == 0;
        let mut pass = |h: &History, i: usize| match sink.as_mut() {
            Some(sink) if first || i > 0 => sink(h, i),
            _ => Ok(()),
        };
        let (h, div) = run_with(
            sim,
            &RunOptions {
                duration: len,
                sample_interval,
                window: None,
            },
            Recording {
                keep: None,
                sink: Some(&mut pass),
            },
            |f| progress((done + f * len) / opts.max_duration),
        )?;
        let amp = amplitude(&h.tip_deflection) / l;
        hist.keep_from(t_win - opts.window);
        hist.append(h);
        out.windows += 1;
        if div.is_some() {
            return Ok((hist, div, out));
        }
        if let Some(p) = prev_amp {
            out.last_change = if amp > 0.0 {
                (amp - p).abs() / amp
            } else {
                0.0
            };
            if out.last_change < opts.tolerance {
                out.steady = true;
                break;
            }
            // at rest: small and not growing (a small but growing response above flutter
            // keeps marching)
            if amp < opts.rest_amplitude && amp <= p {
                out.steady = true;
                out.at_rest = true;
                break;
            }
        }
        prev_amp = Some(amp);
    }
    Ok((hist, None, out))
}

/// Summarise a run's histories over its last `window` seconds.
pub fn summarise(
    sim: &Simulator,
    h: &History,
    divergence: Option<Divergence>,
    window: Option<f64>,
) -> RunReport {
    let model = sim.model();
    let def = model.definition();
    let len = h.time.len();
    let duration = h.time.last().copied().unwrap_or(0.0) - h.time.first().copied().unwrap_or(0.0)
        + h.dropped as f64 * h.dt;
    let win = window.unwrap_or(0.4 * duration).min(duration);
    let nwin = ((win / h.dt).round() as usize).clamp(2.min(len), len);
    let a = len - nwin;
    let tail = |x: &Vec<f64>| x[a..].to_vec();
    let tip = tail(&h.tip_deflection);
    let acc = tail(&h.tip_acceleration);
    let l = def.substrate.length;
    let spec = Spectrum::new(&tip, h.dt);
    let fmin = 2.0 * spec.resolution;
    let f = spec.dominant_frequency(fmin).unwrap_or(0.0);
    let amp = amplitude(&tip);
    // steady: compare with the preceding window of the same length
    let steady = if a >= nwin {
        let prev = amplitude(&h.tip_deflection[a - nwin..a]);
        amp > 0.0 && (amp - prev).abs() / amp < 0.02
    } else {
        false
    };
    let shares = |xs: &Vec<Vec<f64>>| {
        let r: Vec<f64> = xs.iter().map(|x| rms(&x[a..])).collect();
        let s: f64 = r.iter().sum();
        r.iter()
            .map(|v| if s > 0.0 { v / s } else { 0.0 })
            .collect::<Vec<f64>>()
    };
    let ports = model
        .ports()
        .iter()
        .enumerate()
        .map(|(k, p)| {
            // a history without samples (a steady march shorter than a step) has no channels
            fn of(g: &[Vec<f64>], k: usize, a: usize) -> &[f64] {
                g.get(k).map_or(&[], |x| &x[a.min(x.len())..])
            }
            let v = of(&h.port_voltage, k, a);
            PortReport {
                name: p.name.clone(),
                voltage_amplitude_v: amplitude(v),
                voltage_rms_v: rms(v),
                mean_power_w: mean(of(&h.port_power, k, a)),
                dc_voltage_v: mean(of(&h.port_dc_voltage, k, a)),
            }
        })
        .collect();
    let ledger = sim.energy();
    RunReport {
        model: def.name.clone(),
        flow_speed_m_s: sim.flow_speed(),
        duration_s: duration,
        bounded: divergence.is_none(),
        divergence,
        steady_state: steady,
        tip_amplitude_over_length: amp / l,
        tip_acceleration_amplitude_g: amplitude(&acc) / STANDARD_GRAVITY,
        dominant_frequency_hz: f,
        displacement_harmonic_ratio: if f > 0.0 {
            harmonic_ratio(&tip, h.dt, f)
        } else {
            0.0
        },
        acceleration_harmonic_ratio: if f > 0.0 {
            harmonic_ratio(&acc, h.dt, f)
        } else {
            0.0
        },
        displacement_mode_shares: shares(&h.modal),
        acceleration_mode_shares: shares(&h.modal_acceleration),
        ports,
        energy_balance_residual: ledger.relative_residual(),
        energy: ledger.into(),
        march: MarchReport {
            rk4_steps: sim.time_steps(),
            lattice_updates: sim.lattice_updates(),
        },
    }
}

/// Histories as CSV, one row per sample, streamed as the samples come (quoted fields, so
/// port names with commas or quotes stay one column): time, tip deflection/velocity/acceleration,
/// q_i, port voltages, and the DC voltage across C₀ of each port with `bridged[k]` (a
/// diode-bridge load).
pub struct HistoryCsv<W: std::io::Write> {
    out: csv::Writer<W>,
    dc: Vec<usize>,
}

impl<W: std::io::Write> HistoryCsv<W> {
    /// Write the header for `modes` modes and the ports `port_names`.
    pub fn new(
        out: W,
        modes: usize,
        port_names: &[String],
        bridged: &[bool],
    ) -> std::io::Result<Self> {
        let mut out = csv::Writer::from_writer(out);
        let mut head = vec![
            "time_s".to_string(),
            "tip_deflection_m".into(),
            "tip_velocity_m_s".into(),
            "tip_acceleration_m_s2".into(),
        ];
        head.extend((1..=modes).map(|i| format!("q{i}_m")));
        head.extend(port_names.iter().map(|n| format!("{n}_voltage_v")));
        let dc: Vec<usize> = (0..port_names.len())
            .filter(|&k| bridged.get(k) == Some(&true))
            .collect();
        head.extend(
            dc.iter()
                .map(|&k| format!("{}_dc_voltage_v", port_names[k])),
        );
        out.write_record(&head)?;
        Ok(HistoryCsv { out, dc })
    }

    /// Write sample `s` of `h`.
    pub fn row(&mut self, h: &History, s: usize) -> std::io::Result<()> {
        let mut field = |v: f64| self.out.write_field(format!("{v:.9e}"));
        field(h.time[s])?;
        field(h.tip_deflection[s])?;
        field(h.tip_velocity[s])?;
        field(h.tip_acceleration[s])?;
        for q in &h.modal {
            field(q[s])?;
        }
        for v in &h.port_voltage {
            field(v[s])?;
        }
        for &k in &self.dc {
            self.out
                .write_field(format!("{:.9e}", h.port_dc_voltage[k][s]))?;
        }
        self.out.write_record(None::<&[u8]>)?;
        Ok(())
    }

    /// Flush the rows to the writer.
    pub fn finish(mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

/// Write a whole history as CSV (see [`HistoryCsv`]).
pub fn write_csv(
    h: &History,
    port_names: &[String],
    bridged: &[bool],
    out: &mut impl std::io::Write,
) -> std::io::Result<()> {
    let mut w = HistoryCsv::new(out, h.modal.len(), port_names, bridged)?;
    for s in 0..h.time.len() {
        w.row(h, s)?;
    }
    w.finish()
}
