//! Wall-clock cost of building the coupled model (modes, nonlinear coefficients, lattice
//! precomputation) of the default model and of the partly covered example, ms (median of 7).
use piezoflag::spec::ModelDefinition;
use piezoflag::system::CoupledModel;
use std::time::Instant;

fn main() {
    let partly = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/partly_covered.toml"
    ))
    .expect("examples/partly_covered.toml");
    for (name, toml) in [
        ("default model", piezoflag::spec::DEFAULT_MODEL_TOML),
        ("partly covered", partly.as_str()),
    ] {
        let def = ModelDefinition::from_toml(toml).expect("model");
        let mut runs: Vec<f64> = (0..7)
            .map(|_| {
                let t = Instant::now();
                std::hint::black_box(CoupledModel::new(&def).expect("model"));
                t.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        runs.sort_by(f64::total_cmp);
        println!("{name:<16} {:8.2} ms", runs[3]);
    }
}
