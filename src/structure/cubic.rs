//! The cubic (Tang–Dowell) large-amplitude beam: the modal model of the inextensible cantilever
//! expanded to third order in the modal coordinates, with the nonlinear forces of the
//! [`NonlinearCoefficients`] rewritten over distinct monomials so that each is one dense mat-vec,
//! and the small-slope cross-flow drag on the quadrature grid of [`ExactBeam`].
#![allow(clippy::needless_range_loop)] // index loops mirror the equations' sums

use super::exact::{DragParameters, ExactBeam, ExactWork};
use super::{ModeSet, NonlinearCoefficients};
use crate::numeric::dot;
use crate::spec::InertiaVariant;

/// The nonlinear forces over distinct monomials:
///
/// - F^BN_i = Σ_t S_it (q_j q_k q_l)_t over triples j ≤ k ≤ l (P symmetric in j, k, l);
/// - N_il(q) = Σ_p R_(il)p (q_j q_k)_p over pairs j ≤ k (R = M_ijkl + M_ikjl, halved on j = k);
/// - Σ_jkl M_ijkl q_j q̇_k q̇_l = Σ_r V_ir (q_j q̇_k q̇_l)_r over j and pairs k ≤ l.
#[derive(Debug, Clone)]
struct NonlinearKernels {
    triples: Vec<[usize; 3]>,
    pairs: Vec<[usize; 2]>,
    pair_index: Vec<usize>,
    stiffness: Vec<f64>,
    mass: Vec<f64>,
    velocity: Vec<f64>,
}

impl NonlinearKernels {
    fn new(c: &NonlinearCoefficients) -> Self {
        let n = c.n;
        let mut triples = Vec::new();
        for j in 0..n {
            for k in j..n {
                for l in k..n {
                    triples.push([j, k, l]);
                }
            }
        }
        let mut pairs = Vec::new();
        for j in 0..n {
            for k in j..n {
                pairs.push([j, k]);
            }
        }
        let perms = |t: [usize; 3]| -> Vec<[usize; 3]> {
            let [a, b, d] = t;
            let mut v = vec![
                [a, b, d],
                [a, d, b],
                [b, a, d],
                [b, d, a],
                [d, a, b],
                [d, b, a],
            ];
            v.sort();
            v.dedup();
            v
        };
        let mut stiffness = Vec::with_capacity(n * triples.len());
        for i in 0..n {
            for &t in &triples {
                stiffness.push(perms(t).iter().map(|&[j, k, l]| c.p(i, j, k, l)).sum());
            }
        }
        // Both pair kernels: rows and columns over pairs a ≤ b, off-diagonal columns folding the
        // two orderings of the summed pair.
        let pair_matrix = |entry: &dyn Fn([usize; 2], usize, usize) -> f64| -> Vec<f64> {
            let mut out = Vec::with_capacity(pairs.len() * pairs.len());
            for &row in &pairs {
                for &[a, b] in &pairs {
                    out.push(if a == b {
                        entry(row, a, a)
                    } else {
                        entry(row, a, b) + entry(row, b, a)
                    });
                }
            }
            out
        };
        // N(q) is symmetric: rows over pairs i ≤ l, N_il = Σ_jk M_ijkl q_j q_k
        let mass = pair_matrix(&|[i, l], j, k| c.m(i, j, k, l));
        // z_(ij) = Σ_(kl) V_(ij)(kl) q̇_k q̇_l is symmetric in (i, j): rows over pairs i ≤ j only
        let velocity = pair_matrix(&|[i, j], k, l| c.m(i, j, k, l));
        let mut pair_index = vec![0; n * n];
        for (p, &[a, b]) in pairs.iter().enumerate() {
            pair_index[a * n + b] = p;
            pair_index[b * n + a] = p;
        }
        NonlinearKernels {
            triples,
            pairs,
            pair_index,
            stiffness,
            mass,
            velocity,
        }
    }
}

/// The cubic beam: generalised masses, the nonlinear modal coefficients and their monomial
/// kernels, the model's switches, and the drag grid.
#[derive(Debug, Clone)]
pub struct CubicBeam {
    n: usize,
    masses: Vec<f64>,
    coefficients: NonlinearCoefficients,
    kernels: NonlinearKernels,
    /// Cubic stiffness F^BN (`nonlinear.stiffness = on`).
    stiffness: bool,
    inertia: InertiaVariant,
    /// g = [w′ + w′³/6] (`nonlinear.electric = on`).
    electric: bool,
    /// φ_i(x_f) at the shaker.
    shaker_phi: Vec<f64>,
    /// The quadrature grid of the small-slope drag (present when C_d > 0).
    drag_grid: Option<ExactBeam>,
}

