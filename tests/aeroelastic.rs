//! The coupled aeroelastic system: flutter with the circuits, energy balance of aeroelastic runs,
//! linear growth rates against the eigenvalues, the partly covered example against the paper,
//! sweep continuity and the CLI contract of `flutter` and `sweep`.
mod common;
use common::*;
use piezoflag::analysis::flutter::{
    FlutterOptions, FlutterReport, LinearStructure, eigenvalues_at, flutter_analysis,
};
use piezoflag::analysis::sweep::{Direction, SweepOptions, sweep};
use piezoflag::spec::ModelDefinition;
use piezoflag::system::{CoupledModel, PortMode, Simulator};
use std::process::Command;
use std::sync::Arc;

fn fully_covered(overrides: &[&str]) -> ModelDefinition {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    ModelDefinition::from_toml_with_overrides(piezoflag::spec::DEFAULT_MODEL_TOML, &o).unwrap()
}

fn simulator(def: &ModelDefinition) -> Simulator {
    Simulator::new(Arc::new(CoupledModel::new(def).unwrap()), PortMode::Voltage).unwrap()
}

fn coupled_flutter(model: &CoupledModel, opts: &FlutterOptions) -> FlutterReport {
    let ls = LinearStructure::from_coupled(model).unwrap();
    flutter_analysis(&ls, model.aero(), opts).unwrap()
}

const SMALL_LATTICE: [&str; 3] = ["aero.chordwise=10", "aero.spanwise=4", "aero.wake_rows=10"];

/// The linear flutter point (m/s, Hz) of the fully covered flag with circuits on the small
/// lattice; the sweeps below derive their expectations from it (a nonlinear march against the
/// eigen-analysis), not from remembered numbers.
fn small_lattice_flutter() -> (f64, f64) {
    let model = CoupledModel::new(&fully_covered(&SMALL_LATTICE)).unwrap();
    let r = coupled_flutter(
        &model,
        &FlutterOptions {
            u_min: 10.0,
            u_max: 30.0,
            u_step: 1.0,
            tolerance: 0.01,
        },
    );
    (
        r.flutter_speed_m_s.unwrap(),
        r.flutter_frequency_hz.unwrap(),
    )
}

/// Without sheets, `from_coupled` is exactly `from_modes` (same A, B to round-off, same
/// sub-step limit) and gives the same flutter point; with the 24 films and their 750 kΩ loads
/// the fully covered flag's flutter speed moves by less than 0.05 m/s (PVDF couples weakly;
/// measured: 20.744 m/s, 6.252 Hz either way).
#[test]
fn from_coupled_reduces_to_from_modes_without_sheets() {
    let mut def = ModelDefinition::from_toml(&bare_strip_toml()).unwrap();
    def.modes.damping = 0.015;
    let model = CoupledModel::new(&def).unwrap();
    let c = LinearStructure::from_coupled(&model).unwrap();
    let m = LinearStructure::from_modes(
        model.modes(),
        def.modes.damping,
        def.simulation.max_time_step,
    )
    .unwrap();
    assert_eq!(c.states(), m.states());
    assert_eq!(c.n_modes, m.n_modes);
    assert_eq!(c.max_time_step, m.max_time_step);
    let scale = (0..m.states())
        .flat_map(|i| (0..m.states()).map(move |j| (i, j)))
        .map(|(i, j)| m.a[(i, j)].abs())
        .fold(0.0, f64::max);
    for i in 0..m.states() {
        for j in 0..m.states() {
            assert!(
                (c.a[(i, j)] - m.a[(i, j)]).abs() <= 1e-12 * scale,
                "A[{i},{j}]"
            );
        }
        for j in 0..m.n_modes {
            assert!(
                (c.b[(i, j)] - m.b[(i, j)]).abs() <= 1e-12 * m.b[(i, j)].abs().max(1.0),
                "B[{i},{j}]"
            );
        }
    }
    let opts = FlutterOptions {
        u_min: 5.0,
        u_max: 30.0,
        u_step: 1.0,
        tolerance: 0.01,
    };
    let rc = flutter_analysis(&c, model.aero(), &opts).unwrap();
    let rm = flutter_analysis(&m, model.aero(), &opts).unwrap();
    assert_eq!(
        rc.flutter_speed_m_s.is_some(),
        rm.flutter_speed_m_s.is_some()
    );
    if let (Some(a), Some(b)) = (rc.flutter_speed_m_s, rm.flutter_speed_m_s) {
        assert!((a - b).abs() < 1e-6, "{a} vs {b}");
    }
    // With circuits: 24 electric states, flutter nearly unchanged.
    let def = fully_covered(&SMALL_LATTICE);
    let model = CoupledModel::new(&def).unwrap();
    let c = LinearStructure::from_coupled(&model).unwrap();
    assert_eq!(c.states(), 10 + 24);
    let rc = flutter_analysis(&c, model.aero(), &opts).unwrap();
    let m =
        LinearStructure::from_modes(model.modes(), 0.015, def.simulation.max_time_step).unwrap();
    let rm = flutter_analysis(&m, model.aero(), &opts).unwrap();
    let (uc, um) = (rc.flutter_speed_m_s.unwrap(), rm.flutter_speed_m_s.unwrap());
    println!("fully covered, 10 x 4 lattice: U_f = {uc:.4} m/s with circuits, {um:.4} without");
    assert!((uc - um).abs() < 0.05, "{uc} vs {um}");
    assert_eq!(rc.critical_branch, rm.critical_branch);
}

