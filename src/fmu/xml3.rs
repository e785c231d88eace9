//! The FMI 3.0 `modelDescription.xml` and `terminalsAndIcons/terminalsAndIcons.xml`, generated
//! from the FMI 3 view of the same [`VariableTable`] ([`VariableTable::fmi3_variables`]). The
//! `instantiationToken` is the SHA-256 of the description generated with an empty token,
//! followed by the resources, as the FMI 2 GUID is.
//!
//! # Terminals
//! FMI 3.0 (§2.4.9, `<TerminalMemberVariable variableName>`) lets a terminal member name a
//! whole variable of `<ModelVariables>` only: there is no syntax for one element of an array
//! variable. To keep both the arrays (`port.v`, `port.i`) and one terminal per port, the
//! terminals are nested:
//! - `ports` (`matchingRule="bus"`, `terminalKind="_piezoflag_ElectricalPorts"`) has the two
//!   arrays as its members: `port.v` (`memberName="v"`, `variableKind="signal"`) and `port.i`
//!   (`memberName="i"`, `variableKind="outflow"`: positive current flows out of the FMU into
//!   the host's network, in both port modes). Connecting it connects all ports element by
//!   element, which any importer can do;
//! - inside it, one terminal `port[k]` per port (`matchingRule="bus"`,
//!   `terminalKind="_piezoflag_ElectricalPort"`, the port's name in `description`) with no
//!   member variables of its own (a generic importer sees an empty bus) and one annotation of
//!   type `org.piezoflag.arrayElements` that names its members element-wise:
//!   `<Member memberName="v" variableName="port.v" element="k" variableKind="signal"/>` and
//!   the same for `i` (`element` 1-based, as in `fmi3GetVariableDependencies`).

use super::table::{Start, UNITS, Variable3, VariableTable};
use super::xml::{
    DefaultExperiment, DescriptionInfo, LogCategories, UnitDefinitions, default_experiment,
    hash_id, log_categories, real_text, to_xml, unit_definitions,
};
use crate::fmi2::Causality;
use crate::fmi3::VarType3;
use serde::Serialize;

/// Root element.
#[derive(Debug, Serialize)]
#[serde(rename = "fmiModelDescription")]
pub struct Fmi3ModelDescription {
    #[serde(rename = "@fmiVersion")]
    fmi_version: &'static str,
    #[serde(rename = "@modelName")]
    model_name: String,
    #[serde(rename = "@instantiationToken")]
    token: String,
    #[serde(rename = "@description")]
    description: String,
    #[serde(rename = "@author")]
    author: &'static str,
    #[serde(rename = "@version")]
    version: &'static str,
    #[serde(rename = "@generationTool")]
    generation_tool: String,
    #[serde(rename = "@variableNamingConvention")]
    naming: &'static str,
    #[serde(rename = "CoSimulation")]
    co_simulation: CoSimulation,
    #[serde(rename = "UnitDefinitions")]
    units: UnitDefinitions,
    #[serde(rename = "TypeDefinitions")]
    types: TypeDefinitions,
    #[serde(rename = "LogCategories")]
    log_categories: LogCategories,
    #[serde(rename = "DefaultExperiment")]
    default_experiment: DefaultExperiment,
    #[serde(rename = "ModelVariables")]
    model_variables: ModelVariables,
    #[serde(rename = "ModelStructure")]
    model_structure: ModelStructure,
}

