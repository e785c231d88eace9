//! The harvesting study of the source paper (Tang, Dowell et al.): forced vibration versus shaker force, power
//! versus flow speed per sheet position, and the load-resistance sweep.
//!
//! Every study point is one time-domain run ([`run_with`]) of the coupled model with built-in
//! resistor loads, summarised over its steady-state window by [`summarise`]. Powers are *mean*
//! powers over the window, P = ⟨V²⟩/R (what the built-in resistor dissipates); beside them the
//! paper's "reference power" P_ref = V_AC,amplitude²/R (its lossless-converter figure, twice the
//! mean power of a sinusoid).
//!
//! **DC numbers** (the paper's harvesting circuit, its Fig. 9): with [`DcOptions`] every point
//! is run a second time with the port's resistor R replaced by the built-in bridge of four
//! Shockley diodes (DF04S-like defaults of `kind = "shockley_bridge"`) charging C₀ across the
//! same R, for `settle` time constants R·C₀ so that C₀ has charged (6 τ: 99.75 %); the DC
//! voltage is the mean over the last `window` seconds and the DC power is ⟨V_dc²⟩/R. This is
//! the same circuit as the ngspice co-simulation (`examples/ngspice_bridge.py`; the test suite
//! checks that the two agree). DC runs are two-way coupled only (the diodes are nonlinear, so
//! the ε-scaling of the uncoupled runs does not apply to them).
//!
//! **Without electric coupling** means one-way coupling: the structure does not feel the
//! piezoelectric back-force, but the voltages are still computed. It is obtained without a
//! special switch by scaling every material's e₃₁ by ε = 10⁻⁶ (the back-force scales with ε²,
//! the voltage with ε) and dividing the voltages by ε and the powers by ε².

use super::run::{Recording, RunOptions, RunReport, run_with, summarise};
use crate::spec::{Load, ModelDefinition};
use crate::system::{CoupledModel, PortMode, Simulator};
use serde::Serialize;
use std::sync::Arc;

/// Scale of e₃₁ for the one-way-coupled ("without electric coupling") runs.
pub const UNCOUPLED_SCALE: f64 = 1e-6;

/// Study failures: bad options (named field and value) or a model that cannot be built or run.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum StudyError {
    /// An option is out of range.
    #[error("{name} = {value}: {expected}")]
    Invalid {
        /// Option name.
        name: String,
        /// Offending value.
        value: String,
        /// What was expected.
        expected: String,
    },
    /// Building or running the model failed.
    #[error("{0}")]
    Model(String),
}

fn invalid(name: &str, value: impl ToString, expected: &str) -> StudyError {
    StudyError::Invalid {
        name: name.into(),
        value: value.to_string(),
        expected: expected.into(),
    }
}

/// Time controls shared by the studies.
#[derive(Debug, Clone, PartialEq)]
pub struct Timing {
    /// Simulated time per point, s.
    pub duration: f64,
    /// Steady-state window at the end, s (default 40 % of the duration).
    pub window: Option<f64>,
}

impl Timing {
    fn check(&self) -> Result<(), StudyError> {
        if !(self.duration.is_finite() && self.duration > 0.0) {
            return Err(invalid("duration", self.duration, "expected a time > 0 s"));
        }
        if let Some(w) = self.window
            && !(w.is_finite() && w > 0.0 && w <= self.duration)
        {
            return Err(invalid(
                "window",
                w,
                "expected a time > 0 s and at most the duration",
            ));
        }
        Ok(())
    }
}

fn port_index(def: &ModelDefinition, name: &str) -> Result<usize, StudyError> {
    let ports = def.effective_ports();
    if ports.is_empty() {
        return Err(invalid(
            "port",
            name,
            "the model has no electric ports (no piezo sheets)",
        ));
    }
    ports.iter().position(|p| p.name == name).ok_or_else(|| {
        let names: Vec<&str> = ports.iter().map(|p| p.name.as_str()).collect();
        invalid(
            "port",
            name,
            &format!("expected one of the model's ports: {}", names.join(", ")),
        )
    })
}

