//! Property: whatever values the numeric and list options get (NaN, ±inf, negative, zero,
//! huge, tiny, empty lists, malformed ranges), with random `--set` model edits, the binary
//! exits 0 or with exit code 2 and one line "error: …" on stderr: never a panic, an abort, a
//! signal or a hang (each case runs under a wall-clock timeout).
//!
//! Every case uses a small lattice and very short durations, so that a valid case is cheap;
//! values that are valid but would make a long run (a duration of hours) are left out of the
//! random values on purpose: the ranges and size checks that refuse the others are what is
//! tested. Five properties (modes and export, simulate, flutter, sweep, study), 320 cases
//! each: 1600 cases in all, run in parallel by the test harness (about 30 s on two cores in
//! release). A failing case prints its command line; `PIEZOFLAG_PROPS_LOG=1` prints every case
//! with its exit code, time and stderr.

use proptest::prelude::*;
use proptest::test_runner::Config;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Cases per property.
const CASES: u32 = 320;

/// Wall-clock limit of one case (a valid case takes well under a second).
const TIMEOUT: Duration = Duration::from_secs(30);

fn config() -> Config {
    Config {
        cases: CASES,
        failure_persistence: None,
        max_shrink_iters: 16,
        ..Config::default()
    }
}

/// A scratch directory per property.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("piezoflag-props-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The command line as a shell would take it.
fn shell_line(args: &[String]) -> String {
    let quote = |a: &String| {
        if !a.is_empty()
            && a.chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_=.:,/+".contains(c))
        {
            a.clone()
        } else {
            format!("'{}'", a.replace('\'', r"'\''"))
        }
    };
    std::iter::once("piezoflag".to_string())
        .chain(args.iter().map(quote))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Run the binary with `args` (stdout discarded, stderr to a file) under [`TIMEOUT`] and check
/// the property; the error names the command line.
fn check(args: &[String], dir: &Path) -> Result<(), TestCaseError> {
    let line = shell_line(args);
    let err_path = dir.join(format!("stderr-{:?}.txt", std::thread::current().id()));
    let err_file = std::fs::File::create(&err_path).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_piezoflag"))
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::from(err_file))
        .spawn()
        .unwrap();
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(TestCaseError::fail(format!(
                "hang: no exit after {TIMEOUT:?}\n  {line}"
            )));
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let stderr = std::fs::read_to_string(&err_path).unwrap_or_default();
    let fail = |why: &str| {
        Err(TestCaseError::fail(format!(
            "{why} ({status:?}, {:.2} s)\n  {line}\nstderr:\n{stderr}",
            start.elapsed().as_secs_f64()
        )))
    };
    if stderr.contains("panicked") || stderr.contains("memory allocation") {
        return fail("panic or abort");
    }
    if std::env::var_os("PIEZOFLAG_PROPS_LOG").is_some() {
        eprintln!(
            "{:?} {:.3}s {line} => {}",
            status.code(),
            start.elapsed().as_secs_f64(),
            stderr.trim_end()
        );
    }
    match status.code() {
        Some(0) => Ok(()),
        Some(2) => {
            let lines: Vec<&str> = stderr.trim_end().lines().collect();
            if lines.len() == 1 && lines[0].starts_with("error: ") && lines[0].len() > 12 {
                Ok(())
            } else {
                fail("exit 2 without a one-line error")
            }
        }
        Some(_) => fail("exit code neither 0 nor 2"),
        None => fail("killed by a signal"),
    }
}

/// One of the literal values.
fn pick(values: &'static [&'static str]) -> BoxedStrategy<String> {
    prop::sample::select(values).prop_map(String::from).boxed()
}

/// Values outside every option's range, or at its edges: NaN, infinities, negatives, huge
/// and tiny numbers, zero; and text that is no number at all (a parse error of the command
/// line, which must be one line too).
fn wild() -> BoxedStrategy<String> {
    prop_oneof![
        4 => pick(&[
            "NaN", "nan", "inf", "-inf", "infinity", "1e400", "-0", "0", "-1", "-1e-300",
            "1e308", "1.7976931348623157e308", "1e300", "1e-308", "4.9e-324", "1e12", "1e6",
            "100001", "1e-307", "2.2e-308", "1e-4", "abc", "", "1,5", "0x10",
        ]),
        1 => (-1e300f64..-1e-300).prop_map(|v| v.to_string()),
        1 => (1e6f64..1e300).prop_map(|v| format!("{v:e}")),
    ]
    .boxed()
}

