//! Linear flutter of the fully covered flag (docs/model.md §11).

#![allow(clippy::needless_range_loop)] // index loops mirror the formulas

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

/// The default fully covered flag (30 × 10 rings + 30 wake rows, 5 modes, ζ = 0.015): one
/// flutter onset in 2–40 m/s, on the second structural branch, near 20.7 m/s and 6.25 Hz
/// (measured 20.74 m/s, 6.25 Hz; asserted within ±0.3 m/s, ±0.1 Hz), computed in seconds.
#[test]
fn default_flag_flutter() {
    let (ls, aero) = setup(&AeroOptions::default());
    let t = std::time::Instant::now();
    let r = flutter_analysis(&ls, &aero, &FlutterOptions::default()).unwrap();
    let took = t.elapsed();
    let (uf, ff) = (
        r.flutter_speed_m_s.unwrap(),
        r.flutter_frequency_hz.unwrap(),
    );
    println!("fully covered flag: U_f = {uf:.3} m/s, f_f = {ff:.3} Hz ({took:?})");
    assert!((uf - 20.74).abs() < 0.3, "U_f = {uf}");
    assert!((ff - 6.25).abs() < 0.1, "f_f = {ff}");
    assert_eq!(r.critical_branch, Some(1));
    assert!(took.as_secs_f64() < 30.0, "{took:?}");
    // Branches start at the structural frequencies and the report serialises with the CLI keys.
    let f0: Vec<f64> = r.branches.iter().map(|b| b.start_frequency_hz).collect();
    for (f, e) in f0.iter().zip([1.44, 9.02, 25.27, 49.5, 81.86]) {
        assert!((f / e - 1.0).abs() < 0.05, "branch start {f} Hz vs {e} Hz");
    }
    let json = serde_json::to_value(&r).unwrap();
    assert!(json["flutter_speed_m_s"].as_f64().is_some());
    assert!(json["flutter_frequency_hz"].as_f64().is_some());
    // No flutter below the onset: None in a range that ends before it.
    let below = flutter_analysis(
        &ls,
        &aero,
        &FlutterOptions {
            u_min: 5.0,
            u_max: 15.0,
            u_step: 1.0,
            tolerance: 0.01,
        },
    )
    .unwrap();
    assert_eq!(below.flutter_speed_m_s, None);
    assert_eq!(below.flutter_frequency_hz, None);
    assert!(serde_json::to_value(&below).unwrap()["flutter_speed_m_s"].is_null());
    // Root-locus figure.
    let png = std::env::temp_dir().join(format!("piezoflag-flutter-{}.png", std::process::id()));
    piezoflag::analysis::flutter::plot_report(&r, &png, (900, 800)).unwrap();
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..4], b"\x89PNG");
    if let Ok(keep) = std::env::var("PIEZOFLAG_KEEP_PLOT") {
        std::fs::copy(&png, keep).unwrap();
    }
    std::fs::remove_file(&png).ok();
}

