//! The quadrature grid of the exact beam: segments of constant mass per length cut into panels
//! of Chebyshev–Lobatto nodes, each with the cumulative-integration matrix of the polynomial
//! interpolant through its nodes (Trefethen, *Spectral Methods in MATLAB*, ch. 12), the node
//! weights W_k, and the rows that integrate nodal values from the clamp to a set of stations.
//!
//! The layout the kernels rely on (see [`super::kernels`]): nodes are numbered from the clamp,
//! a panel's nodes are contiguous (a node on a panel end is repeated, once per panel), and each
//! panel also stores its integration matrix by columns, each column padded with zeros to the
//! panel's `stride` (the node count rounded up to a multiple of 4).
#![allow(clippy::needless_range_loop)] // index loops mirror the equations' sums

use crate::numeric::dot;
use crate::structure::fem::Beam;

/// Fewest Chebyshev–Lobatto nodes on one segment.
pub const MIN_SEGMENT_NODES: usize = 6;

/// Most Chebyshev–Lobatto nodes on one panel of the grid. The columns of a panel's integration
/// matrix are padded to the next multiple of 4 (8, 12 or 16: the kernels work on fixed-size
/// columns of 4-lane vectors).
pub const PANEL_NODES: usize = 16;

/// One segment of the quadrature grid.
#[derive(Debug, Clone)]
pub(super) struct Segment {
    /// Index of the segment's first node.
    pub(super) first: usize,
    /// Node count p.
    pub(super) len: usize,
    /// Cumulative integration, p × p row-major: ∫_{s_first}^{s_{first+r}} f ≈ Σ_l q_rl f_l.
    pub(super) integration: Vec<f64>,
    /// The columns of `integration`, each padded with zeros to `stride` (column l at
    /// l·stride).
    pub(super) columns: Vec<f64>,
    /// p rounded up to a multiple of 4 (8, 12 or 16).
    pub(super) stride: usize,
}

/// The grid: node positions, panels and weights.
pub(super) struct Grid {
    /// Node positions s_k (segment ends repeated: each segment has its own nodes), m.
    pub(super) s: Vec<f64>,
    pub(super) segments: Vec<Segment>,
    /// Quadrature weight W_k (m) of each node.
    pub(super) weight: Vec<f64>,
    /// W_k m_k, kg.
    pub(super) weight_mass: Vec<f64>,
}

/// Rows that integrate the nodal values from the clamp to a set of stations s*.
#[derive(Debug, Clone)]
pub struct StationRows {
    pub(super) count: usize,
    pub(super) nodes: usize,
    /// count × N row-major.
    pub(super) rows: Vec<f64>,
    /// ψ_i(s*), mode-major (i·count + r).
    pub(super) psi: Vec<f64>,
    /// φ_i(s*), mode-major.
    pub(super) phi: Vec<f64>,
    /// Station positions, m.
    pub(super) s: Vec<f64>,
}

impl StationRows {
    /// Number of stations.
    pub fn count(&self) -> usize {
        self.count
    }
    /// Station positions, m.
    pub fn positions(&self) -> &[f64] {
        &self.s
    }
    /// θ(s*) = Σ q_i ψ_i(s*) at the stations for modal displacements q, into theta (rad).
    #[inline]
    pub fn rotations(&self, q: &[f64], theta: &mut [f64]) {
        let theta = &mut theta[..self.count];
        theta.fill(0.0);
        for (psi, &a) in self.psi.chunks_exact(self.count.max(1)).zip(q) {
            for (t, &p) in theta.iter_mut().zip(psi) {
                *t += a * p;
            }
        }
    }
}

