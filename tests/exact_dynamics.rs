//! The coupled system with the geometrically exact beam: energy conservation at large rotation,
//! the linearisation shared with the cubic model, and the energy ledger of a bounded limit cycle
//! with the exact aerodynamic coupling and the cross-flow drag.
mod common;
use common::{log_peaks, slope};
use piezoflag::analysis::flutter::{FlutterOptions, LinearStructure, flutter_analysis};
use piezoflag::spec::ModelDefinition;
use piezoflag::system::{CoupledModel, PortMode, Simulator};
use std::sync::Arc;

fn simulator(def: &ModelDefinition) -> Simulator {
    Simulator::new(Arc::new(CoupledModel::new(def).unwrap()), PortMode::Voltage).unwrap()
}

fn fully_covered(overrides: &[&str]) -> ModelDefinition {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    ModelDefinition::from_toml_with_overrides(piezoflag::spec::DEFAULT_MODEL_TOML, &o).unwrap()
}

/// Undamped free vibration with open-circuit sheets from a shape whose largest rotation is
/// about 0.9 rad; returns (relative energy drift after 2 s, max |θ| reached).
fn free_vibration(h: f64) -> (f64, f64) {
    let step = format!("simulation.max_time_step={h}");
    let def = fully_covered(&[
        "modes.damping=0",
        "aero.normal_drag_coefficient=0",
        "default_load={kind=\"open\"}",
        "initial.tip_deflection=0",
        &step,
    ]);
    let mut sim = simulator(&def);
    let modes = sim.model().modes().clone();
    let base = [0.25, 0.03, -0.006, 0.002, 0.0008];
    let theta_max = |q: &[f64]| {
        (0..=100)
            .map(|k| modes.shape_at(q, modes.length() * k as f64 / 100.0).1.abs())
            .fold(0.0, f64::max)
    };
    let scale = 0.9 / theta_max(&base);
    let q: Vec<f64> = base.iter().map(|v| v * scale).collect();
    sim.set_modal_state(&q, &[0.0; 5]).unwrap();
    let mut reached: f64 = 0.0;
    for k in 1..=40 {
        sim.advance_to(0.05 * k as f64).unwrap();
        reached = reached.max(theta_max(sim.modal_coordinates()));
    }
    let e = sim.energy();
    assert!(e.damping_dissipated == 0.0 && e.load_dissipated == 0.0);
    (e.relative_residual(), reached)
}

/// T + V (+ ½CV²) is conserved by the semi-discrete equations; RK4's drift falls like h⁴.
#[test]
fn exact_beam_conserves_energy_at_large_rotation() {
    let (r1, th) = free_vibration(2e-4);
    let (r2, _) = free_vibration(1e-4);
    let (r3, _) = free_vibration(5e-5);
    println!(
        "max |θ| {th:.3} rad; relative energy drift {r1:.3e}, {r2:.3e}, {r3:.3e} at h = 2e-4, 1e-4, 5e-5 s (ratios {:.1}, {:.1})",
        r1 / r2,
        r2 / r3
    );
    assert!(th > 0.85, "the test must reach large rotation: {th}");
    // fourth order: each halving at least 10× (16× asymptotically)
    assert!(
        r1 / r2 > 10.0 && r2 / r3 > 10.0,
        "drift does not fall like h⁴: {r1:.3e} {r2:.3e} {r3:.3e}"
    );
    assert!(r3 < 1e-8, "drift {r3:.3e}");
}

/// The linearisation does not depend on the large-amplitude kinematics: the flutter speed is
/// the same for the exact and the cubic beam (coarse lattice).
#[test]
fn flutter_speed_is_identical_for_both_kinematics() {
    let coarse = ["aero.chordwise=10", "aero.spanwise=4", "aero.wake_rows=20"];
    let mut exact = coarse.to_vec();
    exact.push("structure.kinematics=\"exact\"");
    let mut cubic = coarse.to_vec();
    cubic.push("structure.kinematics=\"cubic\"");
    let opts = FlutterOptions::default();
    let speed = |o: &[&str]| {
        let model = CoupledModel::new(&fully_covered(o)).unwrap();
        let ls = LinearStructure::from_coupled(&model).unwrap();
        flutter_analysis(&ls, model.aero(), &opts)
            .unwrap()
            .flutter_speed_m_s
            .unwrap()
    };
    let (ue, uc) = (speed(&exact), speed(&cubic));
    println!("flutter speed: exact {ue:.9} m/s, cubic {uc:.9} m/s");
    assert_eq!(ue, uc);
}

/// In a bounded limit cycle above flutter (exact beam, exact coupling, C_d = 1.8, 750 kΩ loads,
/// damping), the ledger — structure, circuits, air and drag — closes to the integrator's
/// tolerance, and the drag's power is its own line.
#[test]
fn ledger_closes_in_a_bounded_limit_cycle() {
    let def = fully_covered(&[
        "aero.chordwise=12",
        "aero.spanwise=4",
        "aero.wake_rows=24",
        "aero.normal_drag_coefficient=1.8",
        "flow.speed=24",
    ]);
    let mut sim = simulator(&def);
    sim.advance_to(6.0).unwrap();
    let e = sim.energy();
    let tip = sim.tip();
    println!(
        "t = 6 s: tip {:.4} m, ledger: aero {:.4e} J, drag {:.4e} J, damping {:.4e} J, loads {:.4e} J, residual {:.3e} (relative {:.3e})",
        tip.deflection,
        e.aero_work,
        e.drag_work,
        e.damping_dissipated,
        e.load_dissipated,
        e.residual(),
        e.relative_residual()
    );
    // the flow (lattice and drag together) feeds the cycle; the drag's U sin θ part can feed
    // energy in, so its line may have either sign
    assert!(
        e.aero_work + e.drag_work > 0.0,
        "the flow must feed the cycle"
    );
    assert!(
        e.drag_work.abs() > 1e-3 * e.aero_work.abs(),
        "the drag must appear in the ledger"
    );
    assert!(
        e.relative_residual() < 1e-6,
        "ledger residual {:.3e}",
        e.relative_residual()
    );
}

