//! Classical checks of the discrete-time vortex lattice (spec §4) and of its fast stepping.
//!
//! Reference values: spec §4 (Theodorsen C(k), Wagner φ(s), converged 3-D C_Lα).

#![allow(clippy::needless_range_loop)] // index loops mirror the formulas

use piezoflag::aero::dense::DenseAero;
use piezoflag::aero::{AeroError, AeroModel, RigidModes};
use piezoflag::spec::{AeroOptions, ModelDefinition, SpanwiseSpacing};
use piezoflag::structure::ModeSet;
use std::f64::consts::PI;

fn opts_2d(nx: usize, nw: usize, relaxation: f64) -> AeroOptions {
    AeroOptions {
        chordwise: nx,
        spanwise: 1,
        wake_rows: nw,
        relaxation,
        spanwise_spacing: SpanwiseSpacing::Uniform,
        tip_inset: false,
        two_dimensional: true,
        ..AeroOptions::default()
    }
}

fn opts_3d(nx: usize, ny: usize, nw: usize) -> AeroOptions {
    AeroOptions {
        chordwise: nx,
        spanwise: ny,
        wake_rows: nw,
        ..AeroOptions::default()
    }
}

/// 2-D steady flat plate: dC_L/dα = 2π within 0.1 %, centre of pressure at c/4 within 0.1 % c.
#[test]
fn steady_flat_plate_2d() {
    let c = 0.7;
    let modes = RigidModes {
        length: c,
        pivot: 0.0,
    };
    for nx in [1, 4, 20] {
        let (rho, u, b) = (1.225, 12.0, 1.0);
        let m = AeroModel::with_shapes(c, b, &opts_2d(nx, 10, 0.992), rho, u, &modes).unwrap();
        let alpha = 2f64.to_radians();
        let (q, lift) = m.steady(&modes, &[0.0, alpha]).unwrap();
        let cla = lift / (0.5 * rho * u * u * c * b * alpha);
        assert!(
            (cla / (2.0 * PI) - 1.0).abs() < 1e-3,
            "N = {nx}: dCL/dα = {cla}"
        );
        // Pitch mode φ = −x ⇒ Q₁ = −Σ f x = −lift · x_cp.
        let xcp = -q[1] / lift;
        assert!(
            (xcp / c - 0.25).abs() < 1e-3,
            "N = {nx}: x_cp/c = {}",
            xcp / c
        );
    }
}

/// Least-squares fit of y ≈ a0 + a cos ωt + b sin ωt; returns the complex amplitude (a, −b).
fn harmonic_fit(t: &[f64], y: &[f64], omega: f64) -> (f64, f64) {
    let mut ata = [[0.0; 3]; 3];
    let mut aty = [0.0; 3];
    for (&ti, &yi) in t.iter().zip(y) {
        let r = [1.0, (omega * ti).cos(), (omega * ti).sin()];
        for i in 0..3 {
            for j in 0..3 {
                ata[i][j] += r[i] * r[j];
            }
            aty[i] += r[i] * yi;
        }
    }
    // Gaussian elimination, 3 × 3.
    for p in 0..3 {
        for r in p + 1..3 {
            let f = ata[r][p] / ata[p][p];
            for c in p..3 {
                ata[r][c] -= f * ata[p][c];
            }
            aty[r] -= f * aty[p];
        }
    }
    let mut x = [0.0; 3];
    for p in (0..3).rev() {
        let mut s = aty[p];
        for c in p + 1..3 {
            s -= ata[p][c] * x[c];
        }
        x[p] = s / ata[p][p];
    }
    (x[1], -x[2])
}

