//! The march's dense output (`Simulator::advance_to` ending inside an RK4 step and taking the
//! state there from the step's continuous extension): its order of accuracy, a trajectory that
//! does not depend on where the calls end, input changes that take effect at the call's end,
//! and a bit-exact state round trip in the middle of a step.
//!
//! One case throughout: the default model on a 10 × 4 lattice with 10 wake rows (fast in a
//! test) at U = 23 m/s, from its initial tip deflection: the lattice step is
//! Δt = L/10/U = 2.23 ms, and the samples every 1 ms fall inside lattice steps.

use piezoflag::spec::{DEFAULT_MODEL_TOML, ModelDefinition};
use piezoflag::system::{CoupledModel, PortMode, Simulator};
use std::sync::Arc;

const U: f64 = 23.0;
const SAMPLE: f64 = 1e-3;

/// The case with `m` RK4 sub-steps per lattice step.
fn simulator(m: usize, dense: bool) -> Simulator {
    let base = ModelDefinition::from_toml_with_overrides(DEFAULT_MODEL_TOML, &[]).unwrap();
    let dt = base.substrate.length / 10.0 / U;
    let def = ModelDefinition::from_toml_with_overrides(
        DEFAULT_MODEL_TOML,
        &[
            format!("flow.speed={U}"),
            "aero.chordwise=10".into(),
            "aero.spanwise=4".into(),
            "aero.wake_rows=10".into(),
            // m sub-steps: Δt/hmax just below m
            format!(
                "simulation.max_time_step={:e}",
                dt / m as f64 * (1.0 + 1e-9)
            ),
        ],
    )
    .unwrap();
    let mut sim = Simulator::new(
        Arc::new(CoupledModel::new(&def).unwrap()),
        PortMode::Voltage,
    )
    .unwrap();
    sim.set_dense_output(dense);
    sim
}

/// q₁ at every sample over `duration` seconds.
fn samples(sim: &mut Simulator, duration: f64) -> Vec<f64> {
    let count = (duration / SAMPLE).round() as usize;
    (1..=count)
        .map(|s| {
            sim.advance_to(s as f64 * SAMPLE).unwrap();
            sim.modal_coordinates()[0]
        })
        .collect()
}

/// max |a − b| / max |b|.
fn relative_gap(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}

/// The dense output is third order inside a step and RK4 is fourth order at the lattice
/// updates, so the samples' error against a 32-sub-step reference falls as h⁴ (h⁴ from both;
/// a linear interpolant would give h²). Observed orders between successive halvings of h must
/// exceed 3.5, and the error with one sub-step must stay below 1e-4 of the amplitude: 600 times
/// below the lattice's own discretisation error at the default size (about 6 %,
/// docs/validation.md). This case's Δt is 3 times the default lattice's, whose error is then
/// about 3⁴ = 81 times smaller still.
#[test]
fn samples_between_lattice_updates_converge_at_fourth_order() {
    let duration = 0.5;
    let reference = samples(&mut simulator(32, false), duration);
    let gaps: Vec<f64> = [1, 2, 4]
        .iter()
        .map(|&m| relative_gap(&samples(&mut simulator(m, true), duration), &reference))
        .collect();
    let stepped = relative_gap(&samples(&mut simulator(1, false), duration), &reference);
    let orders: Vec<f64> = gaps.windows(2).map(|g| (g[0] / g[1]).log2()).collect();
    println!(
        "dense-output gaps (1, 2, 4 sub-steps) {:.3e} {:.3e} {:.3e}, orders {orders:.2?}; stepping to each sample (1 sub-step): {stepped:.3e}",
        gaps[0], gaps[1], gaps[2]
    );
    assert!(gaps[0] < 1e-4, "one sub-step: gap {:.3e}", gaps[0]);
    for o in orders {
        assert!(o > 3.5, "observed order {o:.2} (gaps {gaps:.3?})");
    }
}

