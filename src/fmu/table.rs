//! The one variable table of the FMU. It is the single source of the XML `<ModelVariables>`
//! and `<ModelStructure>`, of the get/set dispatch of the bridge, and (through the XML) of the
//! GUID.

use crate::fmi2::{Causality, Initial, VarType, Variability, VariableInfo};
use crate::spec::{
    AeroKinematics, BeamKinematics, InertiaVariant, LatticeMotion, ModelDefinition, Switch,
    WakeModel,
};
use crate::system::{CoupledModel, PortMode};

/// What a variable is bound to in the model. Port and mode indices are 0-based here; names are
/// 1-based.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Binding {
    /// Input: flow speed U.
    FlowSpeed,
    /// Input: external point force at the shaker position.
    ExternalForce,
    /// Input: host current (voltage mode) or imposed voltage (current mode) of port k.
    PortInput(usize),
    /// Output: port voltage (voltage mode) or source current (current mode).
    PortOutput(usize),
    /// Output: power delivered to the host at port k.
    PortHostPower(usize),
    /// Output: power dissipated in the built-in load of port k.
    PortLoadPower(usize),
    /// Output: DC voltage across C₀ of the diode-bridge load of port k (bridge ports only).
    PortDcVoltage(usize),
    /// Output: Σ over ports of host and built-in load power.
    TotalPower,
    /// Output: tip deflection.
    TipDeflection,
    /// Output: tip velocity.
    TipVelocity,
    /// Output: tip acceleration.
    TipAcceleration,
    /// Output: modal coordinate i.
    Modal(usize),
    /// Output: aerodynamic lift.
    Lift,
    /// Fixed parameter: air density.
    AirDensity,
    /// Fixed parameter: modal damping ratio.
    ModalDamping,
    /// Fixed parameter: number of modes.
    ModeCount,
    /// Fixed parameter: cubic stiffness switch.
    NonlinearStiffness,
    /// Fixed parameter: cubic electric coupling switch.
    NonlinearElectric,
    /// Fixed parameter: nonlinear inertia variant (0 off, 1 consistent, 2 printed).
    NonlinearInertia,
    /// Fixed parameter: beam kinematics (0 cubic, 1 exact).
    StructureKinematics,
    /// Fixed parameter: aerodynamic coupling (0 the beam's default, 1 linear, 2 exact).
    AeroKinematics,
    /// Fixed parameter: lattice geometry (0 flat, 1 deforming).
    AeroLattice,
    /// Fixed parameter: the deforming lattice's wake (0 prescribed, 1 free).
    AeroWake,
    /// Fixed parameter: the free wake's core radius, a multiple of the ring length.
    CoreRadius,
    /// Fixed parameter: cross-flow drag coefficient C_d.
    DragCoefficient,
    /// Fixed parameter: the flat lattice's range, largest |θ| at a collocation station.
    MaxRotation,
    /// Fixed parameter: tip offset of the stress-free shape in mode i.
    InitialShape(usize),
    /// Fixed parameter: transverse radius of a curved cross-section (0 = flat).
    TransverseRadius,
    /// Tunable parameter: built-in resistor of port k (0 = open).
    PortResistance(usize),
    /// Tunable parameter: shaker amplitude.
    ShakerAmplitude,
    /// Tunable parameter: shaker frequency.
    ShakerFrequency,
    /// Fixed parameter: shaker position.
    ShakerPosition,
    /// Fixed parameter: initial tip deflection.
    InitialTip,
    /// Fixed parameter: largest RK4 step.
    MaxTimeStep,
    /// Fixed parameter: divergence limit |w_tip|/L.
    MaxTipRatio,
    /// Calculated parameter: port capacitance.
    PortCapacitance(usize),
    /// Calculated parameter: port coupling Θ.
    PortCoupling(usize),
    /// Calculated parameter: natural frequency of mode i.
    NaturalFrequency(usize),
}

/// A start value.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    /// Real start.
    Real(f64),
    /// Integer start.
    Integer(i32),
    /// Boolean start.
    Boolean(bool),
}

/// One variable: access facts, binding and documentation.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// Name, vr, type, causality, variability, initial.
    pub info: VariableInfo,
    /// What it is bound to.
    pub binding: Binding,
    /// Unit (Reals), declared in `<UnitDefinitions>`.
    pub unit: Option<&'static str>,
    /// Description.
    pub description: String,
    /// Start value (inputs, parameters).
    pub start: Option<Start>,
    /// Lower bound.
    pub min: Option<f64>,
    /// Upper bound.
    pub max: Option<f64>,
    /// Physical scale (Reals; `nominal` in modelDescription.xml; hosts scale their tolerances by
    /// it), from [`nominal_of`].
    pub nominal: Option<f64>,
    /// FMI 3: the array variable this one is an element of ([`array_of`]); `None` for a scalar
    /// of its own.
    pub array: Option<ArrayElement>,
    /// FMI 3: the enumeration type of an Integer code ([`enumeration_of`]); `None` for a plain
    /// `Int32`.
    pub enumeration: Option<&'static EnumerationType>,
}

/// FMI 3: where a per-port or per-mode scalar of the table sits in its array variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ArrayElement {
    /// Name of the array variable, e.g. `port.v`.
    pub name: &'static str,
    /// 0-based element index (the FMI 2 name's 1-based index minus one).
    pub index: usize,
    /// Description of the whole array.
    pub description: &'static str,
}

/// FMI 3: an `<EnumerationType>` of integer codes.
#[derive(Debug, PartialEq, Eq)]
pub struct EnumerationType {
    /// Type name (`declaredType`).
    pub name: &'static str,
    /// Items: name, value, description.
    pub items: &'static [(&'static str, i64, &'static str)],
}

/// The codes of `nonlinear.inertia` ([`inertia_code`]).
pub const INERTIA_TYPE: EnumerationType = EnumerationType {
    name: "NonlinearInertia",
    items: &[
        ("off", 0, "No nonlinear axial inertia"),
        ("consistent", 1, "Consistent (Lagrange) nonlinear inertia"),
        (
            "printed",
            2,
            "Nonlinear inertia as printed in the source paper",
        ),
    ],
};
/// The codes of `structure.kinematics` ([`kinematics_code`]).
pub const KINEMATICS_TYPE: EnumerationType = EnumerationType {
    name: "BeamKinematics",
    items: &[
        ("cubic", 0, "Cubic expansion of the source paper"),
        ("exact", 1, "Geometrically exact beam"),
    ],
};
/// The codes of `aero.kinematics` ([`aero_kinematics_code`]).
pub const AERO_KINEMATICS_TYPE: EnumerationType = EnumerationType {
    name: "AeroKinematics",
    items: &[
        (
            "beam_default",
            0,
            "Exact with the exact beam, linear with the cubic",
        ),
        ("linear", 1, "Small slopes"),
        (
            "exact",
            2,
            "Normal wash and forces on the deformed plate (exact beam only)",
        ),
    ],
};