#[derive(Debug, Serialize)]
struct CoSimulation {
    #[serde(rename = "@modelIdentifier")]
    model_identifier: String,
    #[serde(rename = "@needsExecutionTool")]
    needs_execution_tool: bool,
    #[serde(rename = "@canBeInstantiatedOnlyOncePerProcess")]
    once_per_process: bool,
    #[serde(rename = "@canGetAndSetFMUState")]
    get_set_state: bool,
    #[serde(rename = "@canSerializeFMUState")]
    serialize_state: bool,
    #[serde(rename = "@providesDirectionalDerivatives")]
    directional: bool,
    #[serde(rename = "@providesAdjointDerivatives")]
    adjoint: bool,
    #[serde(rename = "@providesPerElementDependencies")]
    per_element_dependencies: bool,
    #[serde(rename = "@canHandleVariableCommunicationStepSize")]
    variable_step: bool,
    #[serde(rename = "@maxOutputDerivativeOrder")]
    max_output_derivative_order: u32,
    #[serde(rename = "@providesIntermediateUpdate")]
    intermediate_update: bool,
    #[serde(rename = "@mightReturnEarlyFromDoStep")]
    early_return: bool,
    #[serde(rename = "@canReturnEarlyAfterIntermediateUpdate")]
    early_return_after_update: bool,
    #[serde(rename = "@hasEventMode")]
    event_mode: bool,
    #[serde(rename = "@providesEvaluateDiscreteStates")]
    evaluate_discrete_states: bool,
}

#[derive(Debug, Serialize)]
struct TypeDefinitions {
    #[serde(rename = "$value")]
    types: Vec<TypeDefinition>,
}

#[derive(Debug, Serialize)]
enum TypeDefinition {
    Float64Type {
        #[serde(rename = "@name")]
        name: &'static str,
        #[serde(rename = "@quantity")]
        quantity: &'static str,
        #[serde(rename = "@unit")]
        unit: &'static str,
    },
    EnumerationType {
        #[serde(rename = "@name")]
        name: &'static str,
        #[serde(rename = "Item")]
        items: Vec<Item>,
    },
}

#[derive(Debug, Serialize)]
struct Item {
    #[serde(rename = "@name")]
    name: &'static str,
    #[serde(rename = "@value")]
    value: i64,
    #[serde(rename = "@description")]
    description: &'static str,
}

/// The `<Float64Type>` of each unit: type name and quantity (the unit "1" has none).
pub const FLOAT64_TYPES: &[(&str, &str, &str)] = &[
    ("m", "Length", "Length"),
    ("m/s", "Velocity", "Velocity"),
    ("m/s2", "Acceleration", "Acceleration"),
    ("N", "Force", "Force"),
    ("V", "Voltage", "ElectricPotential"),
    ("A", "Current", "ElectricCurrent"),
    ("W", "Power", "Power"),
    ("F", "Capacitance", "Capacitance"),
    ("Ohm", "Resistance", "Resistance"),
    ("C", "Coupling", "ElectricCharge"),
    ("Hz", "Frequency", "Frequency"),
    ("kg/m3", "Density", "Density"),
    ("s", "Time", "Time"),
    ("rad", "Angle", "Angle"),
];

fn declared_type(unit: Option<&str>) -> Option<&'static str> {
    let unit = unit?;
    FLOAT64_TYPES
        .iter()
        .find(|(u, _, _)| *u == unit)
        .map(|(_, n, _)| *n)
}

#[derive(Debug, Serialize)]
struct ModelVariables {
    #[serde(rename = "$value")]
    vars: Vec<Var>,
}

#[derive(Debug, Serialize)]
struct Dimension {
    #[serde(rename = "@start")]
    start: usize,
}

#[derive(Debug, Serialize)]
struct Common {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@valueReference")]
    vr: u32,
    #[serde(rename = "@description")]
    description: String,
    #[serde(rename = "@causality")]
    causality: &'static str,
    #[serde(rename = "@variability")]
    variability: &'static str,
    #[serde(rename = "@initial", skip_serializing_if = "Option::is_none")]
    initial: Option<&'static str>,
}