/// (a) Energy balance of an aeroelastic run (fully covered flag, 24 films on 750 kΩ, all
/// nonlinear terms on, 10 × 4 lattice, U = 22 m/s, 1.5 s from a 1 cm tip deflection): the
/// ledger's residual (E − E₀) − (W_aero − D_damping − D_load) is small against the work of the
/// air, and falls with `simulation.max_time_step` like RK4's h⁴ (at least h³ asserted).
/// The aerodynamic forces are those the structure actually receives (held over each lattice
/// step), so the balance checks the coupled marcher, not the lattice's own accuracy.
/// Measured relative residuals: printed when run with --nocapture.
#[test]
fn aeroelastic_energy_balance_converges_with_the_step() {
    let mut res = Vec::new();
    for h in ["2e-4", "1e-4", "5e-5"] {
        let step = format!("simulation.max_time_step={h}");
        let mut o = SMALL_LATTICE.to_vec();
        o.extend(["structure.kinematics=cubic", "flow.speed=22", step.as_str()]);
        let mut sim = simulator(&fully_covered(&o));
        sim.advance_to(1.5).unwrap();
        let e = sim.energy();
        // the air did real work and the circuits took some of it
        assert!(e.aero_work.abs() > 0.1 * e.initial, "{e:?}");
        assert!(
            e.load_dissipated > 0.0 && e.damping_dissipated > 0.0,
            "{e:?}"
        );
        let r = e.residual().abs() / e.aero_work.abs();
        println!(
            "h = {h}: W_aero = {:.4e} J, ΔE = {:.4e} J, D = {:.4e} J, D_load = {:.4e} J, residual/W_aero = {r:.3e}",
            e.aero_work,
            e.stored() - e.initial,
            e.damping_dissipated,
            e.load_dissipated
        );
        res.push(r);
    }
    assert!(res[0] < 1e-5, "{res:?}");
    assert!(res[1] < res[0] / 8.0 && res[2] < res[1] / 8.0, "{res:?}");
}

