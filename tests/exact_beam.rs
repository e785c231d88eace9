//! The geometrically exact beam: quadrature convergence against an independent element-wise
//! Gauss–Legendre integration, the linearisation, and the static elastica of a cantilever under
//! a dead tip load (Bisshopp & Drucker 1945).
mod common;
use common::*;
use piezoflag::spec::ModelDefinition;
use piezoflag::structure::ModeSet;
use piezoflag::structure::exact::{ExactBeam, gauss_legendre};

/// Tip position ∫₀ᴸ (cos θ, sin θ) ds by 8-point Gauss–Legendre on every FEM element (θ is a
/// quadratic polynomial there): independent of the exact beam's grid.
fn tip_reference(modes: &ModeSet, q: &[f64]) -> (f64, f64) {
    let (gx, gw) = gauss_legendre(8);
    let beam = modes.beam();
    let (mut x, mut y) = (0.0, 0.0);
    for (e, el) in beam.elements.iter().enumerate() {
        for (&t, &w) in gx.iter().zip(&gw) {
            let xi = 0.5 * (t + 1.0);
            let v = modes.eval_in(e, xi);
            let th: f64 = v.slope.iter().zip(q).map(|(a, b)| a * b).sum();
            x += 0.5 * w * el.length * th.cos();
            y += 0.5 * w * el.length * th.sin();
        }
    }
    (x, y)
}

fn bare_modes() -> (ModelDefinition, ModeSet) {
    bare_modes_with(100)
}

fn bare_modes_with(elements: usize) -> (ModelDefinition, ModeSet) {
    let text = format!("{}\n[mesh]\nelements = {elements}\n", bare_strip_toml());
    let def = ModelDefinition::from_toml(&text).unwrap();
    let modes = ModeSet::from_definition(&def).unwrap();
    (def, modes)
}

/// A shape with |θ| up to about 2.6 rad in all five modes.
fn large_shape(modes: &ModeSet) -> Vec<f64> {
    let base = [0.35, -0.06, 0.02, -0.01, 0.004];
    let l = modes.length();
    let probe = |q: &[f64]| {
        (0..=200)
            .map(|k| {
                let (_, th, _) = modes.shape_at(q, l * k as f64 / 200.0);
                th.abs()
            })
            .fold(0.0, f64::max)
    };
    let scale = 2.6 / probe(&base);
    base.iter().map(|v| v * scale).collect()
}

#[test]
fn tip_position_converges_spectrally() {
    // 400 elements: the FEM slope's kinks (θ is piecewise quadratic) sit below 1e-8 L
    let (def, modes) = bare_modes_with(400);
    let q = large_shape(&modes);
    let (xr, yr) = tip_reference(&modes, &q);
    let l = def.substrate.length;
    let mut errs = Vec::new();
    for nodes in [12, 16, 24, 32, 48, 64] {
        let beam = ExactBeam::new(&modes, nodes, def.shaker.position);
        let mut w = beam.work();
        let zero = vec![0.0; q.len()];
        beam.evaluate(&q, &zero, &mut w);
        let tip = beam.tip(&q, &zero, None, &w);
        let err = ((tip.position[0] - xr).powi(2) + (tip.position[1] - yr).powi(2)).sqrt() / l;
        println!(
            "N = {nodes:3} ({} grid nodes): tip ({:.12}, {:.12}) L, error {err:.2e} L",
            beam.node_count(),
            tip.position[0] / l,
            tip.position[1] / l
        );
        errs.push(err);
    }
    // fast convergence (12 → 48 nodes: more than 10⁴× better; panels of at most 16 nodes) down
    // to the floor set by the FEM slope's kinks, below 1e-8 L from 48 nodes on
    assert!(errs[0] > 1e4 * errs[4], "no convergence: {errs:?}");
    assert!(errs[3] < 1e-7, "32 nodes: tip error {:.2e} L", errs[3]);
    assert!(errs[4] < 1e-8 && errs[5] < 1e-8, "48/64 nodes: {errs:?}");
    // with the default 100 elements the element-wise integrals of the 100- and 400-element
    // modes agree to about 1e-8 L, but the grid interpolates through the larger kinks of the
    // 100-element slopes: at this extreme shape (|θ| = 2.6 rad, five modes) its floor there is
    // 2.5e-6 L (asserted below 5e-6 L; at limit-cycle amplitudes the run's outputs converge to
    // 1e-6 relative, see the structure.quadrature_nodes docs)
    let (_, coarse) = bare_modes();
    let (xc, yc) = tip_reference(&coarse, &q);
    let fem_gap = ((xc - xr).powi(2) + (yc - yr).powi(2)).sqrt() / l;
    let beam = ExactBeam::new(&coarse, 32, def.shaker.position);
    let mut w = beam.work();
    let zero = vec![0.0; q.len()];
    beam.evaluate(&q, &zero, &mut w);
    let tip = beam.tip(&q, &zero, None, &w);
    let grid_gap = ((tip.position[0] - xr).powi(2) + (tip.position[1] - yr).powi(2)).sqrt() / l;
    println!(
        "100 vs 400 elements: {fem_gap:.2e} L; 32-node grid (100 el.) vs 400: {grid_gap:.2e} L"
    );
    assert!(fem_gap < 1e-7, "FEM references differ by {fem_gap:.2e} L");
    assert!(grid_gap < 5e-6, "grid {grid_gap:.2e} L");
}

