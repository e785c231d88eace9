//! A seeded fuzzer of the FMU's C ABI: random sequences of calls to all 34 exported functions of
//! the `.so` of an exported FMU, loaded with libloading as a host loads it.
//!
//! # What is generated
//! Calls in and out of order on up to three instances (of this FMU, or of another model served
//! by the same library); unknown value references; NaN, ±∞, huge, tiny and subnormal values;
//! out-of-range enumerations (fmuType, status kinds, fmi2Boolean); zero, negative and
//! non-finite steps, times that are not the FMU's, steps past a defined stop time; FMU states
//! got, set (also into another instance or model), freed, serialized with wrong sizes, and
//! deserialized from bit-flipped, poked, NaN-injected, truncated, extended or random bytes;
//! `fmi2Reset`, `fmi2Terminate` and `fmi2FreeInstance` at any point. Runs of the normal
//! sequence (instantiate, set up, initialize, step, read) are mixed in so that deep states are
//! reached.
//!
//! # What is checked after every call
//! The status is a valid `fmi2Status`; an `fmi2Error`/`fmi2Discard` was logged through the
//! host's logger with a reason naming the function (unless there is no instance or no logger
//! to log through, or, for `fmi2Discard`, its category is off), always as `"%s"` with a
//! category, never a panic message; no debug, warning or discard message in a category the
//! host switched off (FMI 2.0.4 §2.1.5); a call the state table forbids
//! returns `fmi2Error` with "illegal call sequence" and changes nothing; never `fmi2OK` for an
//! unknown value reference, a bad value, a bad step, a step past the stop time, a state of
//! another model, or deserialized bytes that are not exactly what `fmi2SerializeFMUstate`
//! wrote; `fmi2Instantiate` gives an instance exactly when its arguments are valid; values read
//! with `fmi2OK` are finite (Reals) and 0/1 (Booleans).
//!
//! # How it runs
//! Each episode (one seed, a fixed list of calls) runs in a child process: this test binary
//! re-executed with [`ENV_CHILD`] naming a job file. The parent kills a child that runs longer
//! than the timeout (a hang), and reports a crash (a signal), a hang or a broken invariant with
//! the seed and a reproducer shrunk by delta debugging, printed call by call, with the command
//! that replays it. A child per episode keeps a crash from taking the run with it.
//!
//! `cargo test --release --test fmi_fuzz` runs about 10⁵ calls over three FMUs (the default
//! flag with voltage ports, with current ports, and the partly covered flag);
//! `scripts/fuzz-fmu.sh --calls N` runs N calls in all. Environment: [`ENV_CALLS`] (calls in
//! all), [`ENV_SEED`] (base seed), [`ENV_TIMEOUT`] (seconds per episode).

mod fmi_common;
use fmi_common::fuzz::{F, Filter, FuzzJob, Outcome, Rng, run_child, shrink};
use fmi_common::*;
use piezoflag::fmi2::types::CallbackFunctions;
use piezoflag::fmi2::{Call, Phase};
use piezoflag::spec::ModelDefinition;
use piezoflag::system::PortMode;
use serde::{Deserialize, Serialize};
use std::ffi::{CString, c_char, c_int, c_void};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// Job file of a child (JSON [`Job`]).
pub const ENV_CHILD: &str = "PIEZOFLAG_FUZZ_CHILD";
/// Calls in all, shared by the three FMUs (default 102 000).
pub const ENV_CALLS: &str = "PIEZOFLAG_FUZZ_CALLS";
/// Base seed (default fixed, so that the test command is reproducible).
pub const ENV_SEED: &str = "PIEZOFLAG_FUZZ_SEED";
/// Seconds an episode may run before it counts as a hang (default 60).
pub const ENV_TIMEOUT: &str = "PIEZOFLAG_FUZZ_TIMEOUT";

const DEFAULT_CALLS: usize = 102_000;
const DEFAULT_SEED: u64 = 0x5eed_f1a9;
const OPS_PER_EPISODE: usize = 1200;

// ---------------------------------------------------------------------------------------------
// The calls.

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Text {
    Null,
    Empty,
    Plain,
    Long,
    Unicode,
}
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Guid {
    Own,
    Foreign,
    Wrong,
    Null,
    Empty,
}
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Res {
    Own,
    OwnSlash,
    OwnShort,
    Foreign,
    Missing,
    Empty,
    Null,
    BadPercent,
    Http,
    Relative,
}
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Cb {
    Logger,
    NoLogger,
    Null,
}
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Time {
    /// The FMU's time as the host tracks it.
    Now,
    /// A few ulps off it (round-off of the host's clock).
    NowRounded,
    Given(F),
}
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Mutation {
    None,
    Flip { pos: u32, bit: u8 },
    Poke { pos: u32, xor: u8 },
    Nan { pos: u32 },
    Truncate { keep: u32 },
    Extend { by: u32 },
    Random { seed: u64 },
    Zeros,
    Empty,
    Null,
}

