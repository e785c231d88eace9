//! Wall-clock cost of each kernel of the exact beam on the default model's grid (5 modes,
//! `structure.quadrature_nodes` = 24 unless given as the first argument) at a large-amplitude
//! state, for tuning; one line per kernel, ns per call (median of 7 runs).
use piezoflag::spec::ModelDefinition;
use piezoflag::structure::ModeSet;
use piezoflag::structure::exact::{DragParameters, ExactBeam};
use piezoflag::system::{CoupledModel, PortMode, Simulator};
use std::hint::black_box;
use std::sync::Arc;
use std::time::Instant;

fn time(name: &str, mut f: impl FnMut(usize)) {
    let reps = 200_000;
    let mut runs: Vec<f64> = (0..7)
        .map(|_| {
            let t = Instant::now();
            for r in 0..reps {
                f(r);
            }
            t.elapsed().as_secs_f64() / reps as f64 * 1e9
        })
        .collect();
    runs.sort_by(f64::total_cmp);
    println!("{name:<28} {:8.1} ns", runs[3]);
}

fn main() {
    let nodes: usize = std::env::args()
        .nth(1)
        .map_or(24, |s| s.parse().expect("node count"));
    let def = ModelDefinition::from_toml(piezoflag::spec::DEFAULT_MODEL_TOML).expect("model");
    let modes = ModeSet::from_definition(&def).expect("modes");
    let beam = ExactBeam::new(&modes, nodes, 0.0);
    let n = beam.mode_count();
    let mut w = beam.work();
    let q0 = [0.08, -0.01, 0.004, -0.002, 0.001];
    let qd = [0.6, -0.2, 0.1, -0.05, 0.02];
    let mut q = q0[..n].to_vec();
    let mut rhs = vec![0.0; n];
    let mut m = vec![0.0; n * n];
    let drag = DragParameters {
        factor: 0.5 * 1.2 * 0.5 * 0.1016,
        flow_speed: 23.0,
    };
    println!("{} nodes, {n} modes", beam.node_count());
    time("evaluate", |r| {
        q[0] = q0[0] + 1e-9 * (r % 2) as f64;
        beam.evaluate(black_box(&q), &qd[..n], &mut w);
    });
    time("mass_matrix", |_| beam.mass_matrix(&w, black_box(&mut m)));
    time("subtract_inertial_forces", |_| {
        beam.subtract_inertial_forces(&mut w, black_box(&mut rhs))
    });
    time("add_drag_forces", |_| {
        black_box(beam.add_drag_forces(&qd[..n], drag, &mut w, black_box(&mut rhs)));
    });
    let def23 = ModelDefinition::from_toml_with_overrides(
        piezoflag::spec::DEFAULT_MODEL_TOML,
        &["flow.speed=23".to_string()],
    )
    .expect("model");
    let mut sim = Simulator::new(
        Arc::new(CoupledModel::new(&def23).expect("model")),
        PortMode::Voltage,
    )
    .expect("simulator");
    let dt = def23.substrate.length / def23.aero.chordwise as f64 / 23.0;
    // warm up to a lattice update, so that each Δt below is one update and one RK4 step
    sim.advance_to((1.0 / dt).ceil() * dt).expect("warm-up");
    let mut acc = vec![0.0; n];
    // the beam's kinematics are cached for the unchanged state: the rest of the right-hand side
    time("derivative (cached kinematics)", |_| {
        sim.modal_accelerations(black_box(&mut acc))
    });
    time("lattice step (advance_to)", |_| {
        let t = sim.time() + dt;
        sim.advance_to(t).expect("step")
    });
}
