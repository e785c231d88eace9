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
//! the first two dofs; the lowest modes of the generalised symmetric eigenproblem K φ = ω² M φ
//! come from subspace iteration with the sparse Cholesky factor of K ([`Beam::solve`], faer).
#![allow(clippy::needless_range_loop)] // index loops mirror the equations' sums

use super::StructureError;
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
    ///
    /// Subspace iteration (Bathe, *Finite Element Procedures*, 2nd ed., §11.6) on p =
    /// max(2n, n + 8) vectors (at most the free dofs): Y = K⁻¹ M X with the sparse Cholesky
    /// factor of the banded K (faer), then the Rayleigh–Ritz step on span Y, the p × p pencil
    /// (YᵀKY, YᵀMY), gives the next M-orthonormal X. The error of mode i falls by λ_i/λ_{p+1}
    /// per iteration (below 0.05 for a beam's fifth mode with p = 10); the iteration stops
    /// when no wanted mode changes by more than 1e-13 of its norm (the diagonal of M weights
    /// the dofs). The eigenvalues are the last Ritz values, the vectors M-normalised.
    pub fn solve(&self, count: usize) -> Result<EigenSolution, StructureError> {
        let (k, m) = self.assemble();
        let nf = k.nrows();
        if count > nf {
            return Err(StructureError::TooManyModes {
                requested: count,
                available: nf,
            });
        }
        if count == 0 {
            return Ok(EigenSolution {
                omegas: Vec::new(),
                vectors: Vec::new(),
            });
        }
        // K and M are banded (Hermite elements couple the dofs of two nodes, |i − j| ≤ 3)
        let banded = |a: &Mat<f64>| {
            let mut triplets = Vec::new();
            for j in 0..nf {
                for i in j.saturating_sub(3)..nf.min(j + 4) {
                    if a[(i, j)] != 0.0 {
                        triplets.push(faer::sparse::Triplet::new(i, j, a[(i, j)]));
                    }
                }
            }
            faer::sparse::SparseColMat::<usize, f64>::try_new_from_triplets(nf, nf, &triplets)
                .map_err(|_| StructureError::EigenFailed)
        };
        let (k_band, m_band) = (banded(&k)?, banded(&m)?);
        let times = |a: &faer::sparse::SparseColMat<usize, f64>, x: &Mat<f64>| {
            let mut out = Mat::zeros(nf, x.ncols());
            faer::sparse::linalg::matmul::sparse_dense_matmul(
                out.as_mut(),
                faer::Accum::Replace,
                a.as_ref(),
                x.as_ref(),
                1.0,
                faer::Par::Seq,
            );
            out
        };
        let k_factor = k_band
            .sp_cholesky(Side::Lower)
            .map_err(|_| StructureError::EigenFailed)?;
        let p = (2 * count).max(count + 8).min(nf);
        // start vectors: smooth shapes w = sin((j + ½)π x/L) of growing wave number (with their
        // slopes on the rotation dofs), close to the modes and far from dependent
        let length = *self.nodes.last().expect("a beam has nodes");
        let mut x = Mat::from_fn(nf, p, |i, j| {
            let xn = self.nodes[i / 2 + 1];
            let kappa = (j as f64 + 0.5) * std::f64::consts::PI / length;
            if i % 2 == 0 {
                (kappa * xn).sin()
            } else {
                kappa * (kappa * xn).cos()
            }
        });
        // the Ritz values: λ of the p × p pencil (Yᵀ M X, Yᵀ M Y), free of the cancellation
        // a Rayleigh quotient xᵀKx of a smooth x suffers (relative round-off ε λ_max/λ_i)
        let mut ritz = vec![0.0; p];
        const MAX_ITERATIONS: usize = 200;
        for iteration in 0..MAX_ITERATIONS {
            let mx = times(&m_band, &x);
            let mut y = mx.clone();
            faer::linalg::solvers::Solve::solve_in_place(&k_factor, y.as_mut());
            // Rayleigh–Ritz: Kr = Yᵀ K Y = Yᵀ M X (K Y = M X), Mr = Yᵀ M Y
            let kr = y.transpose() * &mx;
            let mr = y.transpose() * (times(&m_band, &y));
            let kr = Mat::from_fn(p, p, |i, j| 0.5 * (kr[(i, j)] + kr[(j, i)]));
            let mr = Mat::from_fn(p, p, |i, j| 0.5 * (mr[(i, j)] + mr[(j, i)]));
            let llt = mr
                .llt(Side::Lower)
                .map_err(|_| StructureError::MassNotPositive)?;
            let l = llt.L().to_owned();
            let mut a = kr.clone();
            faer::linalg::triangular_solve::solve_lower_triangular_in_place(
                l.as_ref(),
                a.as_mut(),
                faer::Par::Seq,
            );
            let mut a = a.transpose().to_owned();
            faer::linalg::triangular_solve::solve_lower_triangular_in_place(
                l.as_ref(),
                a.as_mut(),
                faer::Par::Seq,
            );
            let a = Mat::from_fn(p, p, |i, j| 0.5 * (a[(i, j)] + a[(j, i)]));
            let evd = a
                .self_adjoint_eigen(Side::Lower)
                .map_err(|_| StructureError::EigenFailed)?;
            let mut q = evd.U().to_owned();
            faer::linalg::triangular_solve::solve_upper_triangular_in_place(
                l.transpose(),
                q.as_mut(),
                faer::Par::Seq,
            );
            let x_new = &y * &q;
            // the wanted modes' change since the last iteration, in the M-norm, signs aligned
            // (the residual ‖Kx − λMx‖ cannot show convergence: its round-off, ε‖K‖‖x‖, is
            // ε λ_max/λ_i of ‖Kx‖)
            let mx_new = times(&m_band, &x_new);
            let converged = iteration > 0
                && (0..count).all(|j| {
                    let dot: f64 = (0..nf).map(|i| x[(i, j)] * mx_new[(i, j)]).sum();
                    let sign = dot.signum();
                    let mut d = 0.0;
                    for i in 0..nf {
                        let e = sign * x[(i, j)] - x_new[(i, j)];
                        d += e * e * m[(i, i)].abs();
                    }
                    let norm: f64 = (0..nf)
                        .map(|i| x_new[(i, j)].powi(2) * m[(i, i)].abs())
                        .sum();
                    d <= 1e-26 * norm
                });
            x = x_new;
            for (j, r) in ritz.iter_mut().enumerate() {
                *r = evd.S().column_vector()[j];
            }
            if converged || p == nf {
                break;
            }
            if iteration + 1 == MAX_ITERATIONS {
                return Err(StructureError::EigenFailed);
            }
        }
        let mut omegas = Vec::with_capacity(count);
        let mut vectors = Vec::with_capacity(count);
        for j in 0..count {
            let xj = Mat::from_fn(nf, 1, |i, _| x[(i, j)]);
            let mx = times(&m_band, &xj);
            let xmx: f64 = (0..nf).map(|i| xj[(i, 0)] * mx[(i, 0)]).sum();
            let lam = ritz[j];
            if !(lam > 0.0 && xmx > 0.0) {
                return Err(StructureError::EigenFailed);
            }
            omegas.push(lam.sqrt());
            let scale = 1.0 / xmx.sqrt();
            let mut v = vec![0.0; nf + 2];
            for i in 0..nf {
                v[i + 2] = xj[(i, 0)] * scale;
            }
            vectors.push(v);
        }
        Ok(EigenSolution { omegas, vectors })
    }
}