/// Lift of the 2-D lattice for plunge h = h0 cos ωt, as (modulus ratio, phase error in degrees)
/// against Theodorsen L = h0 [πρb²ω² − 2πρUbC(k) iω] (b = c/2, upward h and L).
fn theodorsen_error(k: f64, f: f64, g: f64, nx: usize, wake_chords: usize) -> (f64, f64) {
    let (c, u, rho, span) = (1.0, 1.0, 1.0, 1.0);
    let modes = RigidModes {
        length: c,
        pivot: 0.0,
    };
    let nw = wake_chords * nx;
    let mut m = AeroModel::with_shapes(c, span, &opts_2d(nx, nw, 1.0), rho, u, &modes).unwrap();
    let dt = m.time_step();
    let omega = 2.0 * k * u / c;
    let h0 = 0.01;
    let motion = |t: f64| {
        (
            [h0 * (omega * t).cos(), 0.0],
            [-h0 * omega * (omega * t).sin(), 0.0],
        )
    };
    let (q, qd) = motion(0.0);
    m.start(&q, &qd);
    let period = 2.0 * PI / omega;
    // Let the starting vortex leave the lattice's reach (the whole wake), then fit 2 periods.
    let t_fit0 = (nw as f64 * dt).max(2.0 * period);
    let steps = ((t_fit0 + 2.0 * period) / dt).ceil() as usize;
    let (mut ts, mut ls) = (Vec::new(), Vec::new());
    for step in 1..=steps {
        let t = step as f64 * dt;
        let (q, qd) = motion(t);
        m.advance(&q, &qd);
        if t >= t_fit0 {
            ts.push(t);
            ls.push(m.lift());
        }
    }
    let (re, im) = harmonic_fit(&ts, &ls, omega);
    let bs = c / 2.0;
    let lt_re = h0 * (PI * rho * bs * bs * omega * omega + 2.0 * PI * rho * u * bs * g * omega);
    let lt_im = h0 * (-2.0 * PI * rho * u * bs * f * omega);
    let ratio = re.hypot(im) / lt_re.hypot(lt_im);
    let mut dphi = (im.atan2(re) - lt_im.atan2(lt_re)).to_degrees();
    if dphi > 180.0 {
        dphi -= 360.0;
    }
    if dphi < -180.0 {
        dphi += 360.0;
    }
    (ratio, dphi)
}

/// Plunging plate vs Theodorsen: |L/L_T| within 1.5 % and phase within 1.5° for k ≤ 0.5,
/// 5 % (and 5°) at k = 1. N = 80, wake 40 chords long, α = 1 (error ≈ 0.74 % at k = 0.5, first order in 1/N).
#[test]
fn theodorsen_plunge() {
    let table = [
        (0.05, 0.90901, -0.13064, 0.015, 1.5),
        (0.1, 0.83192, -0.17230, 0.015, 1.5),
        (0.2, 0.72758, -0.18862, 0.015, 1.5),
        (0.5, 0.59794, -0.15071, 0.015, 1.5),
        (1.0, 0.53943, -0.10027, 0.05, 5.0),
    ];
    for (k, f, g, tol, tol_deg) in table {
        let (ratio, dphi) = theodorsen_error(k, f, g, 80, 40);
        println!(
            "Theodorsen k = {k}: |L/L_T| − 1 = {:+.4} %, phase error = {dphi:+.3}°",
            100.0 * (ratio - 1.0)
        );
        assert!((ratio - 1.0).abs() < tol, "k = {k}: |L/L_T| = {ratio}");
        assert!(dphi.abs() < tol_deg, "k = {k}: phase error {dphi}°");
    }
}

