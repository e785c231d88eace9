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
    assert!((f[0] - 1.44).abs() < 0.01);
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
