//! Cost of one coupled aeroelastic step: the default 30 × 10 lattice + 30 wake rows coupled to
//! the 5-mode fully covered flag with 24 films (24 ports on 750 kΩ), on the cubic beam
//! (`structure.kinematics = "cubic"`) with curvature stiffness and electric nonlinearity on,
//! `nonlinear.inertia = off` (so the response is a bounded LCO,
//! w/L ≈ 0.33 at 6.56 Hz, for as long as the bench runs), U = 23 m/s: Δt = Δx/U = 0.743 ms,
//! one RK4 step per aerodynamic step (the default `simulation.max_time_step` = 1 ms is longer
//! than Δt). Each bench starts on the LCO (3 s marched first).
//!
//! - `coupled_step_simulator_fast`: `Simulator::advance_to(t + Δt)` with the built-in lattice
//!   (the fast step of `AeroModel`);
//! - `coupled_step_external_fast` / `coupled_step_external_dense`: an otherwise identical marcher
//!   that drives the same `Simulator` (run in still air) with forces from an external lattice —
//!   `AeroModel` or the dense per-step solve `aero::dense::DenseAero` — through
//!   `set_aero_forces`, one lattice update then Δt of RK4 per step (the built-in coupling's
//!   order).
//!
//! After the criterion benches, each variant marches 10 simulated seconds timed with `Instant`
//! and prints µs per step and simulated seconds per wall second; so does the built-in coupling
//! with `simulation.max_time_step = 8e-4` s (also one RK4 sub-step per lattice step: the same
//! figure as the default, a check that no sub-stepping hides in it).
use criterion::{Criterion, criterion_group, criterion_main};
use piezoflag::aero::AeroModel;
use piezoflag::aero::dense::DenseAero;
use piezoflag::spec::ModelDefinition;
use piezoflag::system::{CoupledModel, PortMode, Simulator};
use std::hint::black_box;
use std::sync::Arc;
use std::time::Instant;

const U: f64 = 23.0;

fn definition(speed: f64) -> ModelDefinition {
    definition_with(speed, &[])
}

fn definition_with(speed: f64, extra: &[&str]) -> ModelDefinition {
    let mut o: Vec<String> = vec![
        "structure.kinematics=cubic".into(),
        "nonlinear.inertia=off".into(),
        "nonlinear.stiffness=on".into(),
        "nonlinear.electric=on".into(),
        format!("flow.speed={speed}"),
    ];
    o.extend(extra.iter().map(|s| s.to_string()));
    ModelDefinition::from_toml_with_overrides(piezoflag::spec::DEFAULT_MODEL_TOML, &o).unwrap()
}

/// An external lattice driving a still-air simulator.
trait Lattice {
    fn advance(&mut self, q: &[f64], qd: &[f64]) -> &[f64];
    fn time_step(&self) -> f64;
}
impl Lattice for AeroModel {
    fn advance(&mut self, q: &[f64], qd: &[f64]) -> &[f64] {
        AeroModel::advance(self, q, qd)
    }
    fn time_step(&self) -> f64 {
        AeroModel::time_step(self)
    }
}
impl Lattice for DenseAero {
    fn advance(&mut self, q: &[f64], qd: &[f64]) -> &[f64] {
        DenseAero::advance(self, q, qd)
    }
    fn time_step(&self) -> f64 {
        DenseAero::time_step(self)
    }
}

struct External<L: Lattice> {
    sim: Simulator,
    aero: L,
    q: Vec<f64>,
    qd: Vec<f64>,
}

impl<L: Lattice> External<L> {
    /// Δt of RK4 with the forces held, then the lattice update at the new state.
    fn step(&mut self) {
        let t = self.sim.time() + self.aero.time_step();
        self.sim.advance_to(t).unwrap();
        let n = self.q.len();
        self.q.copy_from_slice(&self.sim.modal_coordinates()[..n]);
        self.qd.copy_from_slice(&self.sim.modal_velocities()[..n]);
        let f = self.aero.advance(&self.q, &self.qd);
        self.sim.set_aero_forces(f);
    }
}