/// Wagner: sudden angle of attack, L(s)/(πρU²cα) = φ(s) at s = Ut/(c/2) = 1, 2, 5, 10 within 1 %.
#[test]
fn wagner_function() {
    let (c, u, rho, span) = (1.0, 1.0, 1.0, 1.0);
    let nx = 100;
    let modes = RigidModes {
        length: c,
        pivot: 0.0,
    };
    let mut m = AeroModel::with_shapes(c, span, &opts_2d(nx, 6 * nx, 1.0), rho, u, &modes).unwrap();
    let alpha = 0.01;
    let q = [0.0, alpha];
    m.start(&q, &[0.0, 0.0]);
    let dt = m.time_step();
    let mut phi = vec![m.lift() / (PI * rho * u * u * c * alpha * span)];
    for _ in 0..(10.0 * c / (2.0 * u) / dt).round() as usize {
        m.advance(&q, &[0.0, 0.0]);
        phi.push(m.lift() / (PI * rho * u * u * c * alpha * span));
    }
    for (s, expect) in [(1.0, 0.6006), (2.0, 0.6693), (5.0, 0.7882), (10.0, 0.8750)] {
        let step = (s * c / (2.0 * u) / dt).round() as usize;
        let got = phi[step];
        println!(
            "Wagner φ({s}) = {got:.4} (exact {expect}), error {:+.3} %",
            100.0 * (got / expect - 1.0)
        );
        assert!((got / expect - 1.0).abs() < 0.01, "φ({s}) = {got}");
    }
}

/// Steady C_Lα (per rad, on the planform area b·c) of a rectangular flat wing of aspect ratio ar.
fn cla_3d(ar: f64, nx: usize, ny: usize, spacing: SpanwiseSpacing, inset: bool) -> f64 {
    let c = 1.0;
    let modes = RigidModes {
        length: c,
        pivot: 0.0,
    };
    let opts = AeroOptions {
        spanwise_spacing: spacing,
        tip_inset: inset,
        ..opts_3d(nx, ny, 1)
    };
    let m = AeroModel::with_shapes(c, ar * c, &opts, 1.0, 1.0, &modes).unwrap();
    let alpha = 0.01;
    let (_, lift) = m.steady(&modes, &[0.0, alpha]).unwrap();
    lift / (0.5 * ar * c * c * alpha)
}

/// Steady rectangular wings: C_Lα within 1 % of the converged 0.3136 (AR 0.2), 1.460 (AR 1),
/// 3.953 (AR 5), with uniform strips + Hough inset and with cosine strips (16 × 16 lattice;
/// measured errors ≤ 0.2 %), and spanwise convergence: the 8 → 16 → 32 strip sequence approaches
/// the reference monotonically for the default uniform + inset rule.
#[test]
fn steady_rectangular_wings() {
    for (ar, reference) in [(0.2, 0.3136), (1.0, 1.460), (5.0, 3.953)] {
        for sp in [SpanwiseSpacing::Uniform, SpanwiseSpacing::Cosine] {
            let v = cla_3d(ar, 16, 16, sp, true);
            println!(
                "AR {ar} {sp:?} 16x16: C_Lα = {v:.4} (ref {reference}), {:+.3} %",
                100.0 * (v / reference - 1.0)
            );
            assert!((v / reference - 1.0).abs() < 0.01, "AR {ar} {sp:?}: {v}");
        }
        let seq: Vec<f64> = [8, 16, 32]
            .iter()
            .map(|&ny| (cla_3d(ar, 8, ny, SpanwiseSpacing::Uniform, true) - reference).abs())
            .collect();
        assert!(
            seq[2] < seq[1] && seq[1] < seq[0],
            "AR {ar}: errors {seq:?}"
        );
    }
}

/// The time-marched 3-D lattice (AR 1, long wake, α = 1) settles on the steady semi-infinite-wake
/// solution: lift within 0.5 % after 30 chords of travel.
#[test]
fn unsteady_3d_settles_on_steady() {
    let c = 1.0;
    let modes = RigidModes {
        length: c,
        pivot: 0.0,
    };
    let nx = 8;
    let opts = AeroOptions {
        relaxation: 1.0,
        ..opts_3d(nx, 8, 40 * nx)
    };
    let mut m = AeroModel::with_shapes(c, c, &opts, 1.0, 1.0, &modes).unwrap();
    let q = [0.0, 0.01];
    m.start(&q, &[0.0, 0.0]);
    for _ in 0..30 * nx {
        m.advance(&q, &[0.0, 0.0]);
    }
    let (_, steady) = m.steady(&modes, &q).unwrap();
    println!("3-D AR 1: marched lift / steady = {}", m.lift() / steady);
    assert!(
        (m.lift() / steady - 1.0).abs() < 5e-3,
        "{} vs {steady}",
        m.lift()
    );
}

