//! Structure: laminated beam section, Hermite FEM, natural modes and the nonlinear modal
//! coefficients of the inextensible cantilever.
//!
//! Section properties at x (docs/model.md §1; layers' second moments about the substrate mid-plane):
//!
//! ```text
//! EI(x) = E_s t_s³ b/12 + Σ_k E_k t_k b_k/3 · (3/4 t_s² + 3/2 t_k t_s + t_k²)
//! m(x)  = ρ_s b t_s + Σ_k ρ_k b_k t_k + added mass
//! ```
//!
//! With w = Σ q_i φ_i the inextensible energies (docs/model.md §3, after Tang & Dowell) give
//!
//! ```text
//! U_b = ½ ∫ EI w″² (1 + w′²) dx  ⇒  F^BN_i = Σ_jkl P_ijkl q_j q_k q_l,
//!       P_ijkl = ∫ EI [φ″_i sym(φ″_j φ′_k φ′_l) + φ′_i sym(φ′_j φ″_k φ″_l)] dx
//! T_nl = ½ ∫ m u̇² dx, u = −½ ∫₀ˣ w′² ⇒ F^BM_i = Σ_jkl M_ijkl (q_j q_k q̈_l + q_j q̇_k q̇_l),
//!       M_ijkl = ∫ m S_ij S_kl dx + Σ_p M_p S_ij(x_p) S_kl(x_p),  S_kl(x) = ∫₀ˣ φ′_k φ′_l
//! ```
//!
//! where `sym` averages over the positions of the distinct factor so that P is symmetric in
//! (j, k, l). The integrals use Gauss–Legendre rules exact for the polynomial integrands of the
//! Hermite elements.
#![allow(clippy::needless_range_loop)] // index loops mirror the equations' sums

pub mod cross_section;
pub mod cubic;
pub mod exact;
pub mod fem;
pub mod large_amplitude;

use crate::spec::{ModelDefinition, Surface};
use fem::{Beam, Element, hermite};

/// First root β₁L of the clamped-free beam's frequency equation cos βL cosh βL = −1.
pub const BETA1_L: f64 = 1.875_104_068_711_961;

/// Errors building the structural model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StructureError {
    /// More modes requested than the mesh has free dofs.
    #[error("modes.count = {requested}: the mesh has only {available} free degrees of freedom")]
    TooManyModes { requested: usize, available: usize },
    /// The assembled mass matrix is not positive definite.
    #[error("the mass matrix is not positive definite (check densities and masses)")]
    MassNotPositive,
    /// The eigen-solver failed or returned a non-positive eigenvalue.
    #[error("the structural eigenproblem failed (non-positive stiffness?)")]
    EigenFailed,
}

/// Bending stiffness and mass per length of a section.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Section {
    /// EI, N·m².
    pub bending_stiffness: f64,
    /// m, kg/m.
    pub mass_per_length: f64,
}

/// Section properties at x (docs/model.md §1), laminate rule, including distributed added mass.
pub fn laminate_section(def: &ModelDefinition, x: f64) -> Section {
    let s = &def.substrate;
    let ts = s.thickness;
    let mut ei = s.modulus * ts.powi(3) * s.width / 12.0;
    let mut m = s.density * s.width * ts;
    for sh in &def.sheets {
        if x > sh.x_start && x < sh.x_start + sh.length {
            let mat = &def.materials[&sh.material];
            let tk = mat.thickness;
            ei += mat.modulus * tk * sh.width / 3.0 * (0.75 * ts * ts + 1.5 * tk * ts + tk * tk);
            m += mat.density * sh.width * tk;
        }
    }
    m += added_mass_at(def, x);
    Section {
        bending_stiffness: ei,
        mass_per_length: m,
    }
}

fn added_mass_at(def: &ModelDefinition, x: f64) -> f64 {
    def.added_masses
        .iter()
        .filter(|a| x > a.x_start && x < a.x_start + a.length)
        .map(|a| a.mass_per_length)
        .sum()
}