/// (b) The full coupled `Simulator` (default 30 × 10 lattice, 24 films on 750 kΩ, all nonlinear
/// terms off — so the march is linear and the divergence guard is lifted — from a 1 µm tip
/// deflection) marched at U_f ∓ 0.5 m/s and U_f + 2 m/s: the growth rate of
/// the tip-deflection peaks after the other branches have decayed (t = 6–14 s; 3–7 s at
/// U_f + 2 m/s) equals Re s of
/// the critical eigenvalue of `flutter_analysis` with `from_coupled` within 1 %.
#[test]
fn linear_march_grows_at_the_critical_eigenvalue_rate() {
    let o = [
        "structure.kinematics=cubic",
        "nonlinear.stiffness=off",
        "nonlinear.inertia=off",
        "nonlinear.electric=off",
        "initial.tip_deflection=1e-6",
        // the system is linear: let the growing cases grow past the inextensible range
        "simulation.max_tip_deflection_ratio=1e9",
    ];
    let def = fully_covered(&o);
    let model = CoupledModel::new(&def).unwrap();
    let ls = LinearStructure::from_coupled(&model).unwrap();
    let r = flutter_analysis(
        &ls,
        model.aero(),
        &FlutterOptions {
            u_min: 15.0,
            u_max: 25.0,
            u_step: 0.5,
            tolerance: 0.01,
        },
    )
    .unwrap();
    let (uf, ff) = (
        r.flutter_speed_m_s.unwrap(),
        r.flutter_frequency_hz.unwrap(),
    );
    println!("fully covered with circuits: U_f = {uf:.3} m/s, f_f = {ff:.3} Hz");
    let model = Arc::new(model);
    // (speed offset, analysed window): the fast-growing case is measured earlier, before it
    // leaves the model's range
    for (du, t0, t1) in [(-0.5, 6.0, 14.0), (0.5, 6.0, 14.0), (2.0, 3.0, 7.0)] {
        let u = uf + du;
        let (eig, _) = eigenvalues_at(&ls, model.aero(), u).unwrap();
        // the critical eigenvalue: the upper-half-plane root nearest the flutter frequency
        let s = eig
            .iter()
            .filter(|s| s.1 > 0.0)
            .min_by(|a, b| {
                (a.1 - 2.0 * std::f64::consts::PI * ff)
                    .abs()
                    .total_cmp(&(b.1 - 2.0 * std::f64::consts::PI * ff).abs())
            })
            .unwrap();
        let mut sim = Simulator::new(model.clone(), PortMode::Voltage).unwrap();
        sim.set_flow_speed(u).unwrap();
        let peaks = log_peaks(&mut sim, t0, t1, 2e-3);
        let rate = slope(&peaks);
        let err = (rate - s.0).abs() / s.0.abs();
        println!(
            "U = {u:.3} m/s: marched {rate:.5} 1/s, Re s = {:.5} 1/s ({:.3} Hz), relative error {:.1e}",
            s.0,
            s.1 / (2.0 * std::f64::consts::PI),
            err
        );
        assert!(rate.signum() == s.0.signum(), "U = {u}: {rate} vs {}", s.0);
        assert!(err < 0.01, "U = {u}: marched {rate}, Re s = {}", s.0);
    }
}

/// (c) The partly covered example (its sheet layout is an assumption, see the example file),
/// circuits included, against the paper's theory (U_f = 18.8 m/s, 6.53 Hz). **Known gap**
/// (docs/validation.md): the speed is 13 % above it (measured 21.30 m/s; the lattice error is
/// 0.24 %, tests/flutter.rs). Asserted, as for the mechanical modes in tests/flutter.rs: the
/// frequency within 3 % of 6.53 Hz (the assumed layout reproduces the paper's modal frequencies
/// to 3 %) and the direction of the gap, U_f > 18.8 m/s. Nothing was tuned.
#[test]
fn partly_covered_flutter_against_the_paper() {
    let def = partly_covered();
    let model = CoupledModel::new(&def).unwrap();
    let r = coupled_flutter(
        &model,
        &FlutterOptions {
            u_min: 10.0,
            u_max: 30.0,
            u_step: 0.5,
            tolerance: 0.01,
        },
    );
    let (uf, ff) = (
        r.flutter_speed_m_s.unwrap(),
        r.flutter_frequency_hz.unwrap(),
    );
    println!(
        "partly covered with circuits: U_f = {uf:.3} m/s ({:+.1} % vs 18.8), f_f = {ff:.3} Hz ({:+.2} % vs 6.53)",
        100.0 * (uf / 18.8 - 1.0),
        100.0 * (ff / 6.53 - 1.0)
    );
    assert!(rel(ff, 6.53) < 0.03, "f_f = {ff}");
    assert!(uf > 18.8, "U_f = {uf}");
}