/// The diode-bridge (DC) runs of a study.
#[derive(Debug, Clone, PartialEq)]
pub struct DcOptions {
    /// Storage capacitance C₀, F (paper: 22e-6).
    pub capacitance: f64,
    /// Simulated time in time constants R·C₀ of the largest R (default 6).
    pub settle: f64,
    /// Averaging window at the end, s (default 1).
    pub window: f64,
}

impl Default for DcOptions {
    fn default() -> Self {
        DcOptions {
            capacitance: 22e-6,
            settle: 6.0,
            window: 1.0,
        }
    }
}

impl DcOptions {
    fn check(&self) -> Result<(), StudyError> {
        if !(self.capacitance.is_finite() && self.capacitance > 0.0) {
            return Err(invalid(
                "C0",
                self.capacitance,
                "expected a capacitance > 0 F",
            ));
        }
        if !(self.settle.is_finite() && self.settle > 0.0) {
            return Err(invalid(
                "dc-settle",
                self.settle,
                "expected a number of time constants > 0",
            ));
        }
        if !(self.window.is_finite() && self.window > 0.0) {
            return Err(invalid("dc-window", self.window, "expected a time > 0 s"));
        }
        Ok(())
    }
}

/// DC result of one port through the bridge.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct DcPort {
    /// Mean DC voltage across C₀ over the window, V.
    pub dc_voltage_v: f64,
    /// Mean DC power ⟨V_dc²⟩/R, W.
    pub dc_power_w: f64,
    /// AC voltage amplitude at the port with the bridge connected, V.
    pub port_voltage_amplitude_v: f64,
}

/// Run `def` with the resistor loads of `ports` (indices; each must have a resistor) replaced
/// by Shockley bridges with C₀ across the same R (module doc). Returns the DC results of those
/// ports and whether the run stayed bounded.
fn run_dc(
    def: &ModelDefinition,
    ports: &[usize],
    dc: &DcOptions,
) -> Result<(Vec<DcPort>, bool), StudyError> {
    dc.check()?;
    let rs = resistances(def);
    let mut d = with_explicit_ports(def);
    let mut rmax = 0.0_f64;
    for &k in ports {
        let r = rs[k].ok_or_else(|| {
            invalid(
                "port",
                &d.ports[k].name,
                "expected a port with a resistor load for the DC bridge run",
            )
        })?;
        rmax = rmax.max(r);
        d.ports[k].load = Some(Load::shockley_bridge(dc.capacitance, r));
    }
    let duration = (dc.settle * rmax * dc.capacitance).max(dc.window);
    let timing = Timing {
        duration,
        window: Some(dc.window),
    };
    let rep = run_point(&d, &timing, true)?;
    let out = ports
        .iter()
        .map(|&k| {
            let p = &rep.ports[k];
            DcPort {
                dc_voltage_v: p.dc_voltage_v,
                dc_power_w: p.mean_power_w,
                port_voltage_amplitude_v: p.voltage_amplitude_v,
            }
        })
        .collect();
    Ok((out, rep.bounded))
}

/// The built-in resistance of each port (Ω), `None` when open or a bridge.
fn resistances(def: &ModelDefinition) -> Vec<Option<f64>> {
    def.effective_ports()
        .iter()
        .map(|p| p.load.unwrap_or(def.default_load).resistance())
        .collect()
}

/// `def` with its implicit one-port-per-sheet list written out, so that a port's load can be
/// set by index.
fn with_explicit_ports(def: &ModelDefinition) -> ModelDefinition {
    let mut d = def.clone();
    if d.ports.is_empty() {
        d.ports = d.effective_ports();
    }
    d
}