#[derive(Debug, Serialize)]
enum Var {
    Float64 {
        #[serde(flatten)]
        common: Common,
        #[serde(rename = "@declaredType", skip_serializing_if = "Option::is_none")]
        declared_type: Option<&'static str>,
        #[serde(rename = "@unit", skip_serializing_if = "Option::is_none")]
        unit: Option<&'static str>,
        #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
        min: Option<String>,
        #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
        max: Option<String>,
        #[serde(rename = "@nominal", skip_serializing_if = "Option::is_none")]
        nominal: Option<String>,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<String>,
        #[serde(rename = "Dimension", skip_serializing_if = "Vec::is_empty")]
        dimensions: Vec<Dimension>,
    },
    Int32 {
        #[serde(flatten)]
        common: Common,
        #[serde(rename = "@min", skip_serializing_if = "Option::is_none")]
        min: Option<i64>,
        #[serde(rename = "@max", skip_serializing_if = "Option::is_none")]
        max: Option<i64>,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<String>,
        #[serde(rename = "Dimension", skip_serializing_if = "Vec::is_empty")]
        dimensions: Vec<Dimension>,
    },
    Boolean {
        #[serde(flatten)]
        common: Common,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<String>,
        #[serde(rename = "Dimension", skip_serializing_if = "Vec::is_empty")]
        dimensions: Vec<Dimension>,
    },
    Enumeration {
        #[serde(flatten)]
        common: Common,
        #[serde(rename = "@declaredType")]
        declared_type: &'static str,
        #[serde(rename = "@start", skip_serializing_if = "Option::is_none")]
        start: Option<String>,
        #[serde(rename = "Dimension", skip_serializing_if = "Vec::is_empty")]
        dimensions: Vec<Dimension>,
    },
}

#[derive(Debug, Serialize)]
struct ModelStructure {
    #[serde(rename = "Output")]
    outputs: Vec<Unknown>,
    #[serde(rename = "InitialUnknown")]
    initial_unknowns: Vec<Unknown>,
}

#[derive(Debug, Serialize)]
struct Unknown {
    #[serde(rename = "@valueReference")]
    vr: u32,
    #[serde(rename = "@dependencies", skip_serializing_if = "Option::is_none")]
    dependencies: Option<String>,
}

/// Space-separated start values of the elements (`None` if an element has none).
fn starts(table: &VariableTable, v: &Variable3) -> Option<String> {
    let vars = table.variables();
    let mut out = Vec::with_capacity(v.members.len());
    for &m in &v.members {
        out.push(match vars[m].start.as_ref()? {
            Start::Real(x) => real_text(*x),
            Start::Integer(x) => x.to_string(),
            Start::Boolean(x) => x.to_string(),
        });
    }
    Some(out.join(" "))
}

/// The elements' common bound: the loosest (`lower` the least, else the greatest) of the
/// elements' bounds, `None` if an element has none.
fn bound(
    table: &VariableTable,
    v: &Variable3,
    of: impl Fn(&super::table::Variable) -> Option<f64>,
    lower: bool,
) -> Option<f64> {
    let vars = table.variables();
    let mut acc: Option<f64> = None;
    for &m in &v.members {
        let x = of(&vars[m])?;
        acc = Some(match acc {
            None => x,
            Some(a) if lower => a.min(x),
            Some(a) => a.max(x),
        });
    }
    acc
}

