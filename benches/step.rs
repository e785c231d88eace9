//! Cost of one RK4 step of the fully covered model: 5 modes, all nonlinear terms, 24 sheets
//! (24 ports with resistors), driven by the shaker near its second mode; and the same step
//! with every port on a built-in Shockley-diode bridge (22 µF, 750 kΩ), whose implicit network
//! solves are split around the RK4 step.
use criterion::{Criterion, criterion_group, criterion_main};
use piezoflag::spec::ModelDefinition;
use piezoflag::system::{CoupledModel, PortMode, Simulator};
use std::hint::black_box;
use std::sync::Arc;

fn rk4_step(c: &mut Criterion) {
    let def = ModelDefinition::from_toml_with_overrides(
        piezoflag::spec::DEFAULT_MODEL_TOML,
        &[
            "initial.tip_deflection=0.05".into(),
            // keep the flag moving (a free decay would end in subnormal numbers)
            "shaker.amplitude=2".into(),
            "shaker.frequency=9".into(),
        ],
    )
    .unwrap();
    bench(c, "rk4_step_fully_covered_5modes_24sheets", &def);
    let mut bridged = def.clone();
    bridged.default_load = piezoflag::spec::Load::shockley_bridge(22e-6, 750e3);
    bench(c, "rk4_step_fully_covered_24_shockley_bridges", &bridged);
}

fn bench(c: &mut Criterion, name: &str, def: &ModelDefinition) {
    let h = def.simulation.max_time_step;
    let model = Arc::new(CoupledModel::new(def).unwrap());
    let mut sim = Simulator::new(model, PortMode::Voltage).unwrap();
    // past the start-up, with the bridges conducting
    sim.advance_to(2.0).unwrap();
    c.bench_function(name, |b| {
        b.iter(|| {
            let t = sim.time() + h;
            sim.advance_to(black_box(t)).unwrap();
        })
    });
}

criterion_group! {
    name = benches;
    // no plots: the plotters backend needs system fonts a fresh machine may not have
    config = Criterion::default().without_plots();
    targets = rk4_step
}
criterion_main!(benches);