/// Mean mass per length of substrate plus sheets (no added or point masses), kg/m.
pub fn laminate_mean_mass(def: &ModelDefinition) -> f64 {
    let s = &def.substrate;
    let mut m = s.density * s.width * s.thickness;
    for sh in &def.sheets {
        let mat = &def.materials[&sh.material];
        m += mat.density * sh.width * mat.thickness * sh.length / s.length;
    }
    m
}

/// Node breakpoints: clamp, tip, sheet and added-mass edges, point masses, shaker.
fn breakpoints(def: &ModelDefinition) -> Vec<f64> {
    let l = def.substrate.length;
    let mut pts = vec![0.0, l];
    for sh in &def.sheets {
        pts.push(sh.x_start);
        pts.push(sh.x_start + sh.length);
    }
    for a in &def.added_masses {
        pts.push(a.x_start);
        pts.push(a.x_start + a.length);
    }
    for p in &def.point_masses {
        pts.push(p.x);
    }
    if def.shaker.amplitude > 0.0 {
        pts.push(def.shaker.position);
    }
    pts.iter_mut().for_each(|p| *p = p.clamp(0.0, l));
    pts.sort_by(f64::total_cmp);
    let tol = 1e-9 * l;
    let mut out: Vec<f64> = Vec::with_capacity(pts.len());
    for p in pts {
        if out.last().is_none_or(|&q| p - q > tol) {
            out.push(p);
        } else if (p - l).abs() <= tol {
            *out.last_mut().unwrap() = l;
        }
    }
    out
}

/// Node positions: `elements` elements spread over the breakpoint segments in proportion to
/// their lengths (largest remainder), at least one per segment.
pub fn mesh_nodes(def: &ModelDefinition) -> Vec<f64> {
    let pts = breakpoints(def);
    let l = def.substrate.length;
    let nseg = pts.len() - 1;
    let total = def.mesh.elements.max(nseg);
    let lens: Vec<f64> = pts.windows(2).map(|w| w[1] - w[0]).collect();
    let ideal: Vec<f64> = lens.iter().map(|s| s / l * total as f64).collect();
    let mut counts: Vec<usize> = ideal.iter().map(|v| (v.floor() as usize).max(1)).collect();
    let mut assigned: usize = counts.iter().sum();
    while assigned < total {
        // give one more to the segment with the longest elements
        let (j, _) = lens
            .iter()
            .zip(&counts)
            .enumerate()
            .map(|(j, (s, c))| (j, s / *c as f64))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        counts[j] += 1;
        assigned += 1;
    }
    while assigned > total {
        let (j, _) = lens
            .iter()
            .zip(&counts)
            .enumerate()
            .filter(|(_, (_, c))| **c > 1)
            .map(|(j, (s, c))| (j, s / *c as f64))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        counts[j] -= 1;
        assigned -= 1;
    }
    let mut nodes = vec![0.0];
    for (j, &c) in counts.iter().enumerate() {
        for k in 1..=c {
            nodes.push(if k == c {
                pts[j + 1]
            } else {
                pts[j] + lens[j] * k as f64 / c as f64
            });
        }
    }
    nodes
}

/// Build the clamped beam of a model definition.
pub fn build_beam(def: &ModelDefinition) -> Beam {
    let nodes = mesh_nodes(def);
    let uniform = def.uniform_section.as_ref().map(|u| {
        let m = u.mass_per_length.unwrap_or_else(|| laminate_mean_mass(def));
        let ei = match (u.bending_stiffness, u.fitted_first_frequency) {
            (Some(ei), _) => ei,
            (None, Some(f1)) => {
                let w = 2.0 * std::f64::consts::PI * f1;
                m * w * w * def.substrate.length.powi(4) / BETA1_L.powi(4)
            }
            (None, None) => unreachable!("validated"),
        };
        (ei, m)
    });
    let elements = nodes
        .windows(2)
        .map(|w| {
            let xm = 0.5 * (w[0] + w[1]);
            let (ei, m) = match uniform {
                Some((ei, m)) => (ei, m + added_mass_at(def, xm)),
                None => {
                    let s = laminate_section(def, xm);
                    (s.bending_stiffness, s.mass_per_length)
                }
            };
            Element {
                x0: w[0],
                length: w[1] - w[0],
                bending_stiffness: ei,
                mass_per_length: m,
            }
        })
        .collect();
    let point_masses = def
        .point_masses
        .iter()
        .map(|p| {
            let node = nodes
                .iter()
                .enumerate()
                .min_by(|a, b| (a.1 - p.x).abs().total_cmp(&(b.1 - p.x).abs()))
                .unwrap()
                .0;
            (node, p.mass)
        })
        .collect();
    Beam {
        elements,
        nodes,
        point_masses,
    }
}