/// The codes of `aero.lattice` ([`lattice_code`]).
pub const LATTICE_TYPE: EnumerationType = EnumerationType {
    name: "AeroLattice",
    items: &[
        (
            "flat",
            0,
            "Rings and wake in the plane of the undeformed plate",
        ),
        (
            "deforming",
            1,
            "Rings on the deformed plate, wake shed from the moving trailing edge (exact coupling only)",
        ),
    ],
};
/// The codes of `aero.wake` ([`wake_code`]).
pub const WAKE_TYPE: EnumerationType = EnumerationType {
    name: "AeroWake",
    items: &[
        ("prescribed", 0, "Wake convected with the free stream"),
        (
            "free",
            1,
            "Wake convected with the local velocity (Vatistas core)",
        ),
    ],
};

/// FMI 3: the array variable of a binding (the one place that decides which FMI 2 scalars are
/// elements of which FMI 3 array). The per-port Reals that exist on every port and the per-mode
/// Reals are arrays; `port[k].Vdc`, which only bridge ports have, stays a scalar.
pub fn array_of(b: Binding, mode: PortMode) -> Option<ArrayElement> {
    let (name, index, description) = match (b, mode) {
        (Binding::PortInput(k), PortMode::Voltage)
        | (Binding::PortOutput(k), PortMode::Current) => (
            "port.i",
            k,
            match mode {
                PortMode::Voltage => {
                    "Per port k (element k): current drawn by the host's network from the port, A"
                }
                PortMode::Current => {
                    "Per port k (element k): source current of the port flowing into the host's network (piezo current minus the built-in load's), A"
                }
            },
        ),
        (Binding::PortOutput(k), PortMode::Voltage)
        | (Binding::PortInput(k), PortMode::Current) => (
            "port.v",
            k,
            match mode {
                PortMode::Voltage => {
                    "Per port k (element k): terminal voltage of the port, a state of the FMU, V"
                }
                PortMode::Current => {
                    "Per port k (element k): voltage imposed by the host across the port (the port capacitance port.C belongs to the host's network), V"
                }
            },
        ),
        (Binding::PortHostPower(k), _) => (
            "port.P",
            k,
            "Per port k (element k): electrical power delivered to the host's network, W",
        ),
        (Binding::PortLoadPower(k), _) => (
            "port.P_load",
            k,
            "Per port k (element k): power dissipated in the built-in load, W",
        ),
        (Binding::PortResistance(k), _) => (
            "port.R",
            k,
            "Per port k (element k): built-in resistor across the port; 0 = none (open), else >= 1e-3 Ohm",
        ),
        (Binding::PortCapacitance(k), _) => (
            "port.C",
            k,
            "Per port k (element k): capacitance seen at the terminals (sum of C_m in parallel, 1/sum(1/C_m) in series), F",
        ),
        (Binding::PortCoupling(k), _) => (
            "port.Theta",
            k,
            "Per port k (element k): electromechanical (Norton) coupling Theta paired with port.C, C",
        ),
        (Binding::Modal(i), _) => (
            "q",
            i,
            "Per mode i (element i): modal coordinate (tip-normalised mode shape; 0 for dropped modes), m",
        ),
        (Binding::NaturalFrequency(i), _) => (
            "f",
            i,
            "Per mode i (element i): natural frequency (short circuit, no flow; 0 for dropped modes), Hz",
        ),
        (Binding::InitialShape(i), _) => (
            "structure.initial_shape.modal",
            i,
            "Per mode i (element i): tip offset of the stress-free shape in that mode (a planeity defect along the length), m",
        ),
        _ => return None,
    };
    Some(ArrayElement {
        name,
        index,
        description,
    })
}

/// FMI 3: how the per-port and per-mode quantities are declared (`fmi3_ports` in
/// `resources/export.toml`, `piezoflag export --fmi3-ports`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PortLayout {
    /// One array variable per quantity, element k-1 is port k: `port.v[P]`, `port.i[P]`, … The
    /// per-port terminals can only name the elements in an annotation ([`super::xml3`]).
    #[default]
    Arrays,
    /// No array variable at all: every variable is a scalar with its FMI 2 name, `port[k].v`,
    /// `port[k].i`, …, `q[i]`, `f[i]`, `structure.initial_shape.modal[i]` (array elements as
    /// scalars, which the structured naming convention allows), for hosts that read every
    /// variable with `nValues = 1`. Every per-port terminal `port[k]` has the port's voltage
    /// and current as its member variables (a pin pair).
    Scalars,
}

impl PortLayout {
    /// Name as written in `export.toml` and on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            PortLayout::Arrays => "arrays",
            PortLayout::Scalars => "scalars",
        }
    }
    /// Whether this is the default layout (not written to `export.toml`).
    pub fn is_arrays(&self) -> bool {
        *self == PortLayout::Arrays
    }
}

/// FMI 3: the array variable of a binding in port layout `layout`: [`array_of`] for
/// [`PortLayout::Arrays`]; with [`PortLayout::Scalars`] none (every variable keeps its FMI 2
/// scalar name).
pub fn array_of_layout(b: Binding, mode: PortMode, layout: PortLayout) -> Option<ArrayElement> {
    match layout {
        PortLayout::Scalars => None,
        PortLayout::Arrays => array_of(b, mode),
    }
}

/// FMI 3: the enumeration type of an Integer binding (`None`: a plain `Int32`).
pub fn enumeration_of(b: Binding) -> Option<&'static EnumerationType> {
    match b {
        Binding::NonlinearInertia => Some(&INERTIA_TYPE),
        Binding::StructureKinematics => Some(&KINEMATICS_TYPE),
        Binding::AeroKinematics => Some(&AERO_KINEMATICS_TYPE),
        Binding::AeroLattice => Some(&LATTICE_TYPE),
        Binding::AeroWake => Some(&WAKE_TYPE),
        _ => None,
    }
}

/// One variable of the FMI 3 view of the table: a scalar, or an array whose elements are
/// table variables.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable3 {
    /// What the generic FMI 3 layer needs (name, value reference, type, element references).
    pub info: crate::fmi3::VariableInfo,
    /// Table positions of the elements, in element order (one for a scalar).
    pub members: Vec<usize>,
    /// Description (the array's for arrays).
    pub description: String,
}