/// `--name=value` with a cheap valid value, a wild one, or no option at all.
fn opt(name: &'static str, valid: BoxedStrategy<String>) -> BoxedStrategy<Vec<String>> {
    prop_oneof![
        4 => Just(vec![]),
        5 => valid.prop_map(move |v| vec![format!("--{name}={v}")]),
        1 => wild().prop_map(move |v| vec![format!("--{name}={v}")]),
    ]
    .boxed()
}

/// A flag or nothing.
fn flag(name: &'static str) -> BoxedStrategy<Vec<String>> {
    prop_oneof![Just(vec![]), Just(vec![format!("--{name}")])].boxed()
}

fn real(lo: f64, hi: f64) -> BoxedStrategy<String> {
    (lo..=hi).prop_map(|v| v.to_string()).boxed()
}

/// `--name=value`, always given: mostly a cheap valid value, sometimes a wild one (for the
/// durations, whose defaults of 10 s or more per run are not cheap).
fn given(name: &'static str, valid: BoxedStrategy<String>) -> BoxedStrategy<Vec<String>> {
    prop_oneof![
        9 => valid.prop_map(move |v| vec![format!("--{name}={v}")]),
        1 => wild().prop_map(move |v| vec![format!("--{name}={v}")]),
    ]
    .boxed()
}

/// Short durations, s (valid, cheap), the tiniest included.
fn short_time() -> BoxedStrategy<String> {
    prop_oneof![
        1 => pick(&["0.001", "0.01", "0.02", "0.05", "1e-300", "4.9e-324"]),
        3 => real(0.005, 0.05),
    ]
    .boxed()
}

/// Shorter windows, s (valid, mostly shorter than [`short_time`]).
fn short_window() -> BoxedStrategy<String> {
    prop_oneof![
        1 => pick(&["0.001", "0.005", "1e-300", "0.05"]),
        3 => real(1e-4, 0.005),
    ]
    .boxed()
}

/// Sampling intervals, s (valid, mostly finer than [`short_window`]).
fn short_sample() -> BoxedStrategy<String> {
    prop_oneof![
        1 => pick(&["1e-6", "1e-5", "0.01", "1"]),
        4 => real(1e-5, 1e-4),
    ]
    .boxed()
}

