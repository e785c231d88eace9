//! Coupled dynamics: energy conservation and balance, nonlinear softening, electromechanical
//! coupling, and the paper's forced-vibration trends.
mod common;
use common::*;
use piezoflag::analysis::run::{RunOptions, run, summarise};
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

/// Free vibration from a large tip deflection (w/L ≈ 0.2), all nonlinear terms on.
fn free_vibration_residual(overrides: &[&str]) -> f64 {
    let mut o = vec![
        "initial.tip_deflection=0.1",
        "modes.damping=0",
        "default_load={kind=\"open\"}",
    ];
    o.extend_from_slice(overrides);
    let mut sim = simulator(&fully_covered(&o));
    // excite several modes
    let q = [0.08, 0.015, -0.004, 0.001, 0.0005];
    sim.set_modal_state(&q, &[0.0; 5]).unwrap();
    sim.advance_to(3.0).unwrap();
    let e = sim.energy();
    assert!(e.damping_dissipated == 0.0 && e.load_dissipated == 0.0);
    e.relative_residual()
}

#[test]
fn undamped_open_circuit_conserves_energy_to_integrator_accuracy() {
    // The drift is RK4's own error: it falls at least as h³ when the step is halved and is
    // below 1e-8 of the stored energy at h = 2.5e-5 s.
    let r1 = free_vibration_residual(&["simulation.max_time_step=1e-4"]);
    let r2 = free_vibration_residual(&["simulation.max_time_step=5e-5"]);
    let r3 = free_vibration_residual(&["simulation.max_time_step=2.5e-5"]);
    println!(
        "consistent inertia: relative energy drift {r1:.3e}, {r2:.3e}, {r3:.3e} at h = 1e-4, 5e-5, 2.5e-5 s"
    );
    assert!(
        r2 < r1 / 8.0 && r3 < r2 / 8.0,
        "drift does not converge with the step"
    );
    assert!(r3 < 1e-8, "energy drift {r3:.3e} ≥ 1e-8");
}

#[test]
fn printed_inertia_breaks_energy_conservation() {
    let h = "simulation.max_time_step=2.5e-5";
    let consistent = free_vibration_residual(&[h]);
    let printed = free_vibration_residual(&[
        h,
        "structure.kinematics=cubic",
        "nonlinear.inertia=\"printed\"",
    ]);
    println!("printed inertia: relative energy drift {printed:.3e} (consistent {consistent:.3e})");
    // the same check that passes for the derived form fails for the paper's printed form
    assert!(printed > 1e-3, "printed inertia drift only {printed:.3e}");
    assert!(printed > 1e4 * consistent);
}

#[test]
fn energy_balance_closes_with_damping_loads_and_shaker() {
    let def = fully_covered(&[
        "shaker.amplitude=2.0",
        "shaker.frequency=9.0",
        "initial.tip_deflection=0.02",
        "simulation.max_time_step=2e-4",
    ]);
    let mut sim = simulator(&def);
    sim.advance_to(4.0).unwrap();
    let e = sim.energy();
    println!(
        "ledger: {e:?}, relative residual {:.3e}",
        e.relative_residual()
    );
    assert!(e.damping_dissipated > 0.0 && e.load_dissipated > 0.0 && e.force_work > 0.0);
    assert!(
        e.relative_residual() < 1e-8,
        "energy balance residual {:.3e}",
        e.relative_residual()
    );
}

/// Period from upward zero crossings of x (linear interpolation), averaged.
fn period(t: &[f64], x: &[f64]) -> f64 {
    let mut crossings = vec![];
    for i in 1..x.len() {
        if x[i - 1] < 0.0 && x[i] >= 0.0 {
            let f = -x[i - 1] / (x[i] - x[i - 1]);
            crossings.push(t[i - 1] + f * (t[i] - t[i - 1]));
        }
    }
    assert!(crossings.len() >= 3, "too few zero crossings");
    (crossings.last().unwrap() - crossings[0]) / (crossings.len() - 1) as f64
}