/// Scratch of [`CubicBeam`] for one state: the monomials of q and q̇.
#[derive(Debug, Clone)]
pub struct CubicWork {
    /// q_j q_k q_l over triples j ≤ k ≤ l.
    triples: Vec<f64>,
    /// q_j q_k over pairs j ≤ k.
    pairs: Vec<f64>,
    /// q̇_j q̇_k over pairs j ≤ k.
    rate_pairs: Vec<f64>,
    /// z_(ij) = Σ_(kl) V_(ij)(kl) q̇_k q̇_l.
    zpair: Vec<f64>,
    /// Scratch of the drag grid.
    drag: Option<ExactWork>,
}

/// Switches of the cubic beam.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CubicSwitches {
    /// Cubic stiffness (`nonlinear.stiffness`).
    pub stiffness: bool,
    /// Axial inertia (`nonlinear.inertia`).
    pub inertia: InertiaVariant,
    /// Cubic piezo coupling (`nonlinear.electric`).
    pub electric: bool,
}

impl CubicBeam {
    /// The cubic beam of `modes` with coefficients `coefficients`; `drag_grid` is the
    /// quadrature grid of the small-slope drag (`None`: no drag).
    pub fn new(
        modes: &ModeSet,
        coefficients: &NonlinearCoefficients,
        switches: CubicSwitches,
        shaker_position: f64,
        drag_grid: Option<ExactBeam>,
    ) -> Self {
        CubicBeam {
            n: modes.count(),
            masses: modes.generalized_masses.clone(),
            coefficients: coefficients.clone(),
            kernels: NonlinearKernels::new(coefficients),
            stiffness: switches.stiffness,
            inertia: switches.inertia,
            electric: switches.electric,
            shaker_phi: modes.eval(shaker_position).phi,
            drag_grid,
        }
    }

    /// Scratch for [`CubicBeam::evaluate`].
    pub fn work(&self) -> CubicWork {
        let n = self.n;
        CubicWork {
            triples: vec![0.0; self.kernels.triples.len()],
            pairs: vec![0.0; self.kernels.pairs.len()],
            rate_pairs: vec![0.0; self.kernels.pairs.len()],
            zpair: vec![0.0; n * (n + 1) / 2],
            drag: self.drag_grid.as_ref().map(ExactBeam::work),
        }
    }

    /// The cubic piezo coupling is on.
    pub fn electric_nonlinear(&self) -> bool {
        self.electric
    }

    /// The mass matrix is diag(M_i) (no axial inertia).
    #[inline(always)]
    pub fn diagonal_mass(&self) -> bool {
        self.inertia == InertiaVariant::Off
    }

    /// Generalised masses M_i, kg.
    #[inline(always)]
    pub fn masses(&self) -> &[f64] {
        &self.masses
    }

    /// φ_i(x_f): the generalised force of a unit vertical force at the shaker.
    #[inline(always)]
    pub fn shaker_vector(&self) -> &[f64] {
        &self.shaker_phi
    }

    /// The monomials of (q, q̇) the switched-on terms need.
    #[inline(always)]
    pub fn evaluate(&self, q: &[f64], qd: &[f64], w: &mut CubicWork) {
        let kn = &self.kernels;
        if self.stiffness {
            // the triples j ≤ k ≤ l in the order of `kn.triples`, (q_j q_k) q_l
            let n = self.n;
            let q = &q[..n];
            let mut out = w.triples.iter_mut();
            for j in 0..n {
                for k in j..n {
                    let pair = q[j] * q[k];
                    // q first: its end stops the zip before it takes a slot of `out`
                    for (&ql, t) in q[k..].iter().zip(&mut out) {
                        *t = pair * ql;
                    }
                }
            }
        }
        if self.inertia != InertiaVariant::Off {
            for (p, &[a, b]) in kn.pairs.iter().enumerate() {
                w.pairs[p] = q[a] * q[b];
                w.rate_pairs[p] = qd[a] * qd[b];
            }
        }
    }