/// Units used, with their SI base-unit exponents (kg, m, s, A); "rad" has the rad exponent 1.
pub const UNITS: &[(&str, [i32; 4])] = &[
    ("1", [0, 0, 0, 0]),
    ("m", [0, 1, 0, 0]),
    ("m/s", [0, 1, -1, 0]),
    ("m/s2", [0, 1, -2, 0]),
    ("N", [1, 1, -2, 0]),
    ("V", [1, 2, -3, -1]),
    ("A", [0, 0, 0, 1]),
    ("W", [1, 2, -3, 0]),
    ("F", [-1, -2, 4, 2]),
    ("Ohm", [1, 2, -3, -2]),
    ("C", [0, 0, 1, 1]),
    ("Hz", [0, 0, -1, 0]),
    ("kg/m3", [1, -3, 0, 0]),
    ("s", [0, 0, 1, 0]),
    ("rad", [0, 0, 0, 0]), // the BaseUnit's rad exponent is 1 (xml.rs)
];

/// The table of one exported model.
#[derive(Debug, Clone, PartialEq)]
pub struct VariableTable {
    vars: Vec<Variable>,
    /// Per type (Real, Integer, Boolean, String): table position of vr 1, 2, …
    by_vr: [Vec<usize>; 4],
    /// Table positions of the Real outputs, in table order.
    real_outputs: Vec<usize>,
    /// Port mode the table was built for.
    pub mode: PortMode,
    /// Number of ports.
    pub ports: usize,
    /// Number of modes exported (`q[i]`, `f[i]`).
    pub modes: usize,
    /// FMI 3 port layout of the view ([`VariableTable::build_with_layout`]).
    pub port_layout: PortLayout,
    /// The FMI 3 view ([`VariableTable::fmi3_variables`]).
    fmi3: Vec<Variable3>,
    /// Per table position: FMI 3 variable index and element index.
    fmi3_of: Vec<(usize, usize)>,
    /// The FMI 3 independent variable ([`TIME_VR`]).
    fmi3_time: crate::fmi3::VariableInfo,
}

/// FMI 3: value reference of the independent variable `time` (s), which FMI 3 requires in
/// `<ModelVariables>`; `fmi3GetFloat64` of it reads the FMU's time.
pub const TIME_VR: u32 = 0;

struct Builder {
    vars: Vec<Variable>,
    next: [u32; 4],
}

impl Builder {
    #[allow(clippy::too_many_arguments)]
    fn add(
        &mut self,
        name: String,
        ty: VarType,
        causality: Causality,
        variability: Variability,
        initial: Option<Initial>,
        binding: Binding,
        unit: Option<&'static str>,
        description: String,
        start: Option<Start>,
        range: (Option<f64>, Option<f64>),
    ) {
        let slot = type_slot(ty);
        let vr = self.next[slot];
        self.next[slot] += 1;
        self.vars.push(Variable {
            info: VariableInfo {
                name,
                vr,
                ty,
                causality,
                variability,
                initial,
            },
            binding,
            unit,
            description,
            start,
            min: range.0,
            max: range.1,
            nominal: None,
            array: None,
            enumeration: enumeration_of(binding),
        });
    }
    #[allow(clippy::too_many_arguments)]
    fn real(
        &mut self,
        name: impl Into<String>,
        causality: Causality,
        variability: Variability,
        binding: Binding,
        unit: &'static str,
        description: impl Into<String>,
        start: Option<f64>,
        range: (Option<f64>, Option<f64>),
    ) {
        let initial = match causality {
            Causality::Parameter => Some(Initial::Exact),
            Causality::CalculatedParameter => Some(Initial::Calculated),
            Causality::Output => Some(Initial::Calculated),
            _ => None,
        };
        self.add(
            name.into(),
            VarType::Real,
            causality,
            variability,
            initial,
            binding,
            Some(unit),
            description.into(),
            start.map(Start::Real),
            range,
        );
    }
    fn output(
        &mut self,
        name: impl Into<String>,
        b: Binding,
        unit: &'static str,
        d: impl Into<String>,
    ) {
        self.real(
            name,
            Causality::Output,
            Variability::Continuous,
            b,
            unit,
            d,
            None,
            (None, None),
        );
    }
    #[allow(clippy::too_many_arguments)]
    fn param(
        &mut self,
        name: &str,
        var: Variability,
        b: Binding,
        unit: &'static str,
        d: impl Into<String>,
        start: f64,
        range: (Option<f64>, Option<f64>),
    ) {
        self.real(
            name,
            Causality::Parameter,
            var,
            b,
            unit,
            d,
            Some(start),
            range,
        );
    }
}

const POS: (Option<f64>, Option<f64>) = (Some(0.0), None);

/// Smallest `simulation.max_time_step` the FMU accepts, s (declared as its `min`): 1e-5 s, the
/// step the flag's fastest dynamics need (the highest retained mode, the aerodynamic update
/// Δx/U; see [`crate::spec::MIN_MAX_TIME_STEP`]), 100 times the model's own floor. A smaller
/// step costs seconds of CPU per simulated second (a 30 ms communication step at 1e-7 s took
/// 5 s); at 1e-5 s a 30 ms step takes at most 3000 RK4 steps.
pub const MIN_TIME_STEP: f64 = 1e-5;

/// Largest flow speed U, m/s (declared as its `max`): the speed of sound in air at 15 °C; the
/// incompressible vortex lattice means nothing at or beyond it.
pub const MAX_FLOW_SPEED: f64 = 340.0;
/// Largest |force| and shaker amplitude, N (declared): far beyond what bends the flag out of
/// the model's range, and small enough that forces and powers stay finite.
pub const MAX_FORCE: f64 = 1e6;
/// Largest |`port[k].i`| (A, voltage ports) or |`port[k].v`| (V, current ports) a host may impose
/// (declared): a host value of 1e300 made the powers overflow to ±∞.
pub const MAX_PORT_INPUT: f64 = 1e6;
/// Largest shaker frequency, Hz (declared).
pub const MAX_SHAKER_FREQUENCY: f64 = 1e6;

impl VariableTable {
    /// Build the table of `model` for port mode `mode` (FMI 3 view: [`PortLayout::Arrays`]).
    pub fn build(model: &CoupledModel, mode: PortMode) -> Self {
        Self::build_with_layout(model, mode, PortLayout::Arrays)
    }