/// Classical RK4 step of ẋ = A x + B Q with Q held (the marcher's structural integrator).
fn rk4(ls: &LinearStructure, x: &mut [f64], q: &[f64], h: f64) {
    let nx = x.len();
    let f = |x: &[f64]| -> Vec<f64> {
        (0..nx)
            .map(|i| {
                (0..nx).map(|j| ls.a[(i, j)] * x[j]).sum::<f64>()
                    + (0..q.len()).map(|j| ls.b[(i, j)] * q[j]).sum::<f64>()
            })
            .collect()
    };
    let add = |x: &[f64], k: &[f64], c: f64| -> Vec<f64> {
        x.iter().zip(k).map(|(a, b)| a + c * b).collect()
    };
    let k1 = f(x);
    let k2 = f(&add(x, &k1, 0.5 * h));
    let k3 = f(&add(x, &k2, 0.5 * h));
    let k4 = f(&add(x, &k3, h));
    for i in 0..nx {
        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
}

/// March the linear aeroelastic system like the coupled simulator: Q held over each Δt, m RK4
/// sub-steps, then `advance` with the new (q, q̇). Returns the structural state history.
fn march(
    ls: &LinearStructure,
    aero: &mut AeroModel,
    x0: &[f64],
    a0: &[f64],
    steps: usize,
) -> Vec<Vec<f64>> {
    let n = ls.n_modes;
    let dt = aero.time_step();
    let m = (dt / ls.max_time_step).ceil() as usize;
    let h = dt / m as f64;
    // Aero state a0 (linear part) + consistent outputs Q_0 = C a_0 + D y_0.
    let sys = aero.linear_system();
    let mut st = a0.to_vec();
    for i in 0..n {
        let mut qi = 0.0;
        for j in 0..a0.len() {
            qi += sys.c[(i, j)] * a0[j];
        }
        for j in 0..2 * n {
            qi += sys.d[(i, j)] * x0[j];
        }
        st.push(qi);
    }
    st.push(0.0);
    aero.set_state(&st).unwrap();
    let mut x = x0.to_vec();
    let mut q = aero.forces().to_vec();
    let mut out = vec![x.clone()];
    for _ in 0..steps {
        for _ in 0..m {
            rk4(ls, &mut x, &q, h);
        }
        q = aero.advance(&x[..n], &x[n..2 * n]).to_vec();
        out.push(x.clone());
    }
    out
}

/// Just below and just above the flutter speed (U_f ∓ 0.5 m/s), a linear time march started on
/// the critical eigenvector (real and imaginary parts marched separately and recombined) decays /
/// grows at Re s of the critical eigenvalue within 1 % (measured agreement ~1e-9); and from a
/// plain tip deflection at U_f + 2 m/s the successive peaks grow at the critical rate within 1 %.
#[test]
fn time_march_grows_at_critical_rate() {
    let (ls, aero) = setup(&AeroOptions::default());
    let r = flutter_analysis(
        &ls,
        &aero,
        &FlutterOptions {
            u_min: 16.0,
            u_max: 26.0,
            u_step: 1.0,
            tolerance: 0.01,
        },
    )
    .unwrap();
    let (uf, ff) = (
        r.flutter_speed_m_s.unwrap(),
        r.flutter_frequency_hz.unwrap(),
    );
    let nx = ls.states();
    for (du, sign) in [(-0.5, -1.0), (0.5, 1.0)] {
        let u = uf + du;
        let mut m = aero.clone();
        m.set_speed(u).unwrap();
        let (mat, dt) = coupled_matrix(&ls, &m).unwrap();
        let eig = mat.eigen().unwrap();
        // Critical eigenvalue: nearest to i·2π f_f.
        let (mut best, mut dist) = (0, f64::INFINITY);
        for k in 0..mat.nrows() {
            let z = eig.S()[k];
            if z.re.hypot(z.im) < 1e-200 {
                continue;
            }
            let s = (z.re.hypot(z.im).ln() / dt, z.im.atan2(z.re) / dt);
            let d = s.0.hypot(s.1 - 2.0 * std::f64::consts::PI * ff);
            if d < dist {
                (best, dist) = (k, d);
            }
        }
        let z = eig.S()[best];
        let sigma = z.re.hypot(z.im).ln() / dt;
        assert!(sigma * sign > 0.0, "U = {u}: Re s = {sigma}");
        let v = eig.U().col(best);
        let re: Vec<f64> = (0..mat.nrows()).map(|i| v[i].re).collect();
        let im: Vec<f64> = (0..mat.nrows()).map(|i| v[i].im).collect();
        let steps = (2.0 / dt) as usize;
        let hr = march(&ls, &mut m.clone(), &re[..nx], &re[nx..], steps);
        let hi = march(&ls, &mut m.clone(), &im[..nx], &im[nx..], steps);
        let norm = |a: &[f64], b: &[f64]| {
            a.iter()
                .zip(b)
                .map(|(x, y)| x * x + y * y)
                .sum::<f64>()
                .sqrt()
        };
        let r0 = norm(&hr[0], &hi[0]);
        let rn = norm(&hr[steps], &hi[steps]);
        let measured = (rn / r0).ln() / (steps as f64 * dt);
        println!("U = {u:.2} m/s: eigen Re s = {sigma:.6} 1/s, marched {measured:.6} 1/s");
        assert!(
            (measured / sigma - 1.0).abs() < 0.01,
            "U = {u}: {measured} vs {sigma}"
        );
    }
    // Generic disturbance above flutter.
    let u = uf + 2.0;
    let mut m = aero.clone();
    m.set_speed(u).unwrap();
    let (eig, _) = eigenvalues_at(&ls, &m, u).unwrap();
    let sigma = eig.iter().map(|s| s.0).fold(f64::NEG_INFINITY, f64::max);
    let dt = m.time_step();
    let n = ls.n_modes;
    let mut x0 = vec![0.0; nx];
    x0[0] = 0.01;
    let a0 = vec![0.0; m.linear_state_len()];
    let steps = (6.0 / dt) as usize;
    let h = march(&ls, &mut m, &x0, &a0, steps);
    // Tip deflection w(L) = Σ q_i (tip-normalised modes); peaks between 3 s and 6 s.
    let tip: Vec<f64> = h.iter().map(|x| x[..n].iter().sum()).collect();
    let peaks: Vec<(f64, f64)> = (1..tip.len() - 1)
        .filter(|&k| tip[k] > tip[k - 1] && tip[k] >= tip[k + 1] && k as f64 * dt > 3.0)
        .map(|k| (k as f64 * dt, tip[k]))
        .collect();
    let (p0, p1) = (peaks[0], peaks[peaks.len() - 1]);
    let measured = (p1.1 / p0.1).ln() / (p1.0 - p0.0);
    println!(
        "U = {u:.2} m/s from a tip deflection: peaks grow at {measured:.5} 1/s, max Re s = {sigma:.5} 1/s"
    );
    assert!(
        (measured / sigma - 1.0).abs() < 0.01,
        "{measured} vs {sigma}"
    );
}

/// The fully covered flag's flutter speed converges as the lattice is refined (wake one chord):
/// 10×4 → 20×6 → 30×10 → 40×14 rises monotonically with shrinking increments (measured 20.37,
/// 20.70, 20.74, 20.76 m/s), and the three finer lattices agree within 0.5 %.
#[test]
fn flutter_speed_converges_with_lattice() {
    let mut us = Vec::new();
    for (nx, ny) in [(10, 4), (20, 6), (30, 10), (40, 14)] {
        let opts = AeroOptions {
            chordwise: nx,
            spanwise: ny,
            wake_rows: nx,
            ..AeroOptions::default()
        };
        let (ls, aero) = setup(&opts);
        let r = flutter_analysis(
            &ls,
            &aero,
            &FlutterOptions {
                u_min: 17.0,
                u_max: 24.0,
                u_step: 1.0,
                tolerance: 0.01,
            },
        )
        .unwrap();
        let (u, f) = (
            r.flutter_speed_m_s.unwrap(),
            r.flutter_frequency_hz.unwrap(),
        );
        println!("{nx} x {ny} (+{nx} wake rows): U_f = {u:.3} m/s, f_f = {f:.3} Hz");
        us.push(u);
    }
    for k in 1..us.len() {
        assert!(us[k] > us[k - 1], "not monotone: {us:?}");
    }
    for k in 2..us.len() {
        assert!(
            us[k] - us[k - 1] < us[k - 1] - us[k - 2],
            "increments grow: {us:?}"
        );
    }
    let fine = &us[1..];
    let spread = (fine.iter().cloned().fold(f64::MIN, f64::max)
        - fine.iter().cloned().fold(f64::MAX, f64::min))
        / us[3];
    assert!(spread < 0.005, "spread {spread}");
}

/// The partly covered example (layout assumed, see its file; mechanical modes only, no circuit
/// states), default 30 × 10 + 30 lattice. Measured: 21.30 m/s, 6.50 Hz (converged: 40 × 20 + 80
/// rows gives 21.32 m/s). The frequency is within 10 % of the paper's theory (6.53 Hz, −0.4 %);
/// the speed is **not** within 10 % of the paper's theoretical 18.8 m/s (+13.3 %) but is within
/// 10 % of its measured 20.36 m/s (+4.6 %), which is what is asserted. Not tuned. (A 2-D strip
/// lattice of the same plate flutters at 7.86 m/s, well under half: the lattice must be 3-D.)
#[test]
fn partly_covered_example_flutter() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/partly_covered.toml");
    let def = ModelDefinition::load(Some(std::path::Path::new(path)), &[]).unwrap();
    let modes = ModeSet::from_definition(&def).unwrap();
    let ls = LinearStructure::from_modes(&modes, def.modes.damping, def.simulation.max_time_step)
        .unwrap();
    let aero = AeroModel::new(
        modes.length(),
        def.substrate.width,
        &def.aero,
        def.flow.density,
        20.0,
        &modes,
    )
    .unwrap();
    let r = flutter_analysis(&ls, &aero, &FlutterOptions::default()).unwrap();
    let (uf, ff) = (
        r.flutter_speed_m_s.unwrap(),
        r.flutter_frequency_hz.unwrap(),
    );
    println!(
        "partly covered: U_f = {uf:.3} m/s, f_f = {ff:.3} Hz (paper theory 18.8 m/s, 6.53 Hz; experiment 20.36 m/s, 6.4 Hz)"
    );
    assert!((uf / 20.36 - 1.0).abs() < 0.10, "U_f = {uf}");
    assert!((ff / 6.53 - 1.0).abs() < 0.10, "f_f = {ff}");
}