/// `make(model, q0, q̇0)` builds the lattice and returns it with Q_0 of its `start`.
fn external<L: Lattice>(
    make: impl FnOnce(&CoupledModel, &[f64], &[f64]) -> (L, Vec<f64>),
) -> External<L> {
    let model = Arc::new(CoupledModel::new(&definition(0.0)).unwrap());
    let mut sim = Simulator::new(model.clone(), PortMode::Voltage).unwrap();
    let (aero, f0) = make(&model, sim.modal_coordinates(), sim.modal_velocities());
    sim.set_aero_forces(&f0);
    let n = sim.modal_coordinates().len();
    External {
        sim,
        aero,
        q: vec![0.0; n],
        qd: vec![0.0; n],
    }
}

fn report(name: &str, dt: f64, mut step: impl FnMut()) {
    let steps = (10.0 / dt).round() as usize;
    let t = Instant::now();
    for _ in 0..steps {
        step();
    }
    let wall = t.elapsed().as_secs_f64();
    println!(
        "{name}: {steps} steps of {:.4} ms in {wall:.3} s: {:.2} µs per step, {:.1} simulated s per wall s",
        dt * 1e3,
        wall / steps as f64 * 1e6,
        10.0 / wall
    );
}

fn coupled(c: &mut Criterion) {
    let def = definition(U);
    let model = Arc::new(CoupledModel::new(&def).unwrap());
    let (l, b, rho) = (def.substrate.length, def.substrate.width, def.flow.density);
    let dt = {
        let mut a = model.aero().clone();
        a.set_speed(U).unwrap();
        a.time_step()
    };

    let mut sim = Simulator::new(model.clone(), PortMode::Voltage).unwrap();
    let warm = (3.0 / dt).ceil();
    sim.advance_to(warm * dt).unwrap();
    let amp = sim.tip().deflection;
    c.bench_function("coupled_step_simulator_fast", |bch| {
        bch.iter(|| {
            let t = sim.time() + dt;
            sim.advance_to(black_box(t)).unwrap();
        })
    });

    let make_fast = |m: &CoupledModel, q: &[f64], qd: &[f64]| {
        let mut a = AeroModel::new(l, b, &def.aero, rho, U, m.modes()).unwrap();
        let f = a.start(q, qd).to_vec();
        (a, f)
    };
    let make_dense = |m: &CoupledModel, q: &[f64], qd: &[f64]| {
        let mut a = DenseAero::new(l, b, &def.aero, rho, U, m.modes()).unwrap();
        let f = a.start(q, qd).to_vec();
        (a, f)
    };
    let mut fast = external(make_fast);
    let warm = (3.0 / dt).ceil() as usize; // as many lattice steps as the built-in simulator
    for _ in 0..warm {
        fast.step();
    }
    let mut dense = external(make_dense);
    for _ in 0..warm {
        dense.step();
    }
    // same physics: both external marchers are on the same LCO as the built-in coupling
    println!(
        "tip deflection after {warm} steps: simulator {amp:.6} m, external fast {:.6} m, external dense {:.6} m",
        fast.sim.tip().deflection,
        dense.sim.tip().deflection
    );
    c.bench_function("coupled_step_external_fast", |bch| bch.iter(|| fast.step()));
    c.bench_function("coupled_step_external_dense", |bch| {
        bch.iter(|| dense.step())
    });

    // twice, interleaved, to expose drift of a shared machine
    for _ in 0..2 {
        report("simulator (built-in fast lattice)", dt, || {
            let t = sim.time() + dt;
            sim.advance_to(t).unwrap();
        });
        report("external marcher, AeroModel (fast)", dt, || fast.step());
    }
    report("external marcher, DenseAero (dense)", dt, || dense.step());
    // One RK4 sub-step per aerodynamic step (simulation.max_time_step ≥ Δt): the structure's
    // cost drops 4×; whether that step is accurate enough is the user's call (see the docs).
    let coarse = Arc::new(
        CoupledModel::new(&definition_with(U, &["simulation.max_time_step=8e-4"])).unwrap(),
    );
    let mut sim1 = Simulator::new(coarse, PortMode::Voltage).unwrap();
    sim1.advance_to(warm as f64 * dt).unwrap();
    report(
        "simulator, simulation.max_time_step = 8e-4 (1 RK4 sub-step per lattice step)",
        dt,
        || {
            let t = sim1.time() + dt;
            sim1.advance_to(t).unwrap();
        },
    );
    println!(
        "LCO amplitude check: simulator tip {:.4} m after the benches (bounded)",
        sim.tip().deflection
    );
}

