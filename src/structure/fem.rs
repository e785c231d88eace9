//! Non-uniform Euler–Bernoulli cantilever discretised by Hermite-cubic elements.
//!
//! Each element has constant bending stiffness EI and mass per length m (evaluated at its
//! midpoint; the mesh puts nodes on every sheet and added-mass edge, so no element straddles a
//! change of section). Element matrices with dofs (w₁, w₁′, w₂, w₂′) and length l:
//!
//! ```text
//! K_e = EI/l³ [[12, 6l, −12, 6l], [6l, 4l², −6l, 2l²], [−12, −6l, 12, −6l], [6l, 2l², −6l, 4l²]]
//! M_e = m l/420 [[156, 22l, 54, −13l], [22l, 4l², 13l, −3l²], [54, 13l, 156, −22l], [−13l, −3l², −22l, 4l²]]
//! ```
//!
//! Point masses are lumped on their node (translation only). The clamp w = w′ = 0 at x = 0 removes
//! the first two dofs; the generalised symmetric eigenproblem K φ = ω² M φ is reduced to standard
//! form with the Cholesky factor of M and solved with faer.
#![allow(clippy::needless_range_loop)] // index loops mirror the equations' sums

use super::StructureError;
use faer::prelude::*;
use faer::{Mat, Side};

/// Properties of one element.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Element {
    /// Fore node position, m.
    pub x0: f64,
    /// Length, m.
    pub length: f64,
    /// Bending stiffness EI, N·m².
    pub bending_stiffness: f64,
    /// Mass per length, kg/m.
    pub mass_per_length: f64,
}

/// Hermite shape functions at local coordinate ξ ∈ [0, 1] on an element of length l:
/// returns (N, dN/dx, d²N/dx²) for the dofs (w₁, w₁′, w₂, w₂′).
#[inline]
pub fn hermite(xi: f64, l: f64) -> ([f64; 4], [f64; 4], [f64; 4]) {
    let x2 = xi * xi;
    let x3 = x2 * xi;
    let n = [
        1.0 - 3.0 * x2 + 2.0 * x3,
        l * (xi - 2.0 * x2 + x3),
        3.0 * x2 - 2.0 * x3,
        l * (x3 - x2),
    ];
    let d = [
        (-6.0 * xi + 6.0 * x2) / l,
        1.0 - 4.0 * xi + 3.0 * x2,
        (6.0 * xi - 6.0 * x2) / l,
        3.0 * x2 - 2.0 * xi,
    ];
    let dd = [
        (-6.0 + 12.0 * xi) / (l * l),
        (-4.0 + 6.0 * xi) / l,
        (6.0 - 12.0 * xi) / (l * l),
        (6.0 * xi - 2.0) / l,
    ];
    (n, d, dd)
}

/// Assembled and clamped beam.
#[derive(Debug, Clone)]
pub struct Beam {
    /// Elements from the clamp to the tip.
    pub elements: Vec<Element>,
    /// Node positions (elements.len() + 1), m.
    pub nodes: Vec<f64>,
    /// Point masses as (node index, kg).
    pub point_masses: Vec<(usize, f64)>,
}

/// Eigen-solution of the clamped beam.
#[derive(Debug, Clone)]
pub struct EigenSolution {
    /// Angular natural frequencies ω, rad/s, ascending.
    pub omegas: Vec<f64>,
    /// Full nodal vectors (2 × nodes, clamp dofs included as zeros), M-orthonormal.
    pub vectors: Vec<Vec<f64>>,
}

impl Beam {
    /// Number of free dofs (clamp removed).
    pub fn free_dofs(&self) -> usize {
        2 * self.elements.len()
    }