fn flag_modes() -> (ModelDefinition, ModeSet) {
    let def = ModelDefinition::default_model();
    let modes = ModeSet::from_definition(&def).unwrap();
    (def, modes)
}

/// A smooth, non-harmonic modal motion exciting every mode.
fn motion(n: usize, t: f64) -> (Vec<f64>, Vec<f64>) {
    let q = (0..n)
        .map(|m| 0.01 / (m + 1) as f64 * ((7.0 + 5.0 * m as f64) * t + 0.3 * m as f64).sin())
        .collect();
    let qd = (0..n)
        .map(|m| {
            0.01 / (m + 1) as f64
                * (7.0 + 5.0 * m as f64)
                * ((7.0 + 5.0 * m as f64) * t + 0.3 * m as f64).cos()
        })
        .collect();
    (q, qd)
}

fn max_rel(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0f64, |s, v| s.max(v.abs())).max(1e-300);
    a.iter()
        .zip(b)
        .fold(0.0f64, |s, (x, y)| s.max((x - y).abs() / scale))
}

/// Fast (symmetric, precomputed, ring-buffer) step == dense all-ring solve, to round-off
/// (max relative difference < 1e-9), for even/odd N_y, both spacings, N_w = 1, 2, 12, 2-D, and
/// across speed changes.
#[test]
fn fast_step_equals_dense_step() {
    let (def, modes) = flag_modes();
    let (l, b) = (modes.length(), def.substrate.width);
    let n = modes.count();
    let cases = [
        opts_3d(8, 6, 12),
        opts_3d(7, 5, 2),
        AeroOptions {
            spanwise_spacing: SpanwiseSpacing::Cosine,
            relaxation: 0.9,
            ..opts_3d(6, 7, 1)
        },
        opts_2d(12, 30, 0.992),
    ];
    for opts in cases {
        let mut fast = AeroModel::new(l, b, &opts, 1.225, 23.0, &modes).unwrap();
        let mut dense = DenseAero::new(l, b, &opts, 1.225, 23.0, &modes).unwrap();
        let dt = fast.time_step();
        assert_eq!(dt, dense.time_step());
        let (q, qd) = motion(n, 0.0);
        let f0 = fast.start(&q, &qd).to_vec();
        let e0 = max_rel(&f0, dense.start(&q, &qd));
        assert!(e0 < 1e-9, "start: {e0}");
        let mut t = 0.0;
        let mut worst: f64 = 0.0;
        for step in 1..=60 {
            if step == 30 {
                fast.set_speed(17.0).unwrap();
                dense.set_speed(17.0).unwrap();
            }
            t += fast.time_step();
            let (q, qd) = motion(n, t);
            let f = fast.advance(&q, &qd).to_vec();
            let d = dense.advance(&q, &qd).to_vec();
            worst = worst.max(max_rel(&f, &d));
            let el = (fast.lift() - dense.lift()).abs() / dense.lift().abs().max(1e-12);
            assert!(
                el < 1e-8,
                "step {step}: lift {} vs {}",
                fast.lift(),
                dense.lift()
            );
        }
        println!("{opts:?}: max relative force difference {worst:e}");
        assert!(worst < 1e-9, "{opts:?}: {worst}");
    }
}

