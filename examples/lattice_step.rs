//! Wall-clock cost of one lattice step of the default physics (exact beam, exact coupling,
//! drag) at 23 m/s on its limit cycle, for profiling (`perf record`); the criterion bench
//! `coupled` is the reference measurement.
use piezoflag::spec::ModelDefinition;
use piezoflag::system::{CoupledModel, PortMode, Simulator};
use std::sync::Arc;
use std::time::Instant;
fn main() {
    let extra: Vec<String> = std::env::args().skip(1).collect();
    let mut o = vec!["flow.speed=23".to_string()];
    o.extend(extra);
    let def = ModelDefinition::from_toml_with_overrides(piezoflag::spec::DEFAULT_MODEL_TOML, &o)
        .expect("model");
    let dt = def.substrate.length / def.aero.chordwise as f64 / 23.0;
    let mut sim = Simulator::new(
        Arc::new(CoupledModel::new(&def).expect("model")),
        PortMode::Voltage,
    )
    .expect("simulator");
    // warm up to a lattice update, so that each Δt below is one update and one RK4 step
    sim.advance_to((3.0 / dt).ceil() * dt).expect("warm-up");
    let steps = (20.0 / dt) as usize;
    let t0 = Instant::now();
    for _ in 0..steps {
        let t = sim.time() + dt;
        sim.advance_to(t).expect("step");
    }
    let wall = t0.elapsed().as_secs_f64();
    println!(
        "{steps} lattice steps: {:.2} µs per step; tip {:.4} m",
        wall / steps as f64 * 1e6,
        sim.tip().deflection
    );
}