fn free_period(sim: &mut Simulator, mode: usize, amplitude: f64, duration: f64, dt: f64) -> f64 {
    let n = sim.model().mode_count();
    let mut q = vec![0.0; n];
    q[mode] = amplitude;
    sim.set_modal_state(&q, &vec![0.0; n]).unwrap();
    let (h, div) = run(
        sim,
        &RunOptions {
            duration,
            sample_interval: Some(dt),
            window: None,
        },
        |_| {},
    )
    .unwrap();
    assert!(div.is_none());
    period(&h.time, &h.modal[mode])
}

/// Mode 2 of a bare strip (two modes, no electric coupling) in free vibration at tip amplitude
/// A: the cubic beam's softening matches its one-mode harmonic balance
/// ω² = (K + ¾α₁A²)/(M + ½α₂A²) within 5 % at A = 0.01 and 0.02 m; the exact beam's backbone
/// agrees with the cubic one to leading order in A²: the coefficients κ₀ of
/// ω/ω₀ − 1 = κ₀A² + κ₁A⁴ (Richardson from the two amplitudes) and the harmonic balance's within
/// 0.5 % (measured: 1e-4 and 1e-5). Still air, no drag.
#[test]
fn mode_two_softens_as_its_coefficients_predict() {
    let kappa = |kinematics: &str| -> (Vec<f64>, Vec<f64>) {
        let def = ModelDefinition::from_toml_with_overrides(
            &bare_strip_toml(),
            &[
                "modes.count=2".into(),
                "simulation.max_time_step=2e-5".into(),
                format!("structure.kinematics={kinematics}"),
                "aero.normal_drag_coefficient=0".into(),
            ],
        )
        .unwrap();
        let model = Arc::new(CoupledModel::new(&def).unwrap());
        let m = model.modes();
        let c = model.coefficients();
        let (m2, w2) = (m.generalized_masses[1], m.omegas[1]);
        let k2 = m2 * w2 * w2;
        let (a1, a2) = (c.p(1, 1, 1, 1), c.m(1, 1, 1, 1));
        let (mut measured, mut predicted) = (Vec::new(), Vec::new());
        for amp in [0.01, 0.02] {
            let mut sim = Simulator::new(model.clone(), PortMode::Voltage).unwrap();
            let t = free_period(&mut sim, 1, amp, 1.0, 2e-5);
            let w = 2.0 * std::f64::consts::PI / t;
            let hb = ((k2 + 0.75 * a1 * amp * amp) / (m2 + 0.5 * a2 * amp * amp)).sqrt();
            println!(
                "{kinematics}: A = {amp} m: ω/ω₀ − 1 measured {:.5e}, harmonic balance {:.5e}",
                w / w2 - 1.0,
                hb / w2 - 1.0
            );
            measured.push((w / w2 - 1.0) / (amp * amp));
            predicted.push((hb / w2 - 1.0) / (amp * amp));
        }
        (measured, predicted)
    };
    let leading = |k: &[f64]| k[0] - (k[1] - k[0]) / 3.0; // κ(A) = κ₀ + κ₁A², A₂ = 2A₁
    let (cubic, hb) = kappa("cubic");
    for (m, p) in cubic.iter().zip(&hb) {
        assert!(*p < 0.0 && *m < 0.0, "mode 2 must soften: {m} {p}");
        assert!(
            (m - p).abs() < 0.05 * p.abs(),
            "cubic κ {m:.4} vs harmonic balance {p:.4}"
        );
    }
    let (exact, _) = kappa("exact");
    let (ke, kc, kh) = (leading(&exact), leading(&cubic), leading(&hb));
    println!("leading κ₀ (1/m²): exact {ke:.4}, cubic {kc:.4}, harmonic balance {kh:.4}");
    assert!(
        (ke - kc).abs() < 5e-3 * kc.abs(),
        "exact κ₀ {ke} vs cubic {kc}"
    );
    assert!(
        (ke - kh).abs() < 5e-3 * kh.abs(),
        "exact κ₀ {ke} vs harmonic balance {kh}"
    );
}