/// `set_speed` keeps every wake row's circulation (and changes Δt = Δx/U); it rejects U ≤ 0 and
/// non-finite U with the value in the error; `set_state(state())` round-trips exactly.
#[test]
fn set_speed_keeps_wake_and_state_round_trips() {
    let (def, modes) = flag_modes();
    let opts = opts_3d(10, 4, 10);
    let mut m = AeroModel::new(
        modes.length(),
        def.substrate.width,
        &opts,
        1.225,
        20.0,
        &modes,
    )
    .unwrap();
    let n = modes.count();
    let (q, qd) = motion(n, 0.0);
    m.start(&q, &qd);
    for k in 1..25 {
        let (q, qd) = motion(n, k as f64 * m.time_step());
        m.advance(&q, &qd);
    }
    let before = m.state();
    let dt0 = m.time_step();
    m.set_speed(25.0).unwrap();
    assert_eq!(m.state(), before);
    assert!((m.time_step() / dt0 - 0.8).abs() < 1e-14);
    let wake_len = opts.wake_rows * 2;
    assert!(before[..wake_len].iter().any(|v| v.abs() > 0.0));
    for bad in [0.0, -3.0, f64::NAN, f64::INFINITY] {
        match m.set_speed(bad) {
            Err(AeroError::InvalidSpeed { speed }) => {
                assert!(speed.to_bits() == bad.to_bits())
            }
            other => panic!("U = {bad}: {other:?}"),
        }
        assert!(matches!(
            AeroModel::new(modes.length(), 0.1, &opts, 1.225, bad, &modes),
            Err(AeroError::InvalidSpeed { .. })
        ));
    }
    let mut copy = m.clone();
    for k in 0..5 {
        let (q, qd) = motion(n, 1.0 + k as f64 * m.time_step());
        m.advance(&q, &qd);
    }
    copy.set_state(&before).unwrap();
    copy.set_speed(25.0).unwrap();
    for k in 0..5 {
        let (q, qd) = motion(n, 1.0 + k as f64 * copy.time_step());
        copy.advance(&q, &qd);
    }
    assert_eq!(copy.state(), m.state());
    assert!(matches!(
        copy.set_state(&before[1..]),
        Err(AeroError::StateLength { .. })
    ));
    let mut bad_state = before.clone();
    bad_state[3] = f64::NAN;
    assert!(matches!(
        copy.set_state(&bad_state),
        Err(AeroError::NonFiniteState { index: 3, .. })
    ));
    // Absurd lattices are refused with the sizes, not allocated.
    let huge = opts_3d(400, 200, 20000);
    assert!(matches!(
        AeroModel::new(modes.length(), 0.1, &huge, 1.225, 20.0, &modes),
        Err(AeroError::TooLarge { plate: 40000, .. })
    ));
    assert!(matches!(
        AeroModel::new(modes.length(), 0.1, &opts, -1.0, 20.0, &modes),
        Err(AeroError::InvalidDensity { .. })
    ));
}

/// The discrete linear system (A, B, C, D) reproduces `advance` (relative 1e-10) step by step.
#[test]
fn linear_system_reproduces_advance() {
    let (def, modes) = flag_modes();
    let opts = opts_3d(10, 6, 15);
    let mut m = AeroModel::new(
        modes.length(),
        def.substrate.width,
        &opts,
        1.225,
        21.0,
        &modes,
    )
    .unwrap();
    let n = modes.count();
    let (q, qd) = motion(n, 0.0);
    m.start(&q, &qd);
    for k in 1..10 {
        let (q, qd) = motion(n, k as f64 * m.time_step());
        m.advance(&q, &qd);
    }
    let sys = m.linear_system();
    let na = sys.a.nrows();
    assert_eq!(na, m.linear_state_len());
    let mut a = faer::Mat::<f64>::from_fn(na, 1, |i, _| m.state()[i]);
    let mut worst: f64 = 0.0;
    for k in 10..60 {
        let (q, qd) = motion(n, k as f64 * m.time_step());
        let y = faer::Mat::<f64>::from_fn(2 * n, 1, |i, _| if i < n { q[i] } else { qd[i - n] });
        a = &sys.a * &a + &sys.b * &y;
        let ql = &sys.c * &a + &sys.d * &y;
        let f = m.advance(&q, &qd).to_vec();
        let lin: Vec<f64> = (0..n).map(|i| ql[(i, 0)]).collect();
        worst = worst.max(max_rel(&lin, &f));
    }
    println!("linear system vs advance: {worst:e}");
    assert!(worst < 1e-10, "{worst}");
}