/// One random `--set KEY=VALUE` edit: mostly a model value in its range (a shaker, a flow
/// speed, the modes, the lattice, the loads, no sheets, a sheet named with a comma), sometimes
/// one out of its range or a malformed override.
fn set_edit() -> BoxedStrategy<String> {
    let valid = prop_oneof![
        (real(0.0, 10.0)).prop_map(|v| format!("shaker.amplitude={v}")),
        (real(0.0, 30.0)).prop_map(|v| format!("shaker.frequency={v}")),
        (real(0.0, 0.5)).prop_map(|v| format!("shaker.position={v}")),
        (real(0.0, 0.1)).prop_map(|v| format!("initial.tip_deflection={v}")),
        (real(0.0, 0.2)).prop_map(|v| format!("modes.damping={v}")),
        (real(0.0, 60.0)).prop_map(|v| format!("flow.speed={v}")),
        (real(0.9, 1.0)).prop_map(|v| format!("aero.relaxation={v}")),
        (real(0.05, 2.0)).prop_map(|v| format!("simulation.max_tip_deflection_ratio={v}")),
        (1usize..=12).prop_map(|v| format!("modes.count={v}")),
        (12usize..=60).prop_map(|v| format!("mesh.elements={v}")),
        (1usize..=8).prop_map(|v| format!("aero.chordwise={v}")),
        (1usize..=4).prop_map(|v| format!("aero.spanwise={v}")),
        (1usize..=16).prop_map(|v| format!("aero.wake_rows={v}")),
        pick(&[
            "aero.two_dimensional=true",
            "aero.spanwise_spacing=\"cosine\"",
            "aero.tip_inset=false",
            "nonlinear.inertia=off",
            "simulation.max_time_step=1e-4",
            "simulation.max_time_step=0.01",
            "simulation.max_time_step=1",
            "default_load.resistance=1e3",
            "default_load.resistance=1e6",
            "default_load={kind=\"open\"}",
            "sheets=[]",
            "sheets.0.name=\"a,b\"",
            "sheets.1.name=\"q\\\"x\"",
            "initial.tip_deflection=0.6",
        ]),
    ];
    let invalid_key = prop::sample::select(
        &[
            "shaker.amplitude",
            "shaker.frequency",
            "shaker.position",
            "initial.tip_deflection",
            "modes.damping",
            "flow.speed",
            "aero.relaxation",
            "simulation.max_tip_deflection_ratio",
            "simulation.max_time_step",
            "substrate.length",
            "sheets.0.length",
            "default_load.resistance",
        ][..],
    );
    let invalid_value = pick(&[
        "nan", "inf", "-inf", "-1", "0", "1e300", "1e-300", "1e-308", "NaN", "abc", "\"3\"", "[]",
    ]);
    let invalid = prop_oneof![
        (invalid_key, invalid_value).prop_map(|(k, v)| format!("{k}={v}")),
        pick(&[
            "modes.count=0",
            "modes.count=13",
            "modes.count=-1",
            "mesh.elements=0",
            "mesh.elements=5001",
            "aero.chordwise=0",
            "aero.chordwise=401",
            "aero.spanwise=0",
            "aero.wake_rows=0",
            "aero.wake_rows=20001",
            "nonlinear.inertia=bogus",
            "default_load.resistance=-5",
            "ports=[]",
            "shaker.frequency=1e5",
            "shaker.frequency=1e9",
            "noequals",
            "=1",
            "a..b=1",
            "unknown.key=1",
            "sheets.99.length=1",
            "flow=3",
            "sheets.0.surface=\"side\"",
        ]),
    ];
    prop_oneof![4 => valid, 1 => invalid].boxed()
}

/// The small lattice first, then 0 to 2 random edits (which may override it).
fn model_args() -> BoxedStrategy<Vec<String>> {
    prop::collection::vec(set_edit(), 0..=2)
        .prop_map(|edits| {
            let mut v: Vec<String> = ["aero.chordwise=4", "aero.spanwise=2", "aero.wake_rows=4"]
                .iter()
                .flat_map(|s| ["--set".to_string(), s.to_string()])
                .collect();
            for e in edits {
                v.push("--set".into());
                v.push(e);
            }
            v
        })
        .boxed()
}

/// Concatenate argument groups.
fn cat(parts: Vec<Vec<String>>) -> Vec<String> {
    parts.into_iter().flatten().collect()
}

/// START:STOP:STEP or a malformed range.
fn speed_range() -> BoxedStrategy<String> {
    prop_oneof![
        6 => (0.0f64..=60.0, 0.0f64..=40.0, 1.0f64..=20.0)
            .prop_map(|(a, b, c)| format!("{a}:{}:{c}", a + b + 0.1)),
        2 => (pick(&["0", "-1", "nan", "5", "150", "inf", "1e300"]),
              pick(&["0", "10", "100", "101", "nan", "-inf"]),
              pick(&["0", "-1", "1e-300", "1e-12", "1", "100", "nan", "inf"]))
            .prop_map(|(a, b, c)| format!("{a}:{b}:{c}")),
        1 => pick(&["", ":", "::", "1:2", "1:2:3:4", "a:b:c", "1,2,3", " 1 : 2 : 1 ", "1:2:"]),
    ]
    .boxed()
}