/// Build the FMI 3 description (with the given token).
pub fn description(
    table: &VariableTable,
    info: &DescriptionInfo,
    token: &str,
) -> Fmi3ModelDescription {
    let vars = table.variables();
    let mut enums: Vec<&'static super::table::EnumerationType> = Vec::new();
    let time = table.fmi3_time();
    let independent = Var::Float64 {
        common: Common {
            name: time.name.clone(),
            vr: time.vr,
            description: "Simulation time (the independent variable), s".into(),
            causality: time.causality.as_str(),
            variability: time.variability.as_str(),
            initial: None,
        },
        declared_type: declared_type(Some("s")),
        unit: Some("s"),
        min: None,
        max: None,
        nominal: None,
        start: None,
        dimensions: vec![],
    };
    let model_vars = std::iter::once(independent)
        .chain(table.fmi3_variables().iter().map(|v| {
            let first = &vars[v.members[0]];
            let common = Common {
                name: v.info.name.clone(),
                vr: v.info.vr,
                description: v.description.clone(),
                causality: v.info.causality.as_str(),
                variability: v.info.variability.as_str(),
                initial: v.info.initial.map(|i| i.as_str()),
            };
            let dimensions: Vec<Dimension> = v
                .info
                .dimensions
                .iter()
                .map(|&start| Dimension { start })
                .collect();
            match v.info.ty {
                VarType3::Float64 => Var::Float64 {
                    common,
                    declared_type: declared_type(first.unit),
                    unit: first.unit,
                    min: bound(table, v, |x| x.min, true).map(real_text),
                    max: bound(table, v, |x| x.max, false).map(real_text),
                    // the largest scale of the elements: one nominal serves the whole array
                    nominal: bound(table, v, |x| x.nominal, false).map(real_text),
                    start: starts(table, v),
                    dimensions,
                },
                VarType3::Int32 => Var::Int32 {
                    common,
                    min: bound(table, v, |x| x.min, true).map(|x| x as i64),
                    max: bound(table, v, |x| x.max, false).map(|x| x as i64),
                    start: starts(table, v),
                    dimensions,
                },
                VarType3::Enumeration => {
                    let e = first.enumeration.expect("an enumeration has its type");
                    if !enums.contains(&e) {
                        enums.push(e);
                    }
                    Var::Enumeration {
                        common,
                        declared_type: e.name,
                        start: starts(table, v),
                        dimensions,
                    }
                }
                VarType3::Boolean | VarType3::String => Var::Boolean {
                    common,
                    start: starts(table, v),
                    dimensions,
                },
            }
        }))
        .collect();
    let used_units: Vec<&str> = vars.iter().filter_map(|v| v.unit).chain(["s"]).collect();
    let mut types: Vec<TypeDefinition> = FLOAT64_TYPES
        .iter()
        .filter(|(u, _, _)| used_units.contains(u))
        .map(|&(unit, name, quantity)| TypeDefinition::Float64Type {
            name,
            quantity,
            unit,
        })
        .collect();
    types.extend(enums.iter().map(|e| {
        TypeDefinition::EnumerationType {
            name: e.name,
            items: e
                .items
                .iter()
                .map(|&(name, value, description)| Item {
                    name,
                    value,
                    description,
                })
                .collect(),
        }
    }));
    let mut outputs = Vec::new();
    let mut initial = Vec::new();
    for v in table.fmi3_variables() {
        match v.info.causality {
            Causality::Output => {
                let mut deps: Vec<u32> = table
                    .output_dependencies3(v.info.vr)
                    .unwrap_or_default()
                    .iter()
                    .map(|d| d.1)
                    .collect();
                deps.sort_unstable();
                deps.dedup();
                outputs.push(Unknown {
                    vr: v.info.vr,
                    dependencies: Some(
                        deps.iter()
                            .map(|d| d.to_string())
                            .collect::<Vec<_>>()
                            .join(" "),
                    ),
                });
                initial.push(Unknown {
                    vr: v.info.vr,
                    dependencies: None,
                });
            }
            Causality::CalculatedParameter => initial.push(Unknown {
                vr: v.info.vr,
                dependencies: None,
            }),
            _ => {}
        }
    }
    debug_assert!(
        UNITS
            .iter()
            .all(|(u, _)| *u == "1" || declared_type(Some(u)).is_some())
    );
    Fmi3ModelDescription {
        fmi_version: "3.0",
        model_name: info.model_name.clone(),
        token: token.to_string(),
        description: info.description.clone(),
        author: "piezoflag",
        version: env!("CARGO_PKG_VERSION"),
        generation_tool: format!("piezoflag {}", env!("CARGO_PKG_VERSION")),
        naming: "structured",
        co_simulation: CoSimulation {
            model_identifier: info.model_identifier.clone(),
            needs_execution_tool: false,
            once_per_process: false,
            get_set_state: true,
            serialize_state: true,
            directional: false,
            adjoint: false,
            per_element_dependencies: true,
            variable_step: true,
            max_output_derivative_order: super::bridge::MAX_OUTPUT_DERIVATIVE_ORDER as u32,
            intermediate_update: false,
            early_return: false,
            early_return_after_update: false,
            event_mode: false,
            evaluate_discrete_states: false,
        },
        units: unit_definitions(),
        types: TypeDefinitions { types },
        log_categories: log_categories(),
        default_experiment: default_experiment(info),
        model_variables: ModelVariables { vars: model_vars },
        model_structure: ModelStructure {
            outputs,
            initial_unknowns: initial,
        },
    }
}

