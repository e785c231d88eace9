//! The exported model: a [`Slave`] that wraps the coupled [`Simulator`]. Parameters of
//! variability `fixed` edit a copy of the [`ModelDefinition`].
//!
//! # When the model is rebuilt
//! Changing a fixed parameter changes the modes, the coefficients or the lattice, so the
//! [`CoupledModel`] is rebuilt (10–100 ms for the default flag). This happens at defined points
//! only, never inside a getter or a step:
//! - parameters set after `fmi2Instantiate` (or `fmi2Reset`) take effect in
//!   `fmi2EnterInitializationMode`, which builds the model once for all of them;
//! - a fixed parameter set in initialization mode rebuilds the model in that `fmi2SetXXX`
//!   call, so that what `fmi2GetXXX` reads next is consistent with it;
//! - `fmi2ExitInitializationMode` only checks that the model is built.
//!
//! `fmi2GetXXX` and `fmi2DoStep` therefore cost what reading the state and marching cost.
//!
//! # Bounded work per step
//! `fmi2DoStep` refuses, before starting, a step whose internal RK4 steps and aerodynamic
//! updates would exceed [`MAX_INTERNAL_STEPS`] (see [`internal_step_bound`]).

use super::table::{
    Binding, MAX_FLOW_SPEED, MAX_FORCE, MAX_PORT_INPUT, MAX_SHAKER_FREQUENCY, MIN_TIME_STEP,
    Variable, VariableTable, aero_kinematics_code, inertia_code, inertia_from_code,
    kinematics_code, lattice_code, lattice_from_code, wake_code, wake_from_code,
};
use super::xml::{DescriptionInfo, model_description};
use super::{ExportSettings, build_id};
use crate::fmi2::{InstantiateArgs, Interface, Slave, SlaveError, VarType, VariableInfo};
use crate::spec::{AeroKinematics, BeamKinematics, ModelDefinition, Switch};
use crate::system::{
    CoupledModel, InputRamp, OutputRates, PortMode, PortOutputs, SimError, Simulator, TipOutputs,
};
use std::sync::Arc;

/// What an FMU is, fixed at instantiation from its resources.
#[derive(Debug)]
pub struct Exported {
    /// The definition in `resources/model.toml`.
    pub def: ModelDefinition,
    /// Its model.
    pub model: Arc<CoupledModel>,
    /// Export settings from `resources/export.toml`.
    pub settings: ExportSettings,
    /// The variable table.
    pub table: VariableTable,
    /// Description facts.
    pub info: DescriptionInfo,
    /// The GUID (FMI 2).
    pub guid: String,
    /// The instantiation token (FMI 3).
    pub token3: String,
}

impl Exported {
    /// Build everything the description needs from a definition and settings.
    pub fn new(def: ModelDefinition, settings: ExportSettings) -> Result<Self, SlaveError> {
        let h = def.simulation.max_time_step;
        if !(h.is_finite() && h >= MIN_TIME_STEP) {
            return Err(SlaveError::Failed {
                message: format!(
                    "model \"{}\": simulation.max_time_step = {}: the FMU needs a step >= {MIN_TIME_STEP:e} s",
                    def.name,
                    num(h)
                ),
            });
        }
        let u = def.flow.speed;
        if !(u.is_finite() && (0.0..=MAX_FLOW_SPEED).contains(&u)) {
            return Err(SlaveError::Failed {
                message: format!(
                    "model \"{}\": flow.speed = {}: the FMU takes 0 <= U <= {MAX_FLOW_SPEED} m/s",
                    def.name,
                    num(u)
                ),
            });
        }
        let model = CoupledModel::new(&def).map_err(|e| SlaveError::Failed {
            message: format!("cannot build model \"{}\": {e}", def.name),
        })?;
        let model = Arc::new(model);
        // The simulator must accept the port mode (e.g. no current ports with a bridge load).
        Simulator::new(model.clone(), settings.port_mode).map_err(|e| SlaveError::Failed {
            message: format!(
                "model \"{}\" cannot run with {:?} ports: {e}",
                def.name, settings.port_mode
            ),
        })?;
        let table =
            VariableTable::build_with_layout(&model, settings.port_mode, settings.fmi3_ports);
        let info = super::description_info(&def, &settings);
        let resources = [def.to_toml(), settings.to_toml()];
        let resources = [resources[0].as_str(), resources[1].as_str()];
        let (_, guid) = model_description(&table, &info, &resources);
        let token3 = super::xml3::token(&table, &info, &resources);
        Ok(Exported {
            def,
            model,
            settings,
            table,
            info,
            guid,
            token3,
        })
    }
}

/// Host-settable values that live in the simulator (inputs and tunable parameters).
#[derive(Debug, PartialEq)]
struct Values {
    u: f64,
    force: f64,
    port_input: Vec<f64>,
    resistance: Vec<f64>,
    shaker_amplitude: f64,
    shaker_frequency: f64,
    /// First and second time derivatives of the continuous inputs at the current time
    /// (`fmi2SetRealInputDerivatives`), in the order U, force, port inputs.
    rates: Vec<[f64; 2]>,
}

clone_fieldwise!(Values {
    u,
    force,
    port_input,
    resistance,
    shaker_amplitude,
    shaker_frequency,
    rates,
});

/// Index in [`Values::rates`] of an input's binding.
fn rate_slot(b: Binding) -> Option<usize> {
    match b {
        Binding::FlowSpeed => Some(0),
        Binding::ExternalForce => Some(1),
        Binding::PortInput(k) => Some(2 + k),
        _ => None,
    }
}

impl Values {
    fn of(model: &CoupledModel) -> Self {
        let def = model.definition();
        Values {
            u: def.flow.speed,
            force: 0.0,
            port_input: vec![0.0; model.ports().len()],
            resistance: model
                .ports()
                .iter()
                .map(|p| p.load.resistance().unwrap_or(0.0))
                .collect(),
            shaker_amplitude: def.shaker.amplitude,
            shaker_frequency: def.shaker.frequency,
            rates: vec![[0.0; 2]; 2 + model.ports().len()],
        }
    }

    /// The value, rate and second derivative of input slot `i` now, `[u, u′, u″]`.
    fn polynomial(&self, i: usize) -> [f64; 3] {
        let u = match i {
            0 => self.u,
            1 => self.force,
            k => self.port_input[k - 2],
        };
        [u, self.rates[i][0], self.rates[i][1]]
    }

    /// Some input has a nonzero derivative.
    fn interpolating(&self) -> bool {
        self.rates.iter().flatten().any(|r| *r != 0.0)
    }

    fn apply(&self, sim: &mut Simulator) -> Result<(), SimError> {
        sim.set_flow_speed(self.u)?;
        sim.set_external_force(self.force)?;
        for (k, &v) in self.port_input.iter().enumerate() {
            sim.set_port_input(k, v)?;
        }
        for (k, &r) in self.resistance.iter().enumerate() {
            sim.set_port_resistance(k, (r > 0.0).then_some(r))?;
        }
        sim.set_shaker(self.shaker_amplitude, self.shaker_frequency)
    }