    /// Build the table of `model` for port mode `mode` whose FMI 3 view declares the per-port
    /// quantities in `layout`. The table itself (FMI 2 variables, bindings, value references
    /// of the slave) does not depend on the layout; only the FMI 3 view does.
    pub fn build_with_layout(model: &CoupledModel, mode: PortMode, layout: PortLayout) -> Self {
        let def: &ModelDefinition = model.definition();
        let ports = model.ports();
        let n = model.mode_count();
        let mut b = Builder {
            vars: Vec::new(),
            next: [1, 1, 1, 1],
        };
        use Causality::*;
        use Variability::*;
        // Inputs.
        b.real(
            "U",
            Input,
            Continuous,
            Binding::FlowSpeed,
            "m/s",
            "Flow speed (finite, >= 0; 0 = still air); may change at any communication point",
            Some(def.flow.speed),
            (Some(0.0), Some(MAX_FLOW_SPEED)),
        );
        b.real(
            "force",
            Input,
            Continuous,
            Binding::ExternalForce,
            "N",
            format!(
                "External transverse point force at x = shaker.position = {} m, added to the shaker's",
                def.shaker.position
            ),
            Some(0.0),
            (Some(-MAX_FORCE), Some(MAX_FORCE)),
        );
        for (k, p) in ports.iter().enumerate() {
            let (name, unit, d) = match mode {
                PortMode::Voltage => (
                    format!("port[{}].i", k + 1),
                    "A",
                    format!(
                        "Current drawn by the host's network from port {} ({}), in parallel with the sheet capacitance and the built-in load",
                        k + 1,
                        p.name
                    ),
                ),
                PortMode::Current => (
                    format!("port[{}].v", k + 1),
                    "V",
                    format!(
                        "Voltage imposed by the host across port {} ({}); the port capacitance port[{}].C (for a series string 1/sum(1/C_m)) belongs to the host's network",
                        k + 1,
                        p.name,
                        k + 1
                    ),
                ),
            };
            b.real(
                name,
                Input,
                Continuous,
                Binding::PortInput(k),
                unit,
                d,
                Some(0.0),
                (Some(-MAX_PORT_INPUT), Some(MAX_PORT_INPUT)),
            );
        }
        // Outputs.
        for (k, p) in ports.iter().enumerate() {
            match mode {
                PortMode::Voltage => b.output(
                    format!("port[{}].v", k + 1),
                    Binding::PortOutput(k),
                    "V",
                    format!("Terminal voltage of port {} ({}), a state of the FMU", k + 1, p.name),
                ),
                PortMode::Current => b.output(
                    format!("port[{}].i", k + 1),
                    Binding::PortOutput(k),
                    "A",
                    format!(
                        "Source current of port {} ({}): piezo current (a Norton source; for a series string C_eq sum(p_m Theta_m dg_m/dt / C_m)) minus the built-in load's current, flowing into the host's network",
                        k + 1,
                        p.name
                    ),
                ),
            }
            b.output(
                format!("port[{}].P", k + 1),
                Binding::PortHostPower(k),
                "W",
                format!(
                    "Electrical power delivered to the host's network at port {} ({})",
                    k + 1,
                    p.name
                ),
            );
            b.output(
                format!("port[{}].P_load", k + 1),
                Binding::PortLoadPower(k),
                "W",
                format!(
                    "Power dissipated in the built-in load of port {} ({})",
                    k + 1,
                    p.name
                ),
            );
            if p.bridge.is_some() {
                b.output(
                    format!("port[{}].Vdc", k + 1),
                    Binding::PortDcVoltage(k),
                    "V",
                    format!(
                        "DC voltage across the storage capacitor C0 of the diode-bridge load of port {} ({}), a state of the FMU",
                        k + 1,
                        p.name
                    ),
                );
            }
        }
        b.output(
            "P_total",
            Binding::TotalPower,
            "W",
            "Total electrical power: host plus built-in loads, all ports",
        );
        b.output(
            "tip.deflection",
            Binding::TipDeflection,
            "m",
            "Tip deflection w(L)",
        );
        b.output(
            "tip.velocity",
            Binding::TipVelocity,
            "m/s",
            "Tip velocity dw(L)/dt",
        );
        b.output(
            "tip.acceleration",
            Binding::TipAcceleration,
            "m/s2",
            "Tip acceleration d2w(L)/dt2",
        );
        for i in 0..n {
            b.output(
                format!("q[{}]", i + 1),
                Binding::Modal(i),
                "m",
                format!(
                    "Modal coordinate of mode {} (tip-normalised mode shape; 0 if modes < {})",
                    i + 1,
                    i + 1
                ),
            );
        }
        b.output(
            "lift",
            Binding::Lift,
            "N",
            "Aerodynamic lift on the plate (0 in still air)",
        );
        // Parameters.
        b.param(
            "air_density",
            Fixed,
            Binding::AirDensity,
            "kg/m3",
            "Air density rho",
            def.flow.density,
            POS,
        );
        b.param(
            "modal_damping",
            Fixed,
            Binding::ModalDamping,
            "1",
            "Modal damping ratio zeta, the same for every mode",
            def.modes.damping,
            (Some(0.0), Some(1.0)),
        );
        b.add(
            "modes".into(),
            VarType::Integer,
            Parameter,
            Fixed,
            Some(Initial::Exact),
            Binding::ModeCount,
            None,
            format!("Number of retained modes (1..{n}; q[i] and f[i] of dropped modes read 0)"),
            Some(Start::Integer(n as i32)),
            (Some(1.0), Some(n as f64)),
        );
        b.add(
            "nonlinear.stiffness".into(),
            VarType::Boolean,
            Parameter,
            Fixed,
            Some(Initial::Exact),
            Binding::NonlinearStiffness,
            None,
            "Include the cubic curvature stiffness".into(),
            Some(Start::Boolean(def.nonlinear.stiffness == Switch::On)),
            (None, None),
        );
        b.add(
            "nonlinear.electric".into(),
            VarType::Boolean,
            Parameter,
            Fixed,
            Some(Initial::Exact),
            Binding::NonlinearElectric,
            None,
            "Include the cubic part of the piezo coupling".into(),
            Some(Start::Boolean(def.nonlinear.electric == Switch::On)),
            (None, None),
        );
        b.add(
            "nonlinear.inertia".into(),
            VarType::Integer,
            Parameter,
            Fixed,
            Some(Initial::Exact),
            Binding::NonlinearInertia,
            None,
            "Nonlinear axial inertia: 0 = off, 1 = consistent (Lagrange), 2 = as printed in the paper"
                .into(),
            Some(Start::Integer(inertia_code(def.nonlinear.inertia))),
            (Some(0.0), Some(2.0)),
        );
        b.add(
            "structure.kinematics".into(),
            VarType::Integer,
            Parameter,
            Fixed,
            Some(Initial::Exact),
            Binding::StructureKinematics,
            None,
            "Beam kinematics: 0 = cubic (the source paper's expansion; nonlinear.* apply), 1 = geometrically exact (nonlinear.* must keep their defaults)"
                .into(),
            Some(Start::Integer(kinematics_code(def.structure.kinematics))),
            (Some(0.0), Some(1.0)),
        );
        b.add(
            "aero.kinematics".into(),
            VarType::Integer,
            Parameter,
            Fixed,
            Some(Initial::Exact),
            Binding::AeroKinematics,
            None,
            "Aerodynamic coupling: 0 = the beam's default (exact with the exact beam, linear with the cubic), 1 = linear (small slopes), 2 = exact (normal wash and forces on the deformed plate; exact beam only)"
                .into(),
            Some(Start::Integer(aero_kinematics_code(def.aero.kinematics))),
            (Some(0.0), Some(2.0)),
        );
        b.add(
            "aero.lattice".into(),
            VarType::Integer,
            Parameter,
            Fixed,
            Some(Initial::Exact),
            Binding::AeroLattice,
            None,
            "Vortex lattice: 0 = flat (rings and wake in the undeformed plane), 1 = deforming (rings on the deformed plate, wake shed from the moving trailing edge; needs aero.kinematics = exact)"
                .into(),
            Some(Start::Integer(lattice_code(def.aero.lattice))),
            (Some(0.0), Some(1.0)),
        );
        b.add(
            "aero.wake".into(),
            VarType::Integer,
            Parameter,
            Fixed,
            Some(Initial::Exact),
            Binding::AeroWake,
            None,
            "Wake of the deforming lattice: 0 = prescribed (convected with the free stream), 1 = free (convected with the local velocity)"
                .into(),
            Some(Start::Integer(wake_code(def.aero.wake))),
            (Some(0.0), Some(1.0)),
        );
        b.param(
            "aero.core_radius",
            Fixed,
            Binding::CoreRadius,
            "1",
            "Free wake's Vatistas core radius as a multiple of the ring length L/N_x",
            def.aero.core_radius,
            (Some(0.0), Some(10.0)),
        );
        b.param(
            "aero.normal_drag_coefficient",
            Fixed,
            Binding::DragCoefficient,
            "1",
            "Cross-flow drag coefficient C_d of the sections, f = -1/2 rho C_d b |v_n| v_n n (0 = off)",
            def.drag_coefficient(),
            (Some(0.0), Some(10.0)),
        );
        b.param(
            "aero.max_rotation",
            Fixed,
            Binding::MaxRotation,
            "rad",
            "Range of the flat vortex lattice: largest |theta| at a collocation station; beyond it the step is discarded (no physical response)",
            def.aero.max_rotation,
            (Some(1e-3), Some(std::f64::consts::PI)),
        );
        let half = 0.5 * def.substrate.length;
        for i in 0..n {
            b.param(
                &format!("structure.initial_shape.modal[{}]", i + 1),
                Fixed,
                Binding::InitialShape(i),
                "m",
                format!(
                    "Tip offset of the stress-free shape in mode {} (a planeity defect along the length; exact beam: bending energy 1/2 int EI (theta' - theta0')^2)",
                    i + 1
                ),
                def.structure.initial_shape.modal.get(i).copied().unwrap_or(0.0),
                (Some(-half), Some(half)),
            );
        }
        b.param(
            "structure.cross_section.transverse_radius",
            Fixed,
            Binding::TransverseRadius,
            "m",
            format!(
                "Transverse radius R of a stress-free section curved across the span (0 = flat; otherwise R >= b = {} m; exact beam only): bending stiffness 1 + b^4/(60 t^2 R^2) times the flat plate's at small amplitude, flattening under large bending",
                def.substrate.width
            ),
            def.structure.cross_section.transverse_radius.unwrap_or(0.0),
            (Some(0.0), Some(1e6)),
        );
        for (k, p) in ports.iter().enumerate() {
            b.param(
                &format!("port[{}].R", k + 1),
                Tunable,
                Binding::PortResistance(k),
                "Ohm",
                format!(
                    "Built-in resistor across port {} ({}); 0 = none (open), else >= 1e-3 Ohm",
                    k + 1,
                    p.name
                ),
                p.load.resistance().unwrap_or(0.0),
                POS,
            );
        }
        b.param(
            "shaker.amplitude",
            Tunable,
            Binding::ShakerAmplitude,
            "N",
            "Shaker force amplitude F0 of F0 sin(2 pi f t)",
            def.shaker.amplitude,
            (Some(0.0), Some(MAX_FORCE)),
        );
        b.param(
            "shaker.frequency",
            Tunable,
            Binding::ShakerFrequency,
            "Hz",
            "Shaker frequency f",
            def.shaker.frequency,
            (Some(0.0), Some(MAX_SHAKER_FREQUENCY)),
        );
        b.param(
            "shaker.position",
            Fixed,
            Binding::ShakerPosition,
            "m",
            "Position x_f of the shaker and of the external force, from the clamp",
            def.shaker.position,
            (Some(0.0), Some(def.substrate.length)),
        );
        b.param(
            "initial.tip_deflection",
            Fixed,
            Binding::InitialTip,
            "m",
            "Initial tip deflection given to the first mode (seeds flutter)",
            def.initial.tip_deflection,
            (Some(-def.substrate.length), Some(def.substrate.length)),
        );
        b.param(
            "simulation.max_time_step",
            Fixed,
            Binding::MaxTimeStep,
            "s",
            "Largest internal RK4 step (>= 1e-5 s)",
            def.simulation.max_time_step,
            (Some(MIN_TIME_STEP), None),
        );
        b.param(
            "simulation.max_tip_deflection_ratio",
            Fixed,
            Binding::MaxTipRatio,
            "1",
            "Divergence limit on |w(L)|/L: beyond it the step returns the status Discard",
            def.simulation.max_tip_deflection_ratio,
            POS,
        );
        // Calculated parameters.
        for (k, p) in ports.iter().enumerate() {
            b.real(
                format!("port[{}].C", k + 1),
                CalculatedParameter,
                Fixed,
                Binding::PortCapacitance(k),
                "F",
                format!(
                    "Capacitance of port {} ({}) seen at its terminals (sum of C_m in parallel, 1/sum(1/C_m) in series)",
                    k + 1,
                    p.name
                ),
                None,
                (None, None),
            );
            b.real(
                format!("port[{}].Theta", k + 1),
                CalculatedParameter,
                Fixed,
                Binding::PortCoupling(k),
                "C",
                format!(
                    "Electromechanical coupling Theta of port {} ({}), the Norton coupling paired with port[k].C: sum of polarity x e31 b (t_s + t)/2 over its sheets (parallel), C_eq sum(polarity x Theta_m / C_m) (series)",
                    k + 1,
                    p.name
                ),
                None,
                (None, None),
            );
        }
        for i in 0..n {
            b.real(
                format!("f[{}]", i + 1),
                CalculatedParameter,
                Fixed,
                Binding::NaturalFrequency(i),
                "Hz",
                format!(
                    "Natural frequency of mode {} (short circuit, no flow)",
                    i + 1
                ),
                None,
                (None, None),
            );
        }
        let scales = Scales::of(model);
        for v in b.vars.iter_mut().filter(|v| v.info.ty == VarType::Real) {
            let start = match v.start {
                Some(Start::Real(x)) => Some(x),
                _ => None,
            };
            v.nominal = nominal_of(v.binding, &scales, mode, start);
        }
        for v in b.vars.iter_mut() {
            v.array = array_of_layout(v.binding, mode, layout);
        }
        let mut by_vr: [Vec<usize>; 4] = Default::default();
        for (i, v) in b.vars.iter().enumerate() {
            by_vr[type_slot(v.info.ty)].push(i);
        }
        let real_outputs = (b.vars.iter().enumerate())
            .filter(|(_, v)| v.info.ty == VarType::Real && v.info.causality == Causality::Output)
            .map(|(i, _)| i)
            .collect();
        let (fmi3, fmi3_of) = fmi3_view(&b.vars);
        VariableTable {
            by_vr,
            real_outputs,
            vars: b.vars,
            mode,
            ports: ports.len(),
            modes: n,
            port_layout: layout,
            fmi3,
            fmi3_of,
            fmi3_time: crate::fmi3::VariableInfo {
                name: "time".into(),
                vr: TIME_VR,
                ty: crate::fmi3::VarType3::Float64,
                causality: Causality::Independent,
                variability: Variability::Continuous,
                initial: None,
                elements: vec![TIME_VR],
                dimensions: vec![],
            },
        }
    }