/// (d) Sweep continuity (fully covered flag, 10 × 4 lattice with 10 wake rows;
/// `nonlinear.inertia = off`, stiffness and electric nonlinearity on): 16:26:2 m/s up and down,
/// 20 s per point at most, against the linear flutter point U_f, f_f of the same lattice. Below
/// U_f (by 0.5 m/s or more): at rest (w/L < 1e-4) on both legs. Above U_f (by 0.5 m/s or more):
/// bounded, steady LCOs whose amplitude grows with U; the first one oscillates within 10 % of
/// f_f (a Hopf limit cycle starts at the critical eigenvalue's frequency); every port carries a
/// voltage; the downward leg retraces the upward one (relative 1 %: no hysteresis with this
/// variant, as in the paper's theory).
#[test]
fn sweep_up_down_gives_growing_bounded_lcos_above_flutter() {
    let (uf, ff) = small_lattice_flutter();
    let mut o = SMALL_LATTICE.to_vec();
    o.extend([
        "structure.kinematics=cubic",
        "nonlinear.inertia=off",
        "flow.speed=16",
    ]);
    let mut sim = simulator(&fully_covered(&o));
    let t = std::time::Instant::now();
    let r = sweep(
        &mut sim,
        &SweepOptions {
            start: 16.0,
            stop: 26.0,
            step: 2.0,
            up_down: true,
            duration_per_point: 20.0,
            window: 2.0,
            tolerance: 0.01,
            sample_interval: None,
            seed: 1e-4,
        },
        |_, _, _, _| {},
    )
    .unwrap();
    println!(
        "sweep took {:?}; linear flutter {uf:.3} m/s, {ff:.3} Hz",
        t.elapsed()
    );
    for p in &r.points {
        println!(
            "{:>4} U = {:>5.1}: w/L = {:.5}, f = {:.3} Hz, a = {:.2} g, steady {}",
            p.direction.as_str(),
            p.speed_m_s,
            p.tip_amplitude_over_length,
            p.lco_frequency_hz,
            p.tip_acceleration_amplitude_g,
            p.steady_state
        );
    }
    assert_eq!(r.points.len(), 11);
    assert!(r.skipped_speeds_m_s.is_empty());
    let below: Vec<_> = r.points.iter().filter(|p| p.speed_m_s < uf - 0.5).collect();
    let above: Vec<_> = r
        .points
        .iter()
        .filter(|p| p.speed_m_s > uf + 0.5 && p.direction == Direction::Up)
        .collect();
    assert!(below.len() >= 2 && above.len() >= 2, "U_f = {uf}");
    for p in &below {
        assert!(p.bounded && p.tip_amplitude_over_length < 1e-4, "{p:?}");
    }
    for p in &above {
        assert!(p.bounded && p.steady_state, "{p:?}");
        assert!(p.ports.iter().all(|q| q.voltage_amplitude_v > 0.0));
    }
    assert!(
        rel(above[0].lco_frequency_hz, ff) < 0.10,
        "{:?} vs f_f = {ff}",
        above[0]
    );
    for w in above.windows(2) {
        assert!(
            w[0].tip_amplitude_over_length < w[1].tip_amplitude_over_length,
            "{w:?}"
        );
    }
    for a in &above {
        if let Some(b) = r
            .points
            .iter()
            .find(|p| p.direction == Direction::Down && p.speed_m_s == a.speed_m_s)
        {
            let (x, y) = (a.tip_amplitude_over_length, b.tip_amplitude_over_length);
            assert!(rel(y, x) < 0.01, "U = {}: up {x}, down {y}", a.speed_m_s);
        }
    }
}

fn piezoflag(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_piezoflag"))
        .args(args)
        .output()
        .unwrap()
}

