//! Flow-speed sweeps with continuation: limit-cycle amplitude, frequency, voltages and power
//! versus U, upward and (optionally) downward to expose hysteresis (docs/model.md §10).
//!
//! # Method
//!
//! One [`Simulator`] is marched through the speeds in turn. At each new speed
//! [`Simulator::set_flow_speed`] changes U on the running simulator, which keeps the structural
//! and electric state *and* the shed wake (the wake rows keep their circulation and position; see
//! [`crate::aero::AeroModel::set_speed`]), so every point continues from the end state of the
//! previous one. Each point is marched by [`run_steady`]: windows of
//! [`SweepOptions::window`] seconds until the tip amplitude changes by less than
//! [`SweepOptions::tolerance`] between windows, the flag is at rest, or
//! [`SweepOptions::duration_per_point`] seconds have been marched. The point's numbers are the
//! summary ([`summarise`]) of its last window.
//!
//! A point that starts from rest (the previous one decayed below 10⁻⁵ L) is re-seeded with a
//! small first-mode displacement ([`SweepOptions::seed`], 10⁻⁴ L by default), so that points
//! just above flutter do not have to grow out of round-off.
//!
//! Speeds: the upward leg is START, START + STEP, …, STOP (the last one clipped to STOP); the
//! downward leg (`up_down`) is the same grid below the top speed reached, descending.
//!
//! # Unbounded points
//!
//! When the response at a speed diverges (state not finite, or |w_tip|/L beyond
//! `simulation.max_tip_deflection_ratio`), the point is reported as "no bounded response at
//! U = …" with the time and amplitude of the divergence, and the simulator is put back to the
//! state it had at the start of that point (the end of the last bounded point). Then:
//!
//! - on the **upward** leg the sweep **stops going up** (higher speeds are listed in
//!   [`SweepReport::skipped_speeds_m_s`]: marching them from the last bounded state would only
//!   repeat the divergence, more violently) and, with `up_down`, the downward leg starts from
//!   the last bounded state at the grid speeds below it;
//! - on the **downward** leg the sweep **continues** to the next lower speed from the restored
//!   state (lower speeds can be bounded again).

use super::run::{Divergence, SteadyOptions, run_steady, summarise};
use crate::system::{SimError, Simulator};
use serde::Serialize;

/// Sweep controls.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SweepOptions {
    /// First speed, m/s (≥ 0).
    pub start: f64,
    /// Last speed of the upward leg, m/s (> start).
    pub stop: f64,
    /// Speed step, m/s (> 0).
    pub step: f64,
    /// After the upward leg, sweep back down to `start`.
    pub up_down: bool,
    /// Longest simulated time per speed, s (default 20).
    pub duration_per_point: f64,
    /// Steady-state window, s (default 2); the summary analyses the last window.
    pub window: f64,
    /// Relative amplitude change between windows that counts as steady (default 0.01).
    pub tolerance: f64,
    /// Sampling interval of the histories, s (default: as [`super::run::RunOptions`]).
    pub sample_interval: Option<f64>,
    /// Re-seed after rest: when a point ended at rest (|w_tip|/L < 1e-5 and not growing), the
    /// next point starts with `seed`·L added to the first modal displacement q₁ (w/L; default
    /// 1e-4; 0 disables). Without it the motion left over at rest keeps decaying (to 1e-40 L
    /// and below over a long stretch below flutter) and points just above flutter would need
    /// far longer than `duration_per_point` to grow out of it. 1e-4 L is deep in the linear
    /// range, so it cannot kick the flag onto a subcritical limit cycle (hysteresis stays
    /// visible).
    pub seed: f64,
}

impl Default for SweepOptions {
    fn default() -> Self {
        SweepOptions {
            start: 15.0,
            stop: 25.0,
            step: 1.0,
            up_down: false,
            duration_per_point: 20.0,
            window: 2.0,
            tolerance: 0.01,
            sample_interval: None,
            seed: 1e-4,
        }
    }
}

/// Errors of a sweep, with the numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SweepError {
    /// Bad speed range.
    #[error(
        "sweep speeds {start}:{stop}:{step} m/s: need 0 ≤ START < STOP, STEP > 0 and at most 10000 points"
    )]
    InvalidRange { start: f64, stop: f64, step: f64 },
    /// Bad run control.
    #[error("{name} = {value}: expected {expected}")]
    Invalid {
        name: &'static str,
        value: f64,
        expected: &'static str,
    },
    /// The run failed (not a divergence: those are reported as points).
    #[error(transparent)]
    Run(#[from] super::run::RunError),
    /// The simulator rejected an input.
    #[error(transparent)]
    Sim(#[from] SimError),
}

/// One port at one sweep point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PortPoint {
    /// Port name.
    pub name: String,
    /// Half peak-to-peak voltage, V.
    pub voltage_amplitude_v: f64,
    /// Mean power into the built-in load and the host, W (bridge load: V_dc²/R).
    pub mean_power_w: f64,
    /// Mean DC voltage across C₀ of a bridge load, V (0 without a bridge).
    pub dc_voltage_v: f64,
}