    /// The checks `fmi2SetReal` applies, on all values at once.
    fn check(&self) -> Result<(), String> {
        let within = |v: &f64, lo: f64, hi: f64| v.is_finite() && (lo..=hi).contains(v);
        let checks = [
            ("U", within(&self.u, 0.0, MAX_FLOW_SPEED)),
            ("force", within(&self.force, -MAX_FORCE, MAX_FORCE)),
            (
                "shaker.amplitude",
                within(&self.shaker_amplitude, 0.0, MAX_FORCE),
            ),
            (
                "shaker.frequency",
                within(&self.shaker_frequency, 0.0, MAX_SHAKER_FREQUENCY),
            ),
            (
                "port inputs",
                self.port_input
                    .iter()
                    .all(|v| within(v, -MAX_PORT_INPUT, MAX_PORT_INPUT)),
            ),
            (
                "port resistances",
                self.resistance
                    .iter()
                    .all(|r| *r == 0.0 || (r.is_finite() && *r >= MIN_RESISTANCE)),
            ),
            (
                "input derivatives",
                self.rates.iter().flatten().all(|r| r.is_finite()),
            ),
        ];
        match checks.iter().find(|(_, ok)| !ok) {
            Some((name, _)) => Err(format!("valid host values ({name} out of range)")),
            None => Ok(()),
        }
    }

    fn to_vec(&self) -> Vec<f64> {
        let mut v = vec![
            self.u,
            self.force,
            self.shaker_amplitude,
            self.shaker_frequency,
        ];
        v.extend(&self.port_input);
        v.extend(&self.resistance);
        v.extend(self.rates.iter().flatten());
        v
    }

    fn from_slice(s: &[f64], ports: usize) -> Option<Self> {
        let rates = 4 + 2 * ports;
        (s.len() == rates + 2 * (2 + ports)).then(|| Values {
            u: s[0],
            force: s[1],
            shaker_amplitude: s[2],
            shaker_frequency: s[3],
            port_input: s[4..4 + ports].to_vec(),
            resistance: s[4 + ports..rates].to_vec(),
            rates: s[rates..].chunks(2).map(|c| [c[0], c[1]]).collect(),
        })
    }
}

/// Outputs computed at most once per state, each only when asked for.
#[derive(Debug, Clone, Default)]
struct Outputs {
    tip: Option<TipOutputs>,
    /// Every port's outputs (empty until the first port is read: all are computed at once).
    ports: Vec<PortOutputs>,
    rates: Option<OutputRates>,
}

impl Outputs {
    /// Forget the outputs (the state or an input changed), keeping the buffers.
    fn clear(&mut self) {
        self.tip = None;
        self.ports.clear();
        self.rates = None;
    }
}

/// A full copy of an instance's state (`fmi2FMUstate`).
#[derive(Debug, Clone)]
pub struct FlagSnapshot {
    /// The GUID of the FMU the state belongs to (checked on restore).
    guid: Arc<str>,
    def: ModelDefinition,
    values: Values,
    sim: Simulator,
    time: f64,
    start: f64,
    dirty: bool,
    initializing: bool,
}

/// The FMU's slave.
pub struct FlagSlave {
    exported: Arc<Exported>,
    guid: Arc<str>,
    def: ModelDefinition,
    values: Values,
    sim: Simulator,
    time: f64,
    start: f64,
    /// A fixed parameter changed since the model was built (only between `fmi2Instantiate` /
    /// `fmi2Reset` and `fmi2EnterInitializationMode`).
    dirty: bool,
    /// In initialization mode: a fixed parameter set now rebuilds the model at once.
    initializing: bool,
    cache: Outputs,
    events: Vec<String>,
    /// What the last `do_step` changed, as it was before ([`FlagSlave::save_checkpoint`]).
    checkpoint: Option<FlagStepCheckpoint>,
    /// A scan of the table found every Real output in the output caches
    /// ([`FlagSlave::first_nonfinite_output`]).
    outputs_in_caches: bool,
}

/// Largest number of internal steps (RK4 steps plus aerodynamic updates) one `fmi2DoStep` may
/// take: about 30 s of CPU for the default flag at 3 µs per step. A longer communication step
/// is refused before it starts, naming the step, the internal step and the count.
pub const MAX_INTERNAL_STEPS: f64 = 1e7;

/// An upper bound on the internal steps the simulator takes to advance by `h` (s) with largest
/// RK4 step `hmax` (s), flow speed `u` (m/s) and lattice ring length `dx` (m). In still air the
/// simulator takes ⌈h/hmax⌉ equal steps; with flow it updates the lattice every Δt = dx/u and
/// cuts each interval into ⌈Δt/hmax⌉ equal RK4 sub-steps, so at most (h/Δt + 2) intervals
/// (the first and the last may be partial) of ⌈Δt/hmax⌉ + 1 steps each.
pub fn internal_step_bound(h: f64, hmax: f64, u: f64, dx: f64) -> f64 {
    if u > 0.0 {
        let dt = dx / u;
        (h / dt + 2.0) * ((dt / hmax).ceil() + 1.0)
    } else {
        (h / hmax).ceil()
    }
}

fn sim_error(e: SimError) -> SlaveError {
    match e {
        SimError::InvalidInput {
            name,
            value,
            expected,
        } => SlaveError::InvalidValue {
            name,
            value: value.to_string(),
            expected,
        },
        e @ SimError::Diverged { .. } => SlaveError::Discard {
            message: e.to_string(),
        },
        e => SlaveError::Failed {
            message: e.to_string(),
        },
    }
}

fn invalid(name: &str, value: impl ToString, expected: &str) -> SlaveError {
    SlaveError::InvalidValue {
        name: name.to_string(),
        value: value.to_string(),
        expected: expected.to_string(),
    }
}

/// A number as a message shows it: plain for ordinary magnitudes, in exponent form for tiny and
/// huge ones (`1e-300`, not three hundred zeros).
fn num(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        v.to_string()
    }
}

fn read_resource(dir: &std::path::Path, file: &str) -> Result<String, SlaveError> {
    let p = dir.join(file);
    std::fs::read_to_string(&p).map_err(|e| SlaveError::Failed {
        message: format!("cannot read resource {}: {e}", p.display()),
    })
}

impl FlagSlave {
    /// The table entry of Real `vr`, which the generic layer has checked before the call.
    fn real_variable(&self, vr: u32) -> &Variable {
        self.exported
            .table
            .find(VarType::Real, vr)
            .expect("the generic layer checks value references")
    }

    /// A fresh instance of an exported model (also used by the tests without the C layer).
    pub fn from_exported(exported: Arc<Exported>) -> Result<Self, SlaveError> {
        let values = Values::of(&exported.model);
        let mut sim = Simulator::new(exported.model.clone(), exported.settings.port_mode)
            .map_err(sim_error)?;
        values.apply(&mut sim).map_err(sim_error)?;
        Ok(FlagSlave {
            def: exported.def.clone(),
            guid: exported.guid.as_str().into(),
            exported,
            values,
            sim,
            time: 0.0,
            start: 0.0,
            dirty: false,
            initializing: false,
            cache: Outputs::default(),
            events: Vec::new(),
            checkpoint: None,
            outputs_in_caches: false,
        })
    }

    /// The variable table.
    pub fn table(&self) -> &VariableTable {
        &self.exported.table
    }

    /// The simulator (read-only).
    pub fn simulator(&self) -> &Simulator {
        &self.sim
    }

    fn mode(&self) -> PortMode {
        self.exported.settings.port_mode
    }

    /// Rebuild the model and simulator if a fixed parameter changed. Called where the module
    /// docs say; the getters and `do_step` call it too, but find nothing to do: outside
    /// `instantiated` no change is ever pending.
    fn ensure_built(&mut self) -> Result<(), SlaveError> {
        if !self.dirty {
            return Ok(());
        }
        self.def.validate().map_err(|e| SlaveError::InvalidValue {
            name: "parameters".into(),
            value: e.to_string(),
            expected: "a valid model definition".into(),
        })?;
        let model = if self.def == self.exported.def {
            self.exported.model.clone()
        } else {
            Arc::new(
                CoupledModel::new(&self.def).map_err(|e| SlaveError::Failed {
                    message: format!("cannot rebuild the model with the parameters set: {e}"),
                })?,
            )
        };
        let mut sim = Simulator::new(model, self.mode()).map_err(sim_error)?;
        self.values.apply(&mut sim).map_err(sim_error)?;
        self.sim = sim;
        self.dirty = false;
        self.cache.clear();
        self.events
            .push("model rebuilt from the fixed parameters set by the host".into());
        Ok(())
    }