/// Arrays passed to the get/set functions: as built, or a NULL pointer with the count.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Arr {
    Ok,
    NullVr,
    NullValue,
    /// n = 0 with NULL pointers.
    Zero,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Op {
    GetTypesPlatform,
    GetVersion,
    Instantiate {
        slot: u8,
        name: Text,
        ty: i32,
        guid: Guid,
        res: Res,
        cb: Cb,
        visible: i32,
        logging: i32,
    },
    Free {
        slot: u8,
    },
    SetDebugLogging {
        slot: u8,
        on: i32,
        cats: Vec<Option<String>>,
        null_array: bool,
    },
    Setup {
        slot: u8,
        tol_defined: i32,
        tol: F,
        start: F,
        stop_defined: i32,
        stop: F,
    },
    Enter {
        slot: u8,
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
    CancelStep {
        slot: u8,
    },
    GetReal {
        slot: u8,
        vrs: Vec<u32>,
        arr: Arr,
    },
    GetInteger {
        slot: u8,
        vrs: Vec<u32>,
        arr: Arr,
    },
    GetBoolean {
        slot: u8,
        vrs: Vec<u32>,
        arr: Arr,
    },
    GetString {
        slot: u8,
        vrs: Vec<u32>,
        arr: Arr,
    },
    SetReal {
        slot: u8,
        vrs: Vec<u32>,
        vals: Vec<F>,
        arr: Arr,
    },
    SetInteger {
        slot: u8,
        vrs: Vec<u32>,
        vals: Vec<i32>,
        arr: Arr,
    },
    SetBoolean {
        slot: u8,
        vrs: Vec<u32>,
        vals: Vec<i32>,
        arr: Arr,
    },
    SetString {
        slot: u8,
        vrs: Vec<u32>,
        vals: Vec<Option<String>>,
        arr: Arr,
    },
    GetState {
        slot: u8,
        state: u8,
    },
    SetState {
        slot: u8,
        state: u8,
    },
    FreeState {
        slot: u8,
        state: u8,
    },
    StateSize {
        slot: u8,
        state: u8,
        null_out: bool,
    },
    /// fmi2SerializedFMUstateSize, then fmi2SerializeFMUstate with that size + `delta`.
    Serialize {
        slot: u8,
        state: u8,
        buf: u8,
        delta: i32,
    },
    DeSerialize {
        slot: u8,
        buf: u8,
        mutation: Mutation,
        state: u8,
        null_state: bool,
    },
    DirectionalDerivative {
        slot: u8,
        n: u8,
    },
    SetInputDerivatives {
        slot: u8,
        vrs: Vec<u32>,
        orders: Vec<i32>,
        vals: Vec<F>,
        arr: Arr,
        /// NULL order array.
        null_order: bool,
    },
    GetOutputDerivatives {
        slot: u8,
        vrs: Vec<u32>,
        orders: Vec<i32>,
        arr: Arr,
        null_order: bool,
    },
    DoStep {
        slot: u8,
        t: Time,
        h: F,
        no_prior: i32,
    },
    GetStatus {
        slot: u8,
        which: u8,
        kind: i32,
        null: bool,
    },
}

// ---------------------------------------------------------------------------------------------
// The FMUs.

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FmuRef {
    pub dir: PathBuf,
    pub lib: PathBuf,
    pub guid: String,
    pub xml: String,
}

impl FmuRef {
    fn of(u: &Unpacked) -> FmuRef {
        FmuRef {
            dir: u.dir.clone(),
            lib: u.lib.clone(),
            guid: u.guid.clone(),
            xml: u.xml.clone(),
        }
    }
    fn uri(&self) -> String {
        piezoflag::fmi2::uri::path_to_uri(&self.dir.join("resources"))
    }
}

/// One variable of the description.
#[derive(Debug, Clone)]
struct Var {
    vr: u32,
    ty: &'static str,
    causality: String,
}

fn variables(xml: &str) -> Vec<Var> {
    let attr = |s: &str, a: &str| -> Option<String> {
        let k = format!(" {a}=\"");
        let i = s.find(&k)? + k.len();
        Some(s[i..i + s[i..].find('"')?].to_string())
    };
    xml.split("<ScalarVariable")
        .skip(1)
        .map(|s| {
            let head = &s[..s.find('>').unwrap()];
            let body = &s[s.find('>').unwrap()..];
            let ty = ["Real", "Integer", "Boolean", "String"]
                .into_iter()
                .find(|t| {
                    body.trim_start_matches(['>', ' ', '\n'])
                        .starts_with(&format!("<{t}"))
                })
                .expect("a type element");
            Var {
                vr: attr(head, "valueReference").unwrap().parse().unwrap(),
                ty,
                causality: attr(head, "causality").unwrap_or_else(|| "local".into()),
            }
        })
        .collect()
}

struct Vars {
    of: [Vec<u32>; 4],
    settable: [Vec<u32>; 4],
    /// Real inputs (all continuous) and outputs: the variables that have derivatives.
    inputs: Vec<u32>,
    outputs: Vec<u32>,
}

fn type_index(ty: &str) -> usize {
    match ty {
        "Real" => 0,
        "Integer" => 1,
        "Boolean" => 2,
        _ => 3,
    }
}

impl Vars {
    fn new(xml: &str) -> Vars {
        let mut of: [Vec<u32>; 4] = Default::default();
        let mut settable: [Vec<u32>; 4] = Default::default();
        let (mut inputs, mut outputs) = (Vec::new(), Vec::new());
        for v in variables(xml) {
            let k = type_index(v.ty);
            of[k].push(v.vr);
            if v.causality == "input" || v.causality == "parameter" {
                settable[k].push(v.vr);
            }
            if k == 0 && v.causality == "input" {
                inputs.push(v.vr);
            }
            if k == 0 && v.causality == "output" {
                outputs.push(v.vr);
            }
        }
        Vars {
            of,
            settable,
            inputs,
            outputs,
        }
    }
    fn known(&self, ty: usize, vr: u32) -> bool {
        self.of[ty].contains(&vr)
    }
}

// ---------------------------------------------------------------------------------------------
// The generator: a pure function of the seed and the description.

const SLOTS: u8 = 3;
const STATES: u8 = 4;
const BUFS: u8 = 3;

fn gen_vrs(r: &mut Rng, vars: &Vars, ty: usize, settable: bool) -> Vec<u32> {
    let wide = r.chance(0.2);
    let n = 1 + r.below(if wide { 6 } else { 2 });
    let pool = if settable {
        &vars.settable[ty]
    } else {
        &vars.of[ty]
    };
    (0..n)
        .map(|_| {
            if pool.is_empty() || r.chance(0.1) {
                let any = r.next() as u32;
                r.pick(&[0, u32::MAX, 1_000_000, vars.of[ty].len() as u32 + 1, any])
            } else {
                r.pick(pool)
            }
        })
        .collect()
}

/// Value references for the derivative functions: mostly inputs (or outputs), some other Reals
/// (parameters, the other direction) and unknown references.
fn gen_derivative_vrs(r: &mut Rng, vars: &Vars, input: bool) -> Vec<u32> {
    let wide = r.chance(0.2);
    let n = 1 + r.below(if wide { 6 } else { 2 });
    let pool = if input { &vars.inputs } else { &vars.outputs };
    (0..n)
        .map(|_| match r.below(20) {
            0 => r.pick(&[0, u32::MAX, 1_000_000, vars.of[0].len() as u32 + 1]),
            1 | 2 if !vars.of[0].is_empty() => r.pick(&vars.of[0]),
            _ if pool.is_empty() => r.next() as u32,
            _ => r.pick(pool),
        })
        .collect()
}

fn gen_orders(r: &mut Rng, n: usize) -> Vec<i32> {
    (0..n)
        .map(|_| r.pick(&[1, 1, 1, 1, 2, 2, 0, -1, 3, i32::MAX, i32::MIN]))
        .collect()
}

fn gen_real(r: &mut Rng) -> F {
    F(match r.below(10) {
        0..=3 => r.pick(&[0.0, 1.0, 1e-3, 0.02, 0.5, 15.0, 23.0, 4.3e5, 1e5, 8.6]),
        4 => r.pick(&[-1.0, -0.0, -1e-3, -1e300]),
        5 => r.pick(&[f64::NAN, f64::INFINITY, f64::NEG_INFINITY]),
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

fn gen_arr(r: &mut Rng) -> Arr {
    match r.below(30) {
        0 => Arr::NullVr,
        1 => Arr::NullValue,
        2 => Arr::Zero,
        _ => Arr::Ok,
    }
}

fn gen_step(r: &mut Rng) -> F {
    F(match r.below(40) {
        0..=27 => r.log_uniform(1e-4, 2e-3),
        28..=30 => r.log_uniform(1e-12, 1e-5),
        31 => r.log_uniform(2e-3, 3e-2),
        32 => 0.0,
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
    match r.below(14) {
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

/// The normal sequence of a host, on one slot.
fn happy(r: &mut Rng, vars: &Vars, out: &mut Vec<Op>) {
    let s = slot(r);
    let foreign = r.chance(0.1);
    out.push(Op::Instantiate {
        slot: s,
        name: Text::Plain,
        ty: 1,
        guid: if foreign { Guid::Foreign } else { Guid::Own },
        res: if foreign { Res::Foreign } else { Res::Own },
        cb: Cb::Logger,
        visible: 0,
        logging: r.chance(0.3) as i32,
    });
    if r.chance(0.5) {
        let vrs = gen_vrs(r, vars, 0, true);
        let vals = vrs.iter().map(|_| gen_real(r)).collect();
        out.push(Op::SetReal {
            slot: s,
            vrs,
            vals,
            arr: Arr::Ok,
        });
    }
    let stop = r.chance(0.3);
    out.push(Op::Setup {
        slot: s,
        tol_defined: 0,
        tol: F(0.0),
        start: F(if r.chance(0.8) { 0.0 } else { r.unit() * 10.0 }),
        stop_defined: stop as i32,
        stop: F(if stop { r.log_uniform(1e-3, 0.1) } else { 0.0 }),
    });
    out.push(Op::Enter { slot: s });
    out.push(Op::Exit { slot: s });
    for _ in 0..r.below(12) {
        if r.chance(0.2) && !vars.inputs.is_empty() {
            // a host interpolating its inputs (valid calls) and reading output rates
            let vrs = vec![r.pick(&vars.inputs)];
            out.push(Op::SetInputDerivatives {
                slot: s,
                vals: vec![F(r.unit() - 0.5)],
                orders: vec![1 + r.below(2) as i32],
                vrs,
                arr: Arr::Ok,
                null_order: false,
            });
        }
        if r.chance(0.2) && !vars.outputs.is_empty() {
            out.push(Op::GetOutputDerivatives {
                slot: s,
                vrs: vec![r.pick(&vars.outputs)],
                orders: vec![1],
                arr: Arr::Ok,
                null_order: false,
            });
        }
        out.push(Op::DoStep {
            slot: s,
            t: Time::Now,
            h: F(r.log_uniform(1e-4, 2e-3)),
            no_prior: 1,
        });
    }
}

/// The calls of one episode.
fn generate(seed: u64, n: usize, vars: &Vars) -> Vec<Op> {
    let mut r = Rng(seed);
    let mut out = Vec::with_capacity(n + 32);
    while out.len() < n {
        let s = slot(&mut r);
        let st = r.below(STATES as usize) as u8;
        let buf = r.below(BUFS as usize) as u8;
        let op = match r.below(100) {
            0..=4 => {
                happy(&mut r, vars, &mut out);
                continue;
            }
            5 => Op::Instantiate {
                slot: s,
                name: r.pick(&[
                    Text::Plain,
                    Text::Null,
                    Text::Empty,
                    Text::Long,
                    Text::Unicode,
                ]),
                ty: r.pick(&[1, 1, 0, 2, -1, i32::MAX]),
                guid: r.pick(&[
                    Guid::Own,
                    Guid::Foreign,
                    Guid::Wrong,
                    Guid::Null,
                    Guid::Empty,
                ]),
                res: r.pick(&[
                    Res::Own,
                    Res::OwnSlash,
                    Res::OwnShort,
                    Res::Foreign,
                    Res::Missing,
                    Res::Empty,
                    Res::Null,
                    Res::BadPercent,
                    Res::Http,
                    Res::Relative,
                ]),
                cb: r.pick(&[Cb::Logger, Cb::Logger, Cb::NoLogger, Cb::Null]),
                visible: r.pick(&[0, 1, 7]),
                logging: r.pick(&[0, 1, -3]),
            },
            6 => Op::Free { slot: s },
            7 => {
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
                    on: r.pick(&[0, 1, 1, 42]),
                    cats,
                    null_array: r.chance(0.05),
                }
            }
            8..=9 => {
                let stop_defined = r.pick(&[0, 1, 1, 5]);
                Op::Setup {
                    slot: s,
                    tol_defined: r.pick(&[0, 1]),
                    tol: r.pick(&[F(1e-6), F(0.0), F(-1.0), F(f64::NAN)]),
                    start: r.pick(&[F(0.0), F(0.0), F(1.5), F(-2.0), F(f64::NAN), F(1e300)]),
                    stop_defined,
                    stop: r.pick(&[F(0.01), F(0.05), F(10.0), F(0.0), F(-1.0), F(f64::INFINITY)]),
                }
            }
            10..=11 => Op::Enter { slot: s },
            12..=13 => Op::Exit { slot: s },
            14 => Op::Terminate { slot: s },
            15 | 17 => Op::Reset { slot: s },
            16 => Op::CancelStep { slot: s },
            18..=27 => Op::GetReal {
                slot: s,
                vrs: gen_vrs(&mut r, vars, 0, false),
                arr: gen_arr(&mut r),
            },
            28..=29 => Op::GetInteger {
                slot: s,
                vrs: gen_vrs(&mut r, vars, 1, false),
                arr: gen_arr(&mut r),
            },
            30..=31 => Op::GetBoolean {
                slot: s,
                vrs: gen_vrs(&mut r, vars, 2, false),
                arr: gen_arr(&mut r),
            },
            32 => Op::GetString {
                slot: s,
                vrs: gen_vrs(&mut r, vars, 3, false),
                arr: gen_arr(&mut r),
            },
            33..=40 => {
                let vrs = gen_vrs(&mut r, vars, 0, true);
                let vals = vrs.iter().map(|_| gen_real(&mut r)).collect();
                Op::SetReal {
                    slot: s,
                    vrs,
                    vals,
                    arr: gen_arr(&mut r),
                }
            }
            41..=42 => {
                let vrs = gen_vrs(&mut r, vars, 1, true);
                let vals = vrs
                    .iter()
                    .map(|_| r.pick(&[0, 1, 2, 3, 5, 9, -1, i32::MAX, i32::MIN]))
                    .collect();
                Op::SetInteger {
                    slot: s,
                    vrs,
                    vals,
                    arr: gen_arr(&mut r),
                }
            }
            43..=44 => {
                let vrs = gen_vrs(&mut r, vars, 2, true);
                let vals = vrs
                    .iter()
                    .map(|_| r.pick(&[0, 1, 0, 1, 2, -1, i32::MAX, 255]))
                    .collect();
                Op::SetBoolean {
                    slot: s,
                    vrs,
                    vals,
                    arr: gen_arr(&mut r),
                }
            }
            45 => {
                let vrs = gen_vrs(&mut r, vars, 3, true);
                let vals = vrs
                    .iter()
                    .map(|_| r.pick(&[Some("x".to_string()), Some(String::new()), None]))
                    .collect();
                Op::SetString {
                    slot: s,
                    vrs,
                    vals,
                    arr: gen_arr(&mut r),
                }
            }
            46..=49 => Op::GetState { slot: s, state: st },
            50..=52 => Op::SetState { slot: s, state: st },
            53 => Op::FreeState { slot: s, state: st },
            54 => Op::StateSize {
                slot: s,
                state: st,
                null_out: r.chance(0.1),
            },
            55..=57 => Op::Serialize {
                slot: s,
                state: st,
                buf,
                delta: r.pick(&[0, 0, 0, 0, -1, 1, i32::MIN]),
            },
            58..=62 => Op::DeSerialize {
                slot: s,
                buf,
                mutation: gen_mutation(&mut r),
                state: st,
                null_state: r.chance(0.03),
            },
            63 => Op::DirectionalDerivative {
                slot: s,
                n: r.below(3) as u8,
            },
            64 => {
                let vrs = gen_derivative_vrs(&mut r, vars, true);
                let orders = gen_orders(&mut r, vrs.len());
                // small rates mostly, so that the following steps stay in range
                let vals = vrs
                    .iter()
                    .map(|_| {
                        if r.chance(0.6) {
                            F(r.unit() * 2.0 - 1.0)
                        } else {
                            gen_real(&mut r)
                        }
                    })
                    .collect();
                Op::SetInputDerivatives {
                    slot: s,
                    vrs,
                    orders,
                    vals,
                    arr: gen_arr(&mut r),
                    null_order: r.chance(0.03),
                }
            }
            65 => {
                let vrs = gen_derivative_vrs(&mut r, vars, false);
                let orders = gen_orders(&mut r, vrs.len());
                Op::GetOutputDerivatives {
                    slot: s,
                    vrs,
                    orders,
                    arr: gen_arr(&mut r),
                    null_order: r.chance(0.03),
                }
            }
            66..=67 => Op::GetStatus {
                slot: s,
                which: r.below(5) as u8,
                kind: r.pick(&[0, 1, 2, 3, -1, 4, i32::MAX]),
                null: r.chance(0.2),
            },
            68 => r.pick(&[Op::GetTypesPlatform, Op::GetVersion]),
            _ => Op::DoStep {
                slot: s,
                t: match r.below(20) {
                    0 => Time::NowRounded,
                    1 => Time::Given(r.pick(&[F(0.0), F(-1.0), F(f64::NAN), F(1e9), F(0.5)])),
                    _ => Time::Now,
                },
                h: gen_step(&mut r),
                no_prior: r.pick(&[0, 1, 1, 3]),
            },
        };
        out.push(op);
    }
    out.truncate(n);
    out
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
    c: Comp,
    phase: Phase,
    time: f64,
    stop: Option<f64>,
    logger: bool,
    /// The host's picture of the instance's log filter.
    filter: Filter,
    model: Model,
}

#[derive(Clone, Copy)]
struct Meta {
    phase: Phase,
    time: f64,
    /// The stop time: part of the FMU state.
    stop: Option<f64>,
    model: Model,
}

struct Exec<'a> {
    api: &'a Api,
    job: &'a Job,
    vars: Vars,
    foreign_vars: Vars,
    log: Box<Log>,
    cb_logger: Box<CallbackFunctions>,
    cb_nolog: Box<CallbackFunctions>,
    slots: Vec<Option<Slot>>,
    states: Vec<(*mut c_void, Option<Meta>)>,
    bufs: Vec<Option<(Vec<u8>, Meta)>>,
    calls: u64,
    hist: [u64; 6],
    slowest: (f64, usize),
    effect: Effect,
}

/// What a successful call does to the host's picture of the instance, beyond its state.
#[derive(Clone, Copy)]
enum Effect {
    None,
    Setup {
        start: f64,
        stop: Option<f64>,
    },
    Step {
        t: f64,
        h: f64,
    },
    Restore(Meta),
    /// The call whose status the op reports is this one.
    Named(Call),
}

/// A broken invariant.
struct Violation(String);

type Res2 = Result<(), Violation>;

fn text(t: Text) -> Option<CString> {
    match t {
        Text::Null => None,
        Text::Empty => Some(CString::new("").unwrap()),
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
        Op::Setup { .. } => Call::SetupExperiment,
        Op::Enter { .. } => Call::EnterInitializationMode,
        Op::Exit { .. } => Call::ExitInitializationMode,
        Op::Terminate { .. } => Call::Terminate,
        Op::Reset { .. } => Call::Reset,
        Op::CancelStep { .. } => Call::CancelStep,
        Op::GetReal { .. } => Call::GetReal,
        Op::GetInteger { .. } => Call::GetInteger,
        Op::GetBoolean { .. } => Call::GetBoolean,
        Op::GetString { .. } => Call::GetString,
        Op::SetReal { .. } => Call::SetReal,
        Op::SetInteger { .. } => Call::SetInteger,
        Op::SetBoolean { .. } => Call::SetBoolean,
        Op::SetString { .. } => Call::SetString,
        Op::GetState { .. } => Call::GetFmuState,
        Op::SetState { .. } => Call::SetFmuState,
        Op::FreeState { .. } => Call::FreeFmuState,
        Op::StateSize { .. } => Call::SerializedFmuStateSize,
        Op::Serialize { .. } => Call::SerializeFmuState,
        Op::DeSerialize { .. } => Call::DeSerializeFmuState,
        Op::DirectionalDerivative { .. } => Call::GetDirectionalDerivative,
        Op::SetInputDerivatives { .. } => Call::SetRealInputDerivatives,
        Op::GetOutputDerivatives { .. } => Call::GetRealOutputDerivatives,
        Op::DoStep { .. } => Call::DoStep,
        Op::GetStatus { which, .. } => [
            Call::GetStatus,
            Call::GetRealStatus,
            Call::GetIntegerStatus,
            Call::GetBooleanStatus,
            Call::GetStringStatus,
        ][*which as usize % 5],
        _ => return None,
    })
}

fn slot_of(op: &Op) -> Option<u8> {
    let s = serde_json::to_value(op).ok()?;
    let (_, v) = s.as_object()?.iter().next()?;
    v.get("slot")?.as_u64().map(|x| x as u8)
}

impl<'a> Exec<'a> {
    fn new(api: &'a Api, job: &'a Job) -> Exec<'a> {
        let log = Box::<Log>::default();
        let cb_logger = Box::new(callbacks(&log));
        let mut cb_nolog = Box::new(callbacks(&log));
        cb_nolog.logger = None;
        Exec {
            api,
            job,
            vars: Vars::new(&job.fmu.xml),
            foreign_vars: Vars::new(&job.foreign.xml),
            log,
            cb_logger,
            cb_nolog,
            slots: (0..SLOTS).map(|_| None).collect(),
            states: (0..STATES).map(|_| (std::ptr::null_mut(), None)).collect(),
            bufs: (0..BUFS).map(|_| None).collect(),
            calls: 0,
            hist: [0; 6],
            slowest: (0.0, 0),
            effect: Effect::None,
        }
    }

    fn comp(&self, s: u8) -> Comp {
        self.slots[s as usize]
            .as_ref()
            .map_or(std::ptr::null_mut(), |x| x.c)
    }

    /// Count a call's status and check that it is one.
    fn status(&mut self, what: &str, st: c_int) -> Result<c_int, Violation> {
        self.calls += 1;
        if !(0..=4).contains(&st) {
            return Err(Violation(format!(
                "{what} returned {st}, not an fmi2Status (0..=4)"
            )));
        }
        self.hist[st as usize] += 1;
        Ok(st)
    }

    /// Checks on what was logged during the call that returned `st` on slot `s`.
    fn check_log(&self, function: &str, s: Option<u8>, st: c_int) -> Res2 {
        if *self.log.bad_format.lock().unwrap() {
            return Err(Violation(format!(
                "{function}: the logger was called without \"%s\" or with a NULL category"
            )));
        }
        let lines = self.log.lines.lock().unwrap().clone();
        if let Some((_, _, m)) = lines.iter().find(|(_, _, m)| m.contains("(panic)")) {
            return Err(Violation(format!("{function}: a panic was caught: {m}")));
        }
        let slot = s.and_then(|s| self.slots[s as usize].as_ref());
        if let Some(sl) = slot {
            if let Some(l) = lines
                .iter()
                .find(|(x, c, _)| matches!(*x, OK | 1 | DISCARD) && !sl.filter.passes(c))
            {
                return Err(Violation(format!(
                    "{function}: a message of status {} in category {} with that category off (loggingOn / fmi2SetDebugLogging, FMI 2.0.4 §2.1.5): {l:?}",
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

    fn run(&mut self, i: usize, op: &Op) -> Res2 {
        self.log.clear();
        *self.log.bad_format.lock().unwrap() = false;
        let t0 = Instant::now();
        let r = self.exec(op);
        let dt = t0.elapsed().as_secs_f64();
        // the slowest call apart from instantiation and initialization (which build the model)
        if dt > self.slowest.0
            && !matches!(
                op,
                Op::Instantiate { .. } | Op::Setup { .. } | Op::Enter { .. } | Op::Exit { .. }
            )
        {
            self.slowest = (dt, i);
        }
        r
    }

    fn exec(&mut self, op: &Op) -> Res2 {
        // The state-table expectation for calls on an instance.
        let (call, s) = (call_of(op), slot_of(op));
        let before = s.and_then(|s| self.slots[s as usize].as_ref().map(|x| x.phase));
        self.effect = Effect::None;
        let st = unsafe { self.dispatch(op)? };
        let (Some(mut call), Some(s), Some(st)) = (call, s, st) else {
            return Ok(());
        };
        if let Effect::Named(c) = self.effect {
            call = c;
        }
        let illegal = before.is_some_and(|p| !call.allowed_in(p));
        let f = call.name();
        let Some(sl) = self.slots[s as usize].as_ref() else {
            // NULL instance: nothing to log through; it must be an error.
            if st != ERROR {
                return Err(Violation(format!("{f} on a NULL instance returned {st}")));
            }
            return Ok(());
        };
        let logger = sl.logger;
        self.check_log(f, Some(s), st)?;
        if illegal {
            let lines = self.log.text();
            if st != ERROR || (logger && !lines.contains(&format!("{f}: illegal call sequence"))) {
                return Err(Violation(format!(
                    "{f} in state {} is not allowed but returned {st}: {lines}",
                    before.unwrap()
                )));
            }
            return Ok(());
        }
        let effect = std::mem::replace(&mut self.effect, Effect::None);
        let sl = self.slots[s as usize].as_mut().unwrap();
        match st {
            ERROR => sl.phase = Phase::Error,
            4 => sl.phase = Phase::Fatal,
            DISCARD if call == Call::DoStep => {
                sl.phase = Phase::StepFailed;
                let mut tl = f64::NAN;
                let st2 = unsafe { (self.api.get_real_status)(sl.c, 2, &mut tl) };
                self.calls += 1;
                if st2 != OK || !tl.is_finite() {
                    return Err(Violation(format!(
                        "after fmi2Discard, fmi2GetRealStatus(fmi2LastSuccessfulTime) returned {st2}, {tl}"
                    )));
                }
                self.slots[s as usize].as_mut().unwrap().time = tl;
            }
            OK => match call {
                Call::EnterInitializationMode => sl.phase = Phase::InitializationMode,
                Call::ExitInitializationMode => sl.phase = Phase::StepComplete,
                Call::Terminate => sl.phase = Phase::Terminated,
                Call::Reset => {
                    sl.phase = Phase::Instantiated;
                    sl.time = 0.0;
                    sl.stop = None;
                }
                Call::DoStep => {
                    if let Effect::Step { t, h } = effect {
                        sl.time = t + h;
                    }
                }
                Call::SetupExperiment => {
                    if let Effect::Setup { start, stop } = effect {
                        sl.time = start;
                        sl.stop = stop;
                    }
                }
                Call::SetFmuState => {
                    if let Effect::Restore(m) = effect {
                        sl.phase = m.phase;
                        sl.time = m.time;
                        sl.stop = m.stop;
                    }
                }
                _ => {}
            },
            _ => {}
        }
        Ok(())
    }

    /// Run one op; Some(status) of its main call on its slot.
    unsafe fn dispatch(&mut self, op: &Op) -> Result<Option<c_int>, Violation> {
        let a = self.api;
        let job = self.job;
        Ok(Some(match op {
            Op::GetTypesPlatform | Op::GetVersion => {
                let p = unsafe {
                    if *op == Op::GetTypesPlatform {
                        (a.get_types_platform)()
                    } else {
                        (a.get_version)()
                    }
                };
                self.calls += 1;
                let s = unsafe { std::ffi::CStr::from_ptr(p) }
                    .to_str()
                    .unwrap_or("");
                if !(s == "default" || s == "2.0") {
                    return Err(Violation(format!("{op:?} gave \"{s}\"")));
                }
                return Ok(None);
            }
            Op::Instantiate {
                slot,
                name,
                ty,
                guid,
                res,
                cb,
                visible,
                logging,
            } => {
                if self.slots[*slot as usize].is_some() {
                    unsafe { (a.free)(self.comp(*slot)) };
                    self.calls += 1;
                    self.slots[*slot as usize] = None;
                    self.log.clear();
                }
                let n = text(*name);
                let g = match guid {
                    Guid::Own => Some(CString::new(job.fmu.guid.clone()).unwrap()),
                    Guid::Foreign => Some(CString::new(job.foreign.guid.clone()).unwrap()),
                    Guid::Wrong => {
                        Some(CString::new("{00000000-0000-0000-0000-000000000000}").unwrap())
                    }
                    Guid::Null => None,
                    Guid::Empty => Some(CString::new("").unwrap()),
                };
                let own = job.fmu.uri();
                let uri = match res {
                    Res::Own => Some(own.clone()),
                    Res::OwnSlash => Some(format!("{own}/")),
                    Res::OwnShort => Some(own.replacen("file://", "file:", 1)),
                    Res::Foreign => Some(job.foreign.uri()),
                    Res::Missing => Some("file:///nonexistent/piezoflag/resources".into()),
                    Res::Empty => Some(String::new()),
                    Res::Null => None,
                    Res::BadPercent => Some("file:///x/%zz".into()),
                    Res::Http => Some("http://example.com/resources".into()),
                    Res::Relative => Some("resources".into()),
                };
                let u = uri.map(|u| CString::new(u).unwrap());
                let cbp: *const CallbackFunctions = match cb {
                    Cb::Logger => &*self.cb_logger,
                    Cb::NoLogger => &*self.cb_nolog,
                    Cb::Null => std::ptr::null(),
                };
                let c = unsafe {
                    (a.instantiate)(ptr(&n), *ty, ptr(&g), ptr(&u), cbp, *visible, *logging)
                };
                self.calls += 1;
                let name_ok = matches!(name, Text::Plain | Text::Long | Text::Unicode);
                let own_res = matches!(res, Res::Own | Res::OwnSlash | Res::OwnShort);
                let model = match (guid, res) {
                    (Guid::Own, _) if own_res => Some(Model::Own),
                    (Guid::Foreign, Res::Foreign) => Some(Model::Foreign),
                    _ => None,
                };
                let valid = name_ok && *ty == 1 && *cb != Cb::Null && model.is_some();
                if valid == c.is_null() {
                    return Err(Violation(format!(
                        "fmi2Instantiate with valid = {valid} returned {c:?}: {}",
                        self.log.text()
                    )));
                }
                if c.is_null() {
                    if *cb == Cb::Logger && !self.log.contains("fmi2Instantiate: ") {
                        return Err(Violation(format!(
                            "fmi2Instantiate returned NULL without a reason: {}",
                            self.log.text()
                        )));
                    }
                    return Ok(None);
                }
                self.slots[*slot as usize] = Some(Slot {
                    c,
                    phase: Phase::Instantiated,
                    time: 0.0,
                    stop: None,
                    logger: *cb == Cb::Logger,
                    filter: Filter::new(*logging != 0),
                    model: model.unwrap(),
                });
                self.check_log("fmi2Instantiate", Some(*slot), OK)?;
                return Ok(None);
            }
            Op::Free { slot } => {
                let c = self.comp(*slot);
                unsafe { (a.free)(c) };
                self.calls += 1;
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
                let p = if *null_array {
                    std::ptr::null()
                } else {
                    ps.as_ptr()
                };
                let n = if *null_array { 1 } else { ps.len() };
                let st = unsafe { (a.set_debug_logging)(self.comp(*slot), *on, n, p) };
                let st = self.status("fmi2SetDebugLogging", st)?;
                if st == OK
                    && let Some(sl) = self.slots[*slot as usize].as_mut()
                {
                    sl.filter.set(*on != 0, cats);
                }
                st
            }
            Op::Setup {
                slot,
                tol_defined,
                tol,
                start,
                stop_defined,
                stop,
            } => {
                let st = unsafe {
                    (a.setup)(
                        self.comp(*slot),
                        *tol_defined,
                        tol.0,
                        start.0,
                        *stop_defined,
                        stop.0,
                    )
                };
                let st = self.status("fmi2SetupExperiment", st)?;
                if st == OK && !(start.0.is_finite() && (*stop_defined == 0 || stop.0 >= start.0)) {
                    return Err(Violation(format!(
                        "fmi2SetupExperiment accepted startTime = {}, stopTime = {}",
                        start.0, stop.0
                    )));
                }
                self.effect = Effect::Setup {
                    start: start.0,
                    stop: (*stop_defined != 0).then_some(stop.0),
                };
                st
            }
            Op::Enter { slot }
            | Op::Exit { slot }
            | Op::Terminate { slot }
            | Op::Reset { slot }
            | Op::CancelStep { slot } => {
                let c = self.comp(*slot);
                let f = match op {
                    Op::Enter { .. } => a.enter,
                    Op::Exit { .. } => a.exit,
                    Op::Terminate { .. } => a.terminate,
                    Op::Reset { .. } => a.reset,
                    _ => a.cancel_step,
                };
                let st = unsafe { f(c) };
                let st = self.status("state transition", st)?;
                if st == OK && matches!(op, Op::CancelStep { .. }) {
                    return Err(Violation("fmi2CancelStep returned fmi2OK".into()));
                }
                st
            }
            Op::GetReal { slot, vrs, arr }
            | Op::GetInteger { slot, vrs, arr }
            | Op::GetBoolean { slot, vrs, arr }
            | Op::GetString { slot, vrs, arr } => {
                let ty = match op {
                    Op::GetReal { .. } => 0,
                    Op::GetInteger { .. } => 1,
                    Op::GetBoolean { .. } => 2,
                    _ => 3,
                };
                let n = if *arr == Arr::Zero { 0 } else { vrs.len() };
                let vp = if matches!(arr, Arr::NullVr | Arr::Zero) {
                    std::ptr::null()
                } else {
                    vrs.as_ptr()
                };
                let null_out = matches!(arr, Arr::NullValue | Arr::Zero);
                let c = self.comp(*slot);
                let mut reals = vec![0.0f64; vrs.len()];
                let mut ints = vec![-77 as c_int; vrs.len()];
                let mut strs = vec![std::ptr::null::<c_char>(); vrs.len()];
                let st = unsafe {
                    match ty {
                        0 => (a.get_real)(
                            c,
                            vp,
                            n,
                            if null_out {
                                std::ptr::null_mut()
                            } else {
                                reals.as_mut_ptr()
                            },
                        ),
                        1 => (a.get_integer)(
                            c,
                            vp,
                            n,
                            if null_out {
                                std::ptr::null_mut()
                            } else {
                                ints.as_mut_ptr()
                            },
                        ),
                        2 => (a.get_boolean)(
                            c,
                            vp,
                            n,
                            if null_out {
                                std::ptr::null_mut()
                            } else {
                                ints.as_mut_ptr()
                            },
                        ),
                        _ => (a.get_string)(
                            c,
                            vp,
                            n,
                            if null_out {
                                std::ptr::null_mut()
                            } else {
                                strs.as_mut_ptr()
                            },
                        ),
                    }
                };
                let st = self.status("fmi2GetXXX", st)?;
                self.check_values(*slot, ty, vrs, n, st)?;
                if st == OK && n > 0 {
                    if ty == 0 && reals.iter().any(|v| !v.is_finite()) {
                        return Err(Violation(format!("fmi2GetReal {vrs:?} gave {reals:?}")));
                    }
                    if ty == 2 && ints.iter().any(|v| !(*v == 0 || *v == 1)) {
                        return Err(Violation(format!("fmi2GetBoolean {vrs:?} gave {ints:?}")));
                    }
                }
                st
            }
            Op::SetReal {
                slot,
                vrs,
                vals,
                arr,
            } => {
                let v: Vec<f64> = vals.iter().map(|x| x.0).collect();
                let (n, vp, xp) = self.arrays(arr, vrs, &v);
                let st = unsafe { (a.set_real)(self.comp(*slot), vp, n, xp) };
                let st = self.status("fmi2SetReal", st)?;
                self.check_values(*slot, 0, vrs, n, st)?;
                if st == OK && v[..n].iter().any(|x| !x.is_finite()) {
                    return Err(Violation(format!("fmi2SetReal {vrs:?} accepted {vals:?}")));
                }
                st
            }
            Op::SetInteger {
                slot,
                vrs,
                vals,
                arr,
            }
            | Op::SetBoolean {
                slot,
                vrs,
                vals,
                arr,
            } => {
                let boolean = matches!(op, Op::SetBoolean { .. });
                let (n, vp, xp) = self.arrays(arr, vrs, vals);
                let c = self.comp(*slot);
                let st = unsafe {
                    if boolean {
                        (a.set_boolean)(c, vp, n, xp)
                    } else {
                        (a.set_integer)(c, vp, n, xp)
                    }
                };
                let st = self.status("fmi2SetInteger/Boolean", st)?;
                self.check_values(*slot, if boolean { 2 } else { 1 }, vrs, n, st)?;
                if st == OK && boolean && vals[..n].iter().any(|x| !(*x == 0 || *x == 1)) {
                    return Err(Violation(format!(
                        "fmi2SetBoolean {vrs:?} accepted {vals:?}"
                    )));
                }
                st
            }
            Op::SetString {
                slot,
                vrs,
                vals,
                arr,
            } => {
                let cs: Vec<Option<CString>> = vals
                    .iter()
                    .map(|c| c.as_ref().map(|c| CString::new(c.as_str()).unwrap()))
                    .collect();
                let ps: Vec<*const c_char> = cs.iter().map(ptr).collect();
                let (n, vp, xp) = self.arrays(arr, vrs, &ps);
                let st = unsafe { (a.set_string)(self.comp(*slot), vp, n, xp) };
                let st = self.status("fmi2SetString", st)?;
                self.check_values(*slot, 3, vrs, n, st)?;
                st
            }
            Op::GetState { slot, state } => {
                let meta = self.meta(*slot);
                let c = self.comp(*slot);
                let p = &mut self.states[*state as usize].0;
                let st = unsafe { (a.get_state)(c, p) };
                let st = self.status("fmi2GetFMUstate", st)?;
                if st == OK {
                    if self.states[*state as usize].0.is_null() {
                        return Err(Violation("fmi2GetFMUstate: OK and NULL".into()));
                    }
                    self.states[*state as usize].1 = meta;
                }
                st
            }
            Op::SetState { slot, state } => {
                let (p, meta) = self.states[*state as usize];
                let st = unsafe { (a.set_state)(self.comp(*slot), p) };
                let st = self.status("fmi2SetFMUstate", st)?;
                if let Some(sl) = self.slots[*slot as usize].as_ref()
                    && st == OK
                {
                    let Some(m) = meta else {
                        return Err(Violation("fmi2SetFMUstate(NULL) returned fmi2OK".into()));
                    };
                    if m.model != sl.model {
                        return Err(Violation(format!(
                            "fmi2SetFMUstate accepted a state of the {:?} model into an instance of the {:?} one",
                            m.model, sl.model
                        )));
                    }
                    self.effect = Effect::Restore(m);
                }
                st
            }
            Op::FreeState { slot, state } => {
                let c = self.comp(*slot);
                let p = &mut self.states[*state as usize].0;
                let st = unsafe { (a.free_state)(c, p) };
                let st = self.status("fmi2FreeFMUstate", st)?;
                if st == OK {
                    if !self.states[*state as usize].0.is_null() {
                        return Err(Violation(
                            "fmi2FreeFMUstate: OK but the pointer is not NULL".into(),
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
                let st = unsafe {
                    (a.state_size)(self.comp(*slot), self.states[*state as usize].0, out)
                };
                self.status("fmi2SerializedFMUstateSize", st)?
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
                let st = self.status("fmi2SerializedFMUstateSize", st)?;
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
                let st2 = self.status("fmi2SerializeFMUstate", st2)?;
                if st2 == OK {
                    if size != n {
                        return Err(Violation(format!(
                            "fmi2SerializeFMUstate accepted size {size}, the state has {n} bytes"
                        )));
                    }
                    b.truncate(size);
                    self.bufs[*buf as usize] = Some((b, meta.expect("a state was serialized")));
                }
                // Checked as fmi2SerializeFMUstate by `exec`.
                st2
            }
            Op::DeSerialize {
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
                let st = self.status("fmi2DeSerializeFMUstate", st)?;
                if st == OK {
                    let sl = self.slots[*slot as usize].as_ref().unwrap();
                    if !exact {
                        return Err(Violation(format!(
                            "fmi2DeSerializeFMUstate accepted changed bytes ({mutation:?})"
                        )));
                    }
                    if meta.model != sl.model {
                        return Err(Violation(
                            "fmi2DeSerializeFMUstate accepted a state of another model".into(),
                        ));
                    }
                    self.states[*state as usize].1 = Some(meta);
                }
                st
            }
            Op::DirectionalDerivative { slot, n } => {
                let k = *n as usize;
                let vr = vec![1u32; k];
                let dv = vec![1.0f64; k];
                let mut out = vec![0.0f64; k];
                let st = unsafe {
                    (a.get_directional_derivative)(
                        self.comp(*slot),
                        vr.as_ptr(),
                        k,
                        vr.as_ptr(),
                        k,
                        dv.as_ptr(),
                        out.as_mut_ptr(),
                    )
                };
                self.unsupported("fmi2GetDirectionalDerivative", st)?
            }
            Op::SetInputDerivatives {
                slot,
                vrs,
                orders,
                vals,
                arr,
                null_order,
            } => {
                let v: Vec<f64> = vals.iter().map(|x| x.0).collect();
                let (n, vp, xp) = self.arrays(arr, vrs, &v);
                let op_ = if *null_order {
                    std::ptr::null()
                } else {
                    orders.as_ptr()
                };
                let st =
                    unsafe { (a.set_real_input_derivatives)(self.comp(*slot), vp, n, op_, xp) };
                let st = self.status("fmi2SetRealInputDerivatives", st)?;
                self.check_derivatives(*slot, true, vrs, orders, n, st)?;
                if st == OK && v[..n].iter().any(|x| !x.is_finite()) {
                    return Err(Violation(format!(
                        "fmi2SetRealInputDerivatives {vrs:?} accepted {vals:?}"
                    )));
                }
                if st == OK && n > 0 && *null_order {
                    return Err(Violation(
                        "fmi2SetRealInputDerivatives accepted a NULL order array".into(),
                    ));
                }
                st
            }
            Op::GetOutputDerivatives {
                slot,
                vrs,
                orders,
                arr,
                null_order,
            } => {
                let mut out = vec![0.0f64; vrs.len()];
                let n = if *arr == Arr::Zero { 0 } else { vrs.len() };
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
                let op_ = if *null_order {
                    std::ptr::null()
                } else {
                    orders.as_ptr()
                };
                let st =
                    unsafe { (a.get_real_output_derivatives)(self.comp(*slot), vp, n, op_, xp) };
                let st = self.status("fmi2GetRealOutputDerivatives", st)?;
                self.check_derivatives(*slot, false, vrs, orders, n, st)?;
                if st == OK && n > 0 && *null_order {
                    return Err(Violation(
                        "fmi2GetRealOutputDerivatives accepted a NULL order array".into(),
                    ));
                }
                if st == OK && out[..n].iter().any(|x| !x.is_finite()) {
                    return Err(Violation(format!(
                        "fmi2GetRealOutputDerivatives {vrs:?} gave {out:?}"
                    )));
                }
                st
            }
            Op::GetStatus {
                slot,
                which,
                kind,
                null,
            } => {
                let c = self.comp(*slot);
                let mut i: c_int = 0;
                let mut r = 0.0f64;
                let mut s: *const c_char = std::ptr::null();
                let st = unsafe {
                    match which % 5 {
                        0 => (a.get_status)(
                            c,
                            *kind,
                            if *null { std::ptr::null_mut() } else { &mut i },
                        ),
                        1 => (a.get_real_status)(
                            c,
                            *kind,
                            if *null { std::ptr::null_mut() } else { &mut r },
                        ),
                        2 => (a.get_integer_status)(
                            c,
                            *kind,
                            if *null { std::ptr::null_mut() } else { &mut i },
                        ),
                        3 => (a.get_boolean_status)(
                            c,
                            *kind,
                            if *null { std::ptr::null_mut() } else { &mut i },
                        ),
                        _ => (a.get_string_status)(
                            c,
                            *kind,
                            if *null { std::ptr::null_mut() } else { &mut s },
                        ),
                    }
                };
                let st = self.status("fmi2GetXXXStatus", st)?;
                if st == OK && which % 5 == 1 && !r.is_finite() {
                    return Err(Violation(format!("fmi2GetRealStatus gave {r}")));
                }
                st
            }
            Op::DoStep {
                slot,
                t,
                h,
                no_prior,
            } => {
                let now = self.slots[*slot as usize].as_ref().map_or(0.0, |s| s.time);
                let t = match t {
                    Time::Now => now,
                    Time::NowRounded => now + now.abs() * 4.0 * f64::EPSILON,
                    Time::Given(x) => x.0,
                };
                let st = unsafe { (a.do_step)(self.comp(*slot), t, h.0, *no_prior) };
                let st = self.status("fmi2DoStep", st)?;
                if let Some(sl) = self.slots[*slot as usize].as_ref() {
                    let past_stop = sl
                        .stop
                        .is_some_and(|stop| t + h.0 - stop > 1e-9 * stop.abs().max(h.0));
                    let time_ok =
                        t.is_finite() && (t - sl.time).abs() <= 1e-9 * sl.time.abs().max(1.0);
                    if st == OK && (past_stop || !time_ok || !(h.0.is_finite() && h.0 > 0.0)) {
                        return Err(Violation(format!(
                            "fmi2DoStep(t = {t:e}, h = {:e}) returned fmi2OK at FMU time {:e} with stop time {:?}",
                            h.0, sl.time, sl.stop
                        )));
                    }
                }
                self.effect = Effect::Step { t, h: h.0 };
                st
            }
        }))
    }

    fn meta(&self, slot: u8) -> Option<Meta> {
        self.slots[slot as usize].as_ref().map(|s| Meta {
            phase: s.phase,
            time: s.time,
            stop: s.stop,
            model: s.model,
        })
    }

    fn arrays<T>(&self, arr: &Arr, vrs: &[u32], vals: &[T]) -> (usize, *const u32, *const T) {
        let n = if *arr == Arr::Zero { 0 } else { vrs.len() };
        let vp = if matches!(arr, Arr::NullVr | Arr::Zero) {
            std::ptr::null()
        } else {
            vrs.as_ptr()
        };
        let xp = if matches!(arr, Arr::NullValue | Arr::Zero) {
            std::ptr::null()
        } else {
            vals.as_ptr()
        };
        (n, vp, xp)
    }

    /// Never fmi2OK with an unknown value reference among the first `n`.
    fn check_values(&self, slot: u8, ty: usize, vrs: &[u32], n: usize, st: c_int) -> Res2 {
        let Some(sl) = self.slots[slot as usize].as_ref() else {
            return Ok(());
        };
        let vars = match sl.model {
            Model::Own => &self.vars,
            Model::Foreign => &self.foreign_vars,
        };
        if st == OK
            && let Some(vr) = vrs[..n].iter().find(|&&vr| !vars.known(ty, vr))
        {
            return Err(Violation(format!(
                "type {ty}: fmi2OK for the unknown value reference {vr} (vrs {vrs:?})"
            )));
        }
        Ok(())
    }

    /// Never fmi2OK for a reference that is not a Real input (`input`) or output among the first
    /// `n`, or an order outside 1..=2 (inputs) or 1..=1 (outputs, maxOutputDerivativeOrder).
    fn check_derivatives(
        &self,
        slot: u8,
        input: bool,
        vrs: &[u32],
        orders: &[i32],
        n: usize,
        st: c_int,
    ) -> Res2 {
        let Some(sl) = self.slots[slot as usize].as_ref() else {
            return Ok(());
        };
        if st != OK {
            return Ok(());
        }
        let vars = match sl.model {
            Model::Own => &self.vars,
            Model::Foreign => &self.foreign_vars,
        };
        let (pool, max) = if input {
            (&vars.inputs, 2)
        } else {
            (&vars.outputs, 1)
        };
        for (vr, order) in vrs[..n].iter().zip(&orders[..n]) {
            if !pool.contains(vr) || !(1..=max).contains(order) {
                return Err(Violation(format!(
                    "fmi2OK for the derivative of order {order} of vr {vr} (input: {input}; vrs {vrs:?}, orders {orders:?})"
                )));
            }
        }
        Ok(())
    }

    fn unsupported(&mut self, f: &str, st: c_int) -> Result<c_int, Violation> {
        let st = self.status(f, st)?;
        if st == OK {
            return Err(Violation(format!("{f} (not provided) returned fmi2OK")));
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
    }
    Some(v)
}

/// Child side: run the job named by [`ENV_CHILD`], print one line per op (`<index> <calls>`)
/// and a summary; exit 3 on a broken invariant.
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
                let _ = writeln!(o, "VIOLATION {i} {v}");
                let _ = o.flush();
                std::process::exit(3);
            }
        }
    }
    ex.finish();
    let _ = writeln!(
        out.lock(),
        "SUMMARY {} {} {} {} {} {} {:.6} {}",
        ex.calls,
        ex.hist[0],
        ex.hist[1],
        ex.hist[2],
        ex.hist[3],
        ex.hist[4],
        ex.slowest.0,
        ex.slowest.1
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

#[derive(Debug, Clone, PartialEq)]
struct Totals {
    episodes: u64,
    calls: u64,
    hist: [u64; 5],
    slowest: (f64, u64, usize),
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
    let dir = scratch(&format!("fuzz_jobs_{name}_{}", std::process::id()));
    let vars = Vars::new(&fmu.xml);
    let mut tot = Totals {
        episodes: 0,
        calls: 0,
        hist: [0; 5],
        slowest: (0.0, 0, 0),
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
        let o = run_child(&job, ENV_CHILD, &dir, timeout);
        match o {
            Outcome::Passed {
                calls,
                hist,
                slowest,
                ..
            } => {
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
                    "fuzz {name}: episode seed {seed:#x} failed: {failure:?}\n\
                     reproducer ({} of {} calls, shrunk; it gives {again:?}):\n{listing}\
                     replay: {ENV_CHILD}={} cargo test --release --test fmi_fuzz -- --exact fuzz_child --nocapture",
                    small.ops.len(),
                    job.ops.len(),
                    repro.display()
                );
            }
        }
        episode += 1;
    }
    println!(
        "fuzz {name}: {} episodes, {} calls in {:.1} s; status OK {} / Warning {} / Discard {} / Error {} / Fatal {}; crashes 0, hangs 0, violations 0; slowest call (instantiation and initialization apart) {:.1} ms: {} (seed {:#x}, op {})",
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
        let base = scratch(&format!("fuzz_fmus_{}", std::process::id()));
        let default = ModelDefinition::default_model();
        let partly = ModelDefinition::from_toml(include_str!("../examples/partly_covered.toml"))
            .expect("partly covered model");
        Fmus {
            voltage: FmuRef::of(&export_unpacked(
                &default,
                PortMode::Voltage,
                &base.join("voltage"),
            )),
            current: FmuRef::of(&export_unpacked(
                &default,
                PortMode::Current,
                &base.join("current"),
            )),
            partly: FmuRef::of(&export_unpacked(
                &partly,
                PortMode::Voltage,
                &base.join("partly"),
            )),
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

/// The generator is a pure function of the seed: a reproducer is the seed.
#[test]
fn the_generator_is_deterministic_and_covers_every_function() {
    let f = fmus();
    let vars = Vars::new(&f.voltage.xml);
    let a = generate(7, 3000, &vars);
    assert!(a == generate(7, 3000, &vars), "same seed, same calls");
    assert_ne!(a, generate(8, 3000, &vars));
    let names: std::collections::BTreeSet<String> = a
        .iter()
        .map(|op| {
            format!("{op:?}")
                .split([' ', '{'])
                .next()
                .unwrap()
                .to_string()
        })
        .collect();
    assert!(names.len() >= 30, "{names:?}");
}