/// One run of `def` (voltage ports, built-in loads); `coupled = false` scales e₃₁ (module docs)
/// and rescales the port voltages and powers in the returned report.
pub fn run_point(
    def: &ModelDefinition,
    timing: &Timing,
    coupled: bool,
) -> Result<RunReport, StudyError> {
    timing.check()?;
    let mut def = def.clone();
    if !coupled {
        for m in def.materials.values_mut() {
            m.e31 *= UNCOUPLED_SCALE;
        }
    }
    let model = Arc::new(CoupledModel::new(&def).map_err(|e| StudyError::Model(e.to_string()))?);
    let mut sim =
        Simulator::new(model, PortMode::Voltage).map_err(|e| StudyError::Model(e.to_string()))?;
    let opts = RunOptions {
        duration: timing.duration,
        sample_interval: None,
        window: timing.window,
    };
    // the summary needs the window and the one before it (steadiness), not the whole run
    let window = timing.window.unwrap_or(0.4 * timing.duration);
    let recording = Recording {
        keep: Some(2.0 * window),
        sink: None,
    };
    let (hist, div) = run_with(&mut sim, &opts, recording, |_| {})
        .map_err(|e| StudyError::Model(e.to_string()))?;
    let mut r = summarise(&sim, &hist, div, timing.window);
    if !coupled {
        for p in &mut r.ports {
            p.voltage_amplitude_v /= UNCOUPLED_SCALE;
            p.voltage_rms_v /= UNCOUPLED_SCALE;
            p.mean_power_w /= UNCOUPLED_SCALE * UNCOUPLED_SCALE;
        }
    }
    Ok(r)
}

/// One row of the forced-vibration study.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ForcedRow {
    /// Shaker force amplitude F₀, N.
    pub force_n: f64,
    /// With the piezoelectric back-force (two-way coupling).
    pub coupled: bool,
    /// The run stayed bounded.
    pub bounded: bool,
    /// Tip amplitude w/L.
    pub tip_amplitude_over_length: f64,
    /// Tip acceleration amplitude, g.
    pub tip_acceleration_g: f64,
    /// Dominant frequency, Hz.
    pub frequency_hz: f64,
    /// Port AC voltage amplitude, V.
    pub port_voltage_amplitude_v: f64,
    /// Port RMS voltage, V.
    pub port_voltage_rms_v: f64,
    /// Mean power into the port's resistor, W.
    pub port_power_w: f64,
    /// Reference power V_AC,amplitude²/R, W.
    pub reference_power_w: f64,
    /// The port's load resistance, Ω.
    pub resistance_ohm: f64,
    /// Through the diode bridge (coupled rows with [`ForcedOptions::dc`]; module doc).
    pub dc: Option<DcPort>,
}

/// Forced-vibration study options.
#[derive(Debug, Clone, PartialEq)]
pub struct ForcedOptions {
    /// Shaker force amplitudes F₀, N.
    pub forces: Vec<f64>,
    /// The port whose voltage and power are reported (needs a resistor load).
    pub port: String,
    /// Also run without electric coupling.
    pub uncoupled: bool,
    /// Time controls.
    pub timing: Timing,
    /// Also run the port through the diode bridge (DC voltage and power).
    pub dc: Option<DcOptions>,
}

/// Tip amplitude, acceleration, port voltage and power versus shaker force, in still air from
/// rest (the shaker's frequency and position are the model's).
pub fn forced_sweep(
    def: &ModelDefinition,
    opts: &ForcedOptions,
) -> Result<Vec<ForcedRow>, StudyError> {
    if opts.forces.is_empty() {
        return Err(invalid("forces", "[]", "expected at least one force"));
    }
    for &f in &opts.forces {
        if !(f.is_finite() && f >= 0.0) {
            return Err(invalid("force", f, "expected a finite force ≥ 0 N"));
        }
    }
    let k = port_index(def, &opts.port)?;
    let r = resistances(def)[k].ok_or_else(|| {
        invalid(
            "port",
            &opts.port,
            "expected a port with a resistor load (set ports.NAME.load.resistance)",
        )
    })?;
    let mut base = def.clone();
    base.flow.speed = 0.0;
    base.initial.tip_deflection = 0.0;
    let mut rows = Vec::new();
    let modes: &[bool] = if opts.uncoupled {
        &[true, false]
    } else {
        &[true]
    };
    for &coupled in modes {
        for &f in &opts.forces {
            let mut d = base.clone();
            d.shaker.amplitude = f;
            let rep = run_point(&d, &opts.timing, coupled)?;
            let p = &rep.ports[k];
            let dc = match (&opts.dc, coupled) {
                (Some(dc), true) => Some(run_dc(&d, &[k], dc)?.0[0]),
                _ => None,
            };
            rows.push(ForcedRow {
                dc,
                force_n: f,
                coupled,
                bounded: rep.bounded,
                tip_amplitude_over_length: rep.tip_amplitude_over_length,
                tip_acceleration_g: rep.tip_acceleration_amplitude_g,
                frequency_hz: rep.dominant_frequency_hz,
                port_voltage_amplitude_v: p.voltage_amplitude_v,
                port_voltage_rms_v: p.voltage_rms_v,
                port_power_w: p.mean_power_w,
                reference_power_w: p.voltage_amplitude_v.powi(2) / r,
                resistance_ohm: r,
            });
        }
    }
    Ok(rows)
}