    /// Assemble the free-dof stiffness and mass matrices.
    pub fn assemble(&self) -> (Mat<f64>, Mat<f64>) {
        let nd = 2 * self.nodes.len();
        let mut k = Mat::<f64>::zeros(nd, nd);
        let mut m = Mat::<f64>::zeros(nd, nd);
        for (e, el) in self.elements.iter().enumerate() {
            let l = el.length;
            let ke = el.bending_stiffness / (l * l * l);
            let kk = [
                [12.0, 6.0 * l, -12.0, 6.0 * l],
                [6.0 * l, 4.0 * l * l, -6.0 * l, 2.0 * l * l],
                [-12.0, -6.0 * l, 12.0, -6.0 * l],
                [6.0 * l, 2.0 * l * l, -6.0 * l, 4.0 * l * l],
            ];
            let me = el.mass_per_length * l / 420.0;
            let mm = [
                [156.0, 22.0 * l, 54.0, -13.0 * l],
                [22.0 * l, 4.0 * l * l, 13.0 * l, -3.0 * l * l],
                [54.0, 13.0 * l, 156.0, -22.0 * l],
                [-13.0 * l, -3.0 * l * l, -22.0 * l, 4.0 * l * l],
            ];
            let base = 2 * e;
            for a in 0..4 {
                for b in 0..4 {
                    k[(base + a, base + b)] += ke * kk[a][b];
                    m[(base + a, base + b)] += me * mm[a][b];
                }
            }
        }
        for &(node, mass) in &self.point_masses {
            m[(2 * node, 2 * node)] += mass;
        }
        let nf = nd - 2;
        let kf = Mat::from_fn(nf, nf, |i, j| k[(i + 2, j + 2)]);
        let mf = Mat::from_fn(nf, nf, |i, j| m[(i + 2, j + 2)]);
        (kf, mf)
    }

    /// Solve K φ = ω² M φ for the lowest `count` modes (M-orthonormal vectors).
    pub fn solve(&self, count: usize) -> Result<EigenSolution, StructureError> {
        let (k, m) = self.assemble();
        let nf = k.nrows();
        if count > nf {
            return Err(StructureError::TooManyModes {
                requested: count,
                available: nf,
            });
        }
        let llt = m
            .llt(Side::Lower)
            .map_err(|_| StructureError::MassNotPositive)?;
        let l = llt.L().to_owned();
        // A = L⁻¹ K L⁻ᵀ
        let mut x = k.clone();
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(
            l.as_ref(),
            x.as_mut(),
            faer::Par::Seq,
        );
        let mut a = x.transpose().to_owned();
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(
            l.as_ref(),
            a.as_mut(),
            faer::Par::Seq,
        );
        // symmetrise against round-off
        let a = Mat::from_fn(nf, nf, |i, j| 0.5 * (a[(i, j)] + a[(j, i)]));
        let evd = a
            .self_adjoint_eigen(Side::Lower)
            .map_err(|_| StructureError::EigenFailed)?;
        let s = evd.S();
        let u = evd.U();
        // φ = L⁻ᵀ y
        let mut y = Mat::from_fn(nf, count, |i, j| u[(i, j)]);
        faer::linalg::triangular_solve::solve_upper_triangular_in_place(
            l.transpose(),
            y.as_mut(),
            faer::Par::Seq,
        );
        let mut omegas = Vec::with_capacity(count);
        let mut vectors = Vec::with_capacity(count);
        for j in 0..count {
            let lam0 = s.column_vector()[j];
            if lam0.is_nan() || lam0 <= 0.0 {
                return Err(StructureError::EigenFailed);
            }
            // One step of shifted inverse iteration, (K − λM) x = M φ, removes the error the
            // Cholesky reduction leaves along the stiff high modes (backward error ~ε κ(M)).
            let phi = Mat::from_fn(nf, 1, |i, _| y[(i, j)]);
            let shifted = Mat::from_fn(nf, nf, |a, b| k[(a, b)] - lam0 * m[(a, b)]);
            let rhs = &m * &phi;
            let refined = shifted.partial_piv_lu().solve(&rhs);
            let ok = refined.col(0).iter().all(|v| v.is_finite());
            let x = if ok { refined } else { phi };
            let mx = &m * &x;
            let kx = &k * &x;
            let xmx: f64 = (0..nf).map(|i| x[(i, 0)] * mx[(i, 0)]).sum();
            let xkx: f64 = (0..nf).map(|i| x[(i, 0)] * kx[(i, 0)]).sum();
            let lam = xkx / xmx;
            if !(lam > 0.0 && xmx > 0.0) {
                return Err(StructureError::EigenFailed);
            }
            omegas.push(lam.sqrt());
            let scale = 1.0 / xmx.sqrt();
            let mut v = vec![0.0; nf + 2];
            for i in 0..nf {
                v[i + 2] = x[(i, 0)] * scale;
            }
            vectors.push(v);
        }
        Ok(EigenSolution { omegas, vectors })
    }
}