/// Natural modes of the clamped beam, normalised to unit tip deflection φ_i(L) = 1.
#[derive(Debug, Clone)]
pub struct ModeSet {
    beam: Beam,
    /// Angular natural frequencies ω_i, rad/s, ascending.
    pub omegas: Vec<f64>,
    /// Generalised masses M_i = ∫ m φ_i² dx + Σ M_p φ_i(x_p)², kg.
    pub generalized_masses: Vec<f64>,
    /// Nodal vectors (w, w′ per node, clamp included), tip-normalised.
    vectors: Vec<Vec<f64>>,
}

/// Values of all modes at one position.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModeValues {
    /// φ_i(x).
    pub phi: Vec<f64>,
    /// φ′_i(x), 1/m.
    pub slope: Vec<f64>,
    /// φ″_i(x), 1/m².
    pub curvature: Vec<f64>,
}

impl ModeSet {
    /// Solve the eigenproblem of `beam` for `count` modes.
    pub fn new(beam: Beam, count: usize) -> Result<Self, StructureError> {
        let sol = beam.solve(count)?;
        let tip = 2 * (beam.nodes.len() - 1);
        let mut vectors = Vec::with_capacity(count);
        let mut masses = Vec::with_capacity(count);
        for v in sol.vectors {
            let s = v[tip];
            if s.abs() < 1e-300 {
                return Err(StructureError::EigenFailed);
            }
            // M-orthonormal v ⇒ φ = v/s has generalised mass 1/s².
            masses.push(1.0 / (s * s));
            vectors.push(v.iter().map(|a| a / s).collect());
        }
        Ok(ModeSet {
            beam,
            omegas: sol.omegas,
            generalized_masses: masses,
            vectors,
        })
    }

    /// Build beam and modes from a model definition.
    pub fn from_definition(def: &ModelDefinition) -> Result<Self, StructureError> {
        Self::new(build_beam(def), def.modes.count)
    }

    /// Number of modes n.
    pub fn count(&self) -> usize {
        self.omegas.len()
    }

    /// Natural frequencies f_i = ω_i/2π, Hz.
    pub fn natural_frequencies(&self) -> Vec<f64> {
        self.omegas
            .iter()
            .map(|w| w / (2.0 * std::f64::consts::PI))
            .collect()
    }

    /// The beam the modes belong to.
    pub fn beam(&self) -> &Beam {
        &self.beam
    }

    /// Plate length L, m.
    pub fn length(&self) -> f64 {
        *self.beam.nodes.last().unwrap()
    }

    fn locate(&self, x: f64) -> (usize, f64) {
        let nodes = &self.beam.nodes;
        let ne = nodes.len() - 1;
        let e = match nodes.binary_search_by(|p| p.total_cmp(&x)) {
            Ok(i) => i.min(ne - 1),
            Err(i) => i.saturating_sub(1).min(ne - 1),
        };
        let l = self.beam.elements[e].length;
        (e, ((x - nodes[e]) / l).clamp(0.0, 1.0))
    }

    /// φ, φ′, φ″ of every mode at x (clamped to [0, L]).
    pub fn eval(&self, x: f64) -> ModeValues {
        let (e, xi) = self.locate(x);
        self.eval_in(e, xi)
    }