/// Per-port numbers at one flow speed.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PortPower {
    /// Port name.
    pub name: String,
    /// Load resistance, Ω (`None`: open circuit, no power).
    pub resistance_ohm: Option<f64>,
    /// AC voltage amplitude, V.
    pub voltage_amplitude_v: f64,
    /// Mean power into the resistor, W.
    pub power_w: f64,
    /// Reference power V_AC,amplitude²/R, W.
    pub reference_power_w: f64,
    /// Through its own diode bridge (with [`DcOptions`]; ports with a resistor only).
    pub dc: Option<DcPort>,
}

/// One flow speed of the power study.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PowerRow {
    /// Flow speed U, m/s.
    pub speed_m_s: f64,
    /// The run stayed bounded (unbounded rows carry the numbers up to divergence).
    pub bounded: bool,
    /// Tip amplitude w/L.
    pub tip_amplitude_over_length: f64,
    /// Dominant frequency, Hz.
    pub frequency_hz: f64,
    /// Per port.
    pub ports: Vec<PortPower>,
    /// Sum of the mean powers, W.
    pub total_power_w: f64,
    /// Sum of the reference powers, W.
    pub total_reference_power_w: f64,
    /// The port with the largest mean power.
    pub best_port: String,
    /// Its share of the total mean power.
    pub best_share: f64,
    /// DC run (every resistor port on its own bridge): bounded, total DC power (W), the port
    /// with the largest DC power and its share.
    pub dc: Option<DcTotals>,
}

/// Totals of the DC run of one flow speed.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct DcTotals {
    /// The bridge run stayed bounded.
    pub bounded: bool,
    /// Sum of the DC powers, W.
    pub total_dc_power_w: f64,
    /// The port with the largest DC power.
    pub best_port: String,
    /// Its share of the total DC power.
    pub best_share: f64,
}