#[test]
fn open_circuit_frequency_exceeds_short_circuit_by_the_coupling() {
    let base = r#"
name = "one_patch"
[substrate]
length = 0.513
width = 0.1016
thickness = 0.000375
density = 2840.0
modulus = 68.9e9
[materials.P-876A12]
modulus = 23.3e9
density = 4666.0
e31 = -0.6
permittivity = 33.63e-9
thickness = 0.0005
[[sheets]]
name = "patch"
material = "P-876A12"
x_start = 0.02
length = 0.061
width = 0.035
surface = "top"
[modes]
count = 1
damping = 0.0
[structure]
kinematics = "cubic"
[nonlinear]
stiffness = "off"
inertia = "off"
electric = "off"
"#;
    let run_with = |load: &str| {
        let def = ModelDefinition::from_toml_with_overrides(base, &[load.to_string()]).unwrap();
        let model = Arc::new(CoupledModel::new(&def).unwrap());
        let mut sim = Simulator::new(model.clone(), PortMode::Voltage).unwrap();
        (free_period(&mut sim, 0, 0.01, 6.0, 1e-4), model)
    };
    // "short circuit": R C ω ≈ 1.6e-3 (R = 2 kΩ keeps the RC pole, 1/RC ≈ 7e3 1/s, inside RK4's
    // stability region at the 1e-4 s step)
    let (t_sc, model) = run_with("default_load={kind=\"resistor\", resistance=2e3}");
    let (t_oc, model_oc) = run_with("default_load={kind=\"open\"}");
    // the linearisation's eigenvalues give the same open-circuit frequency
    let (a, _) = model_oc.linear_matrices();
    let eig = a.eigenvalues().unwrap();
    let w_lin = eig.iter().map(|z| z.im).fold(0.0_f64, f64::max);
    let w_oc = 2.0 * std::f64::consts::PI / t_oc;
    println!("open circuit: ω from the linear matrices {w_lin:.8}, from the run {w_oc:.8}");
    assert!(
        (w_lin - w_oc).abs() < 1e-6 * w_oc,
        "linear ω {w_lin} vs marched {w_oc}"
    );
    let m = model.modes();
    let chi = model.port_modal_coupling(0)[0];
    let cap = model.ports()[0].capacitance;
    let k = m.generalized_masses[0] * m.omegas[0].powi(2);
    // open circuit adds the stiffness χ²/C: ω_oc² = ω_sc² (1 + χ²/(C K))
    let predicted = (1.0 + chi * chi / (cap * k)).sqrt() - 1.0;
    let measured = t_sc / t_oc - 1.0;
    println!("ω_oc/ω_sc − 1: measured {measured:.5e}, predicted {predicted:.5e}");
    assert!(predicted > 1e-5);
    assert!(
        (measured - predicted).abs() < 0.02 * predicted,
        "measured {measured:.4e} predicted {predicted:.4e}"
    );
}

#[test]
fn forced_vibration_trends_follow_the_paper() {
    // partly covered, F₀ sin Ωt at x_f = 60 mm, Ω near the 2nd natural frequency, 430 kΩ on film #4
    let mut last: Option<(f64, f64, f64)> = None;
    for f0 in [0.4, 4.0, 14.4] {
        let mut def = partly_covered();
        def.shaker.amplitude = f0;
        def.shaker.frequency = 8.6;
        def.initial.tip_deflection = 0.0;
        def.modes.damping = 0.015;
        let mut sim = simulator(&def);
        let (h, div) = run(
            &mut sim,
            &RunOptions {
                duration: 8.0,
                sample_interval: Some(5e-4),
                window: Some(3.0),
            },
            |_| {},
        )
        .unwrap();
        let r = summarise(&sim, &h, div, Some(3.0));
        assert!(r.bounded, "F0 = {f0}: {:?}", r.divergence);
        let film4 = r.ports.iter().find(|p| p.name == "film4").unwrap();
        let acc = &h.tip_acceleration[h.tip_acceleration.len() - 6000..];
        let s = piezoflag::analysis::signal::Spectrum::new(acc, h.dt);
        let a3 = s.amplitude_at(3.0 * 8.6);
        println!(
            "F0 = {f0:5.1} N: w/L = {:.4}, acc = {:.3} g, film4 V = {:.4} V, 3Ω acc = {a3:.4} m/s², ratio {:.4}, f = {:.3} Hz",
            r.tip_amplitude_over_length,
            r.tip_acceleration_amplitude_g,
            film4.voltage_amplitude_v,
            r.acceleration_harmonic_ratio,
            r.dominant_frequency_hz
        );
        assert!((r.dominant_frequency_hz - 8.6).abs() < 0.1);
        if let Some((w, v, h3)) = last {
            assert!(
                r.tip_amplitude_over_length > w,
                "tip amplitude grows with F0"
            );
            assert!(
                film4.voltage_amplitude_v > v,
                "film 4 voltage grows with F0"
            );
            assert!(a3 > h3, "3Ω acceleration harmonic grows with F0");
        }
        last = Some((r.tip_amplitude_over_length, film4.voltage_amplitude_v, a3));
    }
}