    /// The FMI 3 independent variable `time` ([`TIME_VR`]).
    pub fn fmi3_time(&self) -> &crate::fmi3::VariableInfo {
        &self.fmi3_time
    }

    /// The FMI 3 variables, in `<ModelVariables>` order: each table variable that is no array
    /// element, and each array ([`array_of`]) at the place of its first element. Value
    /// references are 1, 2, … in this order, unique across all types as FMI 3 asks.
    pub fn fmi3_variables(&self) -> &[Variable3] {
        &self.fmi3
    }

    /// The FMI 3 variable with value reference `vr`.
    pub fn find3(&self, vr: u32) -> Option<&Variable3> {
        self.fmi3
            .get((vr as usize).checked_sub(1)?)
            .filter(|v| v.info.vr == vr)
    }

    /// FMI 3 variable index and element index of the table variable at `position` (0-based).
    pub fn fmi3_position(&self, position: usize) -> (usize, usize) {
        self.fmi3_of[position]
    }

    /// The dependencies of an FMI 3 output, per element, in FMI 3 terms: (element index of the
    /// dependent, value reference of the input, element index of the input), element indices
    /// 1-based for arrays and 0 for scalars, from [`VariableTable::output_dependencies`].
    /// `None` for a variable that is no output.
    pub fn output_dependencies3(&self, vr: u32) -> Option<Vec<(usize, u32, usize)>> {
        let v = self.find3(vr)?;
        if v.info.causality != Causality::Output {
            return None;
        }
        let array = v.info.is_array();
        let mut out = Vec::new();
        for (e, &m) in v.members.iter().enumerate() {
            for d in self.output_dependencies(self.vars[m].binding) {
                let (j, k) = self.fmi3_of[d - 1];
                let dep = &self.fmi3[j];
                out.push((
                    if array { e + 1 } else { 0 },
                    dep.info.vr,
                    if dep.info.is_array() { k + 1 } else { 0 },
                ));
            }
        }
        Some(out)
    }