/// A value list LO:HI:N or a comma list with entries in `lo..hi`, or a malformed one.
fn value_list(lo: f64, hi: f64) -> BoxedStrategy<String> {
    prop_oneof![
        4 => (lo..=hi, lo..=hi, 1usize..=3)
            .prop_map(|(a, b, n)| format!("{}:{}:{n}", a.min(b), a.max(b))),
        4 => prop::collection::vec(real(lo, hi), 1..=3).prop_map(|v| v.join(",")),
        2 => pick(&[
            "", ",", "1,,2", "nan", "-1", "1:0:3", "0:1:0", "0:1:1001",
            "0:1:99999999999999999999", "1e13", "1:2", "1:2:3:4", "x", "1:2:-1", "inf:1:2",
            "0:1e300:2", "1e-300:1e-299:3",
        ]),
        1 => wild(),
    ]
    .boxed()
}

/// Output file option into `dir`, or into a directory that does not exist.
fn out_file(name: &'static str, file: &'static str, dir: &Path) -> BoxedStrategy<Vec<String>> {
    let good = dir.join(file).display().to_string();
    let bad = format!("/nonexistent-piezoflag-dir/{file}");
    prop_oneof![
        3 => Just(vec![]),
        2 => Just(vec![format!("--{name}={good}")]),
        1 => Just(vec![format!("--{name}={bad}")]),
    ]
    .boxed()
}