/// One film, one linear mode, shaken at 8 Hz, feeding an ideal bridge with forward drop.
fn bridge_case(extra: &[&str]) -> ModelDefinition {
    let base = r#"
name = "one_film_bridge"
[substrate]
length = 0.513
width = 0.1016
thickness = 0.000375
density = 2840.0
modulus = 68.9e9
[materials.DT4-028K]
modulus = 3.0e9
density = 1789.0
e31 = -0.01
permittivity = 107e-12
thickness = 40e-6
[[sheets]]
name = "film"
material = "DT4-028K"
x_start = 0.0
length = 0.171
width = 0.016
surface = "top"
[modes]
count = 1
damping = 0.015
[structure]
kinematics = "cubic"
[nonlinear]
stiffness = "off"
inertia = "off"
electric = "off"
[shaker]
amplitude = 0.5
frequency = 3.0
position = 0.513
[default_load]
kind = "bridge"
capacitance = 4.7e-6
resistance = 4.3e6
forward_drop = 0.1
"#;
    let o: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
    ModelDefinition::from_toml_with_overrides(base, &o).unwrap()
}

#[test]
fn bridge_dc_voltage_matches_the_charge_balance() {
    // Steady state of an ideal bridge fed by a sinusoidal source current of amplitude I at ω,
    // through the port capacitance C_p: per half period the source gives 2I/ω, 2C_p(V_dc + 2V_f)
    // of it swings C_p from −V_c to +V_c, the rest feeds R: V_dc π/(ωR) = 2I/ω − 2C_p(V_dc + 2V_f),
    // so V_dc = (2I − 4ωC_pV_f) R / (π + 2ωRC_p). Ripple (T/2)/(RC₀) ≈ 1 %: compare the mean.
    let def = bridge_case(&[]);
    let mut sim = simulator(&def);
    let (h, div) = run(
        &mut sim,
        &RunOptions {
            duration: 120.0,
            sample_interval: Some(1e-3),
            window: Some(5.0),
        },
        |_| {},
    )
    .unwrap();
    assert!(div.is_none());
    let r = summarise(&sim, &h, None, Some(5.0));
    let model = sim.model().clone();
    let cp = model.ports()[0].capacitance;
    // source current amplitude from the modal velocity: i_s = χ q̇
    let chi = model.port_modal_coupling(0)[0];
    let n0 = h.time.len() - 5000;
    let qd: Vec<f64> = h.modal[0][n0..]
        .windows(3)
        .map(|w| (w[2] - w[0]) / (2.0 * h.dt))
        .collect();
    let i_amp = chi.abs() * piezoflag::analysis::signal::amplitude(&qd);
    let w = 2.0 * std::f64::consts::PI * 3.0;
    let (rl, vf) = (4.3e6, 0.1);
    let predicted =
        (2.0 * i_amp - 4.0 * w * cp * vf) * rl / (std::f64::consts::PI + 2.0 * w * rl * cp);
    let measured = r.ports[0].dc_voltage_v;
    println!(
        "bridge: I = {i_amp:.4e} A, V_dc measured {measured:.4} V, predicted {predicted:.4} V, AC amplitude {:.4} V",
        r.ports[0].voltage_amplitude_v
    );
    assert!(predicted > 0.2, "case too weak: {predicted}");
    assert!(
        (measured - predicted).abs() < 0.01 * predicted,
        "V_dc {measured} vs {predicted}"
    );
    // the AC voltage is clamped at V_dc + 2V_f (up to the ripple)
    assert!((r.ports[0].voltage_amplitude_v - (measured + 2.0 * vf)).abs() < 0.1 * measured);
    assert!(
        r.energy_balance_residual < 1e-6,
        "energy residual {}",
        r.energy_balance_residual
    );
}