    fn tip(&mut self) -> Result<TipOutputs, SlaveError> {
        self.ensure_built()?;
        Ok(*self.cache.tip.get_or_insert_with(|| self.sim.tip()))
    }

    /// Every port's outputs (computed together, once per state).
    fn all_ports(&mut self) -> Result<&[PortOutputs], SlaveError> {
        self.ensure_built()?;
        if self.cache.ports.is_empty() {
            self.sim.ports(&mut self.cache.ports);
        }
        Ok(&self.cache.ports)
    }

    /// Change a fixed parameter. Before initialization the change is recorded and takes
    /// effect in `fmi2EnterInitializationMode`; in initialization mode the model is rebuilt at
    /// once (and the change undone if the model cannot be built with it).
    fn set_fixed(
        &mut self,
        name: &str,
        f: impl FnOnce(&mut ModelDefinition),
    ) -> Result<(), SlaveError> {
        let before = self.def.clone();
        f(&mut self.def);
        if self.def == before {
            return Ok(());
        }
        let was_dirty = self.dirty;
        self.dirty = true;
        self.events.push(format!("fixed parameter {name} changed"));
        if self.initializing
            && let Err(e) = self.ensure_built()
        {
            self.def = before;
            self.dirty = was_dirty;
            return Err(e);
        }
        Ok(())
    }

    /// `v`, the value (or `what` of it) of Real `vr`, if finite: a state far outside the model's
    /// range (e.g. a host current of amperes or a built-in resistor of ohms, whose RC the RK4
    /// steps cannot follow) can give finite states with infinite powers or a NaN acceleration.
    fn finite(&self, vr: u32, v: f64, what: &str) -> Result<f64, SlaveError> {
        if v.is_finite() {
            return Ok(v);
        }
        let name = self
            .exported
            .table
            .find(VarType::Real, vr)
            .map_or("?", |x| x.info.name.as_str());
        Err(SlaveError::Failed {
            message: format!(
                "{what}{name} = {v} at t = {} s: the state has left the model's range (port voltages {} V)",
                self.time,
                (0..self.exported.table.ports)
                    .map(|k| num(self.sim.port(k).voltage))
                    .take(4)
                    .collect::<Vec<_>>()
                    .join(", ")
                    + if self.exported.table.ports > 4 {
                        ", …"
                    } else {
                        ""
                    }
            ),
        })
    }

    /// The first Real output (in table order) whose value is not finite, as its message, or
    /// `None` when every output is finite. Fills the output caches once and reads every output
    /// from them, so the host's reads after the step cost nothing more.
    ///
    /// Once a scan of the table has found every output in the caches
    /// ([`FlagSlave::outputs_in_caches`]), a step whose cached values are all finite needs no
    /// scan: every output is one of them or their total.
    fn first_nonfinite_output(&mut self) -> Option<String> {
        if let Err(e) = self.tip().and_then(|_| self.all_ports().map(|_| ())) {
            return Some(e.to_string());
        }
        if self.outputs_in_caches && self.cached_values_finite() {
            return None;
        }
        let exported = Arc::clone(&self.exported);
        let mut in_caches = true;
        for v in exported.table.real_outputs() {
            let vr = v.info.vr;
            let bad = match self.state_output(v.binding) {
                Some(x) => self.finite(vr, x, "").err(),
                // an output no cache holds: its own getter
                None => {
                    in_caches = false;
                    self.get_real(vr).err()
                }
            };
            if let Some(e) = bad {
                return Some(e.to_string());
            }
        }
        self.outputs_in_caches = in_caches;
        None
    }

    /// Whether every value [`Self::state_output`] reads is finite: the tip's outputs, each
    /// port's, their total power, the modal coordinates and the lift (false while a cache is
    /// empty).
    fn cached_values_finite(&self) -> bool {
        let Some(tip) = self.cache.tip else {
            return false;
        };
        let ports = &self.cache.ports;
        let finite = |x: f64| x.is_finite();
        self.state_output(Binding::TotalPower).is_some_and(finite)
            && [tip.deflection, tip.velocity, tip.acceleration]
                .into_iter()
                .all(finite)
            && finite(self.sim.lift())
            && self.sim.modal_coordinates().iter().all(|x| x.is_finite())
            && ports.iter().all(|p| {
                [p.voltage, p.source_current, p.host_power, p.load_power]
                    .into_iter()
                    .all(finite)
                    && finite(p.dc_voltage)
            })
    }

    /// The value of a state-dependent output from the output caches (tip and ports, see
    /// [`Self::tip`], [`Self::all_ports`]) and the state; `None` for a binding that is no such
    /// output or whose cache is empty.
    fn state_output(&self, b: Binding) -> Option<f64> {
        let port = |k: usize| self.cache.ports.get(k);
        Some(match b {
            Binding::Modal(i) => self.sim.modal_coordinates().get(i).copied().unwrap_or(0.0),
            Binding::Lift => self.sim.lift(),
            Binding::PortOutput(k) => match self.mode() {
                PortMode::Voltage => port(k)?.voltage,
                PortMode::Current => port(k)?.source_current,
            },
            Binding::PortHostPower(k) => port(k)?.host_power,
            Binding::PortLoadPower(k) => port(k)?.load_power,
            Binding::PortDcVoltage(k) => port(k)?.dc_voltage,
            Binding::TotalPower => {
                if self.cache.ports.len() != self.exported.table.ports {
                    return None;
                }
                (self.cache.ports.iter()).fold(0.0, |sum, p| sum + (p.host_power + p.load_power))
            }
            Binding::TipDeflection => self.cache.tip?.deflection,
            Binding::TipVelocity => self.cache.tip?.velocity,
            Binding::TipAcceleration => self.cache.tip?.acceleration,
            _ => return None,
        })
    }

    /// The output rates now (computed once per state), for the inputs' present rates.
    fn rates(&mut self) -> Result<&OutputRates, SlaveError> {
        self.ensure_built()?;
        if self.cache.rates.is_none() {
            let force = self.values.rates[1][0];
            let ports: Vec<f64> = self.values.rates[2..].iter().map(|r| r[0]).collect();
            let r = self.sim.output_rates(force, &ports).map_err(sim_error)?;
            self.cache.rates = Some(r);
        }
        Ok(self.cache.rates.as_ref().expect("just set"))
    }

    /// The variable of input slot `i` of [`Values::rates`].
    fn input_variable(&self, i: usize) -> &super::table::Variable {
        let b = match i {
            0 => Binding::FlowSpeed,
            1 => Binding::ExternalForce,
            k => Binding::PortInput(k - 2),
        };
        self.exported
            .table
            .variables()
            .iter()
            .find(|v| v.binding == b)
            .expect("every input is in the table")
    }

