//! A seeded fuzzer of the FMI 3.0 C ABI: random sequences of calls to all 75 exported `fmi3*`
//! functions of the `.so` of an exported FMI 3 package, loaded with libloading as a host loads
//! it. The FMI 2.0 ABI has its own fuzzer (`tests/fmi_fuzz.rs`) with the same machinery.
//!
//! # What is generated
//! Calls in and out of order on up to three instances (of this FMU, or of another model served
//! by the same library): `fmi3InstantiateCoSimulation` with the right, another FMU's, a wrong,
//! an empty or a NULL instantiation token, resource paths with and without the trailing slash,
//! of another FMU, missing, empty, NULL, relative or given as a `file:` URI, NULL/empty/long
//! instance names, `eventModeUsed`/`earlyReturnAllowed` either way, required intermediate
//! variables, with and without a `logMessage` callback; `fmi3InstantiateModelExchange` and
//! `fmi3InstantiateScheduledExecution`. Get/set of every type (`Float32` … `Binary`, `Clock`)
//! with arrays: `nValues` equal to the element total, too few, too many or 0; unknown value
//! references, references of another type, vr 0 (the independent time); NaN, ±∞, huge, tiny
//! and subnormal Float64s, Int32s outside `min`/`max`, enumeration codes (Int64) that are no
//! item, only valid `fmi3Boolean`s (a C `bool` other than 0/1 cannot be passed without
//! undefined behaviour); NULL arrays. `fmi3EnterInitializationMode` with bad tolerance, start
//! and stop times; `fmi3DoStep` with zero, negative, non-finite steps, times that are not the
//! FMU's, steps past the stop time and NULL out-arguments; variable dependencies with the right
//! and wrong counts; output derivatives of good and bad orders and references; FMU states got,
//! set (also into another instance or model), freed, serialized with wrong sizes and
//! deserialized from bit-flipped, poked, NaN-injected, truncated, extended or random bytes,
//! and from forged ones (a byte changed and the checksum recomputed, so that the model's own
//! validation of the payload is reached: the host then tracks that instance's state as unknown
//! until a call pins it down);
//! `fmi3Reset`, `fmi3Terminate` and `fmi3FreeInstance` at any point; the functions refused by
//! design (event mode, configuration mode, clocks, Model Exchange, Scheduled Execution,
//! directional and adjoint derivatives) at any point. Runs of the normal sequence (instantiate,
//! set parameters, initialize, step, read) are mixed in so that deep states are reached.
//!
//! # What is checked after every call
//! The status is a valid `fmi3Status`; an `fmi3Error`/`fmi3Discard` was logged through the
//! host's `logMessage` with a reason that starts with the function's name (unless the instance
//! has no callback), never a panic message, with a non-NULL category; no debug message from
//! an instance whose logging was never switched on; a call the state table forbids returns
//! `fmi3Error` with "illegal call sequence" and changes nothing (the instance stays in its
//! state: a later allowed call is never refused as an illegal sequence); never `fmi3OK` for an
//! unknown reference, a wrong `nValues`, a NULL array, a variable that may not be set in the
//! state (the standard's rule from causality, variability and initial in
//! modelDescription.xml), a non-finite Float64, a value outside `min`/`max`, an enumeration
//! code that is no item, a bad step or time, a step past the stop time, a wrong dependency
//! count, a bad derivative order, a state of another model, a serialization buffer of the
//! wrong size, or deserialized bytes that are not exactly what `fmi3SerializeFMUState` wrote;
//! instantiation gives an instance exactly when its arguments are valid; a get of valid
//! references in Step Mode or Terminated succeeds, unless it reports that the state has
//! left the model's range (extreme inputs within min/max can drive a step there, and the FMU
//! refuses to return the non-finite output); values read with `fmi3OK` are finite (Float64),
//! 0/1 (Boolean), items (enumerations), and vr 0 is the FMU's time; `fmi3DoStep` writes its
//! four out-arguments (flags fmi3False, `lastSuccessfulTime` t + h after `fmi3OK`, within
//! [t, t + h] after `fmi3Discard`); dependencies name known variables and elements.
//!
//! # How it runs
//! Each episode (one seed, a fixed list of calls) runs in a child process: this test binary
//! re-executed with [`ENV_CHILD`] naming a job file. The parent kills a child that runs longer
//! than the timeout (a hang), and reports a crash (a signal), a hang or a broken invariant with
//! the seed and a reproducer shrunk by delta debugging, printed call by call, with the command
//! that replays it.
//!
//! `cargo test --release --test fmi3_fuzz` runs about 10⁵ calls over three FMI 3 packages (the
//! default flag with voltage ports, with current ports, and the partly covered flag, all with
//! 40 elements instead of 100, since instantiation builds the model and is the expensive call);
//! `scripts/fuzz-fmu.sh --fmi 3 --calls N` runs N calls in all. Environment: [`ENV_CALLS`]
//! (calls in all), [`ENV_SEED`] (base seed), [`ENV_TIMEOUT`] (seconds per episode), shared with
//! the FMI 2 fuzzer.

mod fmi_common;
use fmi_common::fuzz::{CATEGORIES, F, Filter, FuzzJob, Outcome, Rng, run_child, shrink};
use fmi_common::{DISCARD, ERROR, Log, OK, scratch};
use piezoflag::fmi3::variables::Access;
use piezoflag::fmi3::{Call, Phase};
use piezoflag::fmu::{ExportOptions, FmiVersion, export};
use piezoflag::spec::ModelDefinition;
use piezoflag::system::PortMode;
use serde::{Deserialize, Serialize};
use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// Job file of a child (JSON [`Job`]).
pub const ENV_CHILD: &str = "PIEZOFLAG_FUZZ3_CHILD";
/// Calls in all, shared by the three FMUs (default 102 000).
pub const ENV_CALLS: &str = "PIEZOFLAG_FUZZ_CALLS";
/// Base seed (default fixed, so that the test command is reproducible).
pub const ENV_SEED: &str = "PIEZOFLAG_FUZZ_SEED";
/// Seconds an episode may run before it counts as a hang (default 60).
pub const ENV_TIMEOUT: &str = "PIEZOFLAG_FUZZ_TIMEOUT";

const DEFAULT_CALLS: usize = 102_000;
const DEFAULT_SEED: u64 = 0x5eed_f1a3;
const OPS_PER_EPISODE: usize = 1500;
const FATAL: c_int = 4;

// ---------------------------------------------------------------------------------------------
// The calls.

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Text {
    Null,
    Empty,
    /// Only white space.
    Blank,
    Plain,
    Long,
    Unicode,
}
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Token {
    Own,
    Foreign,
    Wrong,
    Null,
    Empty,
}
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Res {
    /// `…/resources/` (the standard's form, with the trailing slash).
    Own,
    OwnNoSlash,
    Foreign,
    Missing,
    Empty,
    Null,
    Relative,
    /// A `file:` URI (the FMI 2 form) instead of a path.
    Uri,
}
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Time {
    /// The FMU's time as the host tracks it.
    Now,
    /// A few ulps off it (round-off of the host's clock).
    NowRounded,
    /// 1 ms ahead of it.
    Ahead,
    Given(F),
}
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Mutation {
    None,
    Flip {
        pos: u32,
        bit: u8,
    },
    Poke {
        pos: u32,
        xor: u8,
    },
    Nan {
        pos: u32,
    },
    Truncate {
        keep: u32,
    },
    Extend {
        by: u32,
    },
    Random {
        seed: u64,
    },
    Zeros,
    Empty,
    Null,
    /// A byte before the checksum changed and the CRC-32 recomputed: bytes a host could forge
    /// that pass the envelope's checks and reach the model's own validation.
    Forged {
        pos: u32,
        xor: u8,
    },
}

/// Arrays passed to the get/set functions: as built, or NULL pointers with the counts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Arr {
    Ok,
    NullVr,
    NullValue,
    /// nValueReferences = nValues = 0 with NULL pointers.
    Zero,
}

/// `nValues` relative to the element total of the value references (resolved when the call is
/// made, for the model of the instance).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Count {
    Exact,
    Plus(u8),
    Minus(u8),
    Zero,
}

/// The `fmi3Get/Set{T}` types, in the order of fmi3Functions.h.
const ACCESS: [Access; 14] = [
    Access::Float32,
    Access::Float64,
    Access::Int8,
    Access::UInt8,
    Access::Int16,
    Access::UInt16,
    Access::Int32,
    Access::UInt32,
    Access::Int64,
    Access::UInt64,
    Access::Boolean,
    Access::String,
    Access::Binary,
    Access::Clock,
];
const T_F64: u8 = 1;
const T_I32: u8 = 6;
const T_I64: u8 = 8;
const T_BOOL: u8 = 10;
const T_STR: u8 = 11;
const T_BIN: u8 = 12;
const T_CLOCK: u8 = 13;

/// Bytes of one C value of type `ACCESS[t]`.
fn elem_size(t: u8) -> usize {
    [4, 8, 1, 1, 2, 2, 4, 4, 8, 8, 1, 8, 8, 1][t as usize]
}

/// The values of a set call: a pool, repeated to `nValues`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Vals {
    F64(Vec<F>),
    I32(Vec<i32>),
    I64(Vec<i64>),
    Bool(Vec<bool>),
    Str(Vec<Option<String>>),
    /// Raw C values of a type no variable has (any bits are a valid value of these types).
    Raw(Vec<u64>),
}

/// The functions refused by design whatever the state (event mode, configuration mode,
/// clocks, Model Exchange, Scheduled Execution), in the order of [`refused_call`].
const REFUSED: usize = 25;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Op {
    GetVersion,
    Instantiate {
        slot: u8,
        name: Text,
        token: Token,
        res: Res,
        logger: bool,
        visible: bool,
        logging: bool,
        event_mode: bool,
        early_return: bool,
        /// nRequiredIntermediateVariables (with NULL references when `null_required`).
        required: u8,
        null_required: bool,
    },
    /// fmi3InstantiateModelExchange (`se` false) or fmi3InstantiateScheduledExecution.
    InstantiateOther {
        se: bool,
        token: Token,
        logger: bool,
    },
    Free {
        slot: u8,
    },
    SetDebugLogging {
        slot: u8,
        on: bool,
        cats: Vec<Option<String>>,
        null_array: bool,
    },
    Enter {
        slot: u8,
        tol_defined: bool,
        tol: F,
        start: F,
        stop_defined: bool,
        stop: F,
    },
    Exit {
        slot: u8,
    },
    Terminate {
        slot: u8,
    },
    Reset {
        slot: u8,
    },
    Get {
        slot: u8,
        ty: u8,
        vrs: Vec<u32>,
        count: Count,
        arr: Arr,
    },
    Set {
        slot: u8,
        ty: u8,
        vrs: Vec<u32>,
        count: Count,
        vals: Vals,
        arr: Arr,
    },
    NumberOfDependencies {
        slot: u8,
        vr: u32,
        null_out: bool,
    },
    /// fmi3GetNumberOfVariableDependencies, then fmi3GetVariableDependencies with that count +
    /// `delta`.
    Dependencies {
        slot: u8,
        vr: u32,
        delta: i8,
        null_out: bool,
    },
    GetState {
        slot: u8,
        state: u8,
        null: bool,
    },
    SetState {
        slot: u8,
        state: u8,
    },
    FreeState {
        slot: u8,
        state: u8,
        null: bool,
    },
    StateSize {
        slot: u8,
        state: u8,
        null_out: bool,
    },
    /// fmi3SerializedFMUStateSize, then fmi3SerializeFMUState with that size + `delta`.
    Serialize {
        slot: u8,
        state: u8,
        buf: u8,
        delta: i32,
    },
    Deserialize {
        slot: u8,
        buf: u8,
        mutation: Mutation,
        state: u8,
        null_state: bool,
    },
    /// fmi3GetDirectionalDerivative (`adjoint` false) or fmi3GetAdjointDerivative.
    Derivative {
        slot: u8,
        adjoint: bool,
        n: u8,
    },
    OutputDerivatives {
        slot: u8,
        vrs: Vec<u32>,
        orders: Vec<i32>,
        count: Count,
        arr: Arr,
        null_orders: bool,
    },
    DoStep {
        slot: u8,
        t: Time,
        h: F,
        no_prior: bool,
        /// Bits 0..=3: pass NULL for eventHandlingNeeded, terminateSimulation, earlyReturn,
        /// lastSuccessfulTime.
        null_outs: u8,
    },
    Refused {
        slot: u8,
        which: u8,
    },
}

// ---------------------------------------------------------------------------------------------
// The FMUs and their variables.

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FmuRef {
    pub dir: PathBuf,
    pub lib: PathBuf,
    pub token: String,
    pub xml: String,
}

impl FmuRef {
    fn resources(&self) -> String {
        format!("{}/", self.dir.join("resources").display())
    }
}

fn export3(def: &ModelDefinition, mode: PortMode, dir: &Path) -> FmuRef {
    std::fs::create_dir_all(dir).unwrap();
    let fmu = dir.join("model.fmu");
    let opts = ExportOptions {
        fmi: FmiVersion::Fmi3,
        ..Default::default()
    };
    let rep = export(def, &fmu, mode, &opts).expect("export");
    let unpacked = dir.join("unpacked");
    zip::ZipArchive::new(std::fs::File::open(&fmu).unwrap())
        .unwrap()
        .extract(&unpacked)
        .unwrap();
    FmuRef {
        xml: std::fs::read_to_string(unpacked.join("modelDescription.xml")).unwrap(),
        lib: unpacked.join(format!("binaries/x86_64-linux/{}.so", rep.model_identifier)),
        dir: unpacked,
        token: rep.guid,
    }
}

/// One variable of the description.
#[derive(Debug, Clone)]
struct Var {
    vr: u32,
    /// Index into [`ACCESS`] of the functions that read and write it.
    ty: u8,
    /// Element count (product of the `<Dimension start>`s; 1 for a scalar).
    n: usize,
    causality: String,
    variability: String,
    initial: Option<String>,
    min: Option<f64>,
    max: Option<f64>,
    /// Item values of an enumeration.
    codes: Vec<i64>,
}

