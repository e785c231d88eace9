//! The exported model: a [`Slave`] that wraps the coupled [`Simulator`]. Parameters of
//! variability `fixed` edit a copy of the [`ModelDefinition`]; the model is rebuilt (lazily) when
//! one of them changed, at the latest when leaving initialization mode.

use super::table::{Binding, VariableTable, inertia_code, inertia_from_code};
use super::xml::{DescriptionInfo, model_description};
use super::{ExportSettings, build_id};
use crate::fmi2::{InstantiateArgs, Slave, SlaveError, VarType, VariableInfo};
use crate::spec::{ModelDefinition, Switch};
use crate::system::{CoupledModel, PortMode, PortOutputs, SimError, Simulator, TipOutputs};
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
    /// The GUID.
    pub guid: String,
}

impl Exported {
    /// Build everything the description needs from a definition and settings.
    pub fn new(def: ModelDefinition, settings: ExportSettings) -> Result<Self, SlaveError> {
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
        let table = VariableTable::build(&model, settings.port_mode);
        let info = super::description_info(&def, &settings);
        let (_, guid) = model_description(&table, &info, &[&def.to_toml(), &settings.to_toml()]);
        Ok(Exported {
            def,
            model,
            settings,
            table,
            info,
            guid,
        })
    }
}

/// Host-settable values that live in the simulator (inputs and tunable parameters).
#[derive(Debug, Clone, PartialEq)]
struct Values {
    u: f64,
    force: f64,
    port_input: Vec<f64>,
    resistance: Vec<f64>,
    shaker_amplitude: f64,
    shaker_frequency: f64,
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
        }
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

    fn to_vec(&self) -> Vec<f64> {
        let mut v = vec![
            self.u,
            self.force,
            self.shaker_amplitude,
            self.shaker_frequency,
        ];
        v.extend(&self.port_input);
        v.extend(&self.resistance);
        v
    }

    fn from_slice(s: &[f64], ports: usize) -> Option<Self> {
        (s.len() == 4 + 2 * ports).then(|| Values {
            u: s[0],
            force: s[1],
            shaker_amplitude: s[2],
            shaker_frequency: s[3],
            port_input: s[4..4 + ports].to_vec(),
            resistance: s[4 + ports..].to_vec(),
        })
    }
}

/// Outputs computed at most once per state, each only when asked for.
#[derive(Debug, Clone, Default)]
struct Outputs {
    tip: Option<TipOutputs>,
    ports: Vec<Option<PortOutputs>>,
}

/// A full copy of an instance's state (`fmi2FMUstate`).
#[derive(Debug, Clone)]
pub struct FlagSnapshot {
    def: ModelDefinition,
    values: Values,
    sim: Simulator,
    time: f64,
    start: f64,
    dirty: bool,
}

/// The FMU's slave.
pub struct FlagSlave {
    exported: Arc<Exported>,
    def: ModelDefinition,
    values: Values,
    sim: Simulator,
    time: f64,
    start: f64,
    dirty: bool,
    cache: Outputs,
    events: Vec<String>,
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

fn read_resource(dir: &std::path::Path, file: &str) -> Result<String, SlaveError> {
    let p = dir.join(file);
    std::fs::read_to_string(&p).map_err(|e| SlaveError::Failed {
        message: format!("cannot read resource {}: {e}", p.display()),
    })
}

impl FlagSlave {
    /// A fresh instance of an exported model (also used by the tests without the C layer).
    pub fn from_exported(exported: Arc<Exported>) -> Result<Self, SlaveError> {
        let values = Values::of(&exported.model);
        let mut sim = Simulator::new(exported.model.clone(), exported.settings.port_mode)
            .map_err(sim_error)?;
        values.apply(&mut sim).map_err(sim_error)?;
        Ok(FlagSlave {
            def: exported.def.clone(),
            exported,
            values,
            sim,
            time: 0.0,
            start: 0.0,
            dirty: false,
            cache: Outputs::default(),
            events: Vec::new(),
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

    /// Rebuild the model and simulator if a fixed parameter changed.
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
        self.cache = Outputs::default();
        self.events
            .push("model rebuilt from the fixed parameters set by the host".into());
        Ok(())
    }

    fn tip(&mut self) -> Result<TipOutputs, SlaveError> {
        self.ensure_built()?;
        Ok(*self.cache.tip.get_or_insert_with(|| self.sim.tip()))
    }

    fn port(&mut self, k: usize) -> Result<PortOutputs, SlaveError> {
        self.ensure_built()?;
        if self.cache.ports.is_empty() {
            self.cache.ports = vec![None; self.sim.model().ports().len()];
        }
        Ok(*self.cache.ports[k].get_or_insert_with(|| self.sim.port(k)))
    }

    fn set_fixed(&mut self, name: &str, f: impl FnOnce(&mut ModelDefinition)) {
        let before = self.def.clone();
        f(&mut self.def);
        if self.def != before {
            self.dirty = true;
            self.events.push(format!("fixed parameter {name} changed"));
        }
    }
}

fn positive(name: &str, v: f64) -> Result<f64, SlaveError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(invalid(name, v, "a finite number > 0"))
    }
}

fn nonneg(name: &str, v: f64) -> Result<f64, SlaveError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(invalid(name, v, "a finite number ≥ 0"))
    }
}