/// Small amplitude above flutter (coarse lattice, U = U_f + 0.5 m/s, a 10 nm seed that stays below 0.1 mm): the exact and
/// the cubic model (every nonlinear term on) grow at the rate of the linear model marched the
/// same way within 1e-3 relative, and that rate is the critical eigenvalue's within 1 % (the
/// peak-fit estimator's own accuracy over the 8 s window).
#[test]
fn small_amplitude_growth_is_the_linear_eigenvalue() {
    use piezoflag::analysis::flutter::eigenvalues_at;
    let coarse = [
        "aero.chordwise=10",
        "aero.spanwise=4",
        "aero.wake_rows=10",
        "initial.tip_deflection=1e-8",
    ];
    let with = |extra: &[&str]| {
        let mut o = coarse.to_vec();
        o.extend_from_slice(extra);
        fully_covered(&o)
    };
    let linear = with(&[
        "structure.kinematics=cubic",
        "nonlinear.stiffness=off",
        "nonlinear.inertia=off",
        "nonlinear.electric=off",
    ]);
    let model = CoupledModel::new(&linear).unwrap();
    let ls = LinearStructure::from_coupled(&model).unwrap();
    let report = flutter_analysis(&ls, model.aero(), &FlutterOptions::default()).unwrap();
    let (uf, ff) = (
        report.flutter_speed_m_s.unwrap(),
        report.flutter_frequency_hz.unwrap(),
    );
    let u = uf + 0.5;
    let (eig, _) = eigenvalues_at(&ls, model.aero(), u).unwrap();
    let s = eig
        .iter()
        .filter(|s| s.1 > 0.0)
        .min_by(|a, b| {
            (a.1 - 2.0 * std::f64::consts::PI * ff)
                .abs()
                .total_cmp(&(b.1 - 2.0 * std::f64::consts::PI * ff).abs())
        })
        .unwrap();
    let rate = |def: &ModelDefinition| {
        let mut sim = simulator(def);
        sim.set_flow_speed(u).unwrap();
        slope(&log_peaks(&mut sim, 6.0, 14.0, 2e-3))
    };
    let r_lin = rate(&linear);
    let r_exact = rate(&with(&["structure.kinematics=exact"]));
    let r_cubic = rate(&with(&["structure.kinematics=cubic"]));
    println!(
        "U = {u:.3} m/s: Re s = {:.6} 1/s; marched: linear {r_lin:.6}, exact {r_exact:.6}, cubic {r_cubic:.6}",
        s.0
    );
    assert!(
        (r_lin - s.0).abs() < 0.01 * s.0.abs(),
        "linear march {r_lin} vs {}",
        s.0
    );
    for (name, r) in [("exact", r_exact), ("cubic", r_cubic)] {
        let e = (r - r_lin).abs() / r_lin.abs();
        assert!(e < 1e-3, "{name}: {r} vs linear {r_lin} (relative {e:.2e})");
    }
}

/// Free vibration in mode 1 (undamped, still air, open circuits) released from rest at tip
/// amplitude A: ω(A)/ω₀ − 1 = κ (A/L)² + O(A⁴). Exact and cubic beams are different Ritz
/// coordinates of one inextensible beam, so their backbones agree to leading order: κ from the
/// two models within 3 %, and κ itself stable between A/L = 0.04 and 0.08 (leading order).
#[test]
fn first_mode_backbone_agrees_with_the_cubic_model() {
    let kappa = |kin: &str, amp: f64| {
        let k = format!("structure.kinematics={kin}");
        let tip = format!("initial.tip_deflection={amp}");
        let def = fully_covered(&[
            &k,
            &tip,
            "modes.damping=0",
            "aero.normal_drag_coefficient=0",
            "default_load={kind=\"open\"}",
            "simulation.max_time_step=2e-4",
        ]);
        let mut sim = simulator(&def);
        let l = def.substrate.length;
        // zero crossings of the tip from above over ~12 periods
        let dt = 2e-4;
        let (mut t, mut prev) = (0.0, sim.tip().deflection);
        let mut crossings = Vec::new();
        while crossings.len() < 13 {
            t += dt;
            sim.advance_to(t).unwrap();
            let y = sim.tip().deflection;
            if prev > 0.0 && y <= 0.0 {
                crossings.push(t - dt * y / (y - prev));
            }
            prev = y;
        }
        let period = (crossings[12] - crossings[0]) / 12.0;
        let w0 = sim.model().modes().omegas[0];
        let w = 2.0 * std::f64::consts::PI / period;
        (w / w0 - 1.0) / (amp / l).powi(2)
    };
    let l = 0.513;
    let (e1, e2) = (kappa("exact", 0.04 * l), kappa("exact", 0.08 * l));
    let (c1, c2) = (kappa("cubic", 0.04 * l), kappa("cubic", 0.08 * l));
    println!("mode-1 backbone κ: exact {e1:.4} (A/L 0.04), {e2:.4} (0.08); cubic {c1:.4}, {c2:.4}");
    assert!(
        (e1 - c1).abs() < 0.03 * c1.abs(),
        "exact κ {e1} vs cubic {c1}"
    );
    assert!((e1 - e2).abs() < 0.1 * e1.abs() && (c1 - c2).abs() < 0.1 * c1.abs());
}