    /// Refuse, before it starts, a step over which an input polynomial u + u′τ + ½u″τ² leaves
    /// the input's declared range (the extremes over 0 ≤ τ ≤ h are at the ends and at the vertex).
    fn check_ramps(&self, t: f64, h: f64) -> Result<(), SlaveError> {
        for i in 0..self.values.rates.len() {
            let c = self.values.polynomial(i);
            if c[1] == 0.0 && c[2] == 0.0 {
                continue;
            }
            let mut taus = vec![h];
            if c[2] != 0.0 {
                let vertex = -c[1] / c[2];
                if vertex > 0.0 && vertex < h {
                    taus.push(vertex);
                }
            }
            let var = self.input_variable(i);
            for tau in taus {
                let v = InputRamp::value(&c, tau);
                let lo = var.min.unwrap_or(f64::NEG_INFINITY);
                let hi = var.max.unwrap_or(f64::INFINITY);
                if !(v.is_finite() && (lo..=hi).contains(&v)) {
                    return Err(SlaveError::InvalidValue {
                        name: format!(
                            "{} extrapolated with its derivatives (u = {}, du/dt = {}, d2u/dt2 = {})",
                            var.info.name,
                            num(c[0]),
                            num(c[1]),
                            num(c[2])
                        ),
                        value: format!("{} at t = {} s", num(v), t + tau),
                        expected: format!(
                            "a value within [{}, {}] (modelDescription.xml) over the step t = {t} s, h = {h} s: shorter steps or other derivatives",
                            num(lo),
                            num(hi)
                        ),
                    });
                }
            }
        }
        Ok(())
    }

    /// March from `t` to `t + h` (FMU time) with the inputs' polynomials: the force and port
    /// inputs follow theirs inside every RK4 stage; U is held over each lattice step at its
    /// value at the step's start (the lattice's time step Δx/U is fixed when the step starts),
    /// sampled again at every lattice update, and every `simulation.max_time_step` in still air.
    fn march(&mut self, t: f64, h: f64) -> Result<(), SimError> {
        let end = t + h - self.start;
        if !self.values.interpolating() {
            return self.sim.advance_to(end);
        }
        let t_sim = self.sim.time();
        let ramp = InputRamp {
            t0: t_sim,
            force: self.values.polynomial(1),
            port: (2..self.values.rates.len())
                .map(|i| self.values.polynomial(i))
                .collect(),
        };
        self.sim.set_input_ramp(Some(ramp.clone()))?;
        let u = self.values.polynomial(0);
        let r = if u[1] == 0.0 && u[2] == 0.0 {
            self.sim.advance_to(end)
        } else {
            let hmax = self.sim.model().definition().simulation.max_time_step;
            let mut r = Ok(());
            while self.sim.time() < end && r.is_ok() {
                let now = self.sim.time();
                let next = self.sim.next_aero_update().unwrap_or(now + hmax).min(end);
                r = self.sim.advance_to(next.max(now));
                if r.is_ok() && self.sim.time() < end {
                    let v = InputRamp::value(&u, self.sim.time() - t_sim).max(0.0);
                    r = self.sim.set_flow_speed(v);
                }
            }
            r
        };
        // the inputs at the time reached (a failed RK4 step leaves its stage values)
        self.sim.set_input_ramp(Some(ramp))?;
        self.sim.set_input_ramp(None)?;
        r
    }

    /// After a march from `t` to the FMU's time: the inputs' values and rates there (a
    /// polynomial's Taylor coefficients moved to the new time), U in the simulator too.
    fn advance_inputs(&mut self, t: f64) -> Result<(), SimError> {
        if !self.values.interpolating() {
            return Ok(());
        }
        let tau = self.time - t;
        for i in 0..self.values.rates.len() {
            let c = self.values.polynomial(i);
            let v = InputRamp::value(&c, tau);
            match i {
                0 => self.values.u = v.max(0.0),
                1 => self.values.force = v,
                k => self.values.port_input[k - 2] = v,
            }
            self.values.rates[i][0] = InputRamp::rate(&c, tau);
        }
        if self.sim.flow_speed() != self.values.u {
            self.sim.set_flow_speed(self.values.u)?;
        }
        Ok(())
    }

    /// Refuse a communication step whose internal work exceeds [`MAX_INTERNAL_STEPS`].
    fn check_work(&self, h: f64) -> Result<(), SlaveError> {
        let def = self.sim.model().definition();
        let hmax = def.simulation.max_time_step;
        // the fastest flow over the step (U's polynomial, checked to stay in range)
        let c = self.values.polynomial(0);
        let vertex = if c[2] != 0.0 { -c[1] / c[2] } else { 0.0 };
        let u = [0.0, h, vertex.clamp(0.0, h)]
            .iter()
            .map(|&tau| InputRamp::value(&c, tau))
            .fold(self.sim.flow_speed(), f64::max);
        let dx = self.sim.model().aero().lattice().dx;
        let steps = internal_step_bound(h, hmax, u, dx);
        if steps > MAX_INTERNAL_STEPS || steps.is_nan() {
            return Err(SlaveError::InvalidValue {
                name: "communicationStepSize".into(),
                value: format!("{} s", num(h)),
                expected: format!(
                    "a step the FMU can take in at most {MAX_INTERNAL_STEPS:e} internal steps; with simulation.max_time_step = {} s, U = {} m/s (lattice update every {} s) it needs up to {:.3e}: use shorter communication steps",
                    num(hmax),
                    num(u),
                    if u > 0.0 { num(dx / u) } else { "-".into() },
                    steps.ceil()
                ),
            });
        }
        Ok(())
    }
}

/// Smallest built-in resistor, Ohm (0 means none). Below it 1/R overflows (a subnormal R gave
/// NaN powers at once); no piezo sheet is ever loaded with less.
pub const MIN_RESISTANCE: f64 = 1e-3;

fn positive(name: &str, v: f64) -> Result<f64, SlaveError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(name, num(v), "a finite number > 0"))
    }
}

fn nonneg(name: &str, v: f64) -> Result<f64, SlaveError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(invalid(name, num(v), "a finite number ≥ 0"))
    }
}

fn switch(b: bool) -> Switch {
    if b { Switch::On } else { Switch::Off }
}

/// Magic and format version of the model's part of a serialized state (2: the initialization
/// flag after the rebuild flag; 3: the input derivatives after the host values).
const STATE_MAGIC: &[u8; 10] = b"PZFLAGFMU\x03";

/// `exported` with the FMU's fixed parameters taken from `def`: equal to `def` exactly when
/// `def` differs from `exported` in those parameters only.
fn with_parameters_of(exported: &ModelDefinition, def: &ModelDefinition) -> ModelDefinition {
    let mut d = exported.clone();
    d.flow.density = def.flow.density;
    d.modes.damping = def.modes.damping;
    d.modes.count = def.modes.count;
    d.nonlinear = def.nonlinear.clone();
    d.shaker.position = def.shaker.position;
    d.initial.tip_deflection = def.initial.tip_deflection;
    d.simulation = def.simulation.clone();
    d
}

/// The checks `fmi2SetXXX` applies to the fixed parameters, on a whole definition.
fn check_parameters(d: &ModelDefinition, max_modes: usize) -> Result<(), String> {
    let l = d.substrate.length;
    let checks = [
        (
            "air_density",
            d.flow.density.is_finite() && d.flow.density > 0.0,
        ),
        (
            "modal_damping",
            d.modes.damping.is_finite() && (0.0..1.0).contains(&d.modes.damping),
        ),
        ("modes", (1..=max_modes).contains(&d.modes.count)),
        (
            "shaker.position",
            d.shaker.position.is_finite() && (0.0..=l).contains(&d.shaker.position),
        ),
        (
            "initial.tip_deflection",
            d.initial.tip_deflection.is_finite() && d.initial.tip_deflection.abs() <= l,
        ),
        (
            "simulation.max_time_step",
            d.simulation.max_time_step.is_finite() && d.simulation.max_time_step >= MIN_TIME_STEP,
        ),
        (
            "simulation.max_tip_deflection_ratio",
            d.simulation.max_tip_deflection_ratio.is_finite()
                && d.simulation.max_tip_deflection_ratio > 0.0,
        ),
    ];
    if let Some((name, _)) = checks.iter().find(|(_, ok)| !ok) {
        return Err(format!("{name} out of range"));
    }
    d.validate().map_err(|e| e.to_string())
}

