//! Wall-clock cost of RK4 steps for a few model variants (a quick look; the criterion bench
//! `step` is the reference measurement).
use piezoflag::spec::ModelDefinition;
use piezoflag::system::{CoupledModel, PortMode, Simulator};
use std::sync::Arc;
fn main() {
    let variants: [&[&str]; 3] = [
        &[],
        &[
            "structure.kinematics=cubic",
            "nonlinear.inertia=\"off\"",
            "nonlinear.stiffness=\"off\"",
        ],
        &[
            "nonlinear.inertia=\"off\"",
            "nonlinear.stiffness=\"off\"",
            "structure.kinematics=cubic",
            "nonlinear.electric=\"off\"",
            "ports=[{name=\"a\", sheets=[\"top1a\"]}]",
        ],
    ];
    for o in variants {
        let mut ov: Vec<String> = o.iter().map(|s| s.to_string()).collect();
        ov.push("initial.tip_deflection=0.05".into());
        let def =
            ModelDefinition::from_toml_with_overrides(piezoflag::spec::DEFAULT_MODEL_TOML, &ov)
                .unwrap();
        let mut sim = Simulator::new(
            Arc::new(CoupledModel::new(&def).unwrap()),
            PortMode::Voltage,
        )
        .unwrap();
        let n = std::env::args()
            .nth(1)
            .and_then(|a| a.parse().ok())
            .unwrap_or(200000usize);
        let t0 = std::time::Instant::now();
        sim.advance_to(n as f64 * def.simulation.max_time_step)
            .unwrap();
        println!(
            "{:?}: {:.3} µs/step",
            o,
            t0.elapsed().as_secs_f64() / n as f64 * 1e6
        );
    }
}
