//! N lattice steps of the default model at U = 23 m/s after 3 s on its limit cycle, with the
//! wall time per step: a loop short enough to count its instructions, which no other load on
//! the machine disturbs.
//!
//! ```text
//! cargo run --release --example step_loop -- STEPS [KEY=VALUE ...]
//! valgrind --tool=callgrind target/release/examples/step_loop 2000
//! valgrind --tool=callgrind target/release/examples/step_loop 12000
//! ```
//!
//! The difference of the two counts over 10,000 is the instructions per lattice step (the
//! model build and the warm-up cancel). `KEY=VALUE` edits the model as `--set` does, e.g.
//! `structure.kinematics=cubic nonlinear.inertia=off` for the cubic beam of
//! `coupled_step_simulator_fast`.
use piezoflag::spec::ModelDefinition;
use piezoflag::system::{CoupledModel, PortMode, Simulator};
use std::sync::Arc;
use std::time::Instant;

const U: f64 = 23.0;

fn main() {
    let mut args = std::env::args().skip(1);
    let steps: usize = args
        .next()
        .map_or(200_000, |s| s.parse().expect("STEPS: a step count"));
    let mut edits = vec![format!("flow.speed={U}")];
    edits.extend(args);
    let def =
        ModelDefinition::from_toml_with_overrides(piezoflag::spec::DEFAULT_MODEL_TOML, &edits)
            .expect("model");
    let model = Arc::new(CoupledModel::new(&def).expect("model"));
    let mut sim = Simulator::new(model, PortMode::Voltage).expect("simulator");
    let dt = def.substrate.length / def.aero.chordwise as f64 / U;
    sim.advance_to((3.0 / dt).ceil() * dt).expect("warm-up");
    let start = Instant::now();
    for _ in 0..steps {
        let t = sim.time() + dt;
        sim.advance_to(t).expect("step");
    }
    let per_step = start.elapsed().as_secs_f64() / steps.max(1) as f64;
    println!(
        "{steps} lattice steps: {:.3} us per step; tip {:.6} m",
        per_step * 1e6,
        sim.tip().deflection
    );
}