struct Reader<'a> {
    b: &'a [u8],
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        (self.b.len() >= n).then(|| {
            let (a, rest) = self.b.split_at(n);
            self.b = rest;
            a
        })
    }
    fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }
    fn f64(&mut self) -> Option<f64> {
        Some(f64::from_bits(self.u64()?))
    }
    fn bytes(&mut self) -> Option<&'a [u8]> {
        let n = self.u64()? as usize;
        self.take(n)
    }
    fn str(&mut self) -> Option<&'a str> {
        std::str::from_utf8(self.bytes()?).ok()
    }
}

fn put_bytes(out: &mut Vec<u8>, b: &[u8]) {
    out.extend((b.len() as u64).to_le_bytes());
    out.extend(b);
}

impl Slave for FlagSlave {
    type Snapshot = FlagSnapshot;

    fn instantiate(args: &InstantiateArgs) -> Result<Self, SlaveError> {
        let dir = args.resource_dir.as_ref().ok_or_else(|| SlaveError::Failed {
            message: "fmuResourceLocation is NULL or empty: the FMU needs its resources/ directory (model.toml)".into(),
        })?;
        let text = read_resource(dir, "model.toml")?;
        let def = ModelDefinition::from_toml(&text).map_err(|e| SlaveError::Failed {
            message: format!("{}: {e}", dir.join("model.toml").display()),
        })?;
        let settings_text = read_resource(dir, "export.toml")?;
        let settings =
            ExportSettings::from_toml(&settings_text).map_err(|e| SlaveError::Failed {
                message: format!("{}: {e}", dir.join("export.toml").display()),
            })?;
        let exported = Exported::new(def, settings)?;
        let (expected, what) = match args.interface {
            Interface::Fmi2 => (&exported.guid, "fmuGUID"),
            Interface::Fmi3 => (&exported.token3, "instantiationToken"),
        };
        if args.guid != *expected {
            return Err(SlaveError::Failed {
                message: format!(
                    "{what} \"{}\" does not match this FMU's {what} \"{expected}\" (resources of another export, or of the other FMI version?)",
                    args.guid
                ),
            });
        }
        let expected: Arc<str> = expected.as_str().into();
        let mut s = FlagSlave::from_exported(Arc::new(exported))?;
        s.guid = expected;
        s.events.push(format!(
            "instance \"{}\" of {} (piezoflag {}, build {}), resources {}",
            args.instance_name,
            s.exported.info.model_identifier,
            env!("CARGO_PKG_VERSION"),
            build_id(),
            dir.display()
        ));
        Ok(s)
    }

    fn variable(&self, ty: VarType, vr: u32) -> Option<&VariableInfo> {
        self.exported.table.find(ty, vr).map(|v| &v.info)
    }

    fn setup_experiment(
        &mut self,
        _tolerance: Option<f64>,
        start: f64,
        _stop: Option<f64>,
    ) -> Result<(), SlaveError> {
        self.start = start;
        self.time = start;
        Ok(())
    }

    fn enter_initialization(&mut self) -> Result<(), SlaveError> {
        // The one rebuild for the parameters set since instantiation (see the module docs).
        self.ensure_built()?;
        self.initializing = true;
        Ok(())
    }

    fn exit_initialization(&mut self) -> Result<(), SlaveError> {
        self.ensure_built()?;
        self.initializing = false;
        Ok(())
    }

    fn time(&self) -> f64 {
        self.time
    }