/// Power versus flow speed per port and in total (the model's loads; U from `speeds`), and
/// with `dc` each resistor port through its own diode bridge.
pub fn power_vs_speed(
    def: &ModelDefinition,
    speeds: &[f64],
    timing: &Timing,
    dc: Option<&DcOptions>,
) -> Result<Vec<PowerRow>, StudyError> {
    if speeds.is_empty() {
        return Err(invalid("speeds", "[]", "expected at least one flow speed"));
    }
    for &u in speeds {
        if !(u.is_finite() && u >= 0.0) {
            return Err(invalid("speed", u, "expected a finite flow speed ≥ 0 m/s"));
        }
    }
    let rs = resistances(def);
    if rs.is_empty() {
        return Err(invalid(
            "ports",
            "none",
            "expected a model with at least one electric port (a piezo sheet)",
        ));
    }
    let mut rows = Vec::new();
    for &u in speeds {
        let mut d = def.clone();
        d.flow.speed = u;
        let rep = run_point(&d, timing, true)?;
        let resistive: Vec<usize> = (0..rs.len()).filter(|&k| rs[k].is_some()).collect();
        let dc_run = match dc {
            Some(dc) if !resistive.is_empty() => Some(run_dc(&d, &resistive, dc)?),
            _ => None,
        };
        let ports: Vec<PortPower> = rep
            .ports
            .iter()
            .zip(&rs)
            .enumerate()
            .map(|(k, (p, r))| PortPower {
                name: p.name.clone(),
                resistance_ohm: *r,
                voltage_amplitude_v: p.voltage_amplitude_v,
                power_w: if r.is_some() { p.mean_power_w } else { 0.0 },
                reference_power_w: r.map_or(0.0, |r| p.voltage_amplitude_v.powi(2) / r),
                dc: dc_run
                    .as_ref()
                    .and_then(|(v, _)| resistive.iter().position(|&j| j == k).map(|i| v[i])),
            })
            .collect();
        let dc_totals = dc_run.as_ref().map(|(_, bounded)| {
            let p = |q: &PortPower| q.dc.map_or(0.0, |d| d.dc_power_w);
            let total: f64 = ports.iter().map(p).sum();
            let best = ports.iter().max_by(|a, b| p(a).total_cmp(&p(b)));
            DcTotals {
                bounded: *bounded,
                total_dc_power_w: total,
                best_port: best.map_or(String::new(), |b| b.name.clone()),
                best_share: match best {
                    Some(b) if total > 0.0 => p(b) / total,
                    _ => 0.0,
                },
            }
        });
        let total: f64 = ports.iter().map(|p| p.power_w).sum();
        let total_ref: f64 = ports.iter().map(|p| p.reference_power_w).sum();
        let best = ports.iter().max_by(|a, b| a.power_w.total_cmp(&b.power_w));
        rows.push(PowerRow {
            speed_m_s: u,
            bounded: rep.bounded,
            tip_amplitude_over_length: rep.tip_amplitude_over_length,
            frequency_hz: rep.dominant_frequency_hz,
            best_port: best.map_or(String::new(), |b| b.name.clone()),
            best_share: match best {
                Some(b) if total > 0.0 => b.power_w / total,
                _ => 0.0,
            },
            total_power_w: total,
            total_reference_power_w: total_ref,
            ports,
            dc: dc_totals,
        });
    }
    Ok(rows)
}

/// One resistance of the load sweep.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct LoadPoint {
    /// Load resistance, Ω.
    pub resistance_ohm: f64,
    /// AC voltage amplitude, V.
    pub voltage_amplitude_v: f64,
    /// RMS voltage, V.
    pub voltage_rms_v: f64,
    /// Mean power, W.
    pub power_w: f64,
    /// Dominant frequency, Hz.
    pub frequency_hz: f64,
    /// The run stayed bounded.
    pub bounded: bool,
}

/// Result of the load sweep.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct LoadSweep {
    /// Port name.
    pub port: String,
    /// Port capacitance C, F.
    pub capacitance_f: f64,
    /// Flow speed, m/s.
    pub speed_m_s: f64,
    /// The sweep, in increasing R.
    pub points: Vec<LoadPoint>,
    /// Resistance of the largest power, refined by a parabola through the three best points in
    /// log R, Ω.
    pub optimum_resistance_ohm: f64,
    /// The largest sampled power, W.
    pub optimum_power_w: f64,
    /// Frequency at the optimum, Hz.
    pub optimum_frequency_hz: f64,
    /// 1/(ωC) at that frequency, Ω.
    pub theory_resistance_ohm: f64,
    /// optimum / theory − 1.
    pub relative_difference: f64,
}