#[test]
fn modes_and_export_never_crash() {
    let dir = scratch("modes");
    let d = dir.clone();
    let points = pick(&[
        "0",
        "1",
        "2",
        "11",
        "10001",
        "10002",
        "18446744073709551615",
    ]);
    let modes = (
        model_args(),
        prop_oneof![
            Just(vec![]),
            points.prop_map(|p| vec![format!("--points={p}")])
        ],
        flag("json"),
    )
        .prop_map(|(m, p, j)| cat(vec![vec!["modes".into()], m, p, j]));
    let fmu = dir.join("x.fmu").display().to_string();
    // the library built beside the binary, packaged as it is (never rebuilt)
    let lib = Path::new(env!("CARGO_BIN_EXE_piezoflag")).with_file_name("libpiezoflag.so");
    let lib = if lib.exists() {
        lib.display().to_string()
    } else {
        "/nonexistent/libpiezoflag.so".into()
    };
    let export = (
        model_args(),
        opt("stop-time", short_time()),
        opt("step-size", pick(&["1e-6", "1e-3", "0.01"])),
    )
        .prop_map(move |(m, a, b)| {
            cat(vec![
                vec!["export".into(), "-o".into(), fmu.clone()],
                vec!["--no-build".into(), format!("--library={lib}")],
                m,
                a,
                b,
            ])
        });
    proptest!(config(), |(args in prop_oneof![modes, export])| {
        check(&args, &d)?;
    });
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn simulate_never_crashes() {
    let dir = scratch("simulate");
    let d = dir.clone();
    let args = (
        model_args(),
        given("duration", short_time()),
        opt("u", real(0.0, 100.0)),
        opt("sample", short_sample()),
        opt("window", short_window()),
        flag("steady"),
        flag("json"),
        out_file("csv", "run.csv", &dir),
    )
        .prop_map(|(m, a, b, c, e, f, g, h)| {
            cat(vec![vec!["simulate".into()], m, a, b, c, e, f, g, h])
        });
    proptest!(config(), |(args in args)| {
        check(&args, &d)?;
    });
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn flutter_never_crashes() {
    let dir = scratch("flutter");
    let d = dir.clone();
    let args = (
        model_args(),
        opt(
            "u-min",
            prop_oneof![4 => real(0.1, 30.0), 1 => real(0.1, 100.0)].boxed(),
        ),
        opt(
            "u-max",
            prop_oneof![4 => real(30.0, 100.0), 1 => real(0.1, 100.0)].boxed(),
        ),
        opt("u-step", real(0.05, 50.0)),
        opt("tolerance", pick(&["1e-6", "0.01", "1", "10"])),
        flag("mechanical"),
        flag("json"),
        (
            out_file("plot", "f.png", &dir),
            out_file("csv", "f.csv", &dir),
        ),
    )
        .prop_map(|(m, a, b, c, e, f, g, (h, i))| {
            cat(vec![vec!["flutter".into()], m, a, b, c, e, f, g, h, i])
        });
    proptest!(config(), |(args in args)| {
        check(&args, &d)?;
    });
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn sweep_never_crashes() {
    let dir = scratch("sweep");
    let d = dir.clone();
    let args = (
        model_args(),
        speed_range(),
        given("duration-per-point", short_time()),
        opt("window", short_window()),
        opt("tolerance", real(1e-3, 1.0)),
        opt("sample", short_sample()),
        opt("seed", real(0.0, 0.1)),
        (
            flag("up-down"),
            flag("json"),
            out_file("csv", "s.csv", &dir),
            out_file("plot", "s.png", &dir),
        ),
    )
        .prop_map(|(m, u, a, b, c, e, f, (g, h, i, j))| {
            cat(vec![
                vec!["sweep".into(), format!("--u={u}")],
                m,
                a,
                b,
                c,
                e,
                f,
                g,
                h,
                i,
                j,
            ])
        });
    proptest!(config(), |(args in args)| {
        check(&args, &d)?;
    });
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn studies_never_crash() {
    let dir = scratch("study");
    let d = dir.clone();
    let prefix = dir.join("out/s").display().to_string();
    // DC runs off, or short ones (a tiny C₀ and window): N·R·C₀ stays in milliseconds
    let dc = prop_oneof![
        Just(vec!["--no-dc".to_string()]),
        (
            // not the wild values inside C₀'s range (1e-4 F): a valid DC run of N·R·C₀ =
            // 450 s at every speed of a study is long work, not a hang
            opt("c0", pick(&["1e-9", "2e-9"])).prop_filter(
                "a C0 within 1e-9..=1e-6 F or out of range",
                |a| {
                    a.first()
                        .and_then(|v| v.strip_prefix("--c0=")?.parse::<f64>().ok())
                        .is_none_or(|c| !(c > 1e-6 && c <= 1.0))
                }
            ),
            opt("dc-settle", pick(&["1", "6"])),
            opt("dc-window", pick(&["0.001", "0.005"])),
        )
            .prop_map(|(a, b, c)| {
                // without a short window the default DC run (1 s) is the long part
                let c = if c.is_empty() {
                    vec!["--dc-window=0.002".to_string()]
                } else {
                    c
                };
                let a = if a.is_empty() {
                    vec!["--c0=1e-9".to_string()]
                } else {
                    a
                };
                cat(vec![a, b, c])
            }),
    ];
    let timing = (
        given("duration", short_time()),
        opt("window", short_window()),
    )
        .prop_map(|(a, b)| cat(vec![a, b]));
    let port = pick(&["top1a", "top2a", "nope", "", "a,b", "bottom3d"]);
    let forced = (
        model_args(),
        value_list(0.0, 20.0),
        prop_oneof![
            Just(vec![]),
            port.clone().prop_map(|p| vec![format!("--port={p}")])
        ],
        flag("coupled-only"),
        dc.clone(),
        timing.clone(),
    )
        .prop_map(|(m, f, p, c, dc, t)| {
            cat(vec![
                vec!["study".into(), "forced".into(), format!("--forces={f}")],
                m,
                p,
                c,
                dc,
                t,
            ])
        });
    let power =
        (model_args(), value_list(0.0, 100.0), dc, timing.clone()).prop_map(|(m, s, dc, t)| {
            cat(vec![
                vec!["study".into(), "power".into(), format!("--speeds={s}")],
                m,
                dc,
                t,
            ])
        });
    let resistances = prop_oneof![
        2 => (real(1.0, 1e6), real(1.0, 1e8), 3usize..=4)
            .prop_map(|(a, b, n)| format!("{a}:{b}:{n}")),
        2 => value_list(1.0, 1e9),
    ];
    let load = (
        model_args(),
        port,
        opt("u", real(0.0, 100.0)),
        resistances,
        timing,
    )
        .prop_map(|(m, p, u, r, t)| {
            cat(vec![
                vec![
                    "study".into(),
                    "load".into(),
                    format!("--port={p}"),
                    format!("--resistances={r}"),
                ],
                m,
                u,
                t,
            ])
        });
    proptest!(config(), |(args in prop_oneof![forced, power, load])| {
        let mut args = args;
        args.extend(["-o".to_string(), prefix.clone()]);
        check(&args, &d)?;
    });
    let _ = std::fs::remove_dir_all(&dir);
}
