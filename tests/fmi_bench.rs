//! Benchmark (ignored by default; run with
//! `cargo test --release --test fmi_bench -- --ignored --nocapture cost_per_do_step`): cost
//! per fmi2DoStep from a C-level loop through the exported library, against the engine marched
//! directly.
//!
//! `do_step_loop` marches the default FMU `STEPS` (env, default 2000) steps of `H` (env, s,
//! default 1e-4) at U = 23 m/s after 3 s on its limit cycle, for instruction counts under
//! callgrind: the difference of two runs' counts over the difference of their `STEPS` is the
//! instructions per `fmi2DoStep` (export, instantiation and warm-up cancel).
//!
//! ```text
//! cargo test --release --test fmi_bench --no-run     # prints the test binary's path
//! STEPS=1000 valgrind --tool=callgrind BINARY --ignored --exact do_step_loop
//! STEPS=6000 valgrind --tool=callgrind BINARY --ignored --exact do_step_loop
//! ```

mod fmi_common;
use fmi_common::*;
use piezoflag::spec::ModelDefinition;
use piezoflag::system::{CoupledModel, PortMode, Simulator};
use std::sync::Arc;
use std::time::Instant;

#[test]
#[ignore]
fn cost_per_do_step() {
    let def = ModelDefinition::default_model();
    let f = export_unpacked(&def, PortMode::Voltage, &scratch("bench"));
    let api = Api::load(&f.lib);
    let log = Log::default();
    let cb = callbacks(&log);
    let model = Arc::new(CoupledModel::new(&def).unwrap());
    println!(
        "model {} with {} ports, {} modes",
        def.name,
        model.ports().len(),
        model.mode_count()
    );
    for (u, h, n) in [
        (0.0, 1e-3, 2000usize),
        (0.0, 1e-4, 10000),
        (23.0, 1e-3, 1000),
        (23.0, 1e-4, 5000),
    ] {
        // Engine alone, reading the same outputs.
        let mut best_engine = f64::INFINITY;
        let mut best_fmu = f64::INFINITY;
        let mut best_fmu_all = f64::INFINITY;
        let outs: Vec<u32> = ["tip.deflection", "port[1].v"]
            .iter()
            .map(|x| f.vr(x))
            .collect();
        let out_vrs: Vec<u32> = f
            .xml
            .split("<ScalarVariable ")
            .filter(|s| s.contains("causality=\"output\""))
            .map(|s| {
                let v = s.find("valueReference=\"").unwrap() + 16;
                s[v..v + s[v..].find('"').unwrap()].parse().unwrap()
            })
            .collect();
        let mut steps_per_update = f64::NAN;
        for _ in 0..5 {
            let mut sim = Simulator::new(model.clone(), PortMode::Voltage).unwrap();
            sim.set_flow_speed(u).unwrap();
            let t0 = Instant::now();
            let mut t = 0.0;
            let mut acc = 0.0;
            for _ in 0..n {
                t += h;
                sim.advance_to(t).unwrap();
                acc += sim.tip().deflection + sim.port(0).voltage;
            }
            std::hint::black_box(acc);
            steps_per_update = sim.time_steps() as f64 / sim.lattice_updates() as f64;
            best_engine = best_engine.min(t0.elapsed().as_secs_f64() / n as f64);

            for (vrs, best) in [(&outs, &mut best_fmu), (&out_vrs, &mut best_fmu_all)] {
                let c = api.instantiate_with("b", &f.guid, &f.resource_uri(), &cb, false);
                api.init(c);
                assert_eq!(api.set(c, f.vr("U"), u), OK);
                let mut buf = vec![0.0; vrs.len()];
                let t0 = Instant::now();
                let mut t = 0.0;
                for _ in 0..n {
                    unsafe {
                        assert_eq!((api.do_step)(c, t, h, 1), OK);
                        assert_eq!(
                            (api.get_real)(c, vrs.as_ptr(), vrs.len(), buf.as_mut_ptr()),
                            OK
                        );
                    }
                    t += h;
                }
                *best = best.min(t0.elapsed().as_secs_f64() / n as f64);
                unsafe { (api.free)(c) };
            }
        }
        println!(
            "U = {u} m/s, h = {h:e}: engine {:.2} us/step ({steps_per_update:.3} RK4 steps per lattice update), FMU (2 outputs) {:.2} us/step ({:+.1} %), FMU (all {} outputs) {:.2} us/step ({:+.1} %, {:.0} simulated s per wall s)",
            best_engine * 1e6,
            best_fmu * 1e6,
            (best_fmu / best_engine - 1.0) * 100.0,
            out_vrs.len(),
            best_fmu_all * 1e6,
            (best_fmu_all / best_engine - 1.0) * 100.0,
            h / best_fmu_all
        );
    }
}

#[test]
#[ignore]
fn do_step_loop() {
    let env = |k: &str, default: f64| std::env::var(k).map_or(default, |v| v.parse().expect(k));
    let (steps, h) = (env("STEPS", 2000.0) as usize, env("H", 1e-4));
    let def = ModelDefinition::default_model();
    let f = export_unpacked(&def, PortMode::Voltage, &scratch("step_loop"));
    let api = Api::load(&f.lib);
    let log = Log::default();
    let cb = callbacks(&log);
    let c = api.instantiate_with("loop", &f.guid, &f.resource_uri(), &cb, false);
    api.init(c);
    assert_eq!(api.set(c, f.vr("U"), 23.0), OK);
    let warm_up = (3.0 / h).round() as usize;
    let mut t = 0.0;
    for k in 0..warm_up + steps {
        assert_eq!(unsafe { (api.do_step)(c, t, h, 1) }, OK, "{}", log.text());
        t = (k + 1) as f64 * h;
    }
    let tip = api.get(c, &[f.vr("tip.deflection")])[0];
    println!("{steps} steps of h = {h:e} s after {warm_up} warm-up steps; tip {tip:.9} m");
    unsafe { (api.free)(c) };
}