/// The instantiation token (see the module docs).
pub fn token(table: &VariableTable, info: &DescriptionInfo, resources: &[&str]) -> String {
    hash_id(&to_xml(&description(table, info, "")), resources)
}

/// The complete FMI 3 `modelDescription.xml` text and its instantiation token.
pub fn model_description(
    table: &VariableTable,
    info: &DescriptionInfo,
    resources: &[&str],
) -> (String, String) {
    let t = token(table, info, resources);
    (to_xml(&description(table, info, &t)), t)
}

#[derive(Debug, Serialize)]
#[serde(rename = "fmiTerminalsAndIcons")]
struct TerminalsAndIcons {
    #[serde(rename = "@fmiVersion")]
    fmi_version: &'static str,
    #[serde(rename = "Terminals")]
    terminals: Terminals,
}

#[derive(Debug, Serialize)]
struct Terminals {
    #[serde(rename = "Terminal")]
    terminals: Vec<Terminal>,
}

#[derive(Debug, Serialize)]
struct Terminal {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@matchingRule")]
    matching_rule: &'static str,
    #[serde(rename = "@terminalKind")]
    terminal_kind: &'static str,
    #[serde(rename = "@description")]
    description: String,
    #[serde(rename = "TerminalMemberVariable")]
    members: Vec<Member>,
    #[serde(rename = "Terminal")]
    terminals: Vec<Terminal>,
    #[serde(rename = "Annotations", skip_serializing_if = "Option::is_none")]
    annotations: Option<Annotations>,
}

#[derive(Debug, Serialize)]
struct Member {
    #[serde(rename = "@variableName")]
    variable_name: &'static str,
    #[serde(rename = "@memberName")]
    member_name: &'static str,
    #[serde(rename = "@variableKind")]
    variable_kind: &'static str,
}

#[derive(Debug, Serialize)]
struct Annotations {
    #[serde(rename = "Annotation")]
    annotation: Annotation,
}

#[derive(Debug, Serialize)]
struct Annotation {
    #[serde(rename = "@type")]
    ty: &'static str,
    #[serde(rename = "Member")]
    members: Vec<ElementMember>,
}

#[derive(Debug, Serialize)]
struct ElementMember {
    #[serde(rename = "@memberName")]
    member_name: &'static str,
    #[serde(rename = "@variableName")]
    variable_name: &'static str,
    #[serde(rename = "@element")]
    element: usize,
    #[serde(rename = "@variableKind")]
    variable_kind: &'static str,
}

/// `terminalsAndIcons/terminalsAndIcons.xml` (see the module docs): `port_names[k]` is the
/// name of port k + 1.
pub fn terminals_and_icons(port_names: &[String]) -> String {
    let members = || {
        vec![
            Member {
                variable_name: "port.v",
                member_name: "v",
                variable_kind: "signal",
            },
            Member {
                variable_name: "port.i",
                member_name: "i",
                variable_kind: "outflow",
            },
        ]
    };
    let ports = port_names
        .iter()
        .enumerate()
        .map(|(k, name)| Terminal {
            name: format!("port[{}]", k + 1),
            matching_rule: "bus",
            terminal_kind: "_piezoflag_ElectricalPort",
            description: format!(
                "Port {} ({name}): element {} of port.v (voltage, V) and port.i (current out of the FMU, A)",
                k + 1,
                k + 1
            ),
            members: vec![],
            terminals: vec![],
            annotations: Some(Annotations {
                annotation: Annotation {
                    ty: "org.piezoflag.arrayElements",
                    members: members()
                        .into_iter()
                        .map(|m| ElementMember {
                            member_name: m.member_name,
                            variable_name: m.variable_name,
                            element: k + 1,
                            variable_kind: m.variable_kind,
                        })
                        .collect(),
                },
            }),
        })
        .collect();
    to_xml(&TerminalsAndIcons {
        fmi_version: "3.0",
        terminals: Terminals {
            terminals: vec![Terminal {
                name: "ports".into(),
                matching_rule: "bus",
                terminal_kind: "_piezoflag_ElectricalPorts",
                description: format!(
                    "All {} electrical ports: element k of each member array is port k (one nested terminal per port)",
                    port_names.len()
                ),
                members: members(),
                terminals: ports,
                annotations: None,
            }],
        },
    })
}