/// Leg of the sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Increasing U.
    Up,
    /// Decreasing U.
    Down,
}

impl Direction {
    /// "up" or "down".
    pub fn as_str(self) -> &'static str {
        match self {
            Direction::Up => "up",
            Direction::Down => "down",
        }
    }
}

/// One speed of the sweep.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepPoint {
    /// Flow speed, m/s.
    pub speed_m_s: f64,
    /// Leg.
    pub direction: Direction,
    /// The response stayed within the model's range.
    pub bounded: bool,
    /// The amplitude settled (or the flag came to rest) within the point's duration.
    pub steady_state: bool,
    /// Simulated time at this speed, s.
    pub simulated_s: f64,
    /// Tip amplitude w/L (last window; at divergence: the ratio reached).
    pub tip_amplitude_over_length: f64,
    /// Dominant (LCO) frequency of the tip deflection, Hz (0 when at rest).
    pub lco_frequency_hz: f64,
    /// Tip acceleration amplitude, g.
    pub tip_acceleration_amplitude_g: f64,
    /// Per port.
    pub ports: Vec<PortPoint>,
    /// Present when there was no bounded response at this speed.
    pub divergence: Option<Divergence>,
}

/// The result of a sweep (the `sweep --json` object).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepReport {
    /// Model name.
    pub model: String,
    /// The options used.
    pub options: SweepOptions,
    /// Points in the order they were marched.
    pub points: Vec<SweepPoint>,
    /// Upward speeds not marched because the sweep stopped going up at a divergence.
    pub skipped_speeds_m_s: Vec<f64>,
}

/// The speed grid of the upward leg.
pub fn speed_grid(start: f64, stop: f64, step: f64) -> Result<Vec<f64>, SweepError> {
    let bad = SweepError::InvalidRange { start, stop, step };
    if !(start.is_finite() && stop.is_finite() && step.is_finite())
        || start < 0.0
        || stop <= start
        || step <= 0.0
    {
        return Err(bad);
    }
    let n = ((stop - start) / step * (1.0 - 1e-12)).ceil();
    if n > 10_000.0 {
        return Err(bad);
    }
    let n = n as usize;
    Ok((0..=n)
        .map(|k| (start + k as f64 * step).min(stop))
        .collect())
}

/// Sweep the flow speed on `sim` (which keeps its state, inputs and wake between points).
/// `progress(point index, point count, U, fraction of the point)` is called now and then.
pub fn sweep(
    sim: &mut Simulator,
    opts: &SweepOptions,
    mut progress: impl FnMut(usize, usize, f64, f64),
) -> Result<SweepReport, SweepError> {
    let up = speed_grid(opts.start, opts.stop, opts.step)?;
    for (name, v) in [
        ("duration per point", opts.duration_per_point),
        ("sweep window", opts.window),
        ("sweep tolerance", opts.tolerance),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(SweepError::Invalid {
                name,
                value: v,
                expected: "a finite value > 0",
            });
        }
    }
    if !(opts.seed.is_finite() && (0.0..=0.1).contains(&opts.seed)) {
        return Err(SweepError::Invalid {
            name: "sweep seed",
            value: opts.seed,
            expected: "a tip deflection ratio w/L in [0, 0.1]",
        });
    }
    let length = sim.model().definition().substrate.length;
    let steady = SteadyOptions {
        window: opts.window.min(opts.duration_per_point),
        tolerance: opts.tolerance,
        max_duration: opts.duration_per_point,
        ..SteadyOptions::default()
    };
    let total = if opts.up_down {
        2 * up.len() - 1
    } else {
        up.len()
    };
    let mut points = Vec::new();
    let mut skipped = Vec::new();
    let mut index = 0;
    let mut top = None; // highest bounded upward speed
    let mut at_rest = false; // the previous point ended at rest
    let mut march = |sim: &mut Simulator,
                     u: f64,
                     dir: Direction,
                     index: usize|
     -> Result<SweepPoint, SweepError> {
        let before = sim.snapshot();
        sim.set_flow_speed(u)?;
        if at_rest && opts.seed > 0.0 {
            let mut q = sim.modal_coordinates().to_vec();
            let qd = sim.modal_velocities().to_vec();
            q[0] += opts.seed * length;
            sim.set_modal_state(&q, &qd)?;
        }
        let t0 = sim.time();
        let (hist, div, outcome) = run_steady(sim, &steady, opts.sample_interval, |f| {
            progress(index, total, u, f)
        })?;
        let simulated = sim.time() - t0;
        let r = summarise(sim, &hist, div.clone(), Some(steady.window));
        let point = SweepPoint {
            speed_m_s: u,
            direction: dir,
            bounded: div.is_none(),
            steady_state: div.is_none() && outcome.steady,
            simulated_s: simulated,
            tip_amplitude_over_length: match &div {
                Some(d) => d.tip_ratio,
                None => r.tip_amplitude_over_length,
            },
            lco_frequency_hz: if outcome.at_rest {
                0.0
            } else {
                r.dominant_frequency_hz
            },
            tip_acceleration_amplitude_g: r.tip_acceleration_amplitude_g,
            ports: r
                .ports
                .iter()
                .map(|p| PortPoint {
                    name: p.name.clone(),
                    voltage_amplitude_v: p.voltage_amplitude_v,
                    mean_power_w: p.mean_power_w,
                    dc_voltage_v: p.dc_voltage_v,
                })
                .collect(),
            divergence: div,
        };
        if !point.bounded {
            // back to the end of the last bounded point (U is set again by the next point)
            sim.restore(&before)?;
        } else {
            at_rest = outcome.at_rest;
        }
        Ok(point)
    };
    for (k, &u) in up.iter().enumerate() {
        let p = march(sim, u, Direction::Up, index)?;
        index += 1;
        let bounded = p.bounded;
        points.push(p);
        if !bounded {
            skipped.extend_from_slice(&up[k + 1..]);
            break;
        }
        top = Some(k);
    }
    if opts.up_down {
        // even the first speed diverged (top = None): nothing to continue from
        let below: usize = top.unwrap_or(0);
        for &u in up[..below].iter().rev() {
            let p = march(sim, u, Direction::Down, index)?;
            index += 1;
            points.push(p);
        }
    }
    Ok(SweepReport {
        model: sim.model().definition().name.clone(),
        options: *opts,
        points,
        skipped_speeds_m_s: skipped,
    })
}