fn switch(b: bool) -> Switch {
    if b { Switch::On } else { Switch::Off }
}

const STATE_MAGIC: &[u8; 10] = b"PZFLAGFMU\x01";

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
        if args.guid != exported.guid {
            return Err(SlaveError::Failed {
                message: format!(
                    "fmuGUID \"{}\" does not match this FMU's GUID \"{}\" (resources of another export?)",
                    args.guid, exported.guid
                ),
            });
        }
        let mut s = FlagSlave::from_exported(Arc::new(exported))?;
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
        Ok(())
    }

    fn exit_initialization(&mut self) -> Result<(), SlaveError> {
        self.ensure_built()
    }

    fn time(&self) -> f64 {
        self.time
    }

    fn do_step(&mut self, t: f64, h: f64) -> Result<(), SlaveError> {
        self.ensure_built()?;
        let target = t + h;
        self.cache = Outputs::default();
        match self.sim.advance_to(target - self.start) {
            Ok(()) => {
                self.time = target;
                Ok(())
            }
            Err(e) => {
                self.time = self.start + self.sim.time();
                Err(match sim_error(e) {
                    SlaveError::Discard { message } => SlaveError::Discard {
                        message: format!(
                            "step t = {t} s, h = {h} s: {message}; the state at t = {} s is kept",
                            self.time
                        ),
                    },
                    other => other,
                })
            }
        }
    }

    fn reset(&mut self) -> Result<(), SlaveError> {
        let fresh = FlagSlave::from_exported(self.exported.clone())?;
        *self = fresh;
        Ok(())
    }

    fn get_real(&mut self, vr: u32) -> Result<f64, SlaveError> {
        let b = self
            .exported
            .table
            .find(VarType::Real, vr)
            .expect("checked")
            .binding;
        let d = &self.def;
        Ok(match b {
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
            Binding::Modal(i) => {
                self.ensure_built()?;
                self.sim.modal_coordinates().get(i).copied().unwrap_or(0.0)
            }
            Binding::Lift => {
                self.ensure_built()?;
                self.sim.lift()
            }
            Binding::PortOutput(k) => {
                let p = self.port(k)?;
                match self.mode() {
                    PortMode::Voltage => p.voltage,
                    PortMode::Current => p.source_current,
                }
            }
            Binding::PortHostPower(k) => self.port(k)?.host_power,
            Binding::PortLoadPower(k) => self.port(k)?.load_power,
            Binding::PortDcVoltage(k) => self.port(k)?.dc_voltage,
            Binding::TotalPower => {
                let mut sum = 0.0;
                for k in 0..self.exported.table.ports {
                    let p = self.port(k)?;
                    sum += p.host_power + p.load_power;
                }
                sum
            }
            Binding::TipDeflection => self.tip()?.deflection,
            Binding::TipVelocity => self.tip()?.velocity,
            Binding::TipAcceleration => self.tip()?.acceleration,
            Binding::ModeCount
            | Binding::NonlinearStiffness
            | Binding::NonlinearElectric
            | Binding::NonlinearInertia => unreachable!("not a Real"),
        })
    }

    fn set_real(&mut self, vr: u32, v: f64) -> Result<(), SlaveError> {
        let var = self
            .exported
            .table
            .find(VarType::Real, vr)
            .expect("checked");
        let name = var.info.name.clone();
        let name = name.as_str();
        self.cache = Outputs::default();
        match var.binding {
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
                self.set_fixed(name, |d| d.flow.density = v);
            }
            Binding::ModalDamping => {
                if !(v.is_finite() && (0.0..1.0).contains(&v)) {
                    return Err(invalid(name, v, "a damping ratio in [0, 1)"));
                }
                self.set_fixed(name, |d| d.modes.damping = v);
            }
            Binding::ShakerPosition => {
                let l = self.def.substrate.length;
                if !(v.is_finite() && (0.0..=l).contains(&v)) {
                    return Err(invalid(name, v, &format!("a position in [0, L = {l}] m")));
                }
                self.set_fixed(name, |d| d.shaker.position = v);
            }
            Binding::InitialTip => {
                if !v.is_finite() {
                    return Err(invalid(name, v, "a finite deflection in m"));
                }
                self.set_fixed(name, |d| d.initial.tip_deflection = v);
            }
            Binding::MaxTimeStep => {
                positive(name, v)?;
                self.set_fixed(name, |d| d.simulation.max_time_step = v);
            }
            Binding::MaxTipRatio => {
                positive(name, v)?;
                self.set_fixed(name, |d| d.simulation.max_tip_deflection_ratio = v);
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
                self.set_fixed(&name, |d| d.modes.count = v as usize);
            }
            Binding::NonlinearInertia => {
                let variant = inertia_from_code(v)
                    .ok_or_else(|| invalid(&name, v, "0 (off), 1 (consistent) or 2 (printed)"))?;
                self.set_fixed(&name, |d| d.nonlinear.inertia = variant);
            }
            _ => return Err(invalid(&name, v, "a variable that can be set")),
        }
        self.cache = Outputs::default();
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
                self.set_fixed(&name, |d| d.nonlinear.stiffness = switch(v))
            }
            Binding::NonlinearElectric => {
                self.set_fixed(&name, |d| d.nonlinear.electric = switch(v))
            }
            _ => return Err(invalid(&name, v, "a variable that can be set")),
        }
        self.cache = Outputs::default();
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
            def: self.def.clone(),
            values: self.values.clone(),
            sim: self.sim.clone(),
            time: self.time,
            start: self.start,
            dirty: self.dirty,
        }
    }

    fn restore(&mut self, s: &FlagSnapshot) -> Result<(), SlaveError> {
        self.def = s.def.clone();
        self.values = s.values.clone();
        self.sim = s.sim.clone();
        self.time = s.time;
        self.start = s.start;
        self.dirty = s.dirty;
        self.cache = Outputs::default();
        Ok(())
    }

    fn serialize(&self, s: &FlagSnapshot) -> Vec<u8> {
        let mut out = STATE_MAGIC.to_vec();
        put_bytes(&mut out, self.exported.guid.as_bytes());
        out.extend(s.time.to_bits().to_le_bytes());
        out.extend(s.start.to_bits().to_le_bytes());
        out.push(s.dirty as u8);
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
        if guid != self.exported.guid {
            return Err(bad(&format!(
                "a state of this FMU (GUID {}), not of GUID {guid}",
                self.exported.guid
            )));
        }
        let time = r.f64().ok_or_else(trunc)?;
        let start = r.f64().ok_or_else(trunc)?;
        let dirty = r.take(1).ok_or_else(trunc)?[0] != 0;
        let parse = |t: &str| {
            ModelDefinition::from_toml(t)
                .map_err(|e| bad(&format!("a valid model definition ({e})")))
        };
        let def = parse(r.str().ok_or_else(trunc)?)?;
        let sim_def = parse(r.str().ok_or_else(trunc)?)?;
        let n = r.u64().ok_or_else(trunc)? as usize;
        let mut vals = Vec::with_capacity(n.min(1 << 16));
        for _ in 0..n {
            vals.push(r.f64().ok_or_else(trunc)?);
        }
        let values = Values::from_slice(&vals, self.exported.table.ports)
            .ok_or_else(|| bad("values for this FMU's ports"))?;
        let sim_bytes = r.bytes().ok_or_else(trunc)?;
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
        sim.deserialize_state(sim_bytes).map_err(sim_error)?;
        Ok(FlagSnapshot {
            def,
            values,
            sim,
            time,
            start,
            dirty,
        })
    }

    fn drain_events(&mut self) -> Vec<String> {
        std::mem::take(&mut self.events)
    }
}