    /// φ, φ′, φ″ of every mode at local coordinate ξ of element e.
    pub fn eval_in(&self, e: usize, xi: f64) -> ModeValues {
        let l = self.beam.elements[e].length;
        let (n, d, dd) = hermite(xi, l);
        let n_modes = self.count();
        let mut out = ModeValues {
            phi: vec![0.0; n_modes],
            slope: vec![0.0; n_modes],
            curvature: vec![0.0; n_modes],
        };
        for (i, v) in self.vectors.iter().enumerate() {
            let dof = &v[2 * e..2 * e + 4];
            for a in 0..4 {
                out.phi[i] += n[a] * dof[a];
                out.slope[i] += d[a] * dof[a];
                out.curvature[i] += dd[a] * dof[a];
            }
        }
        out
    }

    /// Σ_i q_i φ_i(x) etc.: deflection, slope and curvature of the modal shape q at x.
    pub fn shape_at(&self, q: &[f64], x: f64) -> (f64, f64, f64) {
        let v = self.eval(x);
        let dot = |a: &[f64]| a.iter().zip(q).map(|(a, b)| a * b).sum::<f64>();
        (dot(&v.phi), dot(&v.slope), dot(&v.curvature))
    }
}

/// Gauss–Legendre nodes and weights on [0, 1].
pub(crate) fn gauss01(points: usize) -> (Vec<f64>, Vec<f64>) {
    let (x, w): (&[f64], &[f64]) = match points {
        4 => (
            &[
                -0.861_136_311_594_052_6,
                -0.339_981_043_584_856_3,
                0.339_981_043_584_856_3,
                0.861_136_311_594_052_6,
            ],
            &[
                0.347_854_845_137_453_9,
                0.652_145_154_862_546_1,
                0.652_145_154_862_546_1,
                0.347_854_845_137_453_9,
            ],
        ),
        6 => (
            &[
                -0.932_469_514_203_152,
                -0.661_209_386_466_264_5,
                -0.238_619_186_083_196_9,
                0.238_619_186_083_196_9,
                0.661_209_386_466_264_5,
                0.932_469_514_203_152,
            ],
            &[
                0.171_324_492_379_170_3,
                0.360_761_573_048_138_6,
                0.467_913_934_572_691,
                0.467_913_934_572_691,
                0.360_761_573_048_138_6,
                0.171_324_492_379_170_3,
            ],
        ),
        _ => panic!("gauss01: unsupported rule {points}"),
    };
    (
        x.iter().map(|t| 0.5 * (t + 1.0)).collect(),
        w.iter().map(|w| 0.5 * w).collect(),
    )
}

/// Fourth-order nonlinear modal coefficients (flat n⁴ tensors, index ((i n + j) n + k) n + l).
#[derive(Debug, Clone, PartialEq)]
pub struct NonlinearCoefficients {
    /// Number of modes n.
    pub n: usize,
    /// Cubic stiffness P_ijkl, N/m³ (for tip-normalised modes), symmetric in (j, k, l).
    pub stiffness: Vec<f64>,
    /// Axial-inertia M_ijkl, kg/m², symmetric in (i, j), in (k, l) and under (ij) ↔ (kl).
    pub inertia: Vec<f64>,
}