    /// Marches from `t` to `t + h`. A step whose outputs at its end would not all be finite
    /// (an extreme but declared-valid input can give a finite state with a NaN acceleration or
    /// an infinite power) is undone and reported as `Discard`, naming the output: the FMU is
    /// back at `t`, as before the call, and the host may retry with other inputs or a smaller
    /// step.
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), SlaveError> {
        self.ensure_built()?;
        self.save_checkpoint();
        self.check_ramps(t, h)?;
        self.check_work(h)?;
        let target = t + h;
        self.cache.clear();
        let marched = self.march(t, h);
        self.time = match marched {
            Ok(()) => target,
            Err(_) => self.start + self.sim.time(),
        };
        let moved = self.advance_inputs(t);
        match marched.and(moved) {
            Ok(()) => match self.first_nonfinite_output() {
                None => Ok(()),
                Some(what) => {
                    crate::fmi3::Model::step_rollback(self)?;
                    Err(SlaveError::Discard {
                        message: format!("step t = {t} s, h = {h} s: {what}; the step is undone"),
                    })
                }
            },
            Err(e) => Err(match sim_error(e) {
                SlaveError::Discard { message } => SlaveError::Discard {
                    message: format!(
                        "step t = {t} s, h = {h} s: {message}; the step stopped at t = {} s",
                        self.time
                    ),
                },
                other => other,
            }),
        }
    }

    fn reset(&mut self) -> Result<(), SlaveError> {
        let mut fresh = FlagSlave::from_exported(self.exported.clone())?;
        // the identity the instance was created with (GUID or FMI 3 token)
        fresh.guid = self.guid.clone();
        *self = fresh;
        Ok(())
    }

    fn get_real(&mut self, vr: u32) -> Result<f64, SlaveError> {
        let b = self.real_variable(vr).binding;
        let d = &self.def;
        let v = match b {
            Binding::FlowSpeed => self.values.u,
            Binding::ExternalForce => self.values.force,
            Binding::PortInput(k) => self.values.port_input[k],
            Binding::PortResistance(k) => self.values.resistance[k],
            Binding::ShakerAmplitude => self.values.shaker_amplitude,
            Binding::ShakerFrequency => self.values.shaker_frequency,
            Binding::AirDensity => d.flow.density,
            Binding::ModalDamping => d.modes.damping,
            Binding::ShakerPosition => d.shaker.position,
            Binding::InitialTip => d.initial.tip_deflection,
            Binding::MaxTimeStep => d.simulation.max_time_step,
            Binding::MaxTipRatio => d.simulation.max_tip_deflection_ratio,
            Binding::DragCoefficient => d.drag_coefficient(),
            Binding::MaxRotation => d.aero.max_rotation,
            Binding::CoreRadius => d.aero.core_radius,
            Binding::InitialShape(i) => d
                .structure
                .initial_shape
                .modal
                .get(i)
                .copied()
                .unwrap_or(0.0),
            Binding::TransverseRadius => d.structure.cross_section.transverse_radius.unwrap_or(0.0),
            Binding::PortCapacitance(k) => {
                self.ensure_built()?;
                self.sim.model().ports()[k].capacitance
            }
            Binding::PortCoupling(k) => {
                self.ensure_built()?;
                self.sim.model().ports()[k].coupling
            }
            Binding::NaturalFrequency(i) => {
                self.ensure_built()?;
                self.sim
                    .model()
                    .modes()
                    .natural_frequencies()
                    .get(i)
                    .copied()
                    .unwrap_or(0.0)
            }
            Binding::Modal(_) | Binding::Lift => {
                self.ensure_built()?;
                self.state_output(b).expect("no cache needed")
            }
            Binding::PortOutput(_)
            | Binding::PortHostPower(_)
            | Binding::PortLoadPower(_)
            | Binding::PortDcVoltage(_)
            | Binding::TotalPower => {
                self.all_ports()?;
                self.state_output(b)
                    .expect("every port's outputs are cached")
            }
            Binding::TipDeflection | Binding::TipVelocity | Binding::TipAcceleration => {
                self.tip()?;
                self.state_output(b).expect("the tip's outputs are cached")
            }
            Binding::ModeCount
            | Binding::NonlinearStiffness
            | Binding::NonlinearElectric
            | Binding::NonlinearInertia
            | Binding::StructureKinematics
            | Binding::AeroKinematics
            | Binding::AeroLattice
            | Binding::AeroWake => unreachable!("not a Real"),
        };
        self.finite(vr, v, "")
    }

    fn set_real(&mut self, vr: u32, v: f64) -> Result<(), SlaveError> {
        let var = self.real_variable(vr);
        let (name, binding) = (var.info.name.clone(), var.binding);
        let name = name.as_str();
        // The bounds declared in modelDescription.xml hold for every Real.
        let (min, max) = (var.min, var.max);
        if let Some(min) = min
            && v < min
        {
            return Err(invalid(
                name,
                num(v),
                &format!("a value >= min = {} (modelDescription.xml)", num(min)),
            ));
        }
        if let Some(max) = max
            && v > max
        {
            return Err(invalid(
                name,
                num(v),
                &format!("a value <= max = {} (modelDescription.xml)", num(max)),
            ));
        }
        self.cache.clear();
        // FMI 2.0.4 §4.2.1: an input set by fmi2SetReal is held, its derivatives are zero
        // until fmi2SetRealInputDerivatives sets them again
        if let Some(i) = rate_slot(binding) {
            self.values.rates[i] = [0.0; 2];
        }
        match binding {
            Binding::FlowSpeed => {
                nonneg(name, v)?;
                self.sim.set_flow_speed(v).map_err(sim_error)?;
                self.values.u = v;
            }
            Binding::ExternalForce => {
                if !v.is_finite() {
                    return Err(invalid(name, v, "a finite force in N"));
                }
                self.sim.set_external_force(v).map_err(sim_error)?;
                self.values.force = v;
            }
            Binding::PortInput(k) => {
                if !v.is_finite() {
                    return Err(invalid(name, v, "a finite value"));
                }
                self.sim.set_port_input(k, v).map_err(sim_error)?;
                self.values.port_input[k] = v;
            }
            Binding::PortResistance(k) => {
                nonneg(name, v)?;
                if v > 0.0 && v < MIN_RESISTANCE {
                    return Err(invalid(
                        name,
                        num(v),
                        &format!("0 (open) or a resistance >= {MIN_RESISTANCE:e} Ohm"),
                    ));
                }
                self.sim
                    .set_port_resistance(k, (v > 0.0).then_some(v))
                    .map_err(sim_error)?;
                self.values.resistance[k] = v;
            }
            Binding::ShakerAmplitude => {
                nonneg(name, v)?;
                self.sim
                    .set_shaker(v, self.values.shaker_frequency)
                    .map_err(sim_error)?;
                self.values.shaker_amplitude = v;
            }
            Binding::ShakerFrequency => {
                nonneg(name, v)?;
                self.sim
                    .set_shaker(self.values.shaker_amplitude, v)
                    .map_err(sim_error)?;
                self.values.shaker_frequency = v;
            }
            Binding::AirDensity => {
                positive(name, v)?;
                self.set_fixed(name, |d| d.flow.density = v)?;
            }
            Binding::ModalDamping => {
                if !(v.is_finite() && (0.0..1.0).contains(&v)) {
                    return Err(invalid(name, v, "a damping ratio in [0, 1)"));
                }
                self.set_fixed(name, |d| d.modes.damping = v)?;
            }
            Binding::ShakerPosition => {
                let l = self.def.substrate.length;
                if !(v.is_finite() && (0.0..=l).contains(&v)) {
                    return Err(invalid(name, v, &format!("a position in [0, L = {l}] m")));
                }
                self.set_fixed(name, |d| d.shaker.position = v)?;
            }
            Binding::InitialTip => {
                if !v.is_finite() {
                    return Err(invalid(name, v, "a finite deflection in m"));
                }
                self.set_fixed(name, |d| d.initial.tip_deflection = v)?;
            }
            Binding::MaxTimeStep => {
                if !(v.is_finite() && v >= MIN_TIME_STEP) {
                    return Err(invalid(
                        name,
                        num(v),
                        &format!(
                            "a finite step >= min = {MIN_TIME_STEP:e} s (modelDescription.xml)"
                        ),
                    ));
                }
                self.set_fixed(name, |d| d.simulation.max_time_step = v)?;
            }
            Binding::MaxTipRatio => {
                positive(name, v)?;
                self.set_fixed(name, |d| d.simulation.max_tip_deflection_ratio = v)?;
            }
            Binding::DragCoefficient => {
                if !(v.is_finite() && (0.0..=10.0).contains(&v)) {
                    return Err(invalid(name, v, "a drag coefficient in [0, 10]"));
                }
                self.set_fixed(name, |d| d.aero.normal_drag_coefficient = Some(v))?;
            }
            Binding::MaxRotation => {
                if !(v.is_finite() && (1e-3..=std::f64::consts::PI).contains(&v)) {
                    return Err(invalid(name, v, "an angle in [1e-3, π] rad"));
                }
                self.set_fixed(name, |d| d.aero.max_rotation = v)?;
            }
            Binding::CoreRadius => {
                if !(v.is_finite() && v > 0.0 && v <= 10.0) {
                    return Err(invalid(name, v, "a multiple of the ring length in (0, 10]"));
                }
                self.set_fixed(name, |d| d.aero.core_radius = v)?;
            }
            Binding::InitialShape(i) => {
                let half = 0.5 * self.def.substrate.length;
                if !(v.is_finite() && v.abs() <= half) {
                    return Err(invalid(
                        name,
                        v,
                        &format!("a tip offset in m with |d| ≤ L/2 = {half}"),
                    ));
                }
                self.set_fixed(name, |d| {
                    let modal = &mut d.structure.initial_shape.modal;
                    if modal.len() <= i {
                        modal.resize(i + 1, 0.0);
                    }
                    modal[i] = v;
                })?;
            }
            Binding::TransverseRadius => {
                let b = self.def.substrate.width;
                if !(v.is_finite() && (v == 0.0 || (b..=1e6).contains(&v))) {
                    return Err(invalid(
                        name,
                        v,
                        &format!("0 (a flat section) or a radius in [b = {b}, 1e6] m"),
                    ));
                }
                self.set_fixed(name, |d| {
                    d.structure.cross_section.transverse_radius = (v > 0.0).then_some(v)
                })?;
            }
            _ => return Err(invalid(name, v, "a variable that can be set")),
        }
        Ok(())
    }

    fn get_integer(&mut self, vr: u32) -> Result<i32, SlaveError> {
        let b = self
            .exported
            .table
            .find(VarType::Integer, vr)
            .expect("checked")
            .binding;
        Ok(match b {
            Binding::ModeCount => self.def.modes.count as i32,
            Binding::NonlinearInertia => inertia_code(self.def.nonlinear.inertia),
            Binding::StructureKinematics => kinematics_code(self.def.structure.kinematics),
            Binding::AeroKinematics => aero_kinematics_code(self.def.aero.kinematics),
            Binding::AeroLattice => lattice_code(self.def.aero.lattice),
            Binding::AeroWake => wake_code(self.def.aero.wake),
            _ => unreachable!("not an Integer"),
        })
    }

    fn set_integer(&mut self, vr: u32, v: i32) -> Result<(), SlaveError> {
        let var = self
            .exported
            .table
            .find(VarType::Integer, vr)
            .expect("checked");
        let name = var.info.name.clone();
        match var.binding {
            Binding::ModeCount => {
                let max = self.exported.table.modes as i32;
                if !(1..=max).contains(&v) {
                    return Err(invalid(&name, v, &format!("an integer in 1..={max}")));
                }
                self.set_fixed(&name, |d| d.modes.count = v as usize)?;
            }
            Binding::NonlinearInertia => {
                let variant = inertia_from_code(v)
                    .ok_or_else(|| invalid(&name, v, "0 (off), 1 (consistent) or 2 (printed)"))?;
                self.set_fixed(&name, |d| d.nonlinear.inertia = variant)?;
            }
            Binding::StructureKinematics => {
                let k = match v {
                    0 => BeamKinematics::Cubic,
                    1 => BeamKinematics::Exact,
                    _ => return Err(invalid(&name, v, "0 (cubic) or 1 (exact)")),
                };
                self.set_fixed(&name, |d| d.structure.kinematics = k)?;
            }
            Binding::AeroKinematics => {
                let k = match v {
                    0 => None,
                    1 => Some(AeroKinematics::Linear),
                    2 => Some(AeroKinematics::Exact),
                    _ => {
                        return Err(invalid(
                            &name,
                            v,
                            "0 (the beam's default), 1 (linear) or 2 (exact)",
                        ));
                    }
                };
                self.set_fixed(&name, |d| d.aero.kinematics = k)?;
            }
            Binding::AeroLattice => {
                let k = lattice_from_code(v)
                    .ok_or_else(|| invalid(&name, v, "0 (flat) or 1 (deforming)"))?;
                self.set_fixed(&name, |d| d.aero.lattice = k)?;
            }
            Binding::AeroWake => {
                let k = wake_from_code(v)
                    .ok_or_else(|| invalid(&name, v, "0 (prescribed) or 1 (free)"))?;
                self.set_fixed(&name, |d| d.aero.wake = k)?;
            }
            _ => return Err(invalid(&name, v, "a variable that can be set")),
        }
        self.cache.clear();
        Ok(())
    }

    fn get_boolean(&mut self, vr: u32) -> Result<bool, SlaveError> {
        let b = self
            .exported
            .table
            .find(VarType::Boolean, vr)
            .expect("checked")
            .binding;
        Ok(match b {
            Binding::NonlinearStiffness => self.def.nonlinear.stiffness == Switch::On,
            Binding::NonlinearElectric => self.def.nonlinear.electric == Switch::On,
            _ => unreachable!("not a Boolean"),
        })
    }

    fn set_boolean(&mut self, vr: u32, v: bool) -> Result<(), SlaveError> {
        let var = self
            .exported
            .table
            .find(VarType::Boolean, vr)
            .expect("checked");
        let name = var.info.name.clone();
        match var.binding {
            Binding::NonlinearStiffness => {
                self.set_fixed(&name, |d| d.nonlinear.stiffness = switch(v))?
            }
            Binding::NonlinearElectric => {
                self.set_fixed(&name, |d| d.nonlinear.electric = switch(v))?
            }
            _ => return Err(invalid(&name, v, "a variable that can be set")),
        }
        self.cache.clear();
        Ok(())
    }

    fn get_string(&mut self, vr: u32) -> Result<String, SlaveError> {
        Err(invalid("vr", vr, "no String variables exist"))
    }

    fn set_string(&mut self, vr: u32, _v: &str) -> Result<(), SlaveError> {
        Err(invalid("vr", vr, "no String variables exist"))
    }

    fn snapshot(&self) -> FlagSnapshot {
        FlagSnapshot {
            guid: self.guid.clone(),
            def: self.def.clone(),
            values: self.values.clone(),
            sim: self.sim.clone(),
            time: self.time,
            start: self.start,
            dirty: self.dirty,
            initializing: self.initializing,
        }
    }

    fn restore(&mut self, s: &FlagSnapshot) -> Result<(), SlaveError> {
        // One library may serve several models: a state of another one must not get in.
        if s.guid != self.guid {
            return Err(invalid(
                "FMUstate",
                format!("a state of the FMU with GUID {}", s.guid),
                &format!("a state of this FMU (GUID {})", self.guid),
            ));
        }
        self.def = s.def.clone();
        self.values = s.values.clone();
        self.sim = s.sim.clone();
        self.time = s.time;
        self.start = s.start;
        self.dirty = s.dirty;
        self.initializing = s.initializing;
        self.cache.clear();
        Ok(())
    }

    fn serialize(&self, s: &FlagSnapshot) -> Vec<u8> {
        let mut out = STATE_MAGIC.to_vec();
        put_bytes(&mut out, s.guid.as_bytes());
        out.extend(s.time.to_bits().to_le_bytes());
        out.extend(s.start.to_bits().to_le_bytes());
        out.push(s.dirty as u8);
        out.push(s.initializing as u8);
        put_bytes(&mut out, s.def.to_toml().as_bytes());
        put_bytes(&mut out, s.sim.model().definition().to_toml().as_bytes());
        let vals = s.values.to_vec();
        out.extend((vals.len() as u64).to_le_bytes());
        for v in vals {
            out.extend(v.to_bits().to_le_bytes());
        }
        put_bytes(&mut out, &s.sim.serialize_state());
        out
    }

    /// Every field is checked: the GUID, the flags, the times, that both definitions differ
    /// from this FMU's only in its fixed parameters and hold valid values for them, the host
    /// values, the simulator's own state (its format, model hash, lengths, finiteness), that
    /// its time and flow speed agree with the FMU's, and that no byte is left over.
    fn deserialize(&self, bytes: &[u8]) -> Result<FlagSnapshot, SlaveError> {
        let bad = |why: &str| SlaveError::InvalidValue {
            name: "serialized FMU state".into(),
            value: format!("{} bytes", bytes.len()),
            expected: why.to_string(),
        };
        if bytes.len() < STATE_MAGIC.len() || &bytes[..STATE_MAGIC.len()] != STATE_MAGIC {
            return Err(bad(
                "bytes written by this piezoflag FMU version (bad magic)",
            ));
        }
        let mut r = Reader {
            b: &bytes[STATE_MAGIC.len()..],
        };
        let trunc = || bad("a complete state (truncated)");
        let guid = r.str().ok_or_else(trunc)?;
        if *guid != *self.guid {
            return Err(bad(&format!(
                "a state of this FMU (GUID {}), not of GUID {guid}",
                self.guid
            )));
        }
        let time = r.f64().ok_or_else(trunc)?;
        let start = r.f64().ok_or_else(trunc)?;
        if !(time.is_finite() && start.is_finite() && time >= start) {
            return Err(bad(&format!(
                "finite times with t >= startTime (t = {}, startTime = {})",
                num(time),
                num(start)
            )));
        }
        let flag = |r: &mut Reader, what: &str| match r.take(1).map(|b| b[0]) {
            Some(0) => Ok(false),
            Some(1) => Ok(true),
            Some(b) => Err(bad(&format!("{what} flag 0 or 1, not {b}"))),
            None => Err(trunc()),
        };
        let dirty = flag(&mut r, "rebuild")?;
        let initializing = flag(&mut r, "initialization")?;
        if dirty && initializing {
            return Err(bad(
                "a consistent state (parameters pending a rebuild in initialization mode)",
            ));
        }
        let exported = &self.exported.def;
        let parse = |t: &str, what: &str| {
            let d =
                ModelDefinition::from_toml(t).map_err(|e| bad(&format!("a valid {what} ({e})")))?;
            if with_parameters_of(exported, &d) != d {
                return Err(bad(&format!(
                    "a {what} that differs from this FMU's only in its parameters"
                )));
            }
            check_parameters(&d, self.exported.table.modes)
                .map_err(|e| bad(&format!("a {what} with valid parameters ({e})")))?;
            Ok(d)
        };
        let def = parse(r.str().ok_or_else(trunc)?, "model definition")?;
        let sim_def = parse(
            r.str().ok_or_else(trunc)?,
            "model definition of the simulator",
        )?;
        if !dirty && sim_def != def {
            return Err(bad(
                "a consistent state (the simulator's model is not built from the parameters)",
            ));
        }
        let n = r.u64().ok_or_else(trunc)? as usize;
        let mut vals = Vec::with_capacity(n.min(1 << 16));
        for _ in 0..n {
            vals.push(r.f64().ok_or_else(trunc)?);
        }
        let values = Values::from_slice(&vals, self.exported.table.ports)
            .ok_or_else(|| bad("values for this FMU's ports"))?;
        values.check().map_err(|e| bad(&e))?;
        let sim_bytes = r.bytes().ok_or_else(trunc)?;
        if !r.b.is_empty() {
            return Err(bad(&format!(
                "no bytes after the simulator's state ({} left over)",
                r.b.len()
            )));
        }
        let model = if sim_def == *self.sim.model().definition() {
            self.sim.model().clone()
        } else if sim_def == self.exported.def {
            self.exported.model.clone()
        } else {
            Arc::new(CoupledModel::new(&sim_def).map_err(|e| SlaveError::Failed {
                message: format!("cannot rebuild the model of the serialized state: {e}"),
            })?)
        };
        let mut sim = Simulator::new(model, self.mode()).map_err(sim_error)?;
        sim.deserialize_state(sim_bytes)
            .map_err(|e| match sim_error(e) {
                SlaveError::Failed { message } | SlaveError::Discard { message } => {
                    bad(&format!("a valid simulator state ({message})"))
                }
                other => other,
            })?;
        let st = sim.time();
        if !(st.is_finite() && (time - start - st).abs() <= 1e-9 * time.abs().max(1.0)) {
            return Err(bad(&format!(
                "the simulator at t - startTime = {} s, not at {} s",
                num(time - start),
                num(st)
            )));
        }
        if sim.flow_speed().to_bits() != values.u.to_bits() {
            return Err(bad(&format!(
                "the simulator's flow speed ({} m/s) equal to U = {} m/s",
                num(sim.flow_speed()),
                num(values.u)
            )));
        }
        Ok(FlagSnapshot {
            guid: self.guid.clone(),
            def,
            values,
            sim,
            time,
            start,
            dirty,
            initializing,
        })
    }

    fn drain_events(&mut self) -> Vec<String> {
        std::mem::take(&mut self.events)
    }

    fn max_input_derivative_order(&self) -> i32 {
        MAX_INPUT_DERIVATIVE_ORDER
    }

    fn max_output_derivative_order(&self) -> i32 {
        MAX_OUTPUT_DERIVATIVE_ORDER
    }

    fn set_real_input_derivative(&mut self, vr: u32, order: i32, v: f64) -> Result<(), SlaveError> {
        let var = self.real_variable(vr);
        let slot = rate_slot(var.binding).expect("a continuous input");
        self.values.rates[slot][order as usize - 1] = v;
        self.cache.clear();
        Ok(())
    }

    fn get_real_output_derivative(&mut self, vr: u32, _order: i32) -> Result<f64, SlaveError> {
        let b = self.real_variable(vr).binding;
        let mode = self.mode();
        let modes = self.sim.model().mode_count();
        let r = self.rates()?;
        let v = match b {
            Binding::PortOutput(k) => match mode {
                PortMode::Voltage => r.ports[k].voltage,
                PortMode::Current => r.ports[k].source_current,
            },
            Binding::PortHostPower(k) => r.ports[k].host_power,
            Binding::PortLoadPower(k) => r.ports[k].load_power,
            Binding::PortDcVoltage(k) => r.ports[k].dc_voltage,
            Binding::TotalPower => r.ports.iter().map(|p| p.host_power + p.load_power).sum(),
            Binding::TipDeflection => r.tip.deflection,
            Binding::TipVelocity => r.tip.velocity,
            Binding::TipAcceleration => r.tip.acceleration,
            Binding::Modal(i) if i < modes => r.modal[i],
            // dropped modes read 0; the lift is held between lattice updates
            Binding::Modal(_) | Binding::Lift => 0.0,
            other => unreachable!("{other:?} is not a continuous output"),
        };
        self.finite(vr, v, "the time derivative of ")
    }
}