#[test]
fn shockley_bridge_converges_with_the_step_and_balances_energy() {
    // The same shaken film on a bridge of four DF04S-like Shockley diodes (the model file's defaults)
    // charging 4.7 µF across 4.3 MΩ. The stiff bridge network is split around each RK4 step
    // (Strang), so V_dc after 20 s must converge at second order in the step; the default
    // 1 ms step must be within 1e-4 of the converged value; and the energy ledger (RK4 part
    // plus the network's losses) must balance.
    let load = "default_load={kind=\"shockley_bridge\",capacitance=4.7e-6,resistance=4.3e6}";
    let at = |h: f64| {
        let step = format!("simulation.max_time_step={h}");
        let mut sim = simulator(&bridge_case(&[load, &step]));
        sim.advance_to(20.0).unwrap();
        (
            sim.port(0).dc_voltage,
            sim.port(0).voltage,
            sim.energy().relative_residual(),
        )
    };
    let reference = at(6.25e-5).0;
    let (v1, _, res1) = at(1e-3);
    let (v2, _, _) = at(5e-4);
    let (v3, _, res3) = at(2.5e-4);
    let (e1, e2, e3) = (v1 - reference, v2 - reference, v3 - reference);
    println!(
        "Shockley bridge V_dc(20 s) = {reference:.6} V; errors at h = 1, 0.5, 0.25 ms: {e1:.3e} {e2:.3e} {e3:.3e}; ledger residual {res1:.2e} / {res3:.2e}"
    );
    assert!(reference > 0.1, "case too weak: V_dc {reference}");
    assert!(
        (e1 / reference).abs() < 1e-4,
        "1 ms step: {v1} vs {reference}"
    );
    let order = (e2 / e3).abs().log2();
    assert!(
        order > 1.6,
        "order {order}: errors {e1:.3e} {e2:.3e} {e3:.3e}"
    );
    assert!(res1 < 1e-6 && res3 < 1e-6, "ledger {res1:.2e} {res3:.2e}");
}

/// The ports' source currents are the currents their port equations see: with no host current,
/// C dV/dt = I_s − G V = `source_current`, to round-off, whether the equations take I_s from
/// the modal map (the exact beam) or from the sheets' edge rates (the cubic beam with its
/// nonlinear electric measure); every port's outputs agree to the bit read one by one or all
/// at once.
#[test]
fn port_source_currents_are_the_port_equations() {
    for extra in [
        &[][..],
        &["structure.kinematics=cubic", "nonlinear.electric=on"][..],
    ] {
        let mut o = vec!["initial.tip_deflection=0.05"];
        o.extend_from_slice(extra);
        let mut sim = simulator(&fully_covered(&o));
        sim.advance_to(0.0505).unwrap();
        let np = sim.model().ports().len();
        let mut ports = Vec::new();
        sim.ports(&mut ports);
        let rates = sim.output_rates(0.0, &vec![0.0; np]).unwrap();
        let scale = ports
            .iter()
            .fold(0.0_f64, |m, p| m.max(p.source_current.abs()));
        assert!(scale > 0.0, "{extra:?}: no current");
        for (k, p) in ports.iter().enumerate() {
            let one = sim.port(k);
            let bits = |p: &piezoflag::system::PortOutputs| {
                [
                    p.voltage,
                    p.source_current,
                    p.host_power,
                    p.load_power,
                    p.dc_voltage,
                ]
                .map(f64::to_bits)
            };
            assert_eq!(bits(&one), bits(p), "{extra:?}: port {k}");
            let c = sim.model().ports()[k].capacitance;
            let from_equation = c * rates.ports[k].voltage;
            assert!(
                (p.source_current - from_equation).abs() <= 1e-12 * scale,
                "{extra:?}: port {k}: source current {:e} A, C dV/dt = {from_equation:e} A",
                p.source_current
            );
        }
    }
}