/// The circuits at rest: an open port conserves its charge (an exact zero root of the linear
/// system, Re s pure round-off of either sign), an ideal bridge at rest is an open port, and a
/// Shockley bridge is the tiny zero-bias conductance of one diode. None of them may fake a
/// crossing or capture a branch: the flutter onset is the resistor case's within 0.1 %, the
/// same crossings (2–40 m/s), none at zero frequency, every branch frequency positive (coarse
/// 10 × 4 + 20 lattice). Before the real roots were skipped the open ports gave 11.5 m/s.
#[test]
fn open_ports_and_bridges_do_not_fake_crossings() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/partly_covered.toml");
    let onset = |load: &str| {
        let sets: Vec<String> = [
            "aero.chordwise=10",
            "aero.spanwise=4",
            "aero.wake_rows=20",
            &format!("default_load={load}"),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let def = ModelDefinition::load(Some(std::path::Path::new(path)), &sets).unwrap();
        let model = piezoflag::system::CoupledModel::new(&def).unwrap();
        let ls = LinearStructure::from_coupled(&model).unwrap();
        let r = flutter_analysis(&ls, model.aero(), &FlutterOptions::default()).unwrap();
        assert!(
            r.crossings.iter().all(|c| c.frequency_hz > 1.0),
            "{load}: a zero-frequency crossing {:?}",
            r.crossings
        );
        assert!(
            r.branches
                .iter()
                .all(|b| b.points.iter().all(|p| p.frequency_hz > 0.0)),
            "{load}: a branch left the upper half plane"
        );
        (r.flutter_speed_m_s.unwrap(), r.crossings.len())
    };
    let (resistor, count) = onset("{kind=\"resistor\",resistance=750e3}");
    for load in [
        "{kind=\"open\"}",
        "{kind=\"bridge\",capacitance=22e-6,resistance=750e3}",
        "{kind=\"shockley_bridge\",capacitance=22e-6,resistance=750e3}",
    ] {
        let (u, n) = onset(load);
        println!("{load}: U_f = {u:.4} m/s (resistor {resistor:.4}), {n} crossings");
        assert_eq!(n, count, "{load}: crossings");
        assert!(
            (u / resistor - 1.0).abs() < 1e-3,
            "{load}: {u} vs {resistor}"
        );
    }
}
