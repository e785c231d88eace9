//! The state of a run: its layout ([`SimState`]: time, the state vector y = [q, q̇, electric
//! states, ledger integrals], inputs, the lattice), the right-hand side's scratch ([`Work`]),
//! snapshot/restore, and the byte serialisation.

use super::integrator::AeroClock;
use super::{PortMode, SimError, Simulator};
use crate::structure::large_amplitude::BeamWork;

pub(super) const LEDGER: usize = 6; // damping, load, host, force, aero, drag

/// Everything that changes during a run (inputs included), for save/restore.
#[derive(Debug)]
pub struct SimState {
    pub(super) time: f64,
    pub(super) y: Vec<f64>,
    pub(super) inputs: Inputs,
    pub(super) initial_energy: f64,
    /// Per sheet: the internal-node charge offset d_m of a series string in current-port mode
    /// (module doc; 0 otherwise).
    pub(super) charge_offsets: Vec<f64>,
    pub(super) aero: Option<AeroClock>,
    /// The RK4 step the march took past the present time ([`Simulator::advance_to`]).
    pub(super) ahead: Option<StepAhead>,
}

clone_fieldwise!(SimState {
    time,
    y,
    inputs,
    initial_energy,
    charge_offsets,
    aero,
    ahead,
});

/// An RK4 step from t_n to t_n + h taken in full although the march ended inside it at the
/// present time t: the present state is the step's continuous extension
///
/// y(t_n + θh) = y_n + h [b₁(θ) k₁ + b₂(θ) (k₂ + k₃) + b₄(θ) k₄],
/// b₁ = θ − 3θ²/2 + 2θ³/3, b₂ = θ² − 2θ³/3, b₄ = −θ²/2 + 2θ³/3,
///
/// the dense output of the classical RK4 (Hairer, Nørsett & Wanner, *Solving Ordinary
/// Differential Equations I*, 2nd ed., §II.6): third order (local error O(h⁴), the order of
/// RK4's global error), continuous, equal to y_n at θ = 0 and to the step's y_{n+1} at θ = 1,
/// with the slope k₁ at θ = 0 and k₄ at θ = 1. It needs no evaluation beyond the step's four
/// stages. The aerodynamic forces are held over the step, as in the step itself.
#[derive(Debug, Default, PartialEq)]
pub(super) struct StepAhead {
    /// t_n, s.
    pub(super) start_time: f64,
    /// h, s.
    pub(super) step: f64,
    /// The clock's time of the step's end (t_n + h up to round-off; the lattice event when
    /// the step ends the lattice's interval), s.
    pub(super) end_time: f64,
    /// y_n.
    pub(super) start: Vec<f64>,
    /// The stages k₁ … k₄.
    pub(super) stages: [Vec<f64>; 4],
    /// y_{n+1}.
    pub(super) end: Vec<f64>,
}

clone_fieldwise!(StepAhead {
    start_time,
    step,
    end_time,
    start,
    stages,
    end,
});

impl StepAhead {
    /// [b₁(θ), b₂(θ) = b₃(θ), b₄(θ)] of the continuous extension.
    pub(super) fn extension_weights(theta: f64) -> [f64; 3] {
        let (t2, t3) = (theta * theta, theta * theta * theta);
        [
            theta - 1.5 * t2 + 2.0 / 3.0 * t3,
            t2 - 2.0 / 3.0 * t3,
            -0.5 * t2 + 2.0 / 3.0 * t3,
        ]
    }
}

#[derive(Debug, PartialEq)]
pub(super) struct Inputs {
    pub(super) flow_speed: f64,
    pub(super) port_input: Vec<f64>,
    pub(super) resistance: Vec<Option<f64>>,
    /// 1/R (0 when open), kept with `resistance`.
    pub(super) conductance: Vec<f64>,
    pub(super) external_force: f64,
    pub(super) shaker_amplitude: f64,
    pub(super) shaker_frequency: f64,
    pub(super) aero_force: Vec<f64>,
}

clone_fieldwise!(Inputs {
    flow_speed,
    port_input,
    resistance,
    conductance,
    external_force,
    shaker_amplitude,
    shaker_frequency,
    aero_force,
});

