//! Cost of one aerodynamic step (`advance`) of the default lattice — 30 × 10 rings + 30 wake
//! rows, 5 modes of the fully covered flag, U = 23 m/s — fast (symmetric, precomputed outputs,
//! ring-buffer wake) vs the dense reference (all 300 rings solved every step with precomputed LU
//! factors, 300 × 300 wake influence product), and the station form of the same lattice (30
//! chordwise downwashes in, 30 row forces out; the downwash is the modal one of the same motion).
//! Also the set-up costs.
use criterion::{Criterion, criterion_group, criterion_main};
use piezoflag::aero::dense::DenseAero;
use piezoflag::aero::{AeroModel, ModeShapes};
use piezoflag::spec::{AeroOptions, ModelDefinition};
use piezoflag::structure::ModeSet;
use std::hint::black_box;

fn motions(n: usize, dt: f64) -> Vec<(Vec<f64>, Vec<f64>)> {
    (0..256)
        .map(|k| {
            let t = k as f64 * dt;
            let q = (0..n)
                .map(|m| 0.01 * ((6.0 + m as f64) * t).sin() / (m + 1) as f64)
                .collect();
            let qd = (0..n)
                .map(|m| 0.01 * (6.0 + m as f64) * ((6.0 + m as f64) * t).cos() / (m + 1) as f64)
                .collect();
            (q, qd)
        })
        .collect()
}

fn aero_step(c: &mut Criterion) {
    let def = ModelDefinition::default_model();
    let modes = ModeSet::from_definition(&def).unwrap();
    let opts = AeroOptions::default();
    let (l, b, rho, u) = (modes.length(), def.substrate.width, def.flow.density, 23.0);
    let mut fast = AeroModel::new(l, b, &opts, rho, u, &modes).unwrap();
    let mut dense = DenseAero::new(l, b, &opts, rho, u, &modes).unwrap();
    let ys = motions(modes.count(), fast.time_step());
    fast.start(&ys[0].0, &ys[0].1);
    dense.start(&ys[0].0, &ys[0].1);
    let mut k = 0;
    c.bench_function("aero_advance_fast_30x10_w30_5modes", |bch| {
        bch.iter(|| {
            k = (k + 1) % ys.len();
            black_box(fast.advance(black_box(&ys[k].0), black_box(&ys[k].1))[0])
        })
    });
    let mut stations = AeroModel::stations(l, b, &opts, rho, u).unwrap();
    let ws: Vec<Vec<f64>> = ys
        .iter()
        .map(|(q, qd)| {
            stations
                .collocation_stations()
                .iter()
                .map(|&x| {
                    let (phi, slope) = ModeShapes::shapes(&modes, x);
                    (0..q.len())
                        .map(|m| phi[m] * qd[m] + u * slope[m] * q[m])
                        .sum()
                })
                .collect()
        })
        .collect();
    stations.start_stations(&ws[0]).unwrap();
    c.bench_function("aero_advance_stations_30x10_w30", |bch| {
        bch.iter(|| {
            k = (k + 1) % ws.len();
            black_box(stations.advance_stations(black_box(&ws[k])).unwrap()[0])
        })
    });
    c.bench_function("aero_advance_dense_30x10_w30_5modes", |bch| {
        bch.iter(|| {
            k = (k + 1) % ys.len();
            black_box(dense.advance(black_box(&ys[k].0), black_box(&ys[k].1))[0])
        })
    });
    c.bench_function("aero_set_speed", |bch| {
        bch.iter(|| fast.set_speed(black_box(23.0)).unwrap())
    });
    c.bench_function("aero_build_30x10_w30", |bch| {
        bch.iter(|| AeroModel::new(l, b, &opts, rho, u, black_box(&modes)).unwrap())
    });
    c.bench_function("aero_build_stations_30x10_w30", |bch| {
        bch.iter(|| AeroModel::stations(l, b, black_box(&opts), rho, u).unwrap())
    });
}

criterion_group! {
    name = benches;
    // No HTML plots: criterion's plotters backend needs system fonts a fresh machine lacks.
    config = Criterion::default().without_plots();
    targets = aero_step
}
criterion_main!(benches);