    /// Subtract F^BN(q), Σ M_ijkl q_j q̇_k q̇_l (and the printed variant's
    /// Σ M_ijkl q̇_j q_k q̇_l) from rhs, for the state of the last `evaluate`.
    #[inline(always)]
    pub fn subtract_internal_forces(
        &self,
        q: &[f64],
        qd: &[f64],
        w: &mut CubicWork,
        rhs: &mut [f64],
    ) {
        let n = self.n;
        let kn = &self.kernels;
        if self.stiffness {
            let nt = kn.triples.len();
            crate::numeric::sub_dot_rows(&kn.stiffness, &w.triples[..nt], &mut rhs[..n]);
        }
        if self.inertia != InertiaVariant::Off {
            let np = kn.pairs.len();
            for p in 0..np {
                w.zpair[p] = dot(&kn.velocity[p * np..(p + 1) * np], &w.rate_pairs[..np]);
            }
            for i in 0..n {
                let mut vel = 0.0;
                for j in 0..n {
                    vel += q[j] * w.zpair[kn.pair_index[i * n + j]];
                }
                rhs[i] -= vel;
            }
            let mi = &self.coefficients.inertia;
            if self.inertia == InertiaVariant::Printed {
                // extra Σ_jkl M_ijkl q̇_j q_k q̇_l
                for i in 0..n {
                    let mut s = 0.0;
                    for j in 0..n {
                        for k in 0..n {
                            for l in 0..n {
                                s += mi[((i * n + j) * n + k) * n + l] * qd[j] * q[k] * qd[l];
                            }
                        }
                    }
                    rhs[i] -= s;
                }
            }
        }
    }

    /// The mass matrix M + N(q) (n × n, row-major) for the state of the last `evaluate`
    /// (with axial inertia; see [`CubicBeam::diagonal_mass`]).
    #[inline(always)]
    pub fn mass_matrix(&self, w: &CubicWork, mass: &mut [f64]) {
        let n = self.n;
        let kn = &self.kernels;
        for i in 0..n {
            for l in 0..n {
                mass[i * n + l] = if i == l { self.masses[i] } else { 0.0 };
            }
        }
        let np = kn.pairs.len();
        for (p, &[i, l]) in kn.pairs.iter().enumerate() {
            let v = dot(&kn.mass[p * np..(p + 1) * np], &w.pairs[..np]);
            mass[i * n + l] += v;
            if i != l {
                mass[l * n + i] += v;
            }
        }
    }

    /// Add the small-slope drag's generalised forces to rhs and return their power (W; 0
    /// without drag). See [`ExactBeam::add_linear_drag_forces`].
    #[inline(always)]
    pub fn add_drag_forces(
        &self,
        q: &[f64],
        qd: &[f64],
        drag: DragParameters,
        w: &mut CubicWork,
        rhs: &mut [f64],
    ) -> f64 {
        match (&self.drag_grid, w.drag.as_mut()) {
            (Some(grid), Some(dw)) => grid.add_linear_drag_forces(q, qd, drag, dw, rhs),
            _ => 0.0,
        }
    }

    /// ½ q̇ᵀ(M + N(q))q̇ = ½ Σ M_i q̇_i² + ½ Σ M_ijkl q_i q̇_j q_k q̇_l, J.
    pub fn kinetic_energy(&self, q: &[f64], qd: &[f64]) -> f64 {
        let mut kin = 0.0;
        for i in 0..self.n {
            kin += 0.5 * self.masses[i] * qd[i] * qd[i];
        }
        if self.inertia != InertiaVariant::Off {
            kin += 0.5 * contract4(&self.coefficients.inertia, self.n, [q, qd, q, qd]);
        }
        kin
    }

    /// The strain energy beyond the linear modal part: ¼ q·F^BN(q) = ¼ Σ P_ijkl q_i q_j q_k q_l, J.
    pub fn nonlinear_strain_energy(&self, q: &[f64]) -> f64 {
        if self.stiffness {
            0.25 * contract4(&self.coefficients.stiffness, self.n, [q, q, q, q])
        } else {
            0.0
        }
    }
}

/// Σ_ijkl T_ijkl a_i b_j c_k d_l for a flat n⁴ tensor.
fn contract4(t: &[f64], n: usize, [a, b, c, d]: [&[f64]; 4]) -> f64 {
    let mut sum = 0.0;
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                let base = ((i * n + j) * n + k) * n;
                sum += a[i] * b[j] * c[k] * dot(&t[base..base + n], d);
            }
        }
    }
    sum
}