/// Scratch buffers for the right-hand side (no allocation per step).
#[derive(Debug, Clone)]
pub(super) struct Work {
    /// The mass matrix M(q), n × n row-major (factorised in place).
    pub(super) mass: Vec<f64>,
    pub(super) rhs: Vec<f64>,
    pub(super) slopes: Vec<f64>,
    pub(super) slope_rates: Vec<f64>,
    pub(super) edge_charge: Vec<f64>,
    pub(super) dg: Vec<f64>,
    /// The ports' source currents of the modal map (outputs), A.
    pub(super) port_source: Vec<f64>,
    pub(super) sheet_v: Vec<f64>,
    /// Generalised force of a unit vertical force at the shaker (φ_i(x_f) for the cubic beam).
    pub(super) shaker: Vec<f64>,
    /// Power of the cross-flow drag at the last evaluation, W.
    pub(super) drag_power: f64,
    /// Kinematics of the beam at the last evaluation.
    pub(super) beam: BeamWork,
    /// The mass matrix of the last evaluation was not positive definite.
    pub(super) mass_failed: bool,
    /// θ, ṙ and the normal wash at the lattice's collocation stations (exact coupling).
    pub(super) station_theta: Vec<f64>,
    pub(super) station_velocity: Vec<[f64; 2]>,
    pub(super) downwash: Vec<f64>,
    /// sin θ and cos θ at the collocation stations.
    pub(super) station_sin: Vec<f64>,
    pub(super) station_cos: Vec<f64>,
    /// The deforming lattice's positions r(s) at its vertex stations (the load stations and the
    /// trailing edge) and at the collocation stations, and θ at the vertex stations.
    pub(super) vertex_position: Vec<[f64; 2]>,
    pub(super) collocation_position: Vec<[f64; 2]>,
    pub(super) vertex_theta: Vec<f64>,
}

impl Simulator {
    /// Save the whole state (inputs included).
    pub fn snapshot(&self) -> SimState {
        self.state.clone()
    }

    /// [`Simulator::snapshot`] into `out`, reusing its buffers (no allocation when `out` holds
    /// a state of this simulator).
    pub fn snapshot_into(&self, out: &mut SimState) {
        out.clone_from(&self.state);
    }

    /// Restore a state taken from a simulator of the same model and port mode.
    pub fn restore(&mut self, s: &SimState) -> Result<(), SimError> {
        if s.y.len() != self.state.y.len()
            || s.inputs.port_input.len() != self.model.ports.len()
            || s.charge_offsets.len() != self.state.charge_offsets.len()
        {
            return Err(SimError::BadState {
                reason: format!(
                    "state has {} values, this model needs {}",
                    s.y.len(),
                    self.state.y.len()
                ),
            });
        }
        self.state.clone_from(s);
        Ok(())
    }