/// Gauss–Legendre nodes and weights on [−1, 1] (Newton on P_m; m ≥ 1).
pub fn gauss_legendre(m: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; m];
    let mut w = vec![0.0; m];
    for i in 0..m {
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (m as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=m {
                let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let pm = if m == 1 { z } else { p1 };
            let pm1 = if m == 1 { 1.0 } else { p0 };
            dp = m as f64 * (z * pm - pm1) / (z * z - 1.0);
            let dz = pm / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        x[i] = -z;
        w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
    }
    (x, w)
}

/// Chebyshev–Lobatto points ξ_j = −cos(πj/(p−1)) on [−1, 1], ascending.
fn lobatto(p: usize) -> Vec<f64> {
    (0..p)
        .map(|j| -(std::f64::consts::PI * j as f64 / (p - 1) as f64).cos())
        .collect()
}

/// Lagrange basis values ℓ_l(x) of the Chebyshev–Lobatto points (barycentric formula).
fn lagrange_values(nodes: &[f64], x: f64, out: &mut [f64]) {
    let p = nodes.len();
    if let Some(j) = nodes.iter().position(|&t| t == x) {
        out.iter_mut().for_each(|v| *v = 0.0);
        out[j] = 1.0;
        return;
    }
    let mut sum = 0.0;
    for j in 0..p {
        let mut lam = if j % 2 == 0 { 1.0 } else { -1.0 };
        if j == 0 || j == p - 1 {
            lam *= 0.5;
        }
        out[j] = lam / (x - nodes[j]);
        sum += out[j];
    }
    out.iter_mut().for_each(|v| *v /= sum);
}

/// ∫_{−1}^{t} ℓ_l(ξ) dξ for every l (Gauss–Legendre, exact for the degree p−1 basis).
fn integral_row(nodes: &[f64], t: f64) -> Vec<f64> {
    let p = nodes.len();
    let (gx, gw) = gauss_legendre(p.div_ceil(2) + 1);
    let mut row = vec![0.0; p];
    let mut l = vec![0.0; p];
    let half = 0.5 * (t + 1.0);
    for (&x, &w) in gx.iter().zip(&gw) {
        let xi = -1.0 + half * (x + 1.0);
        lagrange_values(nodes, xi, &mut l);
        for j in 0..p {
            row[j] += half * w * l[j];
        }
    }
    row
}

impl Grid {
    /// The grid of the beam of length `l` (m) with about `nodes` Chebyshev–Lobatto points in
    /// all, segment ends at the changes of mass per length and at the point masses.
    pub(super) fn new(beam: &Beam, l: f64, nodes: usize) -> Self {
        let tol = 1e-9 * l;
        // segment ends: changes of mass per length, point masses
        let mut ends = vec![0.0, l];
        for w in beam.elements.windows(2) {
            let (a, b) = (w[0].mass_per_length, w[1].mass_per_length);
            if (a - b).abs() > 1e-12 * a.abs().max(b.abs()) {
                ends.push(w[1].x0);
            }
        }
        for &(node, _) in &beam.point_masses {
            ends.push(beam.nodes[node]);
        }
        ends.sort_by(f64::total_cmp);
        ends.dedup_by(|a, b| (*a - *b).abs() <= tol);
        if let Some(last) = ends.last_mut() {
            *last = l;
        }
        // panels of at most PANEL_NODES nodes: each segment of constant mass is cut into equal
        // panels, the nodes spread in proportion to length (cost ∝ Σ p², not N²)
        let panel_nodes = PANEL_NODES;
        let mut panel_ends = vec![0.0];
        let mut counts: Vec<usize> = Vec::new();
        for w in ends.windows(2) {
            let len = w[1] - w[0];
            let want = ((len / l * nodes as f64).round() as usize).max(MIN_SEGMENT_NODES);
            let panels = want.div_ceil(panel_nodes).max(1);
            let per = want.div_ceil(panels).max(MIN_SEGMENT_NODES);
            for k in 1..=panels {
                panel_ends.push(if k == panels {
                    w[1]
                } else {
                    w[0] + len * k as f64 / panels as f64
                });
                counts.push(per);
            }
        }
        let ends = panel_ends;
        let mut s = Vec::new();
        let mut segments = Vec::new();
        let mut weight = Vec::new();
        let mut weight_mass = Vec::new();
        for (j, &p) in counts.iter().enumerate() {
            let (a, b) = (ends[j], ends[j + 1]);
            let h = 0.5 * (b - a);
            let xi = lobatto(p);
            let mut integration = vec![0.0; p * p];
            for r in 0..p {
                let row = integral_row(&xi, xi[r]);
                for c in 0..p {
                    integration[r * p + c] = h * row[c];
                }
            }
            let mid = 0.5 * (a + b);
            let m = beam
                .elements
                .iter()
                .find(|e| mid >= e.x0 && mid <= e.x0 + e.length)
                .map_or(beam.elements[0].mass_per_length, |e| e.mass_per_length);
            let first = s.len();
            for r in 0..p {
                s.push(a + h * (xi[r] + 1.0));
                let wk = integration[(p - 1) * p + r];
                weight.push(wk);
                weight_mass.push(wk * m);
            }
            let stride = p.next_multiple_of(4);
            let mut columns = vec![0.0; p * stride];
            for r in 0..p {
                for c in 0..p {
                    columns[c * stride + r] = integration[r * p + c];
                }
            }
            segments.push(Segment {
                first,
                len: p,
                integration,
                columns,
                stride,
            });
        }
        Grid {
            s,
            segments,
            weight,
            weight_mass,
        }
    }
}

/// ∫₀ᴸ f over the whole grid for the nodal values f(j) (node j): the sum over the panels of
/// the last row of each integration matrix (the node weights) against the panel's values, the
/// value the cumulative integral takes at the last node.
pub(super) fn integral_to_end(segments: &[Segment], f: impl Fn(usize) -> f64) -> f64 {
    let mut base = 0.0;
    // a panel has at most PANEL_NODES nodes (Grid::new)
    let mut values = [0.0f64; PANEL_NODES];
    for sg in segments {
        let p = sg.len;
        let last = &sg.integration[(p - 1) * p..p * p];
        for (c, v) in values[..p].iter_mut().enumerate() {
            *v = f(sg.first + c);
        }
        base += dot(last, &values[..p]);
    }
    base
}

/// The row (one weight per node of `s`) that integrates nodal values from the clamp to the
/// station x (m): whole panels before it, the interpolant's integral on the panel holding it.
pub(super) fn station_row(segments: &[Segment], s: &[f64], x: f64, row: &mut [f64]) {
    for sg in segments {
        let p = sg.len;
        let (a, b) = (s[sg.first], s[sg.first + p - 1]);
        if x >= b {
            // the whole segment lies before the station
            for c in 0..p {
                row[sg.first + c] = sg.integration[(p - 1) * p + c];
            }
        } else if x > a {
            let xi = lobatto(p);
            let t = -1.0 + 2.0 * (x - a) / (b - a);
            let ir = integral_row(&xi, t);
            for c in 0..p {
                row[sg.first + c] = 0.5 * (b - a) * ir[c];
            }
            break;
        } else {
            break;
        }
    }
}