    /// All variables, in `<ModelVariables>` order (index = position + 1).
    pub fn variables(&self) -> &[Variable] {
        &self.vars
    }

    /// The Real outputs, in table order.
    pub fn real_outputs(&self) -> impl Iterator<Item = &Variable> {
        self.real_outputs.iter().map(|&i| &self.vars[i])
    }

    /// Find by type and value reference.
    pub fn find(&self, ty: VarType, vr: u32) -> Option<&Variable> {
        // vrs are dense per type, starting at 1, in table order.
        let i = *self.by_vr[type_slot(ty)].get((vr as usize).checked_sub(1)?)?;
        Some(&self.vars[i]).filter(|v| v.info.vr == vr)
    }

    /// Find by name.
    pub fn by_name(&self, name: &str) -> Option<&Variable> {
        self.vars.iter().find(|v| v.info.name == name)
    }

    /// 1-based index of the variable with this binding.
    pub fn index_of(&self, b: Binding) -> Option<usize> {
        self.vars.iter().position(|v| v.binding == b).map(|i| i + 1)
    }

    /// Inputs that an output depends on directly (1-based indices), per the model equations:
    /// the port voltage (voltage mode), tip position/velocity and modal coordinates are states;
    /// the host power V·i needs the input i; in current mode the imposed voltage enters the
    /// source current (V/R), the powers and, through the coupling force, the acceleration; the
    /// acceleration depends on the external force and on U (switching the flow on or off
    /// changes the aerodynamic force at once), and so does the lift.
    pub fn output_dependencies(&self, b: Binding) -> Vec<usize> {
        let idx = |b| self.index_of(b).expect("binding in table");
        let all_ports = || {
            (0..self.ports)
                .map(|k| idx(Binding::PortInput(k)))
                .collect::<Vec<_>>()
        };
        let mut d = match (self.mode, b) {
            (PortMode::Voltage, Binding::PortHostPower(k)) => vec![idx(Binding::PortInput(k))],
            (PortMode::Voltage, Binding::TotalPower) => all_ports(),
            (PortMode::Current, Binding::PortOutput(k))
            | (PortMode::Current, Binding::PortHostPower(k))
            | (PortMode::Current, Binding::PortLoadPower(k)) => vec![idx(Binding::PortInput(k))],
            (PortMode::Current, Binding::TotalPower) => all_ports(),
            (PortMode::Current, Binding::TipAcceleration) => {
                let mut v = all_ports();
                v.push(idx(Binding::ExternalForce));
                v.push(idx(Binding::FlowSpeed));
                v
            }
            (PortMode::Voltage, Binding::TipAcceleration) => {
                vec![idx(Binding::ExternalForce), idx(Binding::FlowSpeed)]
            }
            (_, Binding::Lift) => vec![idx(Binding::FlowSpeed)],
            _ => vec![],
        };
        d.sort_unstable();
        d
    }
}