    /// Serialize the state to bytes: magic, format version, model hash, port mode, values
    /// (time, initial energy, y, inputs, aerodynamic forces, charge offsets, lattice, the step
    /// ahead).
    pub fn serialize_state(&self) -> Vec<u8> {
        let s = &self.state;
        let mut out = Vec::new();
        out.extend_from_slice(STATE_MAGIC);
        out.extend_from_slice(&STATE_VERSION.to_le_bytes());
        out.extend_from_slice(&self.model.hash.to_le_bytes());
        out.push(match self.mode {
            PortMode::Voltage => 0,
            PortMode::Current => 1,
        });
        let mut vals: Vec<f64> = vec![s.time, s.initial_energy];
        vals.extend_from_slice(&s.y);
        let i = &s.inputs;
        vals.push(i.flow_speed);
        vals.extend_from_slice(&i.port_input);
        vals.extend(i.resistance.iter().map(|r| r.unwrap_or(f64::NAN)));
        vals.push(i.external_force);
        vals.push(i.shaker_amplitude);
        vals.push(i.shaker_frequency);
        vals.extend_from_slice(&i.aero_force);
        vals.extend_from_slice(&s.charge_offsets);
        match &s.aero {
            None => vals.push(0.0),
            Some(c) => {
                vals.push(1.0);
                vals.push(c.t0);
                vals.push(c.k as f64);
                vals.extend(c.model.state());
            }
        }
        match &s.ahead {
            None => vals.push(0.0),
            Some(a) => {
                vals.extend([1.0, a.start_time, a.step, a.end_time]);
                vals.extend_from_slice(&a.start);
                for k in &a.stages {
                    vals.extend_from_slice(k);
                }
                vals.extend_from_slice(&a.end);
            }
        }
        out.extend_from_slice(&(vals.len() as u64).to_le_bytes());
        for v in vals {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out
    }

    /// Restore a state serialized by [`Simulator::serialize_state`] of the same model.
    pub fn deserialize_state(&mut self, bytes: &[u8]) -> Result<(), SimError> {
        let bad = |reason: String| SimError::BadState { reason };
        let head = STATE_MAGIC.len() + 4 + 8 + 1 + 8;
        if bytes.len() < head || &bytes[..4] != STATE_MAGIC {
            return Err(bad("not a piezoflag state (bad magic or too short)".into()));
        }
        let version = u32::from_le_bytes(bytes[4..8].try_into().unwrap());
        if version != STATE_VERSION {
            return Err(bad(format!(
                "state format version {version}, this library reads {STATE_VERSION}"
            )));
        }
        let hash = u64::from_le_bytes(bytes[8..16].try_into().unwrap());
        if hash != self.model.hash {
            return Err(bad(format!(
                "state belongs to another model or library version (hash {hash:016x}, this model {:016x})",
                self.model.hash
            )));
        }
        let mode = match bytes[16] {
            0 => PortMode::Voltage,
            1 => PortMode::Current,
            b => return Err(bad(format!("unknown port mode byte {b}"))),
        };
        if mode != self.mode {
            return Err(bad(format!(
                "state is for port mode {mode:?}, this instance uses {:?}",
                self.mode
            )));
        }
        let count = u64::from_le_bytes(bytes[17..25].try_into().unwrap()) as usize;
        let np = self.model.ports.len();
        let n = self.n;
        let ylen = self.state.y.len();
        let ns = self.state.charge_offsets.len();
        let base = 2 + ylen + 1 + 2 * np + 3 + n + ns;
        let template = self.model.running_lattice();
        let aero_len = template.state_len();
        // the lattice (flag, clock, state) and the step ahead (flag, times, 6 vectors of y)
        let ahead_len = 3 + 6 * ylen;
        let expect_still = base + 2;
        let expect_flow = base + 4 + aero_len;
        let expected = [
            expect_still,
            expect_flow,
            expect_still + ahead_len,
            expect_flow + ahead_len,
        ];
        if !expected.contains(&count) || bytes.len() != head + 8 * count {
            let expect = *expected
                .iter()
                .find(|&&e| e >= count)
                .unwrap_or(&expected[3]);
            return Err(bad(format!(
                "state holds {count} values in {} bytes, this model needs {expect} values",
                bytes.len()
            )));
        }
        let vals: Vec<f64> = bytes[head..]
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect();
        let mut it = vals.into_iter();
        let mut take = |k: usize| -> Vec<f64> { (&mut it).take(k).collect() };
        let tv = take(2);
        let y = take(ylen);
        let u = take(1)[0];
        let port_input = take(np);
        let resistance: Vec<Option<f64>> = take(np)
            .into_iter()
            .map(|r| if r.is_nan() { None } else { Some(r) })
            .collect();
        let conductance = resistance
            .iter()
            .map(|r| r.map_or(0.0, |r| 1.0 / r))
            .collect();
        let rest = take(3);
        let aero_force = take(n);
        let charge_offsets = take(ns);
        let flag = take(1)[0];
        let with_ahead = count > expect_flow || count == expect_still + ahead_len;
        let flow = count == expect_flow || count == expect_flow + ahead_len;
        let aero = match (flag == 1.0, flow) {
            (false, false) if flag == 0.0 => None,
            (true, true) => {
                let clock = take(2);
                let state = take(aero_len);
                let mut model = template;
                model.set_speed(u).map_err(|e| bad(e.to_string()))?;
                model.set_state(&state).map_err(|e| bad(e.to_string()))?;
                Some(AeroClock {
                    model,
                    t0: clock[0],
                    k: clock[1] as u64,
                })
            }
            _ => return Err(bad(format!("inconsistent aerodynamic flag {flag}"))),
        };
        let ahead_flag = take(1)[0];
        let ahead = match (ahead_flag == 1.0, with_ahead) {
            (false, false) if ahead_flag == 0.0 => None,
            (true, true) => {
                let times = take(3);
                let start = take(ylen);
                let stages = std::array::from_fn(|_| take(ylen));
                let end = take(ylen);
                if !(times
                    .iter()
                    .chain(&start)
                    .chain(&end)
                    .all(|v| v.is_finite())
                    && stages.iter().flatten().all(|v| v.is_finite())
                    && times[1] > 0.0)
                {
                    return Err(bad("the step ahead holds non-finite values".into()));
                }
                Some(StepAhead {
                    start_time: times[0],
                    step: times[1],
                    end_time: times[2],
                    start,
                    stages,
                    end,
                })
            }
            _ => return Err(bad(format!("inconsistent step-ahead flag {ahead_flag}"))),
        };
        if !(y.iter().chain(&charge_offsets).all(|v| v.is_finite()) && u.is_finite() && u >= 0.0) {
            return Err(bad("state holds non-finite values".into()));
        }
        self.state = SimState {
            aero,
            ahead,
            time: tv[0],
            initial_energy: tv[1],
            charge_offsets,
            y,
            inputs: Inputs {
                flow_speed: u,
                port_input,
                resistance,
                conductance,
                external_force: rest[0],
                shaker_amplitude: rest[1],
                shaker_frequency: rest[2],
                aero_force,
            },
        };
        Ok(())
    }
}

const STATE_MAGIC: &[u8; 4] = b"PZFS";
/// 2: the series strings' charge offsets (current-port mode) after the aerodynamic forces.
/// 3: the step ahead after the lattice.
const STATE_VERSION: u32 = 3;