/// (e) `flutter --json` and `sweep --json` keys; `--csv` and `--plot` files; bad input is one
/// line on stderr naming the option and value, with a non-zero exit.
#[test]
fn cli_flutter_and_sweep_contract() {
    let small = [
        "--set",
        "aero.chordwise=10",
        "--set",
        "aero.spanwise=4",
        "--set",
        "aero.wake_rows=10",
    ];
    let dir = std::env::temp_dir();
    let pid = std::process::id();
    let (png, locus) = (
        dir.join(format!("pf-flutter-{pid}.png")),
        dir.join(format!("pf-locus-{pid}.png")),
    );
    let mut args = vec!["flutter", "--u-min", "10", "--u-max", "30", "--json"];
    args.extend(small);
    let (p1, p2) = (png.to_str().unwrap(), locus.to_str().unwrap());
    args.extend(["--plot", p1, "--locus", p2]);
    let out = piezoflag(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let uf = v["flutter_speed_m_s"].as_f64().unwrap();
    // the CLI reports the library's flutter point for the same model and lattice (both bisect
    // to 0.01 m/s)
    let lib = coupled_flutter(
        &CoupledModel::new(&fully_covered(&SMALL_LATTICE)).unwrap(),
        &FlutterOptions {
            u_min: 10.0,
            u_max: 30.0,
            ..FlutterOptions::default()
        },
    );
    let ul = lib.flutter_speed_m_s.unwrap();
    assert!((uf - ul).abs() < 0.02, "CLI {uf} vs library {ul}");
    assert!(v["flutter_frequency_hz"].as_f64().is_some());
    let b = &v["branches"][0]["points"][0];
    for key in ["speed_m_s", "real_per_s", "frequency_hz", "damping_ratio"] {
        assert!(b.get(key).is_some(), "branch point key {key}");
    }
    for p in [&png, &locus] {
        assert_eq!(&std::fs::read(p).unwrap()[..4], b"\x89PNG");
        std::fs::remove_file(p).ok();
    }
    // no flutter in range: nulls
    let mut args = vec!["flutter", "--u-min", "5", "--u-max", "10", "--json"];
    args.extend(small);
    let v: serde_json::Value = serde_json::from_slice(&piezoflag(&args).stdout).unwrap();
    assert!(v["flutter_speed_m_s"].is_null() && v["flutter_frequency_hz"].is_null());

    let csv = dir.join(format!("pf-sweep-{pid}.csv"));
    let spng = dir.join(format!("pf-sweep-{pid}.png"));
    let mut args = vec![
        "sweep",
        "--u",
        "18:24:3",
        "--up-down",
        "--duration-per-point",
        "4",
        "--json",
        "--set",
        "structure.kinematics=cubic",
        "--set",
        "nonlinear.inertia=off",
    ];
    args.extend(small);
    let (c, s) = (csv.to_str().unwrap(), spng.to_str().unwrap());
    args.extend(["--csv", c, "--plot", s]);
    let out = piezoflag(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let pts = v["points"].as_array().unwrap();
    assert_eq!(pts.len(), 5);
    for key in [
        "speed_m_s",
        "direction",
        "bounded",
        "steady_state",
        "tip_amplitude_over_length",
        "lco_frequency_hz",
        "tip_acceleration_amplitude_g",
        "ports",
        "divergence",
    ] {
        assert!(pts[0].get(key).is_some(), "sweep point key {key}");
    }
    assert_eq!(pts[3]["direction"], "down");
    assert!(pts[0]["ports"][0].get("voltage_amplitude_v").is_some());
    assert!(pts[0]["ports"][0].get("mean_power_w").is_some());
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().count(), 1 + 5);
    assert!(text.starts_with("direction,speed_m_s,bounded"));
    assert_eq!(&std::fs::read(&spng).unwrap()[..4], b"\x89PNG");
    std::fs::remove_file(&csv).ok();
    std::fs::remove_file(&spng).ok();

    for (args, needle) in [
        (vec!["sweep", "--u", "5:3:1"], "5:3:1"),
        (vec!["sweep", "--u", "abc"], "abc"),
        (
            vec!["sweep", "--u", "1:3:1", "--duration-per-point=-2"],
            "-2",
        ),
        (vec!["flutter", "--u-min=-1"], "-1"),
        (vec!["flutter", "--u-min", "30", "--u-max", "10"], "30"),
        (
            vec!["flutter", "--set", "aero.chordwise=0"],
            "aero.chordwise",
        ),
        (vec!["simulate", "--steady", "--window", "0"], "--window"),
    ] {
        let out = piezoflag(&args);
        assert!(!out.status.success(), "{args:?} succeeded");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

/// An unbounded point (the cubic model with the consistent inertia has no bounded response above
/// flutter, docs/model.md §3) is reported with its divergence, the upward leg stops there (the
/// higher speeds are listed as skipped) and the downward leg restarts from the last bounded state
/// at the speeds below it. Expected from the linear flutter speed U_f of the same lattice
/// (18:26:2 m/s): bounded below U_f, unbounded at the first speed above it.
#[test]
fn sweep_reports_unbounded_points_and_stops_going_up() {
    let (uf, _) = small_lattice_flutter();
    let speeds = [18.0, 20.0, 22.0, 24.0, 26.0];
    assert!(
        speeds.iter().all(|u| (u - uf).abs() > 0.3),
        "U_f = {uf} too close to a sweep speed"
    );
    let mut o = SMALL_LATTICE.to_vec();
    o.extend([
        "structure.kinematics=cubic",
        "nonlinear.inertia=consistent",
        "flow.speed=18",
    ]);
    let mut sim = simulator(&fully_covered(&o));
    let r = sweep(
        &mut sim,
        &SweepOptions {
            start: 18.0,
            stop: 26.0,
            step: 2.0,
            up_down: true,
            duration_per_point: 20.0,
            ..SweepOptions::default()
        },
        |_, _, _, _| {},
    )
    .unwrap();
    let legs: Vec<(Direction, f64, bool)> = r
        .points
        .iter()
        .map(|p| (p.direction, p.speed_m_s, p.bounded))
        .collect();
    println!(
        "U_f = {uf:.3} m/s: {legs:?}, skipped {:?}",
        r.skipped_speeds_m_s
    );
    let stable: Vec<f64> = speeds.iter().copied().filter(|&u| u < uf).collect();
    let first_above = speeds.iter().copied().find(|&u| u > uf).unwrap();
    let mut expect: Vec<(Direction, f64, bool)> =
        stable.iter().map(|&u| (Direction::Up, u, true)).collect();
    expect.push((Direction::Up, first_above, false));
    expect.extend(
        stable[..stable.len() - 1]
            .iter()
            .rev()
            .map(|&u| (Direction::Down, u, true)),
    );
    assert_eq!(legs, expect);
    let k = stable.len();
    let d = r.points[k].divergence.as_ref().unwrap();
    assert!(d.tip_ratio > 1.0 && d.time_s > 0.0, "{d:?}");
    let skipped: Vec<f64> = speeds
        .iter()
        .copied()
        .filter(|&u| u > first_above)
        .collect();
    assert_eq!(r.skipped_speeds_m_s, skipped);
    // the restored state was bounded (the end of the last speed below flutter): at rest below it
    assert!(r.points[k + 1].tip_amplitude_over_length < 1e-3);
}

/// `run_steady` (the `simulate --steady` march): on a bounded LCO (10 × 4 lattice, inertia off,
/// 24 m/s) it stops once two 2 s windows agree within 1 %, returns the last two windows as one
/// uniformly sampled history with every channel aligned, and the amplitude of the last window
/// agrees with the previous one to the tolerance.
#[test]
fn run_steady_detects_the_lco_and_keeps_histories_aligned() {
    use piezoflag::analysis::run::{SteadyOptions, run_steady};
    let mut o = SMALL_LATTICE.to_vec();
    o.extend([
        "structure.kinematics=cubic",
        "nonlinear.inertia=off",
        "flow.speed=24",
    ]);
    let mut sim = simulator(&fully_covered(&o));
    let opts = SteadyOptions {
        window: 2.0,
        ..SteadyOptions::default()
    };
    let (h, div, out) = run_steady(&mut sim, &opts, None, |_| {}).unwrap();
    println!("{out:?} at t = {} s", sim.time());
    assert!(div.is_none() && out.steady && !out.at_rest && out.windows >= 2);
    assert!(out.last_change < 0.01 && sim.time() < opts.max_duration);
    let n = h.time.len();
    assert!(
        (n as f64 - 2.0 * opts.window / h.dt).abs() <= 2.0,
        "{n} samples"
    );
    for w in h.time.windows(2) {
        assert!((w[1] - w[0] - h.dt).abs() < 1e-9, "{w:?}");
    }
    let channels = [&h.tip_deflection, &h.tip_velocity, &h.tip_acceleration];
    assert!(channels.iter().all(|c| c.len() == n));
    for group in [
        &h.modal,
        &h.modal_acceleration,
        &h.port_voltage,
        &h.port_power,
        &h.port_dc_voltage,
    ] {
        assert!(!group.is_empty() && group.iter().all(|c| c.len() == n));
    }
}

/// One steady march of `def` (windows of 3 s until the tip amplitude changes by < 1 %, at most
/// 40 s): (bounded and steady, displacement shares of modes 1 and 2 in %, frequency Hz).
fn lco(def: &ModelDefinition) -> (bool, f64, f64, f64) {
    use piezoflag::analysis::run::{SteadyOptions, run_steady, summarise};
    let mut sim = simulator(def);
    let opts = SteadyOptions {
        max_duration: 40.0,
        ..SteadyOptions::default()
    };
    let (h, div, out) = run_steady(&mut sim, &opts, None, |_| {}).unwrap();
    let r = summarise(&sim, &h, div, Some(opts.window));
    let s = &r.displacement_mode_shares;
    (
        r.bounded && out.steady && !out.at_rest,
        100.0 * s[0],
        100.0 * s[1],
        r.dominant_frequency_hz,
    )
}

/// (h) Limit cycles of the default physics (exact beam, exact coupling, C_d = 0.5) of the partly
/// covered flag against the paper's theory: displacement shape 62 % mode 1 / 37 % mode 2 at
/// 19.7 m/s and 75 % / 24 % at 25 m/s, dominant frequency rising from 6.4 to 7.1 Hz. Our
/// flutter speed is 13 % above the paper's (a documented gap, docs/validation.md), so the points
/// are compared at the same U/U_f (1.048 and 1.330, with our U_f from the eigen-analysis).
/// Shares are the RMS of the tip-normalised modal coordinates over the last window, as a
/// fraction of their sum. Tolerances: shares within 5 percentage points (the drag coefficient,
/// which is chosen, not measured, moves them by 3.5–5 points between C_d = 0.5 and 1 at these
/// amplitudes, docs/model.md §12); the frequency rises, and its rise f(1.330 U_f)/f(1.048 U_f)
/// is within 3 % of the paper's 7.1/6.4 (both rounded to 0.1 Hz: ±1.5 % on the ratio). The
/// absolute frequencies are a documented gap (4–6 % above the paper at equal U/U_f).
#[test]
fn partly_covered_lco_shape_and_frequency_against_the_paper() {
    let def = partly_covered();
    let model = CoupledModel::new(&def).unwrap();
    let r = coupled_flutter(
        &model,
        &FlutterOptions {
            u_min: 10.0,
            u_max: 30.0,
            u_step: 0.5,
            tolerance: 0.01,
        },
    );
    let uf = r.flutter_speed_m_s.unwrap();
    let mut freqs = Vec::new();
    for (u_paper, m1, m2, f_paper) in [(19.7, 62.0, 37.0, 6.4), (25.0, 75.0, 24.0, 7.1)] {
        let u = uf * u_paper / 18.8;
        let mut d = def.clone();
        d.flow.speed = u;
        let (ok, s1, s2, f) = lco(&d);
        println!(
            "U = {u:.2} m/s ({:.3} U_f): modes {s1:.1} / {s2:.1} % (paper {m1}/{m2} at {u_paper} m/s), f = {f:.3} Hz ({:+.1} % vs {f_paper} Hz)",
            u / uf,
            100.0 * (f / f_paper - 1.0)
        );
        assert!(ok, "U = {u}: no steady LCO");
        assert!(
            (s1 - m1).abs() < 5.0 && (s2 - m2).abs() < 5.0,
            "U = {u}: {s1}/{s2} vs {m1}/{m2}"
        );
        freqs.push(f);
    }
    let rise = freqs[1] / freqs[0];
    println!("frequency rise {rise:.4} (paper {:.4})", 7.1 / 6.4);
    assert!(freqs[1] > freqs[0], "{freqs:?}");
    assert!(rel(rise, 7.1 / 6.4) < 0.03, "rise {rise}");
}

/// (i) The fully covered flag at the paper's wind-tunnel speeds 21.78, 23.37, 26.56 m/s (default
/// physics): the dominant frequency rises with U, as the paper reports (6.34 → 6.5 Hz). The shape
/// at 26.56 m/s, 68 % / 30 % in the paper, is a **calibration point**: C_d = 0.5 was chosen among
/// four values on it (docs/model.md §12), so it is held within 2 points — about half the 3.5-point
/// step to the next value tried, so a drift that would have changed the choice is caught — as a
/// regression guard, not as validation. The
/// frequency level is a known gap (`fully_covered_lco_frequency_matches_the_paper`).
#[test]
fn fully_covered_lco_trend_and_calibration_point() {
    let mut fs = Vec::new();
    for u in [21.78, 23.37, 26.56] {
        let def = fully_covered(&[&format!("flow.speed={u}")]);
        let (ok, s1, s2, f) = lco(&def);
        println!("U = {u} m/s: modes {s1:.1} / {s2:.1} %, f = {f:.3} Hz");
        assert!(ok, "U = {u}: no steady LCO");
        if u == 26.56 {
            assert!(
                (s1 - 68.0).abs() < 2.0 && (s2 - 30.0).abs() < 2.0,
                "{s1}/{s2}"
            );
        }
        fs.push(f);
    }
    assert!(fs[0] < fs[1] && fs[1] < fs[2], "{fs:?}");
}

/// **Known gap, ignored** (docs/validation.md): the fully covered LCO frequency at 26.56 m/s
/// within 3 % of the paper's 6.5 Hz (rounded to 0.1 Hz; the linear flutter frequency is
/// converged to 0.1 %), and its rise from 21.78 m/s (6.34 Hz, +2.5 %) within 2 points. Measured:
/// 6.94 Hz (+6.8 %), a rise of +8.3 %.
#[test]
#[ignore = "known gap: the fully covered LCO frequency rises faster than the paper's"]
fn fully_covered_lco_frequency_matches_the_paper() {
    let f = |u: f64| lco(&fully_covered(&[&format!("flow.speed={u}")])).3;
    let (f0, f1) = (f(21.78), f(26.56));
    assert!(rel(f1, 6.5) < 0.03, "f = {f1} Hz vs 6.5 Hz");
    assert!((f1 / f0 - 6.5 / 6.34).abs() < 0.02, "rise {}", f1 / f0);
}

/// A host that steps its end time by the lattice step Δt (t + Δt + Δt + …, whose round-off
/// drifts without bound from the lattice clock's t0 + kΔt) meets every lattice update: one RK4
/// step per update over 30 000 steps (the drift passes 10⁻⁹ Δt within a few thousand), and the
/// trajectory of one long march to the same time to 1e-9 of the amplitude (the updates then run
/// a round-off apart). Default physics at 23 m/s on the default lattice, on its limit cycle.
#[test]
fn a_host_stepping_by_the_lattice_step_meets_every_update() {
    let def = fully_covered(&["flow.speed=23"]);
    let dt = def.substrate.length / def.aero.chordwise as f64 / 23.0;
    let mut host = simulator(&def);
    let mut long = simulator(&def);
    let steps = 30_000;
    for _ in 0..steps {
        let t = host.time() + dt;
        host.advance_to(t).unwrap();
    }
    assert_eq!(
        host.time_steps(),
        steps,
        "RK4 steps for {steps} host steps of Δt = {dt} s (one per lattice update expected)"
    );
    long.advance_to(host.time()).unwrap();
    let amplitude = 0.1;
    let (a, b) = (host.tip().deflection, long.tip().deflection);
    assert!(
        (a - b).abs() < 1e-9 * amplitude,
        "tip after {steps} host steps {a} m vs one march {b} m"
    );
}
