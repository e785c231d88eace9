//! Linear flutter of the fully covered flag (spec §6).

use piezoflag::aero::AeroModel;
use piezoflag::analysis::flutter::{
    FlutterOptions, LinearStructure, coupled_matrix, eigenvalues_at, flutter_analysis,
};
use piezoflag::spec::{AeroOptions, ModelDefinition};
use piezoflag::structure::ModeSet;

fn setup(opts: &AeroOptions) -> (LinearStructure, AeroModel) {
    let def = ModelDefinition::default_model();
    let modes = ModeSet::from_definition(&def).unwrap();
    let ls = LinearStructure::from_modes(&modes, def.modes.damping, def.simulation.max_time_step)
        .unwrap();
    let aero = AeroModel::new(
        modes.length(),
        def.substrate.width,
        opts,
        def.flow.density,
        20.0,
        &modes,
    )
    .unwrap();
    (ls, aero)
}

#[test]
#[ignore]
fn explore() {
    let (ls, aero) = setup(&AeroOptions::default());
    let t = std::time::Instant::now();
    let r = flutter_analysis(&ls, &aero, &FlutterOptions::default()).unwrap();
    println!("{:?}", t.elapsed());
    println!(
        "{:?} {:?} {:?}",
        r.flutter_speed_m_s, r.flutter_frequency_hz, r.crossings
    );
    for b in &r.branches {
        for p in b.points.iter().step_by(4) {
            print!(
                "({:.1} {:.2} {:.2}) ",
                p.speed_m_s, p.real_per_s, p.frequency_hz
            );
        }
        println!();
    }
}

#[test]
#[ignore]
fn explore_convergence() {
    for (nx, ny) in [
        (10, 4),
        (20, 6),
        (30, 10),
        (40, 14),
        (30, 6),
        (30, 14),
        (20, 10),
        (40, 10),
    ] {
        let opts = AeroOptions {
            chordwise: nx,
            spanwise: ny,
            wake_rows: nx,
            ..AeroOptions::default()
        };
        let (ls, aero) = setup(&opts);
        let t = std::time::Instant::now();
        let r = flutter_analysis(
            &ls,
            &aero,
            &FlutterOptions {
                u_min: 14.0,
                u_max: 28.0,
                u_step: 1.0,
                tolerance: 0.01,
            },
        )
        .unwrap();
        println!(
            "{nx}x{ny}: {:?} {:?}  {:?}",
            r.flutter_speed_m_s,
            r.flutter_frequency_hz,
            t.elapsed()
        );
    }
}