impl NonlinearCoefficients {
    /// Integrate P and M over the beam of `modes`.
    pub fn new(modes: &ModeSet) -> Self {
        let n = modes.count();
        let n4 = n * n * n * n;
        let idx = |i: usize, j: usize, k: usize, l: usize| ((i * n + j) * n + k) * n + l;
        let mut p = vec![0.0; n4];
        let mut m = vec![0.0; n4];
        let beam = modes.beam();
        let (gx, gw) = gauss01(6);
        let (ix, iw) = gauss01(4);
        // S at the start of the current element, n×n.
        let mut s0 = vec![0.0; n * n];
        let mut s_nodes: Vec<Vec<f64>> = vec![s0.clone()];
        let (mut sym1, mut sym2) = (vec![0.0; n * n * n], vec![0.0; n * n * n]);
        for (e, el) in beam.elements.iter().enumerate() {
            let l = el.length;
            for (&xi, &wg) in gx.iter().zip(&gw) {
                let v = modes.eval_in(e, xi);
                // S at this Gauss point: s0 + ∫_{x_e}^{x_e + ξ l} φ′_k φ′_l
                let mut s = s0.clone();
                for (&t, &wt) in ix.iter().zip(&iw) {
                    let vi = modes.eval_in(e, t * xi);
                    for a in 0..n {
                        for b in 0..n {
                            s[a * n + b] += wt * xi * l * vi.slope[a] * vi.slope[b];
                        }
                    }
                }
                let we = wg * l;
                let ei = el.bending_stiffness;
                let mass = el.mass_per_length;
                let (d1, d2) = (&v.slope, &v.curvature);
                // sym(φ″_j φ′_k φ′_l) and sym(φ′_j φ″_k φ″_l), shared by every i
                for j in 0..n {
                    for k in 0..n {
                        for ll in 0..n {
                            sym1[(j * n + k) * n + ll] = (d2[j] * d1[k] * d1[ll]
                                + d1[j] * d2[k] * d1[ll]
                                + d1[j] * d1[k] * d2[ll])
                                / 3.0;
                            sym2[(j * n + k) * n + ll] = (d1[j] * d2[k] * d2[ll]
                                + d2[j] * d1[k] * d2[ll]
                                + d2[j] * d2[k] * d1[ll])
                                / 3.0;
                        }
                    }
                }
                let n2 = n * n;
                for (i, (pi, mi)) in p
                    .chunks_exact_mut(n2 * n)
                    .zip(m.chunks_exact_mut(n2 * n))
                    .enumerate()
                {
                    for (j, ((pij, mij), (s1j, s2j))) in pi
                        .chunks_exact_mut(n2)
                        .zip(mi.chunks_exact_mut(n2))
                        .zip(sym1.chunks_exact(n2).zip(sym2.chunks_exact(n2)))
                        .enumerate()
                    {
                        let sij = s[i * n + j];
                        for ((((pv, mv), &s1), &s2), &skl) in
                            pij.iter_mut().zip(mij.iter_mut()).zip(s1j).zip(s2j).zip(&s)
                        {
                            *pv += we * ei * (d2[i] * s1 + d1[i] * s2);
                            *mv += we * mass * sij * skl;
                        }
                    }
                }
            }
            // advance s0 over the whole element
            for (&t, &wt) in gx.iter().zip(&gw) {
                let vi = modes.eval_in(e, t);
                for a in 0..n {
                    for b in 0..n {
                        s0[a * n + b] += wt * l * vi.slope[a] * vi.slope[b];
                    }
                }
            }
            s_nodes.push(s0.clone());
        }
        for &(node, mass) in &beam.point_masses {
            let s = &s_nodes[node];
            for i in 0..n {
                for j in 0..n {
                    for k in 0..n {
                        for ll in 0..n {
                            m[idx(i, j, k, ll)] += mass * s[i * n + j] * s[k * n + ll];
                        }
                    }
                }
            }
        }
        NonlinearCoefficients {
            n,
            stiffness: p,
            inertia: m,
        }
    }

    /// P_ijkl.
    pub fn p(&self, i: usize, j: usize, k: usize, l: usize) -> f64 {
        let n = self.n;
        self.stiffness[((i * n + j) * n + k) * n + l]
    }

    /// M_ijkl.
    pub fn m(&self, i: usize, j: usize, k: usize, l: usize) -> f64 {
        let n = self.n;
        self.inertia[((i * n + j) * n + k) * n + l]
    }
}

/// Lever-arm sign of a surface: +1 top, −1 bottom.
pub fn surface_sign(s: Surface) -> f64 {
    match s {
        Surface::Top => 1.0,
        Surface::Bottom => -1.0,
    }
}