/// Highest input derivative order `fmi2SetRealInputDerivatives` takes: inside a step the input
/// follows u + u′ τ + ½ u″ τ².
pub const MAX_INPUT_DERIVATIVE_ORDER: i32 = 2;
/// `maxOutputDerivativeOrder`: first derivatives of every continuous output.
pub const MAX_OUTPUT_DERIVATIVE_ORDER: i32 = 1;

/// What one `do_step` changes: the simulator's dynamic state (the one
/// `fmi3SerializeFMUState` stores), the host's values and the time (the definition and the
/// built model stay as they are during a step).
#[derive(Debug)]
struct FlagStepCheckpoint {
    state: crate::system::SimState,
    values: Values,
    time: f64,
}

impl FlagSlave {
    /// Save what `do_step` may change into [`FlagSlave::checkpoint`], into the buffers of the
    /// last step's (a step allocates nothing for it).
    fn save_checkpoint(&mut self) {
        match &mut self.checkpoint {
            Some(c) => {
                self.sim.snapshot_into(&mut c.state);
                c.values.clone_from(&self.values);
                c.time = self.time;
            }
            None => {
                self.checkpoint = Some(FlagStepCheckpoint {
                    state: self.sim.snapshot(),
                    values: self.values.clone(),
                    time: self.time,
                })
            }
        }
    }
}

