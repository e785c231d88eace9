//! The command line: JSON output keys, errors as one line with a non-zero exit.
use std::process::Command;

fn piezoflag(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_piezoflag"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn modes_json_has_ascending_frequencies() {
    let out = piezoflag(&["modes", "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let f: Vec<f64> = v["frequencies_hz"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(f.len(), 5);
    assert!(f.windows(2).all(|w| w[0] < w[1]));
    // The default (fully covered) flag is a uniform cantilever: f_n / f_1 = (β_n L / β_1 L)²
    // to 1e-6 (its f_1 is the measured value the EI is fitted to, so it is no check).
    let beta_l: [f64; 5] = [
        1.875104068711961,
        4.694091132974175,
        7.854757438237613,
        10.995540734875467,
        14.137_168_391_046_47,
    ];
    for (n, b) in beta_l.iter().enumerate().skip(1) {
        let ratio = (b / beta_l[0]).powi(2);
        let got = f[n] / f[0];
        assert!((got / ratio - 1.0).abs() < 1e-6, "f{} / f1 = {got}", n + 1);
    }
}

#[test]
fn simulate_json_has_the_summary_keys() {
    let out = piezoflag(&[
        "simulate",
        "--duration",
        "1",
        "--set",
        "shaker.amplitude=1",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for key in [
        "bounded",
        "tip_amplitude_over_length",
        "tip_acceleration_amplitude_g",
        "dominant_frequency_hz",
        "displacement_harmonic_ratio",
        "acceleration_harmonic_ratio",
        "displacement_mode_shares",
        "ports",
        "energy_balance_residual",
    ] {
        assert!(v.get(key).is_some(), "missing key {key}");
    }
    let p = &v["ports"][0];
    for key in [
        "name",
        "voltage_amplitude_v",
        "voltage_rms_v",
        "mean_power_w",
    ] {
        assert!(p.get(key).is_some(), "missing port key {key}");
    }
    assert_eq!(v["bounded"], true);
    assert!(v["energy_balance_residual"].as_f64().unwrap() < 1e-6);
}

#[test]
fn simulate_writes_csv() {
    let dir = std::env::temp_dir().join(format!("piezoflag-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("run.csv");
    let out = piezoflag(&[
        "simulate",
        "--duration",
        "0.1",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with("time_s,tip_deflection_m"));
    assert!(lines.len() > 50);
}

#[test]
fn errors_are_one_line_and_exit_nonzero() {
    for args in [
        vec!["modes", "--set", "substrate.thickness=-1"],
        vec!["modes", "/nonexistent/model.toml"],
        vec!["simulate", "--duration=-1"],
        vec!["simulate", "--duration", "1", "--u", "NaN"],
    ] {
        let out = piezoflag(&args);
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("error:"), "{err}");
    }
}

#[test]
fn divergence_is_reported_not_crashed() {
    // a huge initial deflection leaves the cubic model's range at once
    let out = piezoflag(&[
        "simulate",
        "--duration",
        "1",
        "--set",
        "structure.kinematics=cubic",
        "--set",
        "initial.tip_deflection=0.6",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["bounded"], false);
    assert!(
        v["divergence"]["reason"]
            .as_str()
            .unwrap()
            .contains("max_tip_deflection_ratio")
    );
}

#[test]
fn flutter_csv_table_matches_the_json_report() {
    // a coarse lattice (fast); the CSV rows are the JSON branches, with damping ζ = −Re s/|s|
    let dir = std::env::temp_dir().join(format!("piezoflag-flutter-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("f.csv");
    let common = [
        "flutter",
        "--set",
        "aero.chordwise=8",
        "--set",
        "aero.spanwise=4",
        "--set",
        "aero.wake_rows=16",
        "--u-min",
        "16",
        "--u-max",
        "24",
        "--u-step",
        "1",
    ];
    let mut args = common.to_vec();
    let path = csv.to_str().unwrap();
    args.extend(["--csv", path, "--json"]);
    let out = piezoflag(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "branch,mode,speed_m_s,real_per_s,frequency_hz,damping_ratio"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let branches = v["branches"].as_array().unwrap();
    let n: usize = branches
        .iter()
        .map(|b| b["points"].as_array().unwrap().len())
        .sum();
    assert_eq!(rows.len(), n);
    let first = &branches[0]["points"][0];
    assert_eq!(rows[0][2], first["speed_m_s"].as_f64().unwrap());
    assert!((rows[0][3] / first["real_per_s"].as_f64().unwrap() - 1.0).abs() < 1e-8);
    for r in &rows {
        let (re, f, zeta) = (r[3], r[4], r[5]);
        let w = 2.0 * std::f64::consts::PI * f;
        let expect = -re / (re * re + w * w).sqrt();
        assert!((zeta - expect).abs() < 1e-6, "{r:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A fresh scratch directory for one test.
fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("piezoflag-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The command failed with exit code 2 and one line "error: …" containing every `parts`.
fn assert_one_line_error(args: &[&str], parts: &[&str]) {
    let out = piezoflag(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    assert!(err.starts_with("error: "), "{args:?}: {err}");
    for p in parts {
        assert!(err.contains(p), "{args:?}: {err:?} lacks {p:?}");
    }
}

/// The cheap lattice of the tests that march with flow.
const SMALL: [&str; 6] = [
    "--set",
    "aero.chordwise=4",
    "--set",
    "aero.spanwise=2",
    "--set",
    "aero.wake_rows=4",
];

#[test]
fn power_study_of_a_model_without_sheets_is_an_error() {
    let dir = scratch("nosheets");
    let prefix = dir.join("p");
    assert_one_line_error(
        &[
            "study",
            "power",
            "--set",
            "sheets=[]",
            "--speeds",
            "1",
            "--duration",
            "0.1",
            "-o",
            prefix.to_str().unwrap(),
        ],
        &["no electric ports"],
    );
    // the library says so too, instead of panicking
    let def = piezoflag::spec::ModelDefinition::load(None, &["sheets=[]".to_string()]).unwrap();
    let timing = piezoflag::analysis::study::Timing {
        duration: 0.1,
        window: None,
    };
    let e = piezoflag::analysis::study::power_vs_speed(&def, &[1.0], &timing, None).unwrap_err();
    assert!(e.to_string().contains("at least one electric port"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn huge_sizes_are_refused_before_allocating() {
    let start = std::time::Instant::now();
    assert_one_line_error(
        &["flutter", "--u-step", "1e-12"],
        &["--u-step 1e-12", "speeds"],
    );
    assert_one_line_error(
        &["simulate", "--sample", "1e-12"],
        &["--sample 1e-12", "[1e-6, 1] s"],
    );
    assert_one_line_error(
        &["simulate", "--duration", "1e9"],
        &["--duration 1e9", "(0, 1e5] s"],
    );
    // in range, but the analysed windows would not fit in memory
    assert_one_line_error(
        &["simulate", "--duration", "1e5"],
        &["--duration 1e5 s", "MiB budget"],
    );
    assert_one_line_error(
        &["simulate", "--duration", "10", "--sample", "1e-6"],
        &["--sample 1e-6 s", "MiB budget"],
    );
    assert_one_line_error(&["modes", "--points", "100000000"], &["--points 100000000"]);
    assert!(start.elapsed().as_secs() < 20, "{:?}", start.elapsed());
}

#[test]
fn the_library_refuses_huge_grids_with_an_error() {
    use piezoflag::analysis::flutter::{FlutterError, FlutterOptions, LinearStructure};
    use piezoflag::analysis::run::{RunError, RunOptions, run};
    let def = piezoflag::spec::ModelDefinition::load(
        None,
        &["aero.chordwise=4".into(), "aero.spanwise=2".into()],
    )
    .unwrap();
    let model = std::sync::Arc::new(piezoflag::system::CoupledModel::new(&def).unwrap());
    let s = LinearStructure::from_coupled(&model).unwrap();
    let opts = FlutterOptions {
        u_step: 1e-12,
        ..FlutterOptions::default()
    };
    let e = piezoflag::analysis::flutter::flutter_analysis(&s, model.aero(), &opts).unwrap_err();
    assert!(matches!(e, FlutterError::TooManySpeeds { .. }), "{e}");
    let mut sim =
        piezoflag::system::Simulator::new(model, piezoflag::system::PortMode::Voltage).unwrap();
    let opts = RunOptions {
        duration: 10.0,
        sample_interval: Some(1e-12),
        window: None,
    };
    let e = run(&mut sim, &opts, |_| {}).unwrap_err();
    assert!(matches!(e, RunError::TooManySamples { .. }), "{e}");
    let opts = RunOptions {
        duration: 1e4,
        sample_interval: Some(1e-4),
        window: None,
    };
    let e = run(&mut sim, &opts, |_| {}).unwrap_err();
    assert!(matches!(e, RunError::TooLarge { .. }), "{e}");
}

#[test]
fn a_run_keeps_only_the_analysed_windows() {
    // the whole history of 0.5 s at 1 µs is ~350 MB; the last two 1-ms windows are not.
    // Address space capped at 256 MiB: keeping everything would abort.
    use std::os::unix::process::CommandExt;
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_piezoflag"));
    cmd.args([
        "simulate",
        "--duration",
        "0.5",
        "--sample",
        "1e-6",
        "--window",
        "0.001",
        "--json",
    ]);
    unsafe {
        cmd.pre_exec(|| {
            let lim = libc::rlimit {
                rlim_cur: 256 << 20,
                rlim_max: 256 << 20,
            };
            if libc::setrlimit(libc::RLIMIT_AS, &lim) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // the summary still reports the whole run
    assert!(
        (v["duration_s"].as_f64().unwrap() - 0.5).abs() < 1e-9,
        "{v}"
    );
    assert_eq!(v["bounded"], true);
}

#[test]
fn run_with_drops_old_samples_and_streams_every_one() {
    use piezoflag::analysis::run::{Recording, RunOptions, run, run_with, summarise};
    let def = piezoflag::spec::ModelDefinition::load(None, &["shaker.amplitude=1".into()]).unwrap();
    let model = std::sync::Arc::new(piezoflag::system::CoupledModel::new(&def).unwrap());
    let sim = || {
        piezoflag::system::Simulator::new(model.clone(), piezoflag::system::PortMode::Voltage)
            .unwrap()
    };
    let opts = RunOptions {
        duration: 1.0,
        sample_interval: Some(1e-3),
        window: Some(0.1),
    };
    let (mut a, mut b) = (sim(), sim());
    let (full, _) = run(&mut a, &opts, |_| {}).unwrap();
    let mut streamed = Vec::new();
    let mut sink = |h: &piezoflag::analysis::run::History, i: usize| {
        streamed.push((h.time[i], h.tip_deflection[i]));
        Ok(())
    };
    let recording = Recording {
        keep: Some(0.2),
        sink: Some(&mut sink),
    };
    let (kept, _) = run_with(&mut b, &opts, recording, |_| {}).unwrap();
    assert_eq!(full.time.len(), 1001);
    assert!(kept.time.len() <= 201 + 201 / 4 + 1, "{}", kept.time.len());
    assert!(kept.time.len() >= 201);
    assert_eq!(kept.dropped + kept.time.len(), 1001);
    let all: Vec<(f64, f64)> = full
        .time
        .iter()
        .zip(&full.tip_deflection)
        .map(|(t, w)| (*t, *w))
        .collect();
    assert_eq!(streamed, all);
    // the summary of the kept samples is the summary of the whole run
    let (ra, rb) = (
        summarise(&a, &full, None, Some(0.1)),
        summarise(&b, &kept, None, Some(0.1)),
    );
    assert_eq!(ra, rb);
}

#[test]
fn csv_fields_with_commas_are_quoted() {
    let dir = scratch("quoted");
    let csv = dir.join("run.csv");
    let out = piezoflag(&[
        "simulate",
        "--duration",
        "0.05",
        "--set",
        "sheets.0.name=\"a,b\"",
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut r = csv::Reader::from_path(&csv).unwrap();
    let head = r.headers().unwrap().clone();
    assert!(head.iter().any(|h| h == "a,b_voltage_v"), "{head:?}");
    assert_eq!(head.len(), 4 + 5 + 24);
    let rows: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
    assert_eq!(rows.len(), 51);
    assert!(rows.iter().all(|x| x.len() == head.len()));
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.lines().next().unwrap().contains("\"a,b_voltage_v\""));

    // the study and sweep tables too
    let prefix = dir.join("forced");
    let out = piezoflag(&[
        "study",
        "forced",
        "--set",
        "sheets.0.name=\"a,b\"",
        "--port",
        "a,b",
        "--forces",
        "1",
        "--duration",
        "0.2",
        "--no-dc",
        "--coupled-only",
        "-o",
        prefix.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut r = csv::Reader::from_path(dir.join("forced.csv")).unwrap();
    let n = r.headers().unwrap().len();
    assert_eq!(n, 14);
    assert!(r.records().all(|x| x.unwrap().len() == n));

    let sweep = dir.join("sweep.csv");
    let mut args = vec![
        "sweep",
        "--set",
        "sheets.0.name=\"a,b\"",
        "--u",
        "1:2:1",
        "--duration-per-point",
        "0.2",
        "--window",
        "0.1",
        "--csv",
        sweep.to_str().unwrap(),
    ];
    args.extend(SMALL);
    let out = piezoflag(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut r = csv::Reader::from_path(&sweep).unwrap();
    let head = r.headers().unwrap().clone();
    assert!(
        head.iter().any(|h| h == "a,b_voltage_amplitude_v"),
        "{head:?}"
    );
    assert!(r.records().all(|x| x.unwrap().len() == head.len()));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn forced_study_defaults_to_a_port_of_the_model() {
    let dir = scratch("forced-default");
    let prefix = dir.join("f");
    let p = prefix.to_str().unwrap();
    let common = [
        "--forces",
        "1",
        "--duration",
        "0.2",
        "--no-dc",
        "--coupled-only",
        "-o",
        p,
    ];
    // the default model has no port "film4": the default is one of its own
    let mut args = vec!["study", "forced"];
    args.extend(common);
    let out = piezoflag(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let first = text.lines().next().unwrap();
    assert!(first.starts_with("port top2a "), "{first}");
    // the partly covered model: the large patch, most strongly coupled
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/partly_covered.toml");
    let mut args = vec!["study", "forced", model];
    args.extend(common);
    let out = piezoflag(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("port patch1 "));
    // no ports, or no port with a resistor: a clear error
    let mut args = vec!["study", "forced", "--set", "sheets=[]"];
    args.extend(common);
    assert_one_line_error(&args, &["--port", "no electric ports"]);
    let mut args = vec!["study", "forced", "--set", "default_load={kind=\"open\"}"];
    args.extend(common);
    assert_one_line_error(&args, &["--port", "no port with a resistor load"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn steady_csv_streams_the_whole_march() {
    let dir = scratch("steady");
    let csv = dir.join("s.csv");
    let out = piezoflag(&[
        "simulate",
        "--steady",
        "--duration",
        "1.5",
        "--window",
        "0.5",
        "--set",
        "shaker.amplitude=1",
        "--sample",
        "0.001",
        "--csv",
        csv.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let t_end = v["duration_s"].as_f64().unwrap();
    let mut r = csv::Reader::from_path(&csv).unwrap();
    let t: Vec<f64> = r
        .records()
        .map(|x| x.unwrap()[0].parse::<f64>().unwrap())
        .collect();
    // every sample from 0 to the end once, in order
    assert_eq!(t.len(), (t_end / 1e-3).round() as usize + 1, "{t_end}");
    assert_eq!(t[0], 0.0);
    assert!(t.windows(2).all(|w| (w[1] - w[0] - 1e-3).abs() < 1e-9));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn out_of_range_options_are_one_line_errors() {
    let dir = scratch("ranges");
    let o = dir.join("x");
    let o = o.to_str().unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["simulate", "--u=150"], "--u 150"),
        (vec!["simulate", "--u=-1"], "--u -1"),
        (vec!["simulate", "--u=1e-308"], "--u 1e-308"),
        (
            vec!["simulate", "--set", "flow.speed=2e-308"],
            "flow.speed 2e-308",
        ),
        (vec!["simulate", "--window", "20"], "--window 20"),
        (vec!["simulate", "--sample", "20"], "--sample 20"),
        (vec!["simulate", "--window=inf"], "--window inf"),
        (
            vec!["simulate", "--duration", "1", "--sample", "2"],
            "--sample 2",
        ),
        (vec!["flutter", "--u-min", "0"], "--u-min 0"),
        (vec!["flutter", "--u-max", "1"], "--u-max 1"),
        (vec!["flutter", "--u-max", "NaN"], "--u-max NaN"),
        (vec!["flutter", "--u-step=-1"], "--u-step -1"),
        (vec!["flutter", "--tolerance", "0"], "--tolerance 0"),
        (vec!["sweep", "--u", "1:2"], "--u 1:2"),
        (vec!["sweep", "--u", "2:1:1"], "START < STOP"),
        (vec!["sweep", "--u", "0:200:1"], "STOP 200"),
        (vec!["sweep", "--u", "0:1:0"], "STEP above 0"),
        (
            vec!["sweep", "--u", "0:1:NaN"],
            "'NaN' is not a finite number",
        ),
        (
            vec!["sweep", "--u", "1:2:1", "--tolerance", "0"],
            "--tolerance 0",
        ),
        (vec!["sweep", "--u", "1:2:1", "--seed", "1"], "--seed 1"),
        (vec!["sweep", "--u", "1:2:1", "--window", "0"], "--window 0"),
        (
            vec!["sweep", "--u", "1:2:1", "--duration-per-point", "1e6"],
            "--duration-per-point 1e6",
        ),
        (vec!["sweep", "--u", "1:2:1", "--sample", "5"], "--sample 5"),
        (vec!["study", "power", "--speeds", "", "-o", o], "--speeds"),
        (
            vec!["study", "power", "--speeds", "1:0:2", "-o", o],
            "LO ≤ HI",
        ),
        (
            vec!["study", "power", "--speeds", "500", "-o", o],
            "[0.001, 100] m/s",
        ),
        (vec!["study", "power", "--c0", "0", "-o", o], "--c0 0"),
        (
            vec!["study", "power", "--dc-settle", "1e3", "-o", o],
            "--dc-settle 1000",
        ),
        (
            vec!["study", "power", "--dc-window", "NaN", "-o", o],
            "--dc-window NaN",
        ),
        (
            vec!["study", "power", "--duration", "0", "-o", o],
            "--duration 0",
        ),
        (
            vec!["study", "power", "--window", "20", "-o", o],
            "--window 20",
        ),
        (
            vec!["study", "forced", "--forces", "1:2:0", "-o", o],
            "N must",
        ),
        (
            vec!["study", "forced", "--forces", "1e9", "-o", o],
            "[0, 1000] N",
        ),
        (
            vec!["study", "load", "--port", "top1a", "--u=-3", "-o", o],
            "--u -3",
        ),
        (
            vec![
                "study",
                "load",
                "--port",
                "top1a",
                "--resistances",
                "1,2",
                "-o",
                o,
            ],
            "2 values",
        ),
        (vec!["export", "-o", o, "--stop-time", "0"], "--stop-time 0"),
        (
            vec!["export", "-o", o, "--step-size", "100"],
            "--step-size 100",
        ),
        (vec!["modes", "--points", "1"], "--points 1"),
    ];
    for (args, part) in cases {
        assert_one_line_error(&args, &[part]);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_steady_march_shorter_than_a_sample_is_summarised() {
    // found by the property test: no window marched left a history without channels
    let out = piezoflag(&["simulate", "--duration", "1e-300", "--steady", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["ports"].as_array().unwrap().len(), 24);
    assert_eq!(v["tip_amplitude_over_length"], 0.0);
}

#[test]
fn fmi3_ports_needs_fmi3() {
    let dir = scratch("fmi3ports");
    let o = dir.join("x.fmu");
    let o = o.to_str().unwrap();
    for args in [
        vec!["export", "-o", o, "--fmi3-ports", "scalars"],
        vec!["export", "-o", o, "--fmi", "2", "--fmi3-ports", "arrays"],
    ] {
        assert_one_line_error(&args, &["--fmi3-ports", "only with --fmi 3"]);
    }
    assert_one_line_error(
        &["export", "-o", o, "--fmi", "3", "--fmi3-ports", "pins"],
        &["'pins'", "arrays", "scalars"],
    );
    assert!(!dir.join("x.fmu").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