impl Var {
    /// The standard's rule for fmi3Set{T} in Co-Simulation: before initialization the variables
    /// with initial exact or approx and the inputs; in Initialization Mode those with initial
    /// exact and the inputs; in Step Mode the inputs and the tunable parameters; never a
    /// constant, and nothing in the other states.
    fn settable_in(&self, p: Phase) -> bool {
        if self.variability == "constant" {
            return false;
        }
        let input = self.causality == "input";
        let init = self.initial.as_deref();
        match p {
            Phase::Instantiated => input || matches!(init, Some("exact" | "approx")),
            Phase::InitializationMode => input || init == Some("exact"),
            Phase::StepMode => {
                input || (self.causality == "parameter" && self.variability == "tunable")
            }
            _ => false,
        }
    }
}

fn attr(s: &str, a: &str) -> Option<String> {
    let k = format!(" {a}=\"");
    let i = s.find(&k)? + k.len();
    Some(s[i..i + s[i..].find('"')?].to_string())
}

struct Vars {
    all: Vec<Var>,
    /// Value references per type.
    of: Vec<Vec<u32>>,
    /// Settable somewhere (inputs and parameters) per type.
    settable: Vec<Vec<u32>>,
    /// Settable in Step Mode (inputs and tunable parameters) per type.
    tunable: Vec<Vec<u32>>,
    /// Continuous Float64 outputs.
    outputs: Vec<u32>,
    max_order: i32,
}

impl Vars {
    fn new(xml: &str) -> Vars {
        // enumeration types: name → item values
        let mut enums: Vec<(String, Vec<i64>)> = Vec::new();
        for chunk in xml.split("<EnumerationType ").skip(1) {
            let end = chunk.find("</EnumerationType>").unwrap_or(chunk.len());
            let name = attr(&format!(" {chunk}"), "name").unwrap();
            let codes = chunk[..end]
                .split("<Item ")
                .skip(1)
                .map(|it| attr(&format!(" {it}"), "value").unwrap().parse().unwrap())
                .collect();
            enums.push((name, codes));
        }
        let mv =
            &xml[xml.find("<ModelVariables>").unwrap()..xml.find("</ModelVariables>").unwrap()];
        let mut all: Vec<Var> = Vec::new();
        for tag in mv.split('<').skip(1) {
            let name = tag.split([' ', '>', '/']).next().unwrap();
            let ty = match name {
                "Float64" => T_F64,
                "Int32" => T_I32,
                "Enumeration" => T_I64,
                "Boolean" => T_BOOL,
                "String" => T_STR,
                "Dimension" => {
                    let d: usize = attr(tag, "start").unwrap().parse().unwrap();
                    let last = all.last_mut().unwrap();
                    last.n *= d;
                    continue;
                }
                "Float32" | "Int8" | "UInt8" | "Int16" | "UInt16" | "UInt32" | "Int64"
                | "UInt64" | "Binary" | "Clock" => {
                    panic!("a {name} variable: extend the fuzzer to serve it")
                }
                _ => continue,
            };
            let f = |a: &str| attr(tag, a).and_then(|s| s.parse::<f64>().ok());
            let codes = attr(tag, "declaredType")
                .and_then(|d| enums.iter().find(|(n, _)| *n == d))
                .map(|(_, c)| c.clone())
                .unwrap_or_default();
            all.push(Var {
                vr: attr(tag, "valueReference").unwrap().parse().unwrap(),
                ty,
                n: 1,
                causality: attr(tag, "causality").unwrap_or_else(|| "local".into()),
                variability: attr(tag, "variability").unwrap_or_else(|| "continuous".into()),
                initial: attr(tag, "initial"),
                min: f("min"),
                max: f("max"),
                codes,
            });
        }
        let mut of = vec![Vec::new(); ACCESS.len()];
        let mut settable = vec![Vec::new(); ACCESS.len()];
        let mut outputs = Vec::new();
        let mut tunable = vec![Vec::new(); ACCESS.len()];
        for v in &all {
            if v.settable_in(Phase::StepMode) {
                tunable[v.ty as usize].push(v.vr);
            }
            of[v.ty as usize].push(v.vr);
            if v.causality == "input" || v.causality == "parameter" {
                settable[v.ty as usize].push(v.vr);
            }
            if v.ty == T_F64 && v.causality == "output" && v.variability == "continuous" {
                outputs.push(v.vr);
            }
        }
        let max_order = attr(xml, "maxOutputDerivativeOrder").map_or(0, |s| s.parse().unwrap());
        Vars {
            all,
            of,
            settable,
            tunable,
            outputs,
            max_order,
        }
    }
    fn var(&self, vr: u32) -> Option<&Var> {
        self.all.iter().find(|v| v.vr == vr)
    }
    /// The variable `vr` if the functions of type `ty` serve it.
    fn typed(&self, ty: u8, vr: u32) -> Option<&Var> {
        self.var(vr).filter(|v| v.ty == ty)
    }
    /// The element total of the references the type serves (unknown ones count 1, as a host
    /// that assumes scalars would pass).
    fn total(&self, ty: u8, vrs: &[u32]) -> usize {
        vrs.iter()
            .map(|&vr| self.typed(ty, vr).map_or(1, |v| v.n))
            .sum()
    }
}

// ---------------------------------------------------------------------------------------------
// The generator: a pure function of the seed and the description.

const SLOTS: u8 = 3;
const STATES: u8 = 4;
const BUFS: u8 = 3;

fn gen_vrs(r: &mut Rng, vars: &Vars, ty: u8, settable: bool) -> Vec<u32> {
    let wide = r.chance(0.2);
    let n = 1 + r.below(if wide { 5 } else { 2 });
    let step_settable = settable && r.chance(0.7) && !vars.tunable[ty as usize].is_empty();
    let pool = if step_settable {
        &vars.tunable[ty as usize]
    } else if settable {
        &vars.settable[ty as usize]
    } else {
        &vars.of[ty as usize]
    };
    let nvars = vars.all.len() as u32;
    (0..n)
        .map(|_| {
            if pool.is_empty() || r.chance(0.05) {
                let any = r.next() as u32;
                // vr 0 is the time; an existing reference of another type; unknown ones
                let other = vars.all[r.below(vars.all.len())].vr;
                r.pick(&[0, other, other, u32::MAX, nvars, nvars + 7, any])
            } else {
                r.pick(pool)
            }
        })
        .collect()
}

fn gen_count(r: &mut Rng) -> Count {
    match r.below(40) {
        0 => Count::Plus(1 + r.below(3) as u8),
        1 => Count::Minus(1 + r.below(3) as u8),
        2 => Count::Zero,
        _ => Count::Exact,
    }
}

fn gen_arr(r: &mut Rng) -> Arr {
    match r.below(60) {
        0 => Arr::NullVr,
        1 => Arr::NullValue,
        2 => Arr::Zero,
        _ => Arr::Ok,
    }
}

fn gen_f64(r: &mut Rng) -> F {
    F(match r.below(10) {
        0..=3 => r.pick(&[0.0, 1.0, 1e-3, 0.02, 0.5, 15.0, 8.6, 7.5e5, 1e5, 0.06]),
        4 => r.pick(&[-1.0, -0.0, -1e-3, -1e300]),
        5 => r.pick(&[f64::NAN, -f64::NAN, f64::INFINITY, f64::NEG_INFINITY]),
        6 => r.pick(&[
            1e300,
            f64::MAX,
            1e-300,
            5e-324,
            f64::MIN_POSITIVE,
            1e-7,
            5e-8,
        ]),
        7 => r.unit() * 20.0 - 10.0,
        _ => r.log_uniform(1e-6, 1e6),
    })
}

/// A Float64 for `vr` that the model is likely to accept (inside min/max), or (`clean` false:
/// half of the time) any one.
fn gen_f64_for(r: &mut Rng, vars: &Vars, vr: u32, clean: bool) -> F {
    match vars.var(vr) {
        Some(v) if clean || r.chance(0.5) => {
            let lo = v.min.unwrap_or(-1.0).max(-1e3);
            let hi = v
                .max
                .unwrap_or(lo.abs().max(1.0) * 10.0)
                .min(lo.abs().max(1.0) * 1e3);
            // small flows and forces mostly, so that the steps stay cheap
            let hi = if vr == 1 { hi.min(20.0) } else { hi };
            F(lo + r.unit() * (hi - lo))
        }
        _ => gen_f64(r),
    }
}

fn gen_vals(r: &mut Rng, vars: &Vars, ty: u8, vrs: &[u32]) -> Vals {
    let n = vars.total(ty, vrs) + 2;
    // all values of a call plausible most of the time (one bad element of an array variable
    // fails the whole call)
    let clean = r.chance(0.8);
    match ty {
        T_F64 => {
            // the variable of each element, as the values are laid out
            let mut owner: Vec<u32> = vrs
                .iter()
                .flat_map(|&vr| std::iter::repeat_n(vr, vars.typed(ty, vr).map_or(1, |v| v.n)))
                .collect();
            owner.extend_from_slice(&vrs[..1]);
            owner.extend_from_slice(&vrs[..1]);
            Vals::F64(
                owner
                    .iter()
                    .map(|&vr| gen_f64_for(r, vars, vr, clean))
                    .collect(),
            )
        }
        T_I32 => Vals::I32(
            (0..n)
                .map(|_| {
                    if clean {
                        1 + r.below(5) as i32
                    } else {
                        r.pick(&[1, 5, 0, 6, -1, i32::MAX, i32::MIN])
                    }
                })
                .collect(),
        ),
        T_I64 => Vals::I64(
            (0..n)
                .map(|_| {
                    if clean {
                        return r.below(2) as i64;
                    }
                    r.pick(&[
                        0,
                        1,
                        2,
                        0,
                        1,
                        3,
                        -1,
                        i64::from(i32::MAX) + 1,
                        i64::MAX,
                        i64::MIN,
                    ])
                })
                .collect(),
        ),
        T_BOOL => Vals::Bool((0..n).map(|_| r.chance(0.5)).collect()),
        T_STR => Vals::Str(
            (0..n)
                .map(|_| r.pick(&[Some("x".to_string()), Some(String::new()), None]))
                .collect(),
        ),
        _ => Vals::Raw((0..n).map(|_| r.next()).collect()),
    }
}

fn gen_step(r: &mut Rng) -> F {
    if r.chance(0.8) {
        return F(r.log_uniform(1e-4, 2e-3));
    }
    F(match r.below(40) {
        0..=27 => r.log_uniform(1e-4, 2e-3),
        28..=30 => r.log_uniform(1e-12, 1e-5),
        31 => r.log_uniform(2e-3, 3e-2),
        32 => r.pick(&[0.0, -0.0]),
        33 => -1e-3,
        34 => f64::NAN,
        35 => r.pick(&[f64::INFINITY, f64::NEG_INFINITY]),
        36 => r.pick(&[1e300, 1e6, 1e5]),
        37 => 5e-324,
        _ => 1e-3,
    })
}

fn gen_mutation(r: &mut Rng) -> Mutation {
    let pos = r.next() as u32;
    match r.below(18) {
        14..=17 => Mutation::Forged {
            pos,
            xor: if r.chance(0.5) {
                1 << r.below(8)
            } else {
                1 + r.below(255) as u8
            },
        },
        0..=3 => Mutation::None,
        4 | 5 => Mutation::Flip {
            pos,
            bit: r.below(8) as u8,
        },
        6 => Mutation::Poke {
            pos,
            xor: 1 + r.below(255) as u8,
        },
        7 => Mutation::Nan { pos },
        8 => Mutation::Truncate { keep: pos },
        9 => Mutation::Extend {
            by: 1 + r.below(64) as u32,
        },
        10 => Mutation::Random { seed: r.next() },
        11 => Mutation::Zeros,
        12 => Mutation::Empty,
        _ => Mutation::Null,
    }
}

fn slot(r: &mut Rng) -> u8 {
    // Mostly the first instance, so that its sequence gets deep.
    if r.chance(0.7) {
        0
    } else {
        r.below(SLOTS as usize) as u8
    }
}

fn any_vr(r: &mut Rng, vars: &Vars) -> u32 {
    if r.chance(0.1) {
        r.pick(&[u32::MAX, vars.all.len() as u32 + 3])
    } else {
        vars.all[r.below(vars.all.len())].vr
    }
}

/// The normal sequence of a host, on one slot.
fn happy(r: &mut Rng, vars: &Vars, out: &mut Vec<Op>, live: &mut [bool]) {
    let s = slot(r);
    let foreign = r.chance(0.1);
    // a host that reuses its instance (instantiation reads and builds the model: the
    // expensive call, some 25 ms)
    if live[s as usize] && r.chance(0.8) {
        out.push(Op::Reset { slot: s });
    } else {
        live[s as usize] = true;
        out.push(Op::Instantiate {
            slot: s,
            name: Text::Plain,
            token: if foreign { Token::Foreign } else { Token::Own },
            res: if foreign { Res::Foreign } else { Res::Own },
            logger: true,
            visible: false,
            logging: r.chance(0.3),
            event_mode: false,
            early_return: r.chance(0.3),
            required: 0,
            null_required: false,
        });
    }
    let set = |r: &mut Rng, out: &mut Vec<Op>| {
        let ty = r.pick(&[T_F64, T_F64, T_F64, T_I32, T_I64, T_BOOL]);
        let vrs = gen_vrs(r, vars, ty, true);
        let vals = gen_vals(r, vars, ty, &vrs);
        out.push(Op::Set {
            slot: s,
            ty,
            vrs,
            count: Count::Exact,
            vals,
            arr: Arr::Ok,
        });
    };
    if r.chance(0.5) {
        set(r, out);
    }
    let stop = r.chance(0.3);
    out.push(Op::Enter {
        slot: s,
        tol_defined: r.chance(0.3),
        tol: F(1e-6),
        start: F(if r.chance(0.8) { 0.0 } else { r.unit() * 10.0 }),
        stop_defined: stop,
        stop: F(if stop { r.log_uniform(1e-3, 0.1) } else { 0.0 }),
    });
    if r.chance(0.3) {
        set(r, out);
    }
    out.push(Op::Exit { slot: s });
    for _ in 0..r.below(12) {
        if r.chance(0.2) {
            set(r, out);
        }
        if r.chance(0.3) {
            let ty = r.pick(&[T_F64, T_F64, T_I32, T_I64, T_BOOL]);
            out.push(Op::Get {
                slot: s,
                ty,
                vrs: gen_vrs(r, vars, ty, false),
                count: Count::Exact,
                arr: Arr::Ok,
            });
        }
        if r.chance(0.1) && !vars.outputs.is_empty() {
            let vrs = vec![r.pick(&vars.outputs)];
            out.push(Op::OutputDerivatives {
                slot: s,
                orders: vec![1],
                vrs,
                count: Count::Exact,
                arr: Arr::Ok,
                null_orders: false,
            });
        }
        out.push(Op::DoStep {
            slot: s,
            t: Time::Now,
            h: F(r.log_uniform(1e-4, 2e-3)),
            no_prior: true,
            null_outs: 0,
        });
    }
    if r.chance(0.2) {
        out.push(Op::Terminate { slot: s });
        let ty = r.pick(&[T_F64, T_F64, T_I32, T_I64, T_BOOL]);
        out.push(Op::Get {
            slot: s,
            ty,
            vrs: gen_vrs(r, vars, ty, false),
            count: Count::Exact,
            arr: Arr::Ok,
        });
    }
}