impl crate::fmi3::Model for FlagSlave {
    fn step_rollback(&mut self) -> Result<(), SlaveError> {
        let c = self.checkpoint.as_ref().ok_or_else(|| SlaveError::Failed {
            message: "no step to undo".into(),
        })?;
        self.sim.restore(&c.state).map_err(sim_error)?;
        self.values.clone_from(&c.values);
        self.time = c.time;
        self.cache.clear();
        Ok(())
    }

    fn variable3(&self, vr: u32) -> Option<&crate::fmi3::VariableInfo> {
        if vr == super::table::TIME_VR {
            return Some(self.exported.table.fmi3_time());
        }
        self.exported.table.find3(vr).map(|v| &v.info)
    }

    fn variables3(&self) -> Vec<&crate::fmi3::VariableInfo> {
        let t = &self.exported.table;
        std::iter::once(t.fmi3_time())
            .chain(t.fmi3_variables().iter().map(|v| &v.info))
            .collect()
    }

    fn dependencies3(&self, vr: u32) -> Option<Vec<crate::fmi3::Dependency>> {
        let d = self.exported.table.output_dependencies3(vr)?;
        Some(
            d.into_iter()
                .map(
                    |(element, independent, independent_element)| crate::fmi3::Dependency {
                        element,
                        independent,
                        independent_element,
                        kind: crate::fmi3::types::dependency_kind::DEPENDENT,
                    },
                )
                .collect(),
        )
    }
}