/// Marches that end every 1 ms and every 0.7 ms take the same RK4 steps, one per lattice
/// update: their states at a common time are equal to the last bit (the step ahead included).
#[test]
fn the_trajectory_does_not_depend_on_where_the_calls_end() {
    let end = 0.7;
    let mut states = Vec::new();
    for every in [1e-3, 0.7e-3, 2.9e-3] {
        let mut sim = simulator(1, true);
        let mut s = 1;
        while (s as f64) * every < end - 1e-9 {
            sim.advance_to(s as f64 * every).unwrap();
            s += 1;
        }
        sim.advance_to(end).unwrap();
        // one step per update, plus the step taken ahead past `end`
        assert_eq!(
            sim.time_steps(),
            sim.lattice_updates() + 1,
            "calls every {every} s"
        );
        states.push(sim.serialize_state());
    }
    assert!(states[1] == states[0] && states[2] == states[0]);
}

/// A force set at t_c (inside a lattice step, where the march had already taken the step ahead)
/// acts from t_c: the response equals that of the march that stepped to t_c exactly to the
/// order of the time-stepping error (below 1e-4, as above), and is 100 times closer to it than
/// one where the force came Δt/4 later.
#[test]
fn an_input_set_inside_a_step_takes_effect_at_once() {
    let (t_c, end, force) = (0.3005, 0.6, 0.05);
    let run = |dense: bool, at: f64| {
        let mut sim = simulator(1, dense);
        sim.advance_to(at).unwrap();
        if dense {
            assert!(sim.next_aero_update().unwrap() > at);
        }
        sim.set_external_force(force).unwrap();
        samples_from(&mut sim, at, end)
    };
    let dense = run(true, t_c);
    let stepped = run(false, t_c);
    let late = run(false, t_c + 0.25 * lattice_step());
    let n = dense.len().min(stepped.len()).min(late.len());
    let gap = relative_gap(&dense[..n], &stepped[..n]);
    let late_gap = relative_gap(&late[..n], &stepped[..n]);
    println!("force at t_c: dense vs stepped {gap:.3e}; applied Δt/4 late {late_gap:.3e}");
    assert!(gap < 1e-4, "gap {gap:.3e}");
    assert!(gap < late_gap / 100.0, "gap {gap:.3e}, late {late_gap:.3e}");
}

/// Δt = Δx/U of the case, s.
fn lattice_step() -> f64 {
    let def = ModelDefinition::from_toml_with_overrides(DEFAULT_MODEL_TOML, &[]).unwrap();
    def.substrate.length / 10.0 / U
}

/// q₁ at the samples after `from` up to `end` (the sample grid of [`samples`]).
fn samples_from(sim: &mut Simulator, from: f64, end: f64) -> Vec<f64> {
    let first = (from / SAMPLE).floor() as usize + 1;
    let last = (end / SAMPLE).round() as usize;
    (first..=last)
        .map(|s| {
            sim.advance_to(s as f64 * SAMPLE).unwrap();
            sim.modal_coordinates()[0]
        })
        .collect()
}

/// A state saved inside a step (with its step ahead) and restored into a fresh simulator goes
/// on exactly as the original.
#[test]
fn a_state_saved_inside_a_step_goes_on_bit_for_bit() {
    let mut a = simulator(1, true);
    a.advance_to(0.2505).unwrap();
    let bytes = a.serialize_state();
    let mut b = simulator(1, true);
    b.deserialize_state(&bytes).unwrap();
    let ta = samples_from(&mut a, 0.2505, 0.4);
    let tb = samples_from(&mut b, 0.2505, 0.4);
    assert_eq!(ta, tb);
    assert_eq!(a.serialize_state(), b.serialize_state());
}

/// A snapshot taken into the buffers of another state (`snapshot_into` reuses them: the
/// buffer here holds a state of another time, with no step ahead) and restored into a
/// simulator that has run elsewhere goes on exactly as the original.
#[test]
fn a_snapshot_into_a_used_buffer_restores_bit_for_bit() {
    let mut a = simulator(1, true);
    let mut buffer = a.snapshot();
    a.advance_to(0.2505).unwrap();
    a.snapshot_into(&mut buffer);
    let mut b = simulator(1, true);
    b.advance_to(0.1).unwrap();
    b.restore(&buffer).unwrap();
    assert_eq!(a.serialize_state(), b.serialize_state());
    let ta = samples_from(&mut a, 0.2505, 0.4);
    let tb = samples_from(&mut b, 0.2505, 0.4);
    assert_eq!(ta, tb);
    assert_eq!(a.serialize_state(), b.serialize_state());
}