/// The calls of one episode.
fn generate(seed: u64, n: usize, vars: &Vars) -> Vec<Op> {
    let mut r = Rng(seed);
    let mut out = Vec::with_capacity(n + 64);
    // which slots the generator believes hold an instance (a guess: a valid instantiation may
    // still fail), so that normal sequences reuse instances as hosts do
    let mut live = [false; SLOTS as usize];
    while out.len() < n {
        let s = slot(&mut r);
        let st = r.below(STATES as usize) as u8;
        let buf = r.below(BUFS as usize) as u8;
        let op = match r.below(112) {
            100..=105 => Op::Reset { slot: s },
            0..=4 | 96..=99 | 106..=111 => {
                happy(&mut r, vars, &mut out, &mut live);
                continue;
            }
            5 => {
                let mut op = Op::Instantiate {
                    slot: s,
                    name: r.pick(&[
                        Text::Plain,
                        Text::Plain,
                        Text::Null,
                        Text::Empty,
                        Text::Blank,
                        Text::Long,
                        Text::Unicode,
                    ]),
                    token: r.pick(&[
                        Token::Own,
                        Token::Own,
                        Token::Foreign,
                        Token::Wrong,
                        Token::Null,
                        Token::Empty,
                    ]),
                    res: r.pick(&[
                        Res::Own,
                        Res::Own,
                        Res::OwnNoSlash,
                        Res::Foreign,
                        Res::Missing,
                        Res::Empty,
                        Res::Null,
                        Res::Relative,
                        Res::Uri,
                    ]),
                    logger: r.chance(0.8),
                    visible: r.chance(0.2),
                    logging: r.chance(0.3),
                    event_mode: r.chance(0.15),
                    early_return: r.chance(0.3),
                    required: if r.chance(0.1) {
                        1 + r.below(3) as u8
                    } else {
                        0
                    },
                    null_required: r.chance(0.3),
                };
                // a valid instantiation half of the time, so that the slots stay live
                if r.chance(0.5)
                    && let Op::Instantiate {
                        name,
                        token,
                        res,
                        event_mode,
                        required,
                        ..
                    } = &mut op
                {
                    (*name, *token, *res, *event_mode, *required) =
                        (Text::Plain, Token::Own, Res::Own, false, 0);
                    live[s as usize] = true;
                } else {
                    live[s as usize] = false;
                }
                op
            }
            6 => Op::InstantiateOther {
                se: r.chance(0.5),
                token: r.pick(&[Token::Own, Token::Wrong, Token::Null]),
                logger: r.chance(0.8),
            },
            7 => {
                live[s as usize] = false;
                Op::Free { slot: s }
            }
            8 => {
                let cats = (0..r.below(4))
                    .map(|_| {
                        if r.chance(0.1) {
                            None
                        } else {
                            Some(
                                r.pick(&[
                                    "logEvents",
                                    "logCalls",
                                    "logStatusError",
                                    "logStatusDiscard",
                                    "bogus",
                                    "",
                                ])
                                .to_string(),
                            )
                        }
                    })
                    .collect();
                Op::SetDebugLogging {
                    slot: s,
                    on: r.chance(0.6),
                    cats,
                    null_array: r.chance(0.05),
                }
            }
            9..=11 => Op::Enter {
                slot: s,
                tol_defined: r.chance(0.5),
                tol: r.pick(&[F(1e-6), F(1e-6), F(0.0), F(-1.0), F(f64::NAN)]),
                start: r.pick(&[
                    F(0.0),
                    F(0.0),
                    F(0.0),
                    F(1.5),
                    F(-2.0),
                    F(f64::NAN),
                    F(f64::INFINITY),
                    F(1e300),
                ]),
                stop_defined: r.chance(0.5),
                stop: r.pick(&[
                    F(0.01),
                    F(0.05),
                    F(10.0),
                    F(0.0),
                    F(-1.0),
                    F(f64::INFINITY),
                    F(f64::NAN),
                ]),
            },
            12..=14 => Op::Exit { slot: s },
            15 => Op::Terminate { slot: s },
            16 | 17 => Op::Reset { slot: s },
            18..=33 => {
                // the served types mostly, every type sometimes
                let ty = if r.chance(0.8) {
                    r.pick(&[T_F64, T_F64, T_F64, T_I32, T_I64, T_BOOL, T_STR])
                } else {
                    r.below(ACCESS.len()) as u8
                };
                Op::Get {
                    slot: s,
                    ty,
                    vrs: gen_vrs(&mut r, vars, ty, false),
                    count: gen_count(&mut r),
                    arr: gen_arr(&mut r),
                }
            }
            34..=45 => {
                let ty = if r.chance(0.9) {
                    r.pick(&[
                        T_F64, T_F64, T_F64, T_F64, T_F64, T_F64, T_I32, T_I64, T_BOOL, T_STR,
                    ])
                } else {
                    r.below(ACCESS.len()) as u8
                };
                let vrs = gen_vrs(&mut r, vars, ty, true);
                let vals = gen_vals(&mut r, vars, ty, &vrs);
                Op::Set {
                    slot: s,
                    ty,
                    vrs,
                    count: gen_count(&mut r),
                    vals,
                    arr: gen_arr(&mut r),
                }
            }
            46 => Op::NumberOfDependencies {
                slot: s,
                vr: any_vr(&mut r, vars),
                null_out: r.chance(0.05),
            },
            47 => Op::Dependencies {
                slot: s,
                vr: if r.chance(0.6) && !vars.outputs.is_empty() {
                    r.pick(&vars.outputs)
                } else {
                    any_vr(&mut r, vars)
                },
                delta: r.pick(&[0, 0, 0, 1, -1]),
                null_out: r.chance(0.05),
            },
            48..=51 => Op::GetState {
                slot: s,
                state: st,
                null: r.chance(0.03),
            },
            52..=54 => Op::SetState { slot: s, state: st },
            55 => Op::FreeState {
                slot: s,
                state: st,
                null: r.chance(0.05),
            },
            56 => Op::StateSize {
                slot: s,
                state: st,
                null_out: r.chance(0.1),
            },
            57..=59 => Op::Serialize {
                slot: s,
                state: st,
                buf,
                delta: r.pick(&[0, 0, 0, 0, -1, 1, i32::MIN]),
            },
            60..=63 => Op::Deserialize {
                slot: s,
                buf,
                mutation: gen_mutation(&mut r),
                state: st,
                null_state: r.chance(0.03),
            },
            64 => Op::Derivative {
                slot: s,
                adjoint: r.chance(0.5),
                n: r.below(3) as u8,
            },
            65 | 66 => {
                let k = 1 + r.below(3);
                let vrs: Vec<u32> = (0..k)
                    .map(|_| {
                        if r.chance(0.8) && !vars.outputs.is_empty() {
                            r.pick(&vars.outputs)
                        } else {
                            any_vr(&mut r, vars)
                        }
                    })
                    .collect();
                let orders = vrs
                    .iter()
                    .map(|_| r.pick(&[1, 1, 1, 1, 2, 0, -1, i32::MAX, i32::MIN]))
                    .collect();
                Op::OutputDerivatives {
                    slot: s,
                    vrs,
                    orders,
                    count: gen_count(&mut r),
                    arr: gen_arr(&mut r),
                    null_orders: r.chance(0.03),
                }
            }
            67..=70 => Op::Refused {
                slot: s,
                which: r.below(REFUSED) as u8,
            },
            71 => Op::GetVersion,
            _ => Op::DoStep {
                slot: s,
                t: match r.below(80) {
                    0 | 1 => Time::NowRounded,
                    2 => Time::Ahead,
                    3 => Time::Given(r.pick(&[
                        F(0.0),
                        F(-1.0),
                        F(f64::NAN),
                        F(f64::INFINITY),
                        F(1e9),
                        F(0.5),
                    ])),
                    _ => Time::Now,
                },
                h: gen_step(&mut r),
                no_prior: r.chance(0.7),
                null_outs: if r.chance(0.03) { 1 << r.below(4) } else { 0 },
            },
        };
        out.push(op);
    }
    out.truncate(n);
    out
}

// ---------------------------------------------------------------------------------------------
// The C functions.

type I = *mut c_void;
type LogCb = unsafe extern "C" fn(*mut c_void, c_int, *const c_char, *const c_char);
type GetFn = unsafe extern "C" fn(I, *const u32, usize, *mut c_void, usize) -> c_int;
type SetFn = unsafe extern "C" fn(I, *const u32, usize, *const c_void, usize) -> c_int;
type CsFn = unsafe extern "C" fn(
    *const c_char,
    *const c_char,
    *const c_char,
    bool,
    bool,
    bool,
    bool,
    *const u32,
    usize,
    *mut c_void,
    Option<LogCb>,
    *const c_void,
) -> I;
type MeFn = unsafe extern "C" fn(
    *const c_char,
    *const c_char,
    *const c_char,
    bool,
    bool,
    *mut c_void,
    Option<LogCb>,
) -> I;
type SeFn = unsafe extern "C" fn(
    *const c_char,
    *const c_char,
    *const c_char,
    bool,
    bool,
    *mut c_void,
    Option<LogCb>,
    *const c_void,
    *const c_void,
    *const c_void,
) -> I;
type DerivFn = unsafe extern "C" fn(
    I,
    *const u32,
    usize,
    *const u32,
    usize,
    *const f64,
    usize,
    *mut f64,
    usize,
) -> c_int;
type InstFn = unsafe extern "C" fn(I) -> c_int;
type VrPtrFn = unsafe extern "C" fn(I, *const u32, usize, *mut c_void) -> c_int;
type VrPtr2Fn = unsafe extern "C" fn(I, *const u32, usize, *mut c_void, *mut c_void) -> c_int;
type VrPtr3Fn =
    unsafe extern "C" fn(I, *const u32, usize, *mut c_void, *mut c_void, *mut c_void) -> c_int;
type BufFn = unsafe extern "C" fn(I, *mut f64, usize) -> c_int;
type NFn = unsafe extern "C" fn(I, *mut usize) -> c_int;

macro_rules! sym {
    ($lib:expr, $name:expr) => {{
        let name: String = $name.into();
        *unsafe { $lib.get(format!("{name}\0").as_bytes()) }.expect(&name)
    }};
}

/// Every function of fmi3Functions.h, by the C signature (the value arrays of the get/set
/// functions as untyped pointers: all data pointers have one representation on this ABI).
#[allow(clippy::type_complexity)]
struct Api {
    _lib: libloading::Library,
    version: unsafe extern "C" fn() -> *const c_char,
    set_debug_logging: unsafe extern "C" fn(I, bool, usize, *const *const c_char) -> c_int,
    instantiate: CsFn,
    instantiate_me: MeFn,
    instantiate_se: SeFn,
    free: unsafe extern "C" fn(I),
    enter: unsafe extern "C" fn(I, bool, f64, f64, bool, f64) -> c_int,
    exit: InstFn,
    terminate: InstFn,
    reset: InstFn,
    /// fmi3Get{T} for ACCESS[0..12] (Float32 … String).
    get: Vec<GetFn>,
    set: Vec<SetFn>,
    get_binary:
        unsafe extern "C" fn(I, *const u32, usize, *mut usize, *mut *const u8, usize) -> c_int,
    set_binary:
        unsafe extern "C" fn(I, *const u32, usize, *const usize, *const *const u8, usize) -> c_int,
    get_clock: unsafe extern "C" fn(I, *const u32, usize, *mut bool) -> c_int,
    set_clock: unsafe extern "C" fn(I, *const u32, usize, *const bool) -> c_int,
    n_deps: unsafe extern "C" fn(I, u32, *mut usize) -> c_int,
    deps:
        unsafe extern "C" fn(I, u32, *mut usize, *mut u32, *mut usize, *mut c_int, usize) -> c_int,
    get_state: unsafe extern "C" fn(I, *mut *mut c_void) -> c_int,
    set_state: unsafe extern "C" fn(I, *mut c_void) -> c_int,
    free_state: unsafe extern "C" fn(I, *mut *mut c_void) -> c_int,
    state_size: unsafe extern "C" fn(I, *mut c_void, *mut usize) -> c_int,
    serialize: unsafe extern "C" fn(I, *mut c_void, *mut u8, usize) -> c_int,
    deserialize: unsafe extern "C" fn(I, *const u8, usize, *mut *mut c_void) -> c_int,
    directional: DerivFn,
    adjoint: DerivFn,
    output_derivatives:
        unsafe extern "C" fn(I, *const u32, usize, *const i32, *mut f64, usize) -> c_int,
    do_step:
        unsafe extern "C" fn(I, f64, f64, bool, *mut bool, *mut bool, *mut bool, *mut f64) -> c_int,
    // the refused ones, by shape
    plain: Vec<(Call, InstFn)>,
    update_discrete: unsafe extern "C" fn(
        I,
        *mut bool,
        *mut bool,
        *mut bool,
        *mut bool,
        *mut bool,
        *mut f64,
    ) -> c_int,
    vr_ptr: Vec<(Call, VrPtrFn)>,
    vr_ptr2: Vec<(Call, VrPtr2Fn)>,
    vr_ptr3: Vec<(Call, VrPtr3Fn)>,
    completed_step: unsafe extern "C" fn(I, bool, *mut bool, *mut bool) -> c_int,
    set_time: unsafe extern "C" fn(I, f64) -> c_int,
    buf: Vec<(Call, BufFn)>,
    nfn: Vec<(Call, NFn)>,
    activate: unsafe extern "C" fn(I, u32, f64) -> c_int,
}