/// The default physics (exact beam, exact coupling, C_d = 0.5) of the default model at 23 m/s,
/// on its limit cycle: one lattice step Δt = Δx/U per iteration.
fn default_physics(c: &mut Criterion) {
    let def = ModelDefinition::from_toml_with_overrides(
        piezoflag::spec::DEFAULT_MODEL_TOML,
        &[format!("flow.speed={U}")],
    )
    .unwrap();
    let model = Arc::new(CoupledModel::new(&def).unwrap());
    let mut sim = Simulator::new(model, PortMode::Voltage).unwrap();
    let dt = def.substrate.length / def.aero.chordwise as f64 / U;
    let warm = (3.0 / dt).ceil();
    sim.advance_to(warm * dt).unwrap();
    c.bench_function("coupled_step_default_physics", |bch| {
        bch.iter(|| {
            let t = sim.time() + dt;
            sim.advance_to(black_box(t)).unwrap();
        })
    });
    report(
        "simulator, default physics (exact beam and coupling, drag)",
        dt,
        || {
            let t = sim.time() + dt;
            sim.advance_to(t).unwrap();
        },
    );
    println!(
        "default physics: tip {:.4} m after the bench (bounded LCO)",
        sim.tip().deflection
    );
}

/// The deforming lattice (`aero.lattice = "deforming"`, default 30 × 10 + 30, prescribed and
/// free wake) on the default physics at 23 m/s: one lattice update (influence matrix
/// re-assembled and factorised, loads, wake) and its RK4 step per iteration, from 1 s into the
/// limit cycle's growth.
fn deforming_lattice(c: &mut Criterion) {
    for wake in ["prescribed", "free"] {
        let def = ModelDefinition::from_toml_with_overrides(
            piezoflag::spec::DEFAULT_MODEL_TOML,
            &[
                format!("flow.speed={U}"),
                "aero.lattice=\"deforming\"".into(),
                format!("aero.wake=\"{wake}\""),
            ],
        )
        .unwrap();
        let model = Arc::new(CoupledModel::new(&def).unwrap());
        let mut sim = Simulator::new(model, PortMode::Voltage).unwrap();
        let dt = def.substrate.length / def.aero.chordwise as f64 / U;
        sim.advance_to((1.0 / dt).ceil() * dt).unwrap();
        c.bench_function(&format!("coupled_step_deforming_{wake}"), |bch| {
            bch.iter(|| {
                let t = sim.time() + dt;
                sim.advance_to(black_box(t)).unwrap();
            })
        });
    }
}

/// Building the default model (modes, sheets and ports, both forms of the lattice, the exact
/// beam and its stations): what every FMU instantiation and every study run pays first.
fn model_build(c: &mut Criterion) {
    let def = ModelDefinition::default_model();
    c.bench_function("coupled_model_new_default", |bch| {
        bch.iter(|| CoupledModel::new(black_box(&def)).unwrap())
    });
}

criterion_group! {
    name = benches;
    // No HTML plots: criterion's plotters backend needs system fonts a fresh machine lacks.
    config = Criterion::default().without_plots();
    targets = default_physics, coupled, deforming_lattice, model_build
}
criterion_main!(benches);
