//! Classical checks of the discrete-time vortex lattice (spec §4) and of its fast stepping.
//!
//! Reference values: spec §4 (Theodorsen C(k), Wagner φ(s), converged 3-D C_Lα).

use piezoflag::aero::dense::DenseAero;
use piezoflag::aero::{AeroError, AeroModel, ModeShapes, RigidModes};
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
    let mut m =
        AeroModel::with_shapes(c, span, &opts_2d(nx, 6 * nx, 1.0), rho, u, &modes).unwrap();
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