/// The physical scales of a model the `nominal` attributes derive from: an oscillation of the
/// tip with amplitude w₀ = L/10 (the order of the limit cycles) at the first natural frequency.
#[derive(Debug, Clone)]
pub struct Scales {
    /// w₀ = L/10, m.
    pub deflection: f64,
    /// ω₁ = 2π f₁, rad/s.
    pub omega: f64,
    /// Force that holds the first mode at w₀: ω₁² M₁ w₀, N.
    pub force: f64,
    /// Per port: current χ₁ ω₁ w₀ (A) and voltage χ₁ w₀ / C (V), χ₁ its first-mode coupling.
    pub ports: Vec<(f64, f64)>,
    /// ½ ρ U² L b / 2 at the definition's flow speed (10 m/s in still air), N.
    pub lift: f64,
    /// Flow speed, m/s.
    pub speed: f64,
    /// Natural frequencies, Hz.
    pub frequencies: Vec<f64>,
    /// Per port: capacitance (F) and coupling (C).
    pub electric: Vec<(f64, f64)>,
}

impl Scales {
    /// The scales of `model`.
    pub fn of(model: &CoupledModel) -> Self {
        let def = model.definition();
        let modes = model.modes();
        let w0 = 0.1 * def.substrate.length;
        let omega = modes.omegas.first().copied().unwrap_or(1.0);
        let mass = modes.generalized_masses.first().copied().unwrap_or(1.0);
        let speed = if def.flow.speed > 0.0 {
            def.flow.speed
        } else {
            10.0
        };
        let ports = model
            .ports()
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let chi = model
                    .port_modal_coupling(k)
                    .first()
                    .copied()
                    .unwrap_or(0.0)
                    .abs();
                (chi * omega * w0, chi * w0 / p.capacitance)
            })
            .collect();
        Scales {
            deflection: w0,
            omega,
            force: omega * omega * mass * w0,
            ports,
            lift: 0.25
                * def.flow.density
                * speed
                * speed
                * def.substrate.length
                * def.substrate.width,
            speed,
            frequencies: modes.natural_frequencies(),
            electric: model
                .ports()
                .iter()
                .map(|p| (p.capacitance, p.coupling.abs()))
                .collect(),
        }
    }
}

/// The `nominal` of a Real bound to `b` (`start` its start value): outputs and inputs from the
/// model's [`Scales`], parameters from their start values (their calculated values for the
/// calculated ones); `None` (the default 1) where no positive finite scale exists.
pub fn nominal_of(b: Binding, s: &Scales, mode: PortMode, start: Option<f64>) -> Option<f64> {
    let (w0, om) = (s.deflection, s.omega);
    let current = |k: usize| s.ports.get(k).map_or(0.0, |p| p.0);
    let voltage = |k: usize| s.ports.get(k).map_or(0.0, |p| p.1);
    let v = match b {
        Binding::FlowSpeed => s.speed,
        Binding::ExternalForce | Binding::ShakerAmplitude => s.force,
        // a voltage port takes a current and gives a voltage, a current port the reverse
        Binding::PortInput(k) => match mode {
            PortMode::Voltage => current(k),
            PortMode::Current => voltage(k),
        },
        Binding::PortOutput(k) => match mode {
            PortMode::Voltage => voltage(k),
            PortMode::Current => current(k),
        },
        Binding::PortHostPower(k) | Binding::PortLoadPower(k) => current(k) * voltage(k),
        Binding::PortDcVoltage(k) => voltage(k),
        Binding::TotalPower => (0..s.ports.len()).map(|k| current(k) * voltage(k)).sum(),
        Binding::TipDeflection | Binding::Modal(_) => w0,
        Binding::TipVelocity => om * w0,
        Binding::TipAcceleration => om * om * w0,
        Binding::Lift => s.lift,
        Binding::PortCapacitance(k) => s.electric.get(k).map_or(0.0, |e| e.0),
        Binding::PortCoupling(k) => s.electric.get(k).map_or(0.0, |e| e.1),
        Binding::NaturalFrequency(i) => s.frequencies.get(i).copied().unwrap_or(0.0),
        // 0 = open: the resistance that matches the port, 1/(ω₁ C)
        Binding::PortResistance(k) => match start {
            Some(r) if r > 0.0 => r,
            _ => s.electric.get(k).map_or(0.0, |e| 1.0 / (om * e.0)),
        },
        Binding::InitialTip | Binding::InitialShape(_) => w0,
        _ => start.map_or(0.0, f64::abs),
    };
    (v.is_finite() && v > 0.0).then_some(v)
}