/// Power versus load resistance of one port at the model's conditions (flow speed, shaker).
pub fn load_sweep(
    def: &ModelDefinition,
    port: &str,
    resistances_ohm: &[f64],
    timing: &Timing,
) -> Result<LoadSweep, StudyError> {
    if resistances_ohm.len() < 3 {
        return Err(invalid(
            "resistances",
            resistances_ohm.len(),
            "expected at least 3 resistances",
        ));
    }
    for &r in resistances_ohm {
        if !(r.is_finite() && r > 0.0) {
            return Err(invalid("resistance", r, "expected a resistance > 0 Ω"));
        }
    }
    let k = port_index(def, port)?;
    let mut rs = resistances_ohm.to_vec();
    rs.sort_by(f64::total_cmp);
    let model = CoupledModel::new(def).map_err(|e| StudyError::Model(e.to_string()))?;
    let c = model.ports()[k].capacitance;
    let mut points = Vec::new();
    for &r in &rs {
        let mut d = with_explicit_ports(def);
        d.ports[k].load = Some(Load::Resistor { resistance: r });
        let rep = run_point(&d, timing, true)?;
        let p = &rep.ports[k];
        points.push(LoadPoint {
            resistance_ohm: r,
            voltage_amplitude_v: p.voltage_amplitude_v,
            voltage_rms_v: p.voltage_rms_v,
            power_w: p.mean_power_w,
            frequency_hz: rep.dominant_frequency_hz,
            bounded: rep.bounded,
        });
    }
    let best = (0..points.len())
        .max_by(|&a, &b| points[a].power_w.total_cmp(&points[b].power_w))
        .unwrap_or(0); // at least 3 points (checked above)
    let i = best.clamp(1, points.len() - 2);
    let x: Vec<f64> = (i - 1..=i + 1)
        .map(|j| points[j].resistance_ohm.ln())
        .collect();
    let y: Vec<f64> = (i - 1..=i + 1).map(|j| points[j].power_w).collect();
    let ropt = if best == i {
        parabola_peak(&x, &y).map_or(points[best].resistance_ohm, f64::exp)
    } else {
        points[best].resistance_ohm // optimum at the edge of the sweep: no refinement
    };
    let f = points[best].frequency_hz;
    let theory = 1.0 / (2.0 * std::f64::consts::PI * f * c);
    Ok(LoadSweep {
        port: port.into(),
        capacitance_f: c,
        speed_m_s: def.flow.speed,
        optimum_resistance_ohm: ropt,
        optimum_power_w: points[best].power_w,
        optimum_frequency_hz: f,
        theory_resistance_ohm: theory,
        relative_difference: ropt / theory - 1.0,
        points,
    })
}

/// Vertex of the parabola through three points (x strictly increasing), if it opens downward
/// and the vertex lies within [x₀, x₂].
pub fn parabola_peak(x: &[f64], y: &[f64]) -> Option<f64> {
    let (x0, x1, x2) = (x[0], x[1], x[2]);
    let (y0, y1, y2) = (y[0], y[1], y[2]);
    let d01 = (y1 - y0) / (x1 - x0);
    let d12 = (y2 - y1) / (x2 - x1);
    let a = (d12 - d01) / (x2 - x0);
    if a.is_nan() || a >= 0.0 {
        return None;
    }
    let xv = 0.5 * (x0 + x1) - d01 / (2.0 * a);
    (xv >= x0 && xv <= x2).then_some(xv)
}

/// `n` values from `lo` to `hi`, evenly spaced (linear) or geometric (`log`).
pub fn spaced(lo: f64, hi: f64, n: usize, log: bool) -> Vec<f64> {
    if n == 1 {
        return vec![lo];
    }
    (0..n)
        .map(|i| {
            let s = i as f64 / (n - 1) as f64;
            if log {
                (lo.ln() + s * (hi.ln() - lo.ln())).exp()
            } else {
                lo + s * (hi - lo)
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parabola_vertex() {
        let x = [0.0, 1.0, 3.0];
        let y: Vec<f64> = x.iter().map(|x| -(x - 1.4f64).powi(2) + 2.0).collect();
        assert!((parabola_peak(&x, &y).unwrap() - 1.4).abs() < 1e-12);
        assert_eq!(parabola_peak(&x, &[0.0, 1.0, 2.0]), None);
    }

    #[test]
    fn spacing() {
        let v = spaced(1.0, 100.0, 3, true);
        assert!((v[1] - 10.0).abs() < 1e-12);
        assert_eq!(spaced(0.4, 14.4, 3, false), vec![0.4, 7.4, 14.4]);
    }
}