/// Write the sweep table as CSV (quoted fields): direction, U, bounded, steady, w/L,
/// frequency, acceleration, then per port its voltage amplitude and mean power.
pub fn write_csv(r: &SweepReport, out: &mut impl std::io::Write) -> std::io::Result<()> {
    let mut w = csv::Writer::from_writer(out);
    let mut head: Vec<String> = [
        "direction",
        "speed_m_s",
        "bounded",
        "steady_state",
        "tip_amplitude_over_length",
        "lco_frequency_hz",
        "tip_acceleration_amplitude_g",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    if let Some(p) = r.points.first() {
        for port in &p.ports {
            head.push(format!("{}_voltage_amplitude_v", port.name));
            head.push(format!("{}_mean_power_w", port.name));
        }
    }
    w.write_record(&head)?;
    for p in &r.points {
        let mut row = vec![
            p.direction.as_str().to_string(),
            format!("{}", p.speed_m_s),
            p.bounded.to_string(),
            p.steady_state.to_string(),
            format!("{:.6e}", p.tip_amplitude_over_length),
            format!("{:.6e}", p.lco_frequency_hz),
            format!("{:.6e}", p.tip_acceleration_amplitude_g),
        ];
        for port in &p.ports {
            row.push(format!("{:.6e}", port.voltage_amplitude_v));
            row.push(format!("{:.6e}", port.mean_power_w));
        }
        w.write_record(&row)?;
    }
    w.flush()
}

/// Two-panel PNG: tip amplitude w/L and LCO frequency vs U, upward and downward legs as separate
/// series (bounded points only). `size` in px.
pub fn plot(
    r: &SweepReport,
    path: &std::path::Path,
    size: (u32, u32),
) -> Result<(), crate::plot::PlotError> {
    use crate::plot::{Legend, Panel, Series, figure};
    let series = |f: &dyn Fn(&SweepPoint) -> f64| -> Vec<Series> {
        [Direction::Up, Direction::Down]
            .into_iter()
            .filter_map(|d| {
                let pts: Vec<(f64, f64)> = r
                    .points
                    .iter()
                    .filter(|p| p.direction == d && p.bounded)
                    .map(|p| (p.speed_m_s, f(p)))
                    .collect();
                (!pts.is_empty()).then(|| Series {
                    name: format!("U {}", d.as_str()),
                    points: pts,
                })
            })
            .collect()
    };
    let unbounded: Vec<String> = r
        .points
        .iter()
        .filter(|p| !p.bounded)
        .map(|p| format!("{}", p.speed_m_s))
        .collect();
    let title = if unbounded.is_empty() {
        format!("Sweep of {}", r.model)
    } else {
        format!(
            "Sweep of {} (no bounded response at U = {} m/s)",
            r.model,
            unbounded.join(", ")
        )
    };
    let panels = [
        Panel {
            title: "LCO amplitude".into(),
            x_label: "flow speed U (m/s)".into(),
            y_label: "tip amplitude w/L".into(),
            series: series(&|p| p.tip_amplitude_over_length),
            zero_line: true,
            legend: Legend::UpperLeft,
        },
        Panel {
            title: "LCO frequency".into(),
            x_label: "flow speed U (m/s)".into(),
            y_label: "frequency (Hz)".into(),
            // at rest there is no frequency: NaN points are left out of the line
            series: series(&|p| {
                if p.lco_frequency_hz > 0.0 {
                    p.lco_frequency_hz
                } else {
                    f64::NAN
                }
            }),
            zero_line: false,
            legend: Legend::Hidden,
        },
    ];
    figure(path, Some(&title), &panels, size)
}