/// Build the FMI 3 view of the table variables `vars` (see [`VariableTable::fmi3_variables`]).
fn fmi3_view(vars: &[Variable]) -> (Vec<Variable3>, Vec<(usize, usize)>) {
    use crate::fmi3::{VarType3, VariableInfo as Info3};
    let mut out: Vec<Variable3> = Vec::new();
    let mut of = Vec::with_capacity(vars.len());
    let mut arrays: Vec<(&'static str, usize)> = Vec::new();
    for (i, v) in vars.iter().enumerate() {
        if let Some(a) = v.array
            && let Some(&(_, j)) = arrays.iter().find(|(n, _)| *n == a.name)
        {
            let var = &mut out[j];
            debug_assert_eq!(
                a.index,
                var.members.len(),
                "{} in element order",
                v.info.name
            );
            debug_assert_eq!(
                (var.info.causality, var.info.variability, var.info.initial),
                (v.info.causality, v.info.variability, v.info.initial),
                "{}: elements of one array share their attributes",
                v.info.name
            );
            of.push((j, var.members.len()));
            var.members.push(i);
            var.info.elements.push(v.info.vr);
            var.info.dimensions = vec![var.members.len()];
            continue;
        }
        let ty = match (v.info.ty, v.enumeration) {
            (VarType::Real, _) => VarType3::Float64,
            (VarType::Integer, Some(_)) => VarType3::Enumeration,
            (VarType::Integer, None) => VarType3::Int32,
            (VarType::Boolean, _) => VarType3::Boolean,
            (VarType::String, _) => VarType3::String,
        };
        let j = out.len();
        let (name, description, dimensions) = match v.array {
            Some(a) => {
                arrays.push((a.name, j));
                (a.name.to_string(), a.description.to_string(), vec![1])
            }
            None => (v.info.name.clone(), v.description.clone(), vec![]),
        };
        of.push((j, 0));
        out.push(Variable3 {
            info: Info3 {
                name,
                vr: (j + 1) as u32,
                ty,
                causality: v.info.causality,
                variability: v.info.variability,
                initial: v.info.initial,
                elements: vec![v.info.vr],
                dimensions,
            },
            members: vec![i],
            description,
        });
    }
    (out, of)
}

fn type_slot(ty: VarType) -> usize {
    match ty {
        VarType::Real => 0,
        VarType::Integer => 1,
        VarType::Boolean => 2,
        VarType::String => 3,
    }
}

/// Integer code of the inertia variant.
pub fn inertia_code(v: InertiaVariant) -> i32 {
    match v {
        InertiaVariant::Off => 0,
        InertiaVariant::Consistent => 1,
        InertiaVariant::Printed => 2,
    }
}

/// Integer code of the beam kinematics (0 cubic, 1 exact).
pub fn kinematics_code(v: BeamKinematics) -> i32 {
    match v {
        BeamKinematics::Cubic => 0,
        BeamKinematics::Exact => 1,
    }
}

/// Integer code of the aerodynamic coupling (0 the beam's default, 1 linear, 2 exact).
pub fn aero_kinematics_code(v: Option<AeroKinematics>) -> i32 {
    match v {
        None => 0,
        Some(AeroKinematics::Linear) => 1,
        Some(AeroKinematics::Exact) => 2,
    }
}

/// Integer code of the lattice geometry (0 flat, 1 deforming).
pub fn lattice_code(v: LatticeMotion) -> i32 {
    match v {
        LatticeMotion::Flat => 0,
        LatticeMotion::Deforming => 1,
    }
}

/// Inverse of [`lattice_code`].
pub fn lattice_from_code(c: i32) -> Option<LatticeMotion> {
    [LatticeMotion::Flat, LatticeMotion::Deforming]
        .into_iter()
        .find(|&v| lattice_code(v) == c)
}

/// Integer code of the deforming lattice's wake (0 prescribed, 1 free).
pub fn wake_code(v: WakeModel) -> i32 {
    match v {
        WakeModel::Prescribed => 0,
        WakeModel::Free => 1,
    }
}

/// Inverse of [`wake_code`].
pub fn wake_from_code(c: i32) -> Option<WakeModel> {
    [WakeModel::Prescribed, WakeModel::Free]
        .into_iter()
        .find(|&v| wake_code(v) == c)
}

/// Inverse of [`inertia_code`].
pub fn inertia_from_code(c: i32) -> Option<InertiaVariant> {
    match c {
        0 => Some(InertiaVariant::Off),
        1 => Some(InertiaVariant::Consistent),
        2 => Some(InertiaVariant::Printed),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The FMI 3 view covers every table variable exactly once, each array holds its elements
    /// in the order of their FMI 2 indices, and the arrays are the per-port and per-mode Reals.
    #[test]
    fn the_fmi3_view_partitions_the_table() {
        let def = ModelDefinition::from_toml_with_overrides(
            crate::spec::DEFAULT_MODEL_TOML,
            &["mesh.elements=20".to_string()],
        )
        .unwrap();
        let model = CoupledModel::new(&def).unwrap();
        for mode in [PortMode::Voltage, PortMode::Current] {
            let t = VariableTable::build(&model, mode);
            let mut seen = vec![0; t.variables().len()];
            for (j, v) in t.fmi3_variables().iter().enumerate() {
                assert_eq!(v.info.vr as usize, j + 1);
                assert_eq!(v.members.len(), v.info.elements.len());
                for (e, &m) in v.members.iter().enumerate() {
                    seen[m] += 1;
                    assert_eq!(t.fmi3_position(m), (j, e));
                    assert_eq!(t.variables()[m].info.vr, v.info.elements[e]);
                    if v.info.is_array() {
                        // element e is the FMI 2 variable with index e + 1
                        assert!(t.variables()[m].info.name.contains(&format!("[{}]", e + 1)));
                    }
                }
            }
            assert!(seen.iter().all(|&n| n == 1), "{seen:?}");
            let p = t.ports;
            for (name, n) in [
                ("port.v", p),
                ("port.i", p),
                ("port.P", p),
                ("port.P_load", p),
                ("port.R", p),
                ("port.C", p),
                ("port.Theta", p),
                ("q", t.modes),
                ("f", t.modes),
                ("structure.initial_shape.modal", t.modes),
            ] {
                let v = t
                    .fmi3_variables()
                    .iter()
                    .find(|v| v.info.name == name)
                    .unwrap_or_else(|| panic!("{name}"));
                assert_eq!(v.info.dimensions, vec![n], "{name}");
            }
            assert_eq!(
                t.fmi3_variables().len(),
                t.variables().len() - 7 * (p - 1) - 3 * (t.modes - 1),
                "7 port arrays and 3 mode arrays replace their elements"
            );
        }
    }

    /// The scalar layout: every FMI 3 variable is a scalar with its FMI 2 name (no array at
    /// all), and the table itself (FMI 2 names, value references,
    /// bindings) does not depend on the layout.
    #[test]
    fn the_scalar_port_layout_keeps_the_per_port_scalars() {
        let def = ModelDefinition::from_toml_with_overrides(
            crate::spec::DEFAULT_MODEL_TOML,
            &["mesh.elements=20".to_string()],
        )
        .unwrap();
        let model = CoupledModel::new(&def).unwrap();
        for mode in [PortMode::Voltage, PortMode::Current] {
            let a = VariableTable::build(&model, mode);
            let s = VariableTable::build_with_layout(&model, mode, PortLayout::Scalars);
            assert_eq!(s.port_layout, PortLayout::Scalars);
            let info = |t: &VariableTable| {
                t.variables()
                    .iter()
                    .map(|v| (v.info.clone(), v.binding))
                    .collect::<Vec<_>>()
            };
            assert_eq!(info(&a), info(&s), "the layout changes the FMI 3 view only");
            assert!(s.modes > 1 && s.ports > 1, "arrays to flatten");
            for v in s.fmi3_variables() {
                let first = &s.variables()[v.members[0]];
                assert!(!v.info.is_array(), "{}", v.info.name);
                assert_eq!(v.members.len(), 1, "{}", v.info.name);
                assert_eq!(v.info.name, first.info.name);
            }
            for name in [
                "q[2]",
                "f[2]",
                "structure.initial_shape.modal[2]",
                "port[2].R",
            ] {
                assert!(
                    s.fmi3_variables().iter().any(|v| v.info.name == name),
                    "{name}"
                );
            }
            assert_eq!(
                s.fmi3_variables().len(),
                s.variables().len(),
                "one FMI 3 scalar per table variable"
            );
        }
    }
}
