//! Structural model: FEM modes against the analytic cantilever, the paper's frequencies, and
//! the nonlinear single-mode coefficients.
mod common;
use common::*;
use piezoflag::spec::ModelDefinition;
use piezoflag::structure::{ModeSet, NonlinearCoefficients};

#[test]
fn uniform_cantilever_matches_beta_l() {
    let def = ModelDefinition::from_toml(&bare_strip_toml()).unwrap();
    let modes = ModeSet::from_definition(&def).unwrap();
    let s = &def.substrate;
    let ei = s.modulus * s.thickness.powi(3) * s.width / 12.0;
    let m = s.density * s.width * s.thickness;
    for (i, f) in modes.natural_frequencies().iter().enumerate() {
        let exact =
            BETA_L[i].powi(2) / (2.0 * std::f64::consts::PI * s.length.powi(2)) * (ei / m).sqrt();
        let e = rel(*f, exact);
        println!("mode {}: {f:.6} Hz vs {exact:.6} Hz, rel {e:.2e}", i + 1);
        assert!(e < 1e-6, "mode {} relative error {e:.3e} ≥ 1e-6", i + 1);
    }
}

#[test]
fn fully_covered_frequencies_match_paper() {
    let def = ModelDefinition::default_model();
    let modes = ModeSet::from_definition(&def).unwrap();
    for (i, f) in modes.natural_frequencies().iter().enumerate() {
        println!("mode {}: {f:.3} Hz (paper {})", i + 1, FULLY_COVERED_HZ[i]);
        // the paper rounds to 3-4 significant digits
        assert!(
            rel(*f, FULLY_COVERED_HZ[i]) < 2.5e-3,
            "mode {}: {f} Hz vs {}",
            i + 1,
            FULLY_COVERED_HZ[i]
        );
    }
}

#[test]
fn partly_covered_frequencies_within_three_percent() {
    let def = partly_covered();
    let modes = ModeSet::from_definition(&def).unwrap();
    for (i, f) in modes.natural_frequencies().iter().enumerate() {
        println!("mode {}: {f:.3} Hz (paper {})", i + 1, PARTLY_COVERED_HZ[i]);
        assert!(
            rel(*f, PARTLY_COVERED_HZ[i]) < 0.03,
            "mode {}: {f} Hz vs {}",
            i + 1,
            PARTLY_COVERED_HZ[i]
        );
    }
}

#[test]
fn modes_are_mass_orthogonal_and_solve_the_eigenproblem() {
    let def = ModelDefinition::default_model();
    let modes = ModeSet::from_definition(&def).unwrap();
    let beam = modes.beam().clone();
    let (k, m) = beam.assemble();
    let sol = beam.solve(5).unwrap();
    let nf = k.nrows();
    for a in 0..5 {
        let va = &sol.vectors[a][2..];
        // normwise backward error ‖Kφ − ω²Mφ‖ / ((‖K‖_F + ω²‖M‖_F) ‖φ‖): the residual relative
        // to ‖Kφ‖ alone is not meaningful for a stiffness matrix with condition number ~1e11.
        let mut r2 = 0.0;
        let fro = |a: &faer::Mat<f64>| {
            (0..nf)
                .flat_map(|i| (0..nf).map(move |j| (i, j)))
                .map(|(i, j)| a[(i, j)].powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let lam = sol.omegas[a].powi(2);
        let denom = (fro(&k) + lam * fro(&m)) * va.iter().map(|v| v * v).sum::<f64>().sqrt();
        for i in 0..nf {
            let (mut kv, mut mv) = (0.0, 0.0);
            for j in 0..nf {
                kv += k[(i, j)] * va[j];
                mv += m[(i, j)] * va[j];
            }
            r2 += (kv - lam * mv).powi(2);
        }
        let eta = r2.sqrt() / denom;
        assert!(eta < 1e-13, "mode {a}: eigen backward error {eta:.3e}");
        for b in 0..5 {
            let vb = &sol.vectors[b][2..];
            let mut dot = 0.0;
            for i in 0..nf {
                for j in 0..nf {
                    dot += va[i] * m[(i, j)] * vb[j];
                }
            }
            let expect = if a == b { 1.0 } else { 0.0 };
            assert!((dot - expect).abs() < 1e-9, "φ{a}ᵀMφ{b} = {dot}");
        }
    }
    // tip normalisation and generalised masses
    for (i, mi) in modes.generalized_masses.iter().enumerate() {
        assert!((modes.eval(modes.length()).phi[i] - 1.0).abs() < 1e-12);
        assert!(*mi > 0.0);
    }
}

#[test]
fn single_mode_nonlinear_coefficients() {
    let beam = uniform_beam(1.0, 1.0, 1.0, 100);
    let modes = ModeSet::new(beam, 2).unwrap();
    let c = NonlinearCoefficients::new(&modes);
    for (i, (a1, a2)) in SINGLE_MODE_ALPHA.iter().enumerate() {
        // rescale tip-normalised modes to ∫φ² dx = L = 1: φ̃ = φ/√M_i
        let mi = modes.generalized_masses[i];
        let alpha1 = c.p(i, i, i, i) / (mi * mi);
        let alpha2 = c.m(i, i, i, i) / (mi * mi);
        println!(
            "mode {}: α1 = {alpha1:.4} (ref {a1}), α2 = {alpha2:.4} (ref {a2})",
            i + 1
        );
        assert!(rel(alpha1, *a1) < 1e-4, "mode {} α1 = {alpha1}", i + 1);
        assert!(rel(alpha2, *a2) < 1e-4, "mode {} α2 = {alpha2}", i + 1);
    }
}

#[test]
fn coefficient_symmetries() {
    let beam = uniform_beam(1.0, 1.0, 1.0, 40);
    let modes = ModeSet::new(beam, 3).unwrap();
    let c = NonlinearCoefficients::new(&modes);
    let n = 3;
    let scale = c.p(2, 2, 2, 2).abs();
    let mscale = c.m(2, 2, 2, 2).abs();
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                for l in 0..n {
                    let p = c.p(i, j, k, l);
                    assert!((p - c.p(i, k, j, l)).abs() <= 1e-10 * scale);
                    assert!((p - c.p(i, l, k, j)).abs() <= 1e-10 * scale);
                    let m = c.m(i, j, k, l);
                    assert!((m - c.m(j, i, k, l)).abs() <= 1e-10 * mscale);
                    assert!((m - c.m(i, j, l, k)).abs() <= 1e-10 * mscale);
                    assert!((m - c.m(k, l, i, j)).abs() <= 1e-10 * mscale);
                }
            }
        }
    }
}