impl Api {
    fn load(path: &Path) -> Api {
        let lib = unsafe { libloading::Library::new(path) }.expect("dlopen");
        let typed = |k: usize, set: bool| {
            format!(
                "fmi3{}{}",
                if set { "Set" } else { "Get" },
                ACCESS[k].as_str()
            )
        };
        let get = (0..12).map(|k| sym!(lib, typed(k, false))).collect();
        let set = (0..12).map(|k| sym!(lib, typed(k, true))).collect();
        let named = |c: Call| c.name().to_string();
        let plain: Vec<(Call, InstFn)> = [
            Call::EnterEventMode,
            Call::EnterStepMode,
            Call::EnterConfigurationMode,
            Call::ExitConfigurationMode,
            Call::EvaluateDiscreteStates,
            Call::EnterContinuousTimeMode,
        ]
        .into_iter()
        .map(|c| (c, sym!(lib, named(c))))
        .collect();
        let vr_ptr = [
            Call::GetShiftDecimal,
            Call::SetIntervalDecimal,
            Call::SetShiftDecimal,
        ]
        .into_iter()
        .map(|c| (c, sym!(lib, named(c))))
        .collect();
        let vr_ptr2 = [
            Call::GetIntervalDecimal,
            Call::GetShiftFraction,
            Call::SetIntervalFraction,
            Call::SetShiftFraction,
        ]
        .into_iter()
        .map(|c| (c, sym!(lib, named(c))))
        .collect();
        let vr_ptr3 = [Call::GetIntervalFraction]
            .into_iter()
            .map(|c| (c, sym!(lib, named(c))))
            .collect();
        let buf = [
            Call::SetContinuousStates,
            Call::GetContinuousStateDerivatives,
            Call::GetEventIndicators,
            Call::GetContinuousStates,
            Call::GetNominalsOfContinuousStates,
        ]
        .into_iter()
        .map(|c| (c, sym!(lib, named(c))))
        .collect();
        let nfn = [
            Call::GetNumberOfEventIndicators,
            Call::GetNumberOfContinuousStates,
        ]
        .into_iter()
        .map(|c| (c, sym!(lib, named(c))))
        .collect();
        Api {
            version: sym!(lib, "fmi3GetVersion"),
            set_debug_logging: sym!(lib, "fmi3SetDebugLogging"),
            instantiate: sym!(lib, "fmi3InstantiateCoSimulation"),
            instantiate_me: sym!(lib, "fmi3InstantiateModelExchange"),
            instantiate_se: sym!(lib, "fmi3InstantiateScheduledExecution"),
            free: sym!(lib, "fmi3FreeInstance"),
            enter: sym!(lib, "fmi3EnterInitializationMode"),
            exit: sym!(lib, "fmi3ExitInitializationMode"),
            terminate: sym!(lib, "fmi3Terminate"),
            reset: sym!(lib, "fmi3Reset"),
            get,
            set,
            get_binary: sym!(lib, "fmi3GetBinary"),
            set_binary: sym!(lib, "fmi3SetBinary"),
            get_clock: sym!(lib, "fmi3GetClock"),
            set_clock: sym!(lib, "fmi3SetClock"),
            n_deps: sym!(lib, "fmi3GetNumberOfVariableDependencies"),
            deps: sym!(lib, "fmi3GetVariableDependencies"),
            get_state: sym!(lib, "fmi3GetFMUState"),
            set_state: sym!(lib, "fmi3SetFMUState"),
            free_state: sym!(lib, "fmi3FreeFMUState"),
            state_size: sym!(lib, "fmi3SerializedFMUStateSize"),
            serialize: sym!(lib, "fmi3SerializeFMUState"),
            deserialize: sym!(lib, "fmi3DeserializeFMUState"),
            directional: sym!(lib, "fmi3GetDirectionalDerivative"),
            adjoint: sym!(lib, "fmi3GetAdjointDerivative"),
            output_derivatives: sym!(lib, "fmi3GetOutputDerivatives"),
            do_step: sym!(lib, "fmi3DoStep"),
            plain,
            update_discrete: sym!(lib, "fmi3UpdateDiscreteStates"),
            vr_ptr,
            vr_ptr2,
            vr_ptr3,
            completed_step: sym!(lib, "fmi3CompletedIntegratorStep"),
            set_time: sym!(lib, "fmi3SetTime"),
            buf,
            nfn,
            activate: sym!(lib, "fmi3ActivateModelPartition"),
            _lib: lib,
        }
    }
}

/// The refused function number `which` (0..REFUSED).
fn refused_call(which: u8) -> Call {
    use Call::*;
    [
        EnterEventMode,
        EnterStepMode,
        EnterConfigurationMode,
        ExitConfigurationMode,
        EvaluateDiscreteStates,
        EnterContinuousTimeMode,
        UpdateDiscreteStates,
        GetShiftDecimal,
        SetIntervalDecimal,
        SetShiftDecimal,
        GetIntervalDecimal,
        GetShiftFraction,
        SetIntervalFraction,
        SetShiftFraction,
        GetIntervalFraction,
        CompletedIntegratorStep,
        SetTime,
        SetContinuousStates,
        GetContinuousStateDerivatives,
        GetEventIndicators,
        GetContinuousStates,
        GetNominalsOfContinuousStates,
        GetNumberOfEventIndicators,
        GetNumberOfContinuousStates,
        ActivateModelPartition,
    ][which as usize % REFUSED]
}

/// The host's `logMessageCallback`: records (status, category, message) into the [`Log`] the
/// environment points to; a NULL category or message is flagged.
unsafe extern "C" fn record(
    env: *mut c_void,
    status: c_int,
    cat: *const c_char,
    msg: *const c_char,
) {
    let log = unsafe { &*(env as *const Log) };
    let s = |p: *const c_char| {
        if p.is_null() {
            "<NULL>".to_string()
        } else {
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    if cat.is_null() || msg.is_null() || unsafe { *cat } == 0 {
        *log.bad_format.lock().unwrap() = true;
    }
    log.lines.lock().unwrap().push((status, s(cat), s(msg)));
}

// ---------------------------------------------------------------------------------------------
// The executor (child side).

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Job {
    pub seed: u64,
    pub fmu: FmuRef,
    pub foreign: FmuRef,
    pub ops: Vec<Op>,
}

impl FuzzJob for Job {
    type Op = Op;
    fn seed(&self) -> u64 {
        self.seed
    }
    fn ops(&self) -> &[Op] {
        &self.ops
    }
    fn ops_mut(&mut self) -> &mut Vec<Op> {
        &mut self.ops
    }
}

/// Which model an instance, state or buffer belongs to.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Model {
    Own,
    Foreign,
}

struct Slot {
    c: I,
    phase: Phase,
    time: f64,
    stop: Option<f64>,
    logger: bool,
    /// The host's picture of the instance's log filter.
    filter: Filter,
    model: Model,
    /// Whether the host knows the state and time: not after restoring a forged FMU state
    /// (valid bytes with a recomputed checksum) until a call pins them down again.
    tracked: bool,
}

#[derive(Clone, Copy)]
struct Meta {
    phase: Phase,
    time: f64,
    /// The stop time: part of the FMU state.
    stop: Option<f64>,
    model: Model,
    /// Forged (or taken from an instance whose state the host does not know): phase and time
    /// unknown.
    forged: bool,
}

/// What a successful call does to the host's picture of the instance, beyond its state.
#[derive(Clone, Copy)]
enum Effect {
    None,
    Enter {
        start: f64,
        stop: Option<f64>,
    },
    Step {
        last: f64,
    },
    Restore(Meta),
    /// The call whose status the op reports is this one.
    Named(Call),
}

/// The log categories of modelDescription.xml.
/// A broken invariant.
struct Violation(String);

type Res3 = Result<(), Violation>;

struct Exec<'a> {
    api: &'a Api,
    job: &'a Job,
    vars: Vars,
    foreign_vars: Vars,
    log: Box<Log>,
    slots: Vec<Option<Slot>>,
    states: Vec<(*mut c_void, Option<Meta>)>,
    bufs: Vec<Option<(Vec<u8>, Meta)>>,
    calls: u64,
    hist: [u64; 5],
    slowest: (f64, usize),
    effect: Effect,
    /// Ops on an instance per state it was in (as [`phase_index`]).
    phases: [u64; 7],
}

fn text(t: Text) -> Option<CString> {
    match t {
        Text::Null => None,
        Text::Empty => Some(CString::new("").unwrap()),
        Text::Blank => Some(CString::new(" \t ").unwrap()),
        Text::Plain => Some(CString::new("fuzz").unwrap()),
        Text::Long => Some(CString::new("n".repeat(5000)).unwrap()),
        Text::Unicode => Some(CString::new("ünï cødé").unwrap()),
    }
}

fn ptr(c: &Option<CString>) -> *const c_char {
    c.as_ref().map_or(std::ptr::null(), |c| c.as_ptr())
}

fn call_of(op: &Op) -> Option<Call> {
    Some(match op {
        Op::SetDebugLogging { .. } => Call::SetDebugLogging,
        Op::Enter { .. } => Call::EnterInitializationMode,
        Op::Exit { .. } => Call::ExitInitializationMode,
        Op::Terminate { .. } => Call::Terminate,
        Op::Reset { .. } => Call::Reset,
        Op::Get { ty, .. } => Call::Get(ACCESS[*ty as usize]),
        Op::Set { ty, .. } => Call::Set(ACCESS[*ty as usize]),
        Op::NumberOfDependencies { .. } => Call::GetNumberOfVariableDependencies,
        Op::Dependencies { .. } => Call::GetVariableDependencies,
        Op::GetState { .. } => Call::GetFmuState,
        Op::SetState { .. } => Call::SetFmuState,
        Op::FreeState { .. } => Call::FreeFmuState,
        Op::StateSize { .. } => Call::SerializedFmuStateSize,
        Op::Serialize { .. } => Call::SerializeFmuState,
        Op::Deserialize { .. } => Call::DeserializeFmuState,
        Op::Derivative { adjoint, .. } => {
            if *adjoint {
                Call::GetAdjointDerivative
            } else {
                Call::GetDirectionalDerivative
            }
        }
        Op::OutputDerivatives { .. } => Call::GetOutputDerivatives,
        Op::DoStep { .. } => Call::DoStep,
        Op::Refused { which, .. } => refused_call(*which),
        _ => return None,
    })
}

fn slot_of(op: &Op) -> Option<u8> {
    let s = serde_json::to_value(op).ok()?;
    let (_, v) = s.as_object()?.iter().next()?;
    v.get("slot")?.as_u64().map(|x| x as u8)
}

/// 0 for an empty slot, then the states in the order of [`PHASE_NAMES`].
fn phase_index(p: Option<Phase>) -> usize {
    match p {
        None => 0,
        Some(Phase::Instantiated) => 1,
        Some(Phase::InitializationMode) => 2,
        Some(Phase::StepMode) => 3,
        Some(Phase::Terminated) => 4,
        Some(Phase::Error) => 5,
        Some(Phase::Fatal) => 6,
    }
}
const PHASE_NAMES: [&str; 7] = [
    "no instance",
    "Instantiated",
    "Initialization Mode",
    "Step Mode",
    "Terminated",
    "Error",
    "Fatal",
];

fn resolve(count: Count, exact: usize) -> usize {
    match count {
        Count::Exact => exact,
        Count::Plus(k) => exact + k as usize,
        Count::Minus(k) => exact.saturating_sub(k as usize),
        Count::Zero => 0,
    }
}

/// `pool` repeated to `n` elements.
fn cycle<T: Clone>(pool: &[T], n: usize) -> Vec<T> {
    (0..n).map(|k| pool[k % pool.len()].clone()).collect()
}