/// A top-level terminal of the scalar port layout: a pin pair.
#[derive(Debug, Serialize)]
struct PinTerminal {
    #[serde(rename = "@name")]
    name: String,
    #[serde(rename = "@matchingRule")]
    matching_rule: &'static str,
    #[serde(rename = "@terminalKind")]
    terminal_kind: &'static str,
    #[serde(rename = "@description")]
    description: String,
    #[serde(rename = "TerminalMemberVariable")]
    members: Vec<PinMember>,
}

#[derive(Debug, Serialize)]
struct PinMember {
    #[serde(rename = "@variableName")]
    variable_name: String,
    #[serde(rename = "@memberName")]
    member_name: &'static str,
    #[serde(rename = "@variableKind")]
    variable_kind: &'static str,
}

#[derive(Debug, Serialize)]
#[serde(rename = "fmiTerminalsAndIcons")]
struct PinTerminalsAndIcons {
    #[serde(rename = "@fmiVersion")]
    fmi_version: &'static str,
    #[serde(rename = "Terminals")]
    terminals: PinTerminals,
}

#[derive(Debug, Serialize)]
struct PinTerminals {
    #[serde(rename = "Terminal")]
    terminals: Vec<PinTerminal>,
}

/// The FMI 3 names of the voltage and the current variable of port `k` (0-based) in the FMI 3
/// view of `table`: the port output and input, which of them is the voltage depending on the
/// port mode.
pub fn port_pin_names(table: &VariableTable, k: usize) -> (String, String) {
    use super::table::Binding;
    use crate::system::PortMode;
    let (v, i) = match table.mode {
        PortMode::Voltage => (Binding::PortOutput(k), Binding::PortInput(k)),
        PortMode::Current => (Binding::PortInput(k), Binding::PortOutput(k)),
    };
    let name = |b| {
        let position = table
            .index_of(b)
            .expect("every port has its voltage and current")
            - 1;
        let v = &table.fmi3_variables()[table.fmi3_position(position).0];
        debug_assert!(!v.info.is_array(), "{}: a scalar pin", v.info.name);
        v.info.name.clone()
    };
    (name(v), name(i))
}

/// `terminalsAndIcons/terminalsAndIcons.xml` of the scalar port layout
/// ([`super::table::PortLayout::Scalars`]): one top-level terminal `port[k]` per port
/// (`matchingRule="bus"`, `terminalKind="_piezoflag_ElectricalPort"`, as the nested terminals
/// of the array layout), whose two `<TerminalMemberVariable>`s are the port's own scalars
/// ([`port_pin_names`]): `port[k].v` (`memberName="v"`, `variableKind="signal"`) and
/// `port[k].i` (`memberName="i"`, `variableKind="outflow"`: positive current flows out of the
/// FMU into the host's network, in both port modes). `port_names[k]` is the name of port k + 1.
pub fn terminals_and_icons_scalars(table: &VariableTable, port_names: &[String]) -> String {
    let terminals = port_names
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let (v, i) = port_pin_names(table, k);
            PinTerminal {
                name: format!("port[{}]", k + 1),
                matching_rule: "bus",
                terminal_kind: "_piezoflag_ElectricalPort",
                description: format!(
                    "Port {} ({name}): voltage {v} (V) and current {i} out of the FMU (A)",
                    k + 1
                ),
                members: vec![
                    PinMember {
                        variable_name: v,
                        member_name: "v",
                        variable_kind: "signal",
                    },
                    PinMember {
                        variable_name: i,
                        member_name: "i",
                        variable_kind: "outflow",
                    },
                ],
            }
        })
        .collect();
    to_xml(&PinTerminalsAndIcons {
        fmi_version: "3.0",
        terminals: PinTerminals { terminals },
    })
}