#[test]
fn linearisation_is_the_modal_model() {
    let (def, modes) = bare_modes();
    let n = modes.count();
    let beam = ExactBeam::new(&modes, 32, def.shaker.position);
    let mut w = beam.work();
    let zero = vec![0.0; n];
    beam.evaluate(&zero, &zero, &mut w);
    let mut m = vec![0.0; n * n];
    beam.mass_matrix(&w, &mut m);
    for i in 0..n {
        for j in 0..n {
            let expect = if i == j {
                modes.generalized_masses[i]
            } else {
                0.0
            };
            assert!(
                (m[i * n + j] - expect).abs() <= 1e-13 * modes.generalized_masses[0],
                "M[{i}][{j}] = {} vs {expect}",
                m[i * n + j]
            );
        }
    }
    // unit modal velocity: the tip moves by φ_i(L) = 1 vertically and not at all axially
    for i in 0..n {
        let mut qd = vec![0.0; n];
        qd[i] = 1.0;
        let tip = beam.tip(&zero, &qd, None, &w);
        assert!((tip.velocity[1] - 1.0).abs() < 1e-12 && tip.velocity[0].abs() < 1e-15);
    }
}

/// Static elastica: uniform cantilever, vertical dead tip load P with P L²/EI = 1. Bisshopp &
/// Drucker (1945): δ_v/L = 0.3017, δ_h/L = 0.0564 (shooting: 0.30172 / 0.05643). Five modes of
/// the Ritz basis θ = Σ q_i φ′_i must land within 0.1 %.
#[test]
fn elastica_tip_load_matches_bisshopp_drucker() {
    let (def, modes) = bare_modes();
    let n = modes.count();
    let s = &def.substrate;
    let ei = s.modulus * s.thickness.powi(3) * s.width / 12.0;
    let l = s.length;
    let p = ei / (l * l);
    let k: Vec<f64> = (0..n)
        .map(|i| modes.omegas[i].powi(2) * modes.generalized_masses[i])
        .collect();
    let beam = ExactBeam::new(&modes, 48, def.shaker.position);
    let mut w = beam.work();
    // ∂y(L)/∂q_i: the tip velocity for q̇ = e_i
    let grad = |q: &[f64], w: &mut piezoflag::structure::exact::ExactWork| -> Vec<f64> {
        let zero = vec![0.0; n];
        beam.evaluate(q, &zero, w);
        (0..n)
            .map(|i| {
                let mut e = vec![0.0; n];
                e[i] = 1.0;
                k[i] * q[i] - p * beam.tip(q, &e, None, w).velocity[1]
            })
            .collect()
    };
    // Newton on K q − P a_y(L; q) = 0 with a finite-difference Jacobian
    let mut q = vec![0.0; n];
    for _ in 0..50 {
        let g = grad(&q, &mut w);
        let norm: f64 = g.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm < 1e-13 * p {
            break;
        }
        let mut jac = faer::Mat::<f64>::zeros(n, n);
        for j in 0..n {
            let h = 1e-7 * l;
            let mut qp = q.clone();
            qp[j] += h;
            let gp = grad(&qp, &mut w);
            for i in 0..n {
                jac[(i, j)] = (gp[i] - g[i]) / h;
            }
        }
        let rhs = faer::Mat::<f64>::from_fn(n, 1, |i, _| -g[i]);
        use faer::linalg::solvers::Solve;
        let dq = jac.partial_piv_lu().solve(&rhs);
        for i in 0..n {
            q[i] += dq[(i, 0)];
        }
    }
    let zero = vec![0.0; n];
    beam.evaluate(&q, &zero, &mut w);
    let tip = beam.tip(&q, &zero, None, &w);
    let dv = tip.position[1] / l;
    let dh = (l - tip.position[0]) / l;
    println!("elastica P L²/EI = 1: δ_v/L = {dv:.5} (0.30172), δ_h/L = {dh:.5} (0.05643)");
    assert!(rel(dv, 0.30172) < 1e-3, "δ_v/L = {dv}");
    assert!(rel(dh, 0.05643) < 1e-3, "δ_h/L = {dh}");
}