impl<'a> Exec<'a> {
    fn new(api: &'a Api, job: &'a Job) -> Exec<'a> {
        Exec {
            api,
            job,
            vars: Vars::new(&job.fmu.xml),
            foreign_vars: Vars::new(&job.foreign.xml),
            log: Box::<Log>::default(),
            slots: (0..SLOTS).map(|_| None).collect(),
            states: (0..STATES).map(|_| (std::ptr::null_mut(), None)).collect(),
            bufs: (0..BUFS).map(|_| None).collect(),
            calls: 0,
            hist: [0; 5],
            slowest: (0.0, 0),
            effect: Effect::None,
            phases: [0; 7],
        }
    }

    fn comp(&self, s: u8) -> I {
        self.slots[s as usize]
            .as_ref()
            .map_or(std::ptr::null_mut(), |x| x.c)
    }

    fn env(&self) -> *mut c_void {
        &*self.log as *const Log as *mut c_void
    }

    /// The description of the model of the instance in `s` (the own one for an empty slot).
    fn vars_of(&self, s: u8) -> &Vars {
        match self.slots[s as usize].as_ref().map(|x| x.model) {
            Some(Model::Foreign) => &self.foreign_vars,
            _ => &self.vars,
        }
    }

    /// Count a call's status and check that it is one.
    fn status(&mut self, what: &str, st: c_int) -> Result<c_int, Violation> {
        self.calls += 1;
        if !(0..=4).contains(&st) {
            return Err(Violation(format!(
                "{what} returned {st}, not an fmi3Status (0..=4)"
            )));
        }
        self.hist[st as usize] += 1;
        Ok(st)
    }

    /// Checks on what was logged during a call of `function` that returned `st` on slot `s`.
    fn check_log(&self, function: &str, s: Option<u8>, st: c_int) -> Res3 {
        if *self.log.bad_format.lock().unwrap() {
            return Err(Violation(format!(
                "{function}: logMessage was called with a NULL or empty category or a NULL message"
            )));
        }
        let lines = self.log.lines.lock().unwrap().clone();
        if let Some((_, _, m)) = lines
            .iter()
            .find(|(_, _, m)| m.contains("(panic)") || m.contains("panicked"))
        {
            return Err(Violation(format!("{function}: a panic was caught: {m}")));
        }
        let slot = s.and_then(|s| self.slots[s as usize].as_ref());
        if let Some(sl) = slot {
            if !sl.logger && !lines.is_empty() {
                return Err(Violation(format!(
                    "{function}: log lines from an instance without a logMessage callback: {lines:?}"
                )));
            }
            if let Some(l) = lines
                .iter()
                .find(|(x, c, _)| (*x == OK || *x == DISCARD) && !sl.filter.passes(c))
            {
                return Err(Violation(format!(
                    "{function}: a message of status {} in category {} with that category off (loggingOn / fmi3SetDebugLogging): {l:?}",
                    l.0, l.1
                )));
            }
            let must_log = st >= ERROR || (st == DISCARD && sl.filter.passes("logStatusDiscard"));
            if must_log
                && sl.logger
                && !lines.iter().any(|(x, _, m)| {
                    *x == st && m.starts_with(function) && m.len() > function.len() + 2
                })
            {
                return Err(Violation(format!(
                    "{function} returned {st} without logging a reason that names it: {lines:?}"
                )));
            }
        }
        Ok(())
    }

    fn run(&mut self, i: usize, op: &Op) -> Res3 {
        self.log.clear();
        *self.log.bad_format.lock().unwrap() = false;
        let t0 = Instant::now();
        let r = self.exec(op);
        let dt = t0.elapsed().as_secs_f64();
        // the slowest call apart from instantiation and initialization (which build the model)
        if dt > self.slowest.0
            && !matches!(
                op,
                Op::Instantiate { .. }
                    | Op::InstantiateOther { .. }
                    | Op::Enter { .. }
                    | Op::Exit { .. }
            )
        {
            self.slowest = (dt, i);
        }
        r
    }

    fn exec(&mut self, op: &Op) -> Res3 {
        let (call, s) = (call_of(op), slot_of(op));
        let before = s.and_then(|s| self.slots[s as usize].as_ref().map(|x| x.phase));
        if s.is_some() {
            self.phases[phase_index(before)] += 1;
        }
        self.effect = Effect::None;
        let st = unsafe { self.dispatch(op)? };
        let (Some(mut call), Some(s), Some(st)) = (call, s, st) else {
            return Ok(());
        };
        if let Effect::Named(c) = self.effect {
            call = c;
        }
        let f = call.name();
        let Some(sl) = self.slots[s as usize].as_ref() else {
            // NULL instance: nothing to log through; it must be an error.
            if st != ERROR {
                return Err(Violation(format!("{f} on a NULL instance returned {st}")));
            }
            return Ok(());
        };
        let logger = sl.logger;
        let tracked = sl.tracked;
        self.check_log(f, Some(s), st)?;
        let lines = self.log.text();
        let says_illegal = lines.contains(&format!("{f}: illegal call sequence"));
        if !tracked {
            return self.resync(s, call, st, says_illegal);
        }
        let illegal = before.is_some_and(|p| !call.allowed_in(p));
        if illegal {
            if st != ERROR || (logger && !says_illegal) {
                return Err(Violation(format!(
                    "{f} in state {} is not allowed but returned {st}: {lines}",
                    before.unwrap()
                )));
            }
            // it changes nothing: the state stays as tracked
            return Ok(());
        }
        if says_illegal {
            return Err(Violation(format!(
                "{f} is allowed in state {} (as the host tracks it) but was refused as an illegal call sequence: the instance's state changed behind the host's back: {lines}",
                before.unwrap()
            )));
        }
        let effect = std::mem::replace(&mut self.effect, Effect::None);
        let sl = self.slots[s as usize].as_mut().unwrap();
        match st {
            ERROR => sl.phase = Phase::Error,
            FATAL => sl.phase = Phase::Fatal,
            DISCARD if call == Call::DoStep => {
                // stays in Step Mode at lastSuccessfulTime
                if let Effect::Step { last } = effect {
                    sl.time = last;
                }
            }
            OK => match call {
                Call::EnterInitializationMode => {
                    sl.phase = Phase::InitializationMode;
                    if let Effect::Enter { start, stop } = effect {
                        sl.time = start;
                        sl.stop = stop;
                    }
                }
                Call::ExitInitializationMode => sl.phase = Phase::StepMode,
                Call::Terminate => sl.phase = Phase::Terminated,
                Call::Reset => {
                    sl.phase = Phase::Instantiated;
                    sl.time = 0.0;
                    sl.stop = None;
                }
                Call::DoStep => {
                    if let Effect::Step { last } = effect {
                        sl.time = last;
                    }
                }
                Call::SetFmuState => {
                    if let Effect::Restore(m) = effect {
                        sl.phase = m.phase;
                        sl.time = m.time;
                        sl.stop = m.stop;
                        sl.tracked = !m.forged;
                    }
                }
                _ => {}
            },
            _ => {}
        }
        Ok(())
    }

    /// After a call on an instance whose state the host does not know: learn it back from
    /// calls whose outcome pins it down.
    fn resync(&mut self, s: u8, call: Call, st: c_int, says_illegal: bool) -> Res3 {
        let effect = std::mem::replace(&mut self.effect, Effect::None);
        let sl = self.slots[s as usize].as_mut().unwrap();
        match (st, call) {
            (ERROR, _) if !says_illegal => {
                sl.phase = Phase::Error;
                sl.tracked = true;
            }
            (FATAL, _) => {
                sl.phase = Phase::Fatal;
                sl.tracked = true;
            }
            (OK, Call::Reset) => {
                (sl.phase, sl.time, sl.stop, sl.tracked) = (Phase::Instantiated, 0.0, None, true);
            }
            (OK, Call::EnterInitializationMode) => {
                if let Effect::Enter { start, stop } = effect {
                    (sl.phase, sl.time, sl.stop, sl.tracked) =
                        (Phase::InitializationMode, start, stop, true);
                }
            }
            (OK | DISCARD, Call::DoStep) => {
                if let Effect::Step { last } = effect {
                    (sl.phase, sl.time, sl.tracked) = (Phase::StepMode, last, true);
                }
            }
            (OK, Call::SetFmuState) => {
                if let Effect::Restore(m) = effect {
                    (sl.phase, sl.time, sl.stop, sl.tracked) = (m.phase, m.time, m.stop, !m.forged);
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// Whether the host knows that `call` is allowed on slot `s` now.
    fn allowed(&self, s: u8, call: Call) -> bool {
        self.slots[s as usize]
            .as_ref()
            .is_some_and(|x| x.tracked && call.allowed_in(x.phase))
    }

    /// Run one op; Some(status) of its main call on its slot.
    unsafe fn dispatch(&mut self, op: &Op) -> Result<Option<c_int>, Violation> {
        let a = self.api;
        let job = self.job;
        Ok(Some(match op {
            Op::GetVersion => {
                let p = unsafe { (a.version)() };
                self.calls += 1;
                let v = unsafe { CStr::from_ptr(p) }.to_str().unwrap_or("");
                if v != "3.0" {
                    return Err(Violation(format!("fmi3GetVersion gave \"{v}\"")));
                }
                return Ok(None);
            }
            Op::Instantiate {
                slot,
                name,
                token,
                res,
                logger,
                visible,
                logging,
                event_mode,
                early_return,
                required,
                null_required,
            } => {
                if self.slots[*slot as usize].is_some() {
                    unsafe { (a.free)(self.comp(*slot)) };
                    self.calls += 1;
                    self.slots[*slot as usize] = None;
                    self.log.clear();
                }
                let n = text(*name);
                let t = self.token(*token);
                let own = job.fmu.resources();
                let r = match res {
                    Res::Own => Some(own.clone()),
                    Res::OwnNoSlash => Some(own.trim_end_matches('/').to_string()),
                    Res::Foreign => Some(job.foreign.resources()),
                    Res::Missing => Some("/nonexistent/piezoflag/resources/".into()),
                    Res::Empty => Some(String::new()),
                    Res::Null => None,
                    Res::Relative => Some("resources/".into()),
                    Res::Uri => Some(piezoflag::fmi2::uri::path_to_uri(
                        &job.fmu.dir.join("resources"),
                    )),
                }
                .map(|u| CString::new(u).unwrap());
                let req: Vec<u32> = (1..=*required as u32).collect();
                let rp = if *null_required {
                    std::ptr::null()
                } else {
                    req.as_ptr()
                };
                let rn = req.len();
                let c = unsafe {
                    (a.instantiate)(
                        ptr(&n),
                        ptr(&t),
                        ptr(&r),
                        *visible,
                        *logging,
                        *event_mode,
                        *early_return,
                        rp,
                        rn,
                        self.env(),
                        if *logger { Some(record) } else { None },
                        std::ptr::null(),
                    )
                };
                self.calls += 1;
                let name_ok = matches!(name, Text::Plain | Text::Long | Text::Unicode);
                let own_res = matches!(res, Res::Own | Res::OwnNoSlash);
                let model = match (token, res) {
                    (Token::Own, _) if own_res => Some(Model::Own),
                    (Token::Foreign, Res::Foreign) => Some(Model::Foreign),
                    _ => None,
                };
                let valid = name_ok && !*event_mode && rn == 0 && model.is_some();
                if valid == c.is_null() {
                    if !c.is_null() {
                        unsafe { (a.free)(c) };
                    }
                    return Err(Violation(format!(
                        "fmi3InstantiateCoSimulation with valid = {valid} returned {c:?}: {}",
                        self.log.text()
                    )));
                }
                if c.is_null() {
                    if *logger && !self.log.contains("fmi3InstantiateCoSimulation: ") {
                        return Err(Violation(format!(
                            "fmi3InstantiateCoSimulation returned NULL without a reason: {}",
                            self.log.text()
                        )));
                    }
                    self.check_log("fmi3InstantiateCoSimulation", None, ERROR)?;
                    return Ok(None);
                }
                self.slots[*slot as usize] = Some(Slot {
                    c,
                    phase: Phase::Instantiated,
                    time: 0.0,
                    stop: None,
                    logger: *logger,
                    filter: Filter::new(*logging),
                    model: model.unwrap(),
                    tracked: true,
                });
                self.check_log("fmi3InstantiateCoSimulation", Some(*slot), OK)?;
                return Ok(None);
            }
            Op::InstantiateOther { se, token, logger } => {
                let n = text(Text::Plain);
                let t = self.token(*token);
                let r = Some(CString::new(job.fmu.resources()).unwrap());
                let lg = if *logger { Some(record as LogCb) } else { None };
                let c = unsafe {
                    if *se {
                        (a.instantiate_se)(
                            ptr(&n),
                            ptr(&t),
                            ptr(&r),
                            false,
                            false,
                            self.env(),
                            lg,
                            std::ptr::null(),
                            std::ptr::null(),
                            std::ptr::null(),
                        )
                    } else {
                        (a.instantiate_me)(ptr(&n), ptr(&t), ptr(&r), false, false, self.env(), lg)
                    }
                };
                self.calls += 1;
                let f = if *se {
                    "fmi3InstantiateScheduledExecution"
                } else {
                    "fmi3InstantiateModelExchange"
                };
                if !c.is_null() {
                    return Err(Violation(format!("{f} returned an instance")));
                }
                if *logger && !self.log.contains(&format!("{f}: ")) {
                    return Err(Violation(format!(
                        "{f} returned NULL without a reason: {}",
                        self.log.text()
                    )));
                }
                self.check_log(f, None, ERROR)?;
                return Ok(None);
            }
            Op::Free { slot } => {
                let c = self.comp(*slot);
                unsafe { (a.free)(c) };
                self.calls += 1;
                self.check_log("fmi3FreeInstance", Some(*slot), OK)?;
                self.slots[*slot as usize] = None;
                return Ok(None);
            }
            Op::SetDebugLogging {
                slot,
                on,
                cats,
                null_array,
            } => {
                let cs: Vec<Option<CString>> = cats
                    .iter()
                    .map(|c| c.as_ref().map(|c| CString::new(c.as_str()).unwrap()))
                    .collect();
                let ps: Vec<*const c_char> = cs.iter().map(ptr).collect();
                let (p, n) = if *null_array {
                    (std::ptr::null(), 1)
                } else {
                    (ps.as_ptr(), ps.len())
                };
                let st = unsafe { (a.set_debug_logging)(self.comp(*slot), *on, n, p) };
                let st = self.status("fmi3SetDebugLogging", st)?;
                let bad = *null_array
                    || cats
                        .iter()
                        .any(|c| !c.as_deref().is_some_and(|c| CATEGORIES.contains(&c)));
                if st == OK && bad {
                    return Err(Violation(format!(
                        "fmi3SetDebugLogging accepted the categories {cats:?} (NULL array: {null_array})"
                    )));
                }
                if st == OK
                    && let Some(sl) = self.slots[*slot as usize].as_mut()
                {
                    sl.filter.set(*on, cats);
                }
                st
            }
            Op::Enter {
                slot,
                tol_defined,
                tol,
                start,
                stop_defined,
                stop,
            } => {
                let st = unsafe {
                    (a.enter)(
                        self.comp(*slot),
                        *tol_defined,
                        tol.0,
                        start.0,
                        *stop_defined,
                        stop.0,
                    )
                };
                let st = self.status("fmi3EnterInitializationMode", st)?;
                let good = start.0.is_finite()
                    && (!*stop_defined || (stop.0.is_finite() && stop.0 >= start.0))
                    && (!*tol_defined || (tol.0.is_finite() && tol.0 > 0.0));
                if st == OK && !good {
                    return Err(Violation(format!(
                        "fmi3EnterInitializationMode accepted tolerance {:?} ({tol_defined}), startTime {}, stopTime {:?} ({stop_defined})",
                        tol.0, start.0, stop.0
                    )));
                }
                self.effect = Effect::Enter {
                    start: start.0,
                    stop: stop_defined.then_some(stop.0),
                };
                st
            }
            Op::Exit { slot } | Op::Terminate { slot } | Op::Reset { slot } => {
                let f = match op {
                    Op::Exit { .. } => a.exit,
                    Op::Terminate { .. } => a.terminate,
                    _ => a.reset,
                };
                let st = unsafe { f(self.comp(*slot)) };
                self.status("a state transition", st)?
            }
            Op::Get {
                slot,
                ty,
                vrs,
                count,
                arr,
            } => self.get(*slot, *ty, vrs, *count, *arr)?,
            Op::Set {
                slot,
                ty,
                vrs,
                count,
                vals,
                arr,
            } => self.set(*slot, *ty, vrs, *count, vals, *arr)?,
            Op::NumberOfDependencies { slot, vr, null_out } => {
                let mut n = usize::MAX;
                let out: *mut usize = if *null_out {
                    std::ptr::null_mut()
                } else {
                    &mut n
                };
                let st = unsafe { (a.n_deps)(self.comp(*slot), *vr, out) };
                let st = self.status("fmi3GetNumberOfVariableDependencies", st)?;
                if st == OK && (*null_out || self.vars_of(*slot).var(*vr).is_none()) {
                    return Err(Violation(format!(
                        "fmi3GetNumberOfVariableDependencies of vr {vr} (NULL out: {null_out}) returned fmi3OK"
                    )));
                }
                if st == OK && n == usize::MAX {
                    return Err(Violation(
                        "fmi3GetNumberOfVariableDependencies: fmi3OK without writing nDependencies"
                            .into(),
                    ));
                }
                st
            }
            Op::Dependencies {
                slot,
                vr,
                delta,
                null_out,
            } => {
                let c = self.comp(*slot);
                let mut n = 0usize;
                let st = unsafe { (a.n_deps)(c, *vr, &mut n) };
                let st = self.status("fmi3GetNumberOfVariableDependencies", st)?;
                if st != OK {
                    self.effect = Effect::Named(Call::GetNumberOfVariableDependencies);
                    return Ok(Some(st));
                }
                let k = (n as i64 + *delta as i64).max(0) as usize;
                let mut e = vec![usize::MAX; k + 1];
                let mut iv = vec![u32::MAX; k + 1];
                let mut ie = vec![usize::MAX; k + 1];
                let mut kinds = vec![-1 as c_int; k + 1];
                let ep = if *null_out {
                    std::ptr::null_mut()
                } else {
                    e.as_mut_ptr()
                };
                let st = unsafe {
                    (a.deps)(
                        c,
                        *vr,
                        ep,
                        iv.as_mut_ptr(),
                        ie.as_mut_ptr(),
                        kinds.as_mut_ptr(),
                        k,
                    )
                };
                let st = self.status("fmi3GetVariableDependencies", st)?;
                if st == OK {
                    if k != n || (*null_out && k > 0) {
                        return Err(Violation(format!(
                            "fmi3GetVariableDependencies of vr {vr} accepted nDependencies = {k}, fmi3GetNumberOfVariableDependencies said {n} (NULL array: {null_out})"
                        )));
                    }
                    let vars = self.vars_of(*slot);
                    let dep = vars.var(*vr).unwrap();
                    for j in 0..k {
                        let ind = vars.var(iv[j]);
                        // element 0: a scalar, or every element of an array
                        let ok_e = e[j] == 0 || (dep.n > 1 && e[j] <= dep.n);
                        let ok_i = ind.is_some_and(|v| ie[j] == 0 || (v.n > 1 && ie[j] <= v.n));
                        if !ok_e || !ok_i || !(0..=5).contains(&kinds[j]) {
                            return Err(Violation(format!(
                                "fmi3GetVariableDependencies of vr {vr}: entry {j} = (element {}, independent {}, element {}, kind {}) is not a valid dependency",
                                e[j], iv[j], ie[j], kinds[j]
                            )));
                        }
                    }
                    if e[k] != usize::MAX || iv[k] != u32::MAX {
                        return Err(Violation(format!(
                            "fmi3GetVariableDependencies of vr {vr} wrote past nDependencies = {k}"
                        )));
                    }
                }
                st
            }
            Op::GetState { slot, state, null } => {
                let meta = self.meta(*slot);
                let c = self.comp(*slot);
                let p: *mut *mut c_void = if *null {
                    std::ptr::null_mut()
                } else {
                    &mut self.states[*state as usize].0
                };
                let st = unsafe { (a.get_state)(c, p) };
                let st = self.status("fmi3GetFMUState", st)?;
                if st == OK {
                    if *null {
                        return Err(Violation(
                            "fmi3GetFMUState with FMUState = NULL returned fmi3OK".into(),
                        ));
                    }
                    if self.states[*state as usize].0.is_null() {
                        return Err(Violation("fmi3GetFMUState: fmi3OK and NULL".into()));
                    }
                    self.states[*state as usize].1 = meta;
                }
                st
            }
            Op::SetState { slot, state } => {
                let (p, meta) = self.states[*state as usize];
                let st = unsafe { (a.set_state)(self.comp(*slot), p) };
                let st = self.status("fmi3SetFMUState", st)?;
                if let Some(sl) = self.slots[*slot as usize].as_ref()
                    && st == OK
                {
                    let Some(m) = meta else {
                        return Err(Violation("fmi3SetFMUState(NULL) returned fmi3OK".into()));
                    };
                    if m.model != sl.model {
                        return Err(Violation(format!(
                            "fmi3SetFMUState accepted a state of the {:?} model into an instance of the {:?} one",
                            m.model, sl.model
                        )));
                    }
                    self.effect = Effect::Restore(m);
                }
                st
            }
            Op::FreeState { slot, state, null } => {
                let c = self.comp(*slot);
                let p: *mut *mut c_void = if *null {
                    std::ptr::null_mut()
                } else {
                    &mut self.states[*state as usize].0
                };
                let st = unsafe { (a.free_state)(c, p) };
                let st = self.status("fmi3FreeFMUState", st)?;
                if st == OK && !*null {
                    if !self.states[*state as usize].0.is_null() {
                        return Err(Violation(
                            "fmi3FreeFMUState: fmi3OK but the pointer is not NULL".into(),
                        ));
                    }
                    self.states[*state as usize].1 = None;
                }
                st
            }
            Op::StateSize {
                slot,
                state,
                null_out,
            } => {
                let mut n = 0usize;
                let out: *mut usize = if *null_out {
                    std::ptr::null_mut()
                } else {
                    &mut n
                };
                let p = self.states[*state as usize].0;
                let st = unsafe { (a.state_size)(self.comp(*slot), p, out) };
                let st = self.status("fmi3SerializedFMUStateSize", st)?;
                if st == OK && (*null_out || p.is_null() || n == 0) {
                    return Err(Violation(format!(
                        "fmi3SerializedFMUStateSize returned fmi3OK (NULL out: {null_out}, NULL state: {}, size {n})",
                        p.is_null()
                    )));
                }
                st
            }
            Op::Serialize {
                slot,
                state,
                buf,
                delta,
            } => {
                let c = self.comp(*slot);
                let (p, meta) = self.states[*state as usize];
                let mut n = 0usize;
                let st = unsafe { (a.state_size)(c, p, &mut n) };
                let st = self.status("fmi3SerializedFMUStateSize", st)?;
                if st != OK {
                    self.effect = Effect::Named(Call::SerializedFmuStateSize);
                    return Ok(Some(st));
                }
                let size = if *delta == i32::MIN {
                    0
                } else {
                    (n as i64 + *delta as i64).max(0) as usize
                };
                let mut b = vec![0u8; size.max(1)];
                let bp = if size == 0 {
                    std::ptr::null_mut()
                } else {
                    b.as_mut_ptr()
                };
                let st2 = unsafe { (a.serialize)(c, p, bp, size) };
                let st2 = self.status("fmi3SerializeFMUState", st2)?;
                if st2 == OK {
                    if size != n {
                        return Err(Violation(format!(
                            "fmi3SerializeFMUState accepted size {size}, the state has {n} bytes"
                        )));
                    }
                    b.truncate(size);
                    self.bufs[*buf as usize] = Some((b, meta.expect("a state was serialized")));
                }
                st2
            }
            Op::Deserialize {
                slot,
                buf,
                mutation,
                state,
                null_state,
            } => {
                let Some((orig, meta)) = self.bufs[*buf as usize].clone() else {
                    return Ok(None);
                };
                let b = mutate(&orig, *mutation);
                let exact = b.as_deref() == Some(&orig[..]);
                let (bp, n) = match &b {
                    None => (std::ptr::null(), orig.len()),
                    Some(b) if b.is_empty() => (std::ptr::null(), 0),
                    Some(b) => (b.as_ptr(), b.len()),
                };
                let c = self.comp(*slot);
                let sp: *mut *mut c_void = if *null_state {
                    std::ptr::null_mut()
                } else {
                    &mut self.states[*state as usize].0
                };
                let st = unsafe { (a.deserialize)(c, bp, n, sp) };
                let st = self.status("fmi3DeserializeFMUState", st)?;
                if st == OK {
                    let sl = self.slots[*slot as usize].as_ref().unwrap();
                    let forged = matches!(mutation, Mutation::Forged { .. });
                    if (!exact && !forged) || *null_state {
                        return Err(Violation(format!(
                            "fmi3DeserializeFMUState accepted changed bytes ({mutation:?}; NULL FMUState: {null_state})"
                        )));
                    }
                    if meta.model != sl.model {
                        return Err(Violation(
                            "fmi3DeserializeFMUState accepted a state of another model".into(),
                        ));
                    }
                    // forged bytes the model accepts are a state whose phase and time the
                    // host does not know
                    let forged = meta.forged || !exact;
                    self.states[*state as usize].1 = Some(Meta { forged, ..meta });
                }
                st
            }
            Op::Derivative { slot, adjoint, n } => {
                let k = *n as usize;
                let vr = vec![1u32; k];
                let dv = vec![1.0f64; k];
                let mut out = vec![0.0f64; k];
                let f = if *adjoint { a.adjoint } else { a.directional };
                let st = unsafe {
                    f(
                        self.comp(*slot),
                        vr.as_ptr(),
                        k,
                        vr.as_ptr(),
                        k,
                        dv.as_ptr(),
                        k,
                        out.as_mut_ptr(),
                        k,
                    )
                };
                let st = self.status("fmi3Get*Derivative", st)?;
                if st == OK {
                    return Err(Violation(format!(
                        "{} (not provided) returned fmi3OK",
                        call_of(op).unwrap().name()
                    )));
                }
                st
            }
            Op::OutputDerivatives {
                slot,
                vrs,
                orders,
                count,
                arr,
                null_orders,
            } => {
                let vars = self.vars_of(*slot);
                let exact = vars.total(T_F64, vrs);
                let nv = if *arr == Arr::Zero {
                    0
                } else {
                    resolve(*count, exact)
                };
                let nvr = if *arr == Arr::Zero { 0 } else { vrs.len() };
                let good =
                    vrs[..nvr].iter().zip(orders).all(|(vr, o)| {
                        vars.outputs.contains(vr) && (1..=vars.max_order).contains(o)
                    }) && nv == vars.total(T_F64, &vrs[..nvr])
                        && (nvr == 0 || !(*null_orders || *arr != Arr::Ok));
                let mut out = vec![f64::NAN; nv + 1];
                let vp = if matches!(arr, Arr::NullVr | Arr::Zero) {
                    std::ptr::null()
                } else {
                    vrs.as_ptr()
                };
                let xp = if matches!(arr, Arr::NullValue | Arr::Zero) {
                    std::ptr::null_mut()
                } else {
                    out.as_mut_ptr()
                };
                let op_ = if *null_orders {
                    std::ptr::null()
                } else {
                    orders.as_ptr()
                };
                let st = unsafe { (a.output_derivatives)(self.comp(*slot), vp, nvr, op_, xp, nv) };
                let st = self.status("fmi3GetOutputDerivatives", st)?;
                if st == OK && !good {
                    return Err(Violation(format!(
                        "fmi3GetOutputDerivatives {vrs:?} orders {orders:?}, nValues {nv} ({arr:?}, NULL orders: {null_orders}) returned fmi3OK"
                    )));
                }
                if st == OK && out[..nv].iter().any(|x| !x.is_finite()) {
                    return Err(Violation(format!(
                        "fmi3GetOutputDerivatives {vrs:?} gave {:?}",
                        &out[..nv]
                    )));
                }
                st
            }
            Op::DoStep {
                slot,
                t,
                h,
                no_prior,
                null_outs,
            } => {
                let now = self.slots[*slot as usize].as_ref().map_or(0.0, |s| s.time);
                let t = match t {
                    Time::Now => now,
                    Time::NowRounded => now + now.abs() * 4.0 * f64::EPSILON,
                    Time::Ahead => now + 1e-3,
                    Time::Given(x) => x.0,
                };
                // out-arguments start as values the FMU never writes (no valid bool can be
                // pre-set to "unwritten", so the flags start true and must become false)
                let (mut ev, mut term, mut early, mut last) = (true, true, true, f64::NAN);
                let nb = |b: u8, p: &mut bool| -> *mut bool {
                    if null_outs & (1 << b) != 0 {
                        std::ptr::null_mut()
                    } else {
                        p
                    }
                };
                let pev = nb(0, &mut ev);
                let pterm = nb(1, &mut term);
                let pearly = nb(2, &mut early);
                let plast: *mut f64 = if null_outs & 8 != 0 {
                    std::ptr::null_mut()
                } else {
                    &mut last
                };
                let st = unsafe {
                    (a.do_step)(
                        self.comp(*slot),
                        t,
                        h.0,
                        *no_prior,
                        pev,
                        pterm,
                        pearly,
                        plast,
                    )
                };
                let st = self.status("fmi3DoStep", st)?;
                let h = h.0;
                if let Some(sl) = self.slots[*slot as usize].as_ref() {
                    let past_stop = sl
                        .stop
                        .is_some_and(|stop| t + h - stop > 1e-9 * stop.abs().max(h));
                    let time_ok = !sl.tracked
                        || (t.is_finite() && (t - sl.time).abs() <= 1e-9 * sl.time.abs().max(1.0));
                    let bad = past_stop || !time_ok || !(h.is_finite() && h > 0.0);
                    if (st == OK || st == DISCARD) && (bad || *null_outs != 0) {
                        return Err(Violation(format!(
                            "fmi3DoStep(t = {t:e}, h = {h:e}, NULL outs {null_outs:#b}) returned {st} at FMU time {:e} with stop time {:?}",
                            sl.time, sl.stop
                        )));
                    }
                    if st == OK || st == DISCARD {
                        if ev || term || early {
                            return Err(Violation(format!(
                                "fmi3DoStep returned {st} with eventHandlingNeeded {ev}, terminateSimulation {term}, earlyReturn {early} (the FMU declares no events and never returns early)"
                            )));
                        }
                        let tol = 1e-9 * (t + h).abs().max(1.0);
                        let sane = if st == OK {
                            (last - (t + h)).abs() <= tol
                        } else {
                            last >= t - tol && last <= t + h + tol
                        };
                        if !sane {
                            return Err(Violation(format!(
                                "fmi3DoStep(t = {t:e}, h = {h:e}) returned {st} with lastSuccessfulTime = {last:e}"
                            )));
                        }
                        self.effect = Effect::Step { last };
                    }
                }
                st
            }
            Op::Refused { slot, which } => {
                let c = self.comp(*slot);
                let call = refused_call(*which);
                let vr = [1u32, 2];
                let mut f = [0.0f64; 4];
                let mut u = [0u64; 4];
                let mut q = [0 as c_int; 4];
                let mut b = [false; 6];
                let mut n = 0usize;
                let st = unsafe {
                    if let Some((_, g)) = a.plain.iter().find(|(k, _)| *k == call) {
                        g(c)
                    } else if let Some((_, g)) = a.vr_ptr.iter().find(|(k, _)| *k == call) {
                        g(c, vr.as_ptr(), 2, f.as_mut_ptr() as *mut c_void)
                    } else if let Some((_, g)) = a.vr_ptr2.iter().find(|(k, _)| *k == call) {
                        let second = if call == Call::GetIntervalDecimal {
                            q.as_mut_ptr() as *mut c_void
                        } else {
                            u.as_mut_ptr() as *mut c_void
                        };
                        let first = if call == Call::GetIntervalDecimal {
                            f.as_mut_ptr() as *mut c_void
                        } else {
                            u.as_mut_ptr() as *mut c_void
                        };
                        g(c, vr.as_ptr(), 2, first, second)
                    } else if let Some((_, g)) = a.vr_ptr3.iter().find(|(k, _)| *k == call) {
                        let mut u2 = [0u64; 4];
                        g(
                            c,
                            vr.as_ptr(),
                            2,
                            u.as_mut_ptr() as *mut c_void,
                            u2.as_mut_ptr() as *mut c_void,
                            q.as_mut_ptr() as *mut c_void,
                        )
                    } else if let Some((_, g)) = a.buf.iter().find(|(k, _)| *k == call) {
                        g(c, f.as_mut_ptr(), 4)
                    } else if let Some((_, g)) = a.nfn.iter().find(|(k, _)| *k == call) {
                        g(c, &mut n)
                    } else {
                        match call {
                            Call::UpdateDiscreteStates => {
                                let [b0, b1, b2, b3, b4, _] = &mut b;
                                (a.update_discrete)(c, b0, b1, b2, b3, b4, f.as_mut_ptr())
                            }
                            Call::CompletedIntegratorStep => {
                                let [b0, b1, ..] = &mut b;
                                (a.completed_step)(c, true, b0, b1)
                            }
                            Call::SetTime => (a.set_time)(c, 0.0),
                            Call::ActivateModelPartition => (a.activate)(c, 1, 0.0),
                            other => unreachable!("{other:?}"),
                        }
                    }
                };
                let st = self.status(call.name(), st)?;
                if st == OK {
                    return Err(Violation(format!(
                        "{} (refused by design) returned fmi3OK",
                        call.name()
                    )));
                }
                st
            }
        }))
    }

    fn token(&self, t: Token) -> Option<CString> {
        match t {
            Token::Own => Some(CString::new(self.job.fmu.token.clone()).unwrap()),
            Token::Foreign => Some(CString::new(self.job.foreign.token.clone()).unwrap()),
            Token::Wrong => Some(CString::new("{00000000-0000-0000-0000-000000000000}").unwrap()),
            Token::Null => None,
            Token::Empty => Some(CString::new("").unwrap()),
        }
    }

    fn meta(&self, slot: u8) -> Option<Meta> {
        self.slots[slot as usize].as_ref().map(|s| Meta {
            phase: s.phase,
            time: s.time,
            stop: s.stop,
            model: s.model,
            forged: !s.tracked,
        })
    }

    /// (nValueReferences, nValues, vr pointer, whether the value pointer is NULL).
    fn counts(&self, slot: u8, ty: u8, vrs: &[u32], count: Count, arr: Arr) -> (usize, usize) {
        if arr == Arr::Zero {
            return (0, 0);
        }
        let exact = self.vars_of(slot).total(ty, vrs);
        let nv = if ty == T_CLOCK {
            vrs.len()
        } else {
            resolve(count, exact)
        };
        (vrs.len(), nv)
    }

    /// Whether the references (all of them served by type `ty`) and nValues are right for the
    /// model of the instance in `slot`.
    fn well_formed(&self, slot: u8, ty: u8, vrs: &[u32], nv: usize, arr: Arr) -> bool {
        let vars = self.vars_of(slot);
        let nvr = vrs.len();
        if nvr == 0 {
            return nv == 0;
        }
        vrs.iter().all(|&vr| vars.typed(ty, vr).is_some())
            && nv == vars.total(ty, vrs)
            && arr == Arr::Ok
    }

    fn get(
        &mut self,
        slot: u8,
        ty: u8,
        vrs: &[u32],
        count: Count,
        arr: Arr,
    ) -> Result<c_int, Violation> {
        let a = self.api;
        let c = self.comp(slot);
        let (nvr, nv) = self.counts(slot, ty, vrs, count, arr);
        let vp = if matches!(arr, Arr::NullVr | Arr::Zero) {
            std::ptr::null()
        } else {
            vrs.as_ptr()
        };
        let null_out = matches!(arr, Arr::NullValue | Arr::Zero);
        // one element more than nValues, to catch writes past the end
        let sentinel = 0xa5u8;
        // 8-byte aligned storage for every C type
        let words = ((nv + 1) * elem_size(ty)).div_ceil(8);
        let mut store = vec![u64::from_ne_bytes([sentinel; 8]); words];
        if ty == T_CLOCK {
            // fmi3Clock is a bool: start with valid ones
            store.iter_mut().for_each(|x| *x = 0);
        }
        let mut sizes = vec![usize::MAX; nv + 1];
        let out = if null_out {
            std::ptr::null_mut()
        } else {
            store.as_mut_ptr() as *mut c_void
        };
        let f = Call::Get(ACCESS[ty as usize]).name();
        let st = unsafe {
            match ty {
                T_BIN => (a.get_binary)(
                    c,
                    vp,
                    nvr,
                    if null_out {
                        std::ptr::null_mut()
                    } else {
                        sizes.as_mut_ptr()
                    },
                    out as *mut *const u8,
                    nv,
                ),
                T_CLOCK => (a.get_clock)(c, vp, nvr, out as *mut bool),
                _ => (a.get[ty as usize])(c, vp, nvr, out, nv),
            }
        };
        let st = self.status(f, st)?;
        let good = self.well_formed(slot, ty, &vrs[..nvr], nv, arr);
        if st == OK && !good {
            return Err(Violation(format!(
                "{f} {vrs:?} (nValueReferences {nvr}, nValues {nv}, {arr:?}) returned fmi3OK"
            )));
        }
        // (after fmi3Error the model may be unable to compute its outputs; a state that has
        // left the model's range, reached by a step with extreme but declared-valid inputs,
        // gives an output that is not finite, which the get refuses)
        // (before Step Mode a parameter set may be inconsistent: the model reports that when
        // it first needs to build, which a get of an output can be)
        let allowed = self.allowed(slot, Call::Get(ACCESS[ty as usize]))
            && matches!(
                self.slots[slot as usize].as_ref().unwrap().phase,
                Phase::StepMode | Phase::Terminated
            );
        let out_of_range =
            st == ERROR
                && self.log.lines.lock().unwrap().iter().any(|(x, _, m)| {
                    *x == ERROR && m.contains("the state has left the model's range")
                });
        if good && allowed && st != OK && !out_of_range {
            return Err(Violation(format!(
                "{f} of the valid references {vrs:?} (nValues {nv}) in state {} returned {st}: {}",
                self.slots[slot as usize].as_ref().unwrap().phase,
                self.log.text()
            )));
        }
        if st == OK && nv > 0 && ty != T_CLOCK {
            let es = elem_size(ty);
            let raw: Vec<u8> = store.iter().flat_map(|w| w.to_ne_bytes()).collect();
            if raw[nv * es..].iter().any(|&x| x != sentinel) {
                return Err(Violation(format!("{f} {vrs:?} wrote past nValues = {nv}")));
            }
            self.check_read(slot, ty, vrs, &raw[..nv * es])?;
        }
        Ok(st)
    }

    /// Values read with fmi3OK: finite Float64s (vr 0 the FMU's time), Booleans 0/1, items of
    /// enumerations, non-NULL strings.
    fn check_read(&self, slot: u8, ty: u8, vrs: &[u32], raw: &[u8]) -> Res3 {
        let vars = self.vars_of(slot);
        let sl = self.slots[slot as usize].as_ref().unwrap();
        let mut k = 0usize;
        for &vr in vrs {
            let v = vars.typed(ty, vr).unwrap();
            for _ in 0..v.n {
                let es = elem_size(ty);
                let b = &raw[k * es..(k + 1) * es];
                let bad = match ty {
                    T_F64 => {
                        let x = f64::from_le_bytes(b.try_into().unwrap());
                        // (after fmi3Error the state is undefined but for reading)
                        if vr == 0
                            && sl.tracked
                            && sl.phase != Phase::Error
                            && (x - sl.time).abs() > 1e-9 * sl.time.abs().max(1.0)
                        {
                            return Err(Violation(format!(
                                "fmi3GetFloat64 of vr 0 (time) gave {x:e}, the FMU's time is {:e}",
                                sl.time
                            )));
                        }
                        (!x.is_finite()).then(|| format!("{x}"))
                    }
                    T_I32 => {
                        let x = i32::from_le_bytes(b.try_into().unwrap()) as f64;
                        (v.min.is_some_and(|m| x < m) || v.max.is_some_and(|m| x > m))
                            .then(|| format!("{x} outside min/max"))
                    }
                    T_I64 => {
                        let x = i64::from_le_bytes(b.try_into().unwrap());
                        (!v.codes.contains(&x)).then(|| format!("{x}, no item of the enumeration"))
                    }
                    T_BOOL => (b[0] > 1).then(|| format!("the byte {}", b[0])),
                    T_STR => (u64::from_le_bytes(b.try_into().unwrap()) == 0)
                        .then(|| "a NULL string".to_string()),
                    _ => None,
                };
                if let Some(what) = bad {
                    return Err(Violation(format!(
                        "{} of vr {vr} (element {}) gave {what}",
                        Call::Get(ACCESS[ty as usize]).name(),
                        k
                    )));
                }
                k += 1;
            }
        }
        Ok(())
    }

    fn set(
        &mut self,
        slot: u8,
        ty: u8,
        vrs: &[u32],
        count: Count,
        vals: &Vals,
        arr: Arr,
    ) -> Result<c_int, Violation> {
        let a = self.api;
        let c = self.comp(slot);
        let (nvr, nv) = self.counts(slot, ty, vrs, count, arr);
        let vp = if matches!(arr, Arr::NullVr | Arr::Zero) {
            std::ptr::null()
        } else {
            vrs.as_ptr()
        };
        let null_in = matches!(arr, Arr::NullValue | Arr::Zero);
        // the values as C arrays of nValues elements (kept alive over the call)
        let strings: Vec<Option<CString>>;
        let mut str_ptrs: Vec<*const c_char> = Vec::new();
        let blobs: Vec<Vec<u8>>;
        let mut blob_ptrs: Vec<*const u8> = Vec::new();
        let mut blob_sizes: Vec<usize> = Vec::new();
        let mut raw: Vec<u64> = Vec::new();
        let mut f64s: Vec<f64> = Vec::new();
        let mut i64s: Vec<i64> = Vec::new();
        let mut i32s: Vec<i32> = Vec::new();
        let mut bools: Vec<bool> = Vec::new();
        let n1 = nv.max(1);
        let p: *const c_void = match vals {
            Vals::F64(x) => {
                f64s = cycle(x, n1).into_iter().map(|v| v.0).collect();
                f64s.as_ptr() as *const c_void
            }
            Vals::I32(x) => {
                i32s = cycle(x, n1);
                i32s.as_ptr() as *const c_void
            }
            Vals::I64(x) => {
                i64s = cycle(x, n1);
                i64s.as_ptr() as *const c_void
            }
            Vals::Bool(x) => {
                bools = cycle(x, n1);
                bools.as_ptr() as *const c_void
            }
            Vals::Str(x) => {
                strings = cycle(x, n1)
                    .into_iter()
                    .map(|s| s.map(|s| CString::new(s).unwrap()))
                    .collect();
                str_ptrs = strings.iter().map(ptr).collect();
                str_ptrs.as_ptr() as *const c_void
            }
            Vals::Raw(x) => {
                let words = cycle(x, n1);
                if ty == T_BIN {
                    blobs = words.iter().map(|w| w.to_le_bytes().to_vec()).collect();
                    blob_ptrs = blobs.iter().map(|b| b.as_ptr()).collect();
                    blob_sizes = blobs.iter().map(|b| b.len()).collect();
                    blob_ptrs.as_ptr() as *const c_void
                } else {
                    // 8-byte aligned storage of any C type (any bits are valid values of
                    // these types, except fmi3Clock, a bool: only 0/1 bytes)
                    raw = words;
                    if ty == T_CLOCK {
                        raw.iter_mut().for_each(|w| *w &= 0x0101_0101_0101_0101);
                    }
                    raw.as_ptr() as *const c_void
                }
            }
        };
        let p = if null_in { std::ptr::null() } else { p };
        let f = Call::Set(ACCESS[ty as usize]).name();
        let st = unsafe {
            match ty {
                T_BIN => (a.set_binary)(
                    c,
                    vp,
                    nvr,
                    if null_in {
                        std::ptr::null()
                    } else {
                        blob_sizes.as_ptr()
                    },
                    p as *const *const u8,
                    nv,
                ),
                T_CLOCK => (a.set_clock)(c, vp, nvr, p as *const bool),
                _ => (a.set[ty as usize])(c, vp, nvr, p, nv),
            }
        };
        let _ = (&str_ptrs, &blob_ptrs, &raw, &f64s, &i32s, &i64s, &bools);
        let st = self.status(f, st)?;
        if st != OK || nvr == 0 {
            return Ok(st);
        }
        if !self.well_formed(slot, ty, &vrs[..nvr], nv, arr) {
            return Err(Violation(format!(
                "{f} {vrs:?} (nValueReferences {nvr}, nValues {nv}, {arr:?}) returned fmi3OK"
            )));
        }
        // every value valid for its variable, every variable settable now
        let vars = self.vars_of(slot);
        let sl = self.slots[slot as usize].as_ref().unwrap();
        let (phase, tracked) = (sl.phase, sl.tracked);
        let mut k = 0usize;
        for &vr in &vrs[..nvr] {
            let v = vars.typed(ty, vr).unwrap();
            if tracked && !v.settable_in(phase) {
                return Err(Violation(format!(
                    "{f} of vr {vr} (causality {}, variability {}, initial {:?}) returned fmi3OK in state {phase}",
                    v.causality, v.variability, v.initial
                )));
            }
            for _ in 0..v.n {
                let bad = match ty {
                    T_F64 => {
                        let x = f64s[k];
                        (!x.is_finite()
                            || v.min.is_some_and(|m| x < m)
                            || v.max.is_some_and(|m| x > m))
                        .then(|| format!("{x:e} (min {:?}, max {:?})", v.min, v.max))
                    }
                    T_I32 => {
                        let x = i32s[k] as f64;
                        (v.min.is_some_and(|m| x < m) || v.max.is_some_and(|m| x > m))
                            .then(|| format!("{x} (min {:?}, max {:?})", v.min, v.max))
                    }
                    T_I64 => (!v.codes.contains(&i64s[k]))
                        .then(|| format!("{}, no item of {:?}", i64s[k], v.codes)),
                    _ => None,
                };
                if let Some(what) = bad {
                    return Err(Violation(format!(
                        "{f} of vr {vr} (element {k}) accepted {what}"
                    )));
                }
                k += 1;
            }
        }
        Ok(st)
    }

    fn finish(&mut self) {
        for s in 0..SLOTS {
            let c = self.comp(s);
            if !c.is_null() {
                for k in 0..STATES as usize {
                    let p = &mut self.states[k].0;
                    if !p.is_null() {
                        unsafe { (self.api.free_state)(c, p) };
                    }
                }
                unsafe { (self.api.free)(c) };
            }
        }
    }
}

/// The bytes a host would pass (None: a NULL pointer).
fn mutate(b: &[u8], m: Mutation) -> Option<Vec<u8>> {
    let n = b.len().max(1);
    let mut v = b.to_vec();
    match m {
        Mutation::None => {}
        Mutation::Flip { pos, bit } => {
            let k = pos as usize % n;
            if k < v.len() {
                v[k] ^= 1 << (bit % 8);
            }
        }
        Mutation::Poke { pos, xor } => {
            let k = pos as usize % n;
            if k < v.len() {
                v[k] ^= xor.max(1);
            }
        }
        Mutation::Nan { pos } => {
            let k = pos as usize % n;
            let end = (k + 8).min(v.len());
            v[k.min(end)..end].copy_from_slice(&f64::NAN.to_le_bytes()[..end - k.min(end)]);
        }
        Mutation::Truncate { keep } => v.truncate(keep as usize % n),
        Mutation::Extend { by } => v.extend((0..by).map(|i| i as u8)),
        Mutation::Random { seed } => {
            let mut r = Rng(seed);
            v.iter_mut().for_each(|x| *x = r.next() as u8);
        }
        Mutation::Zeros => v.iter_mut().for_each(|x| *x = 0),
        Mutation::Empty => v.clear(),
        Mutation::Null => return None,
        Mutation::Forged { pos, xor } => {
            if v.len() > 4 {
                let body = v.len() - 4;
                v[pos as usize % body] ^= xor.max(1);
                let crc = crc32fast::hash(&v[..body]);
                v[body..].copy_from_slice(&crc.to_le_bytes());
            }
        }
    }
    Some(v)
}

/// Child side: run the job named by [`ENV_CHILD`], print one line per op (`OP <index>
/// <calls>`) and a summary; exit 3 on a broken invariant.
fn child(job_path: &Path) {
    let job: Job = serde_json::from_str(&std::fs::read_to_string(job_path).unwrap()).unwrap();
    let api = Api::load(&job.fmu.lib);
    let mut ex = Exec::new(&api, &job);
    let out = std::io::stdout();
    for (i, op) in job.ops.iter().enumerate() {
        let r = ex.run(i, op);
        let mut o = out.lock();
        match r {
            Ok(()) => {
                let _ = writeln!(o, "OP {i} {}", ex.calls);
            }
            Err(Violation(v)) => {
                let _ = writeln!(o, "VIOLATION {i} {}", v.replace('\n', " | "));
                let _ = o.flush();
                std::process::exit(3);
            }
        }
    }
    ex.finish();
    let _ = writeln!(
        out.lock(),
        "SUMMARY {} {} {} {} {} {} {:.6} {} {}",
        ex.calls,
        ex.hist[0],
        ex.hist[1],
        ex.hist[2],
        ex.hist[3],
        ex.hist[4],
        ex.slowest.0,
        ex.slowest.1,
        ex.phases.map(|x| x.to_string()).join(" ")
    );
}

#[test]
fn fuzz_child() {
    if let Ok(p) = std::env::var(ENV_CHILD) {
        child(Path::new(&p));
    }
}

// ---------------------------------------------------------------------------------------------
// Parent side.

struct Totals {
    episodes: u64,
    calls: u64,
    hist: [u64; 5],
    slowest: (f64, u64, usize),
    phases: [u64; 7],
}

fn fuzz(name: &str, fmu: &FmuRef, foreign: &FmuRef, index: u64) {
    let calls: usize = std::env::var(ENV_CALLS)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(DEFAULT_CALLS)
        / 3;
    let base: u64 = std::env::var(ENV_SEED)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(DEFAULT_SEED);
    let timeout = Duration::from_secs(
        std::env::var(ENV_TIMEOUT)
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(60),
    );
    let dir = scratch(&format!("fuzz3_jobs_{name}_{}", std::process::id()));
    let vars = Vars::new(&fmu.xml);
    let mut tot = Totals {
        episodes: 0,
        calls: 0,
        hist: [0; 5],
        slowest: (0.0, 0, 0),
        phases: [0; 7],
    };
    let t0 = Instant::now();
    let mut episode = 0u64;
    let mut slowest_op = String::new();
    while (tot.calls as usize) < calls {
        let seed = base
            .wrapping_mul(0x100_0000_01b3)
            .wrapping_add(index << 40)
            .wrapping_add(episode);
        let n = OPS_PER_EPISODE.min(calls - tot.calls as usize).max(50);
        let job = Job {
            seed,
            fmu: fmu.clone(),
            foreign: foreign.clone(),
            ops: generate(seed, n, &vars),
        };
        match run_child(&job, ENV_CHILD, &dir, timeout) {
            Outcome::Passed {
                calls,
                hist,
                slowest,
                extra: phases,
            } => {
                for (t, p) in tot.phases.iter_mut().zip(phases) {
                    *t += p;
                }
                tot.episodes += 1;
                tot.calls += calls;
                for (t, h) in tot.hist.iter_mut().zip(hist) {
                    *t += h;
                }
                if slowest.0 > tot.slowest.0 {
                    tot.slowest = (slowest.0, seed, slowest.1);
                    let op = format!("{:?}", job.ops.get(slowest.1));
                    // the call with its arguments (value references, values), cut at 240
                    // characters
                    let op = op.strip_prefix("Some(").and_then(|o| o.strip_suffix(')'));
                    let op = op.unwrap_or("?");
                    slowest_op = op.chars().take(240).collect();
                }
            }
            failure => {
                let small = shrink(&job, &failure, ENV_CHILD, &dir);
                let repro = dir.join(format!("repro-{seed:016x}.json"));
                std::fs::write(&repro, serde_json::to_string_pretty(&small).unwrap()).unwrap();
                let again = run_child(&small, ENV_CHILD, &dir, timeout);
                let listing: String = small
                    .ops
                    .iter()
                    .enumerate()
                    .map(|(i, op)| format!("  {i:4}: {op:?}\n"))
                    .collect();
                panic!(
                    "fuzz3 {name}: episode seed {seed:#x} failed: {failure:?}\n\
                     reproducer ({} of {} calls, shrunk; it gives {again:?}):\n{listing}\
                     replay: {ENV_CHILD}={} cargo test --release --test fmi3_fuzz -- --exact fuzz_child --nocapture",
                    small.ops.len(),
                    job.ops.len(),
                    repro.display()
                );
            }
        }
        episode += 1;
    }
    println!(
        "fuzz3 {name}: {} episodes, {} calls in {:.1} s; status OK {} / Warning {} / Discard {} / Error {} / Fatal {}; crashes 0, hangs 0, violations 0; slowest call (instantiation and initialization apart) {:.1} ms: {} (seed {:#x}, op {})",
        tot.episodes,
        tot.calls,
        t0.elapsed().as_secs_f64(),
        tot.hist[0],
        tot.hist[1],
        tot.hist[2],
        tot.hist[3],
        tot.hist[4],
        tot.slowest.0 * 1e3,
        slowest_op,
        tot.slowest.1,
        tot.slowest.2
    );
    let ops: u64 = tot.phases.iter().sum();
    println!(
        "fuzz3 {name}: calls on an instance by its state: {}",
        PHASE_NAMES
            .iter()
            .zip(tot.phases)
            .map(|(n, k)| format!("{n} {:.1} %", 100.0 * k as f64 / ops.max(1) as f64))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------------------------------------------
// The three FMUs.

struct Fmus {
    voltage: FmuRef,
    current: FmuRef,
    partly: FmuRef,
}

fn fmus() -> &'static Fmus {
    static F: OnceLock<Fmus> = OnceLock::new();
    F.get_or_init(|| {
        let base = scratch(&format!("fuzz3_fmus_{}", std::process::id()));
        // 40 elements instead of 100: instantiation (which builds the model) is the
        // expensive call, and the C ABI does not depend on the mesh
        let small = ["mesh.elements=40".to_string()];
        let default =
            ModelDefinition::from_toml_with_overrides(piezoflag::spec::DEFAULT_MODEL_TOML, &small)
                .expect("default model");
        let partly = ModelDefinition::from_toml_with_overrides(
            include_str!("../examples/partly_covered.toml"),
            &small,
        )
        .expect("partly covered model");
        Fmus {
            voltage: export3(&default, PortMode::Voltage, &base.join("voltage")),
            current: export3(&default, PortMode::Current, &base.join("current")),
            partly: export3(&partly, PortMode::Voltage, &base.join("partly")),
        }
    })
}

#[test]
fn fuzz_default_fmu() {
    if std::env::var(ENV_CHILD).is_ok() {
        return;
    }
    let f = fmus();
    fuzz("default", &f.voltage, &f.partly, 1);
}

#[test]
fn fuzz_current_port_fmu() {
    if std::env::var(ENV_CHILD).is_ok() {
        return;
    }
    let f = fmus();
    fuzz("current-ports", &f.current, &f.voltage, 2);
}

#[test]
fn fuzz_partly_covered_fmu() {
    if std::env::var(ENV_CHILD).is_ok() {
        return;
    }
    let f = fmus();
    fuzz("partly-covered", &f.partly, &f.current, 3);
}

/// The generator is a pure function of the seed (a reproducer is the seed) and reaches every
/// one of the 75 functions.
#[test]
fn the_generator_is_deterministic_and_covers_every_function() {
    if std::env::var(ENV_CHILD).is_ok() {
        return;
    }
    let f = fmus();
    let vars = Vars::new(&f.voltage.xml);
    // 60,000 calls: the rarest call (a set of one Int type out of ten) is drawn often enough
    // that every function appears whatever the variable table's size
    let a = generate(7, 60_000, &vars);
    assert!(a == generate(7, 60_000, &vars), "same seed, same calls");
    assert_ne!(a, generate(8, 60_000, &vars));
    let mut names = std::collections::BTreeSet::new();
    for op in &a {
        let n: Vec<&str> = match op {
            Op::GetVersion => vec!["fmi3GetVersion"],
            Op::Instantiate { .. } => vec!["fmi3InstantiateCoSimulation"],
            Op::InstantiateOther { se: true, .. } => vec!["fmi3InstantiateScheduledExecution"],
            Op::InstantiateOther { se: false, .. } => vec!["fmi3InstantiateModelExchange"],
            Op::Free { .. } => vec!["fmi3FreeInstance"],
            Op::Dependencies { .. } => vec![
                "fmi3GetNumberOfVariableDependencies",
                "fmi3GetVariableDependencies",
            ],
            Op::Serialize { .. } => vec!["fmi3SerializedFMUStateSize", "fmi3SerializeFMUState"],
            other => vec![call_of(other).unwrap().name()],
        };
        names.extend(n);
    }
    assert_eq!(names.len(), 75, "{names:?}");
}
