//! The geometrically exact inextensible planar beam.
//!
//! # Model
//!
//! Arclength s ∈ [0, L] from the clamp; the rotation of the section is the Ritz variable
//!
//! ```text
//! θ(s, t) = Σ_i q_i(t) ψ_i(s),   ψ_i = φ′_i   (slopes of the linear modes)
//! r(s)    = ∫₀ˢ (cos θ, sin θ) ds′                 (inextensible: |r′| = 1)
//! a_i(s)  = ∂r/∂q_i = ∫₀ˢ ψ_i (−sin θ, cos θ) ds′
//! r̈       = Σ_j a_j q̈_j + c,   c(s) = −∫₀ˢ θ̇² (cos θ, sin θ) ds′
//! ```
//!
//! Lagrange's equations of T = ½ ∫ m |ṙ|² ds + ½ Σ_p M_p |ṙ(s_p)|² and of the bending energy
//! V = ½ ∫ EI (θ′ − θ₀′)² ds, which is exactly quadratic in q, give
//!
//! ```text
//! M(q) q̈ = −∫ m a_i·c ds − Σ_p M_p a_i·c(s_p) − K (q − q₀) − C q̇ + Q
//! M_ij(q) = ∫ m a_i·a_j ds + Σ_p M_p a_i·a_j(s_p)
//! ```
//!
//! with K = diag(ω_i² M_i) and C = diag(2ζω_i M_i) the linear modal stiffness and damping (the
//! modes are orthogonal in ∫EI φ″_i φ″_j), q₀ the stress-free shape θ₀ = Σ q₀_i ψ_i, and Q the
//! generalised external forces Q_i = ∫ f·a_i ds (+ point forces F·a_i(s_F)). At θ = 0,
//! a_i = (0, φ_i) and M = diag(M_i): the linearisation is exactly the linear modal model.
//!
//! # Quadrature
//!
//! The beam is cut into segments on which the mass per length is constant (their ends also at
//! point masses); each segment carries a Chebyshev–Lobatto grid and the
//! cumulative-integration matrix of the polynomial interpolant through it (spectral accuracy for
//! smooth integrands; the kinks of θ′ at property jumps fall on segment ends). To keep the
//! linear part exact whatever the grid, only the nonlinear remainders are integrated
//! numerically:
//!
//! ```text
//! a_i = (−∫ψ_i sin θ, φ_i + ∫ψ_i (cos θ − 1)),   r = (s + ∫(cos θ − 1), Σ q_i φ_i + ∫(sin θ − θ)),
//! M(q) = diag(M_i) + M_h(q) − M_h(0)
//! ```
//!
//! where M_h is the quadrature of ∫ m a_i·a_j: the constant shift M_h(0) − diag(M_i) changes
//! neither the Lagrangian structure (energy is conserved exactly by the semi-discrete equations)
//! nor the linearisation.
//!
//! References: the inextensible flag of Eloy, Kofman & Schouveiler, J. Fluid Mech. 691 (2012)
//! and Michelin & Doaré, J. Fluid Mech. 714 (2013); the elastica of Bisshopp & Drucker,
//! Q. Appl. Math. 3 (1945); spectral integration as in Trefethen, *Spectral Methods in MATLAB*
//! (2000), ch. 12.
//!
//! # Code layout
//!
//! This module states the equations above and evaluates the ones that are plain sums;
//! `quadrature` builds the grid (nodes, weights, integration matrices, station rows) and
//! `kernels` holds the flat buffers of one state ([`ExactWork`]) and the vector code of the
//! nodal sums, with its contract with this module written at its top.
#![allow(clippy::needless_range_loop)] // index loops mirror the equations' sums

mod kernels;
mod quadrature;

pub use kernels::ExactWork;
pub use quadrature::{MIN_SEGMENT_NODES, PANEL_NODES, StationRows, gauss_legendre};

use super::ModeSet;
use super::cross_section::CrossSection;
use crate::numeric::dot;
use quadrature::{Grid, Segment};

/// Geometrically exact beam: quadrature grid, mode slopes and shapes on it, and masses.
#[derive(Debug, Clone)]
pub struct ExactBeam {
    n: usize,
    /// Node positions s_k (segment ends repeated: each segment has its own nodes), m.
    s: Vec<f64>,
    segments: Vec<Segment>,
    /// Quadrature weight W_k (m) of each node.
    weight: Vec<f64>,
    /// W_k m_k, kg.
    weight_mass: Vec<f64>,
    /// ψ_i(s_k) = φ′_i(s_k), mode-major (i·N + k), 1/m.
    psi: Vec<f64>,
    /// φ_i(s_k), mode-major.
    phi: Vec<f64>,
    /// Point masses: (node index, kg).
    point_masses: Vec<(usize, f64)>,
    /// diag(M_i) − M_h(0), n × n.
    mass_shift: Vec<f64>,
    /// The shaker position as a station.
    shaker: Option<Box<StationRows>>,
    /// The vector instruction set the kernels are compiled for, detected once at construction.
    arch: pulp::Arch,
    /// A curved cross-section's bending law (none: flat section, bending energy ½∫EI κ²).
    cross_section: Option<CrossSection>,
}

/// Section drag parameters for [`ExactBeam::add_drag_forces`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DragParameters {
    /// ½ ρ C_d b, kg/m².
    pub factor: f64,
    /// Flow speed U, m/s.
    pub flow_speed: f64,
}

impl DragParameters {
    /// The section's normal force per length, −½ρC_d b |v_n| v_n (N/m), for the normal velocity
    /// v_n (m/s) of the section relative to the air.
    #[inline]
    pub fn force_per_length(&self, normal_velocity: f64) -> f64 {
        -self.factor * normal_velocity.abs() * normal_velocity
    }
}

/// Position, velocity and acceleration of one point of the beam.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PointKinematics {
    /// r = (x, y), m.
    pub position: [f64; 2],
    /// ṙ, m/s.
    pub velocity: [f64; 2],
    /// r̈, m/s² (zero unless q̈ was given).
    pub acceleration: [f64; 2],
    /// θ, rad.
    pub rotation: f64,
}

impl ExactBeam {
    /// Grid for the modes of `modes` with about `nodes` Chebyshev–Lobatto points in all, the
    /// shaker at `shaker_position` (m).
    pub fn new(modes: &ModeSet, nodes: usize, shaker_position: f64) -> Self {
        let beam = modes.beam();
        let l = modes.length();
        let n = modes.count();
        let Grid {
            s,
            segments,
            weight,
            weight_mass,
        } = Grid::new(beam, l, nodes);
        let total = s.len();
        let mut psi = vec![0.0; n * total];
        let mut phi = vec![0.0; n * total];
        for (k, &x) in s.iter().enumerate() {
            let v = modes.eval(x);
            for i in 0..n {
                psi[i * total + k] = v.slope[i];
                phi[i * total + k] = v.phi[i];
            }
        }
        let node_at = |x: f64| -> usize {
            // the last node at x (end of the segment ending there, or the tip)
            (0..total)
                .min_by(|&a, &b| (s[a] - x).abs().total_cmp(&(s[b] - x).abs()))
                .unwrap_or(0)
        };
        let point_masses: Vec<(usize, f64)> = beam
            .point_masses
            .iter()
            .map(|&(node, mass)| (node_at(beam.nodes[node]), mass))
            .collect();
        let mut beam_out = ExactBeam {
            n,
            s,
            segments,
            weight,
            weight_mass,
            psi,
            phi,
            point_masses,
            mass_shift: vec![0.0; n * n],
            shaker: None,
            arch: pulp::Arch::new(),
            cross_section: None,
        };
        beam_out.shaker = Some(Box::new(
            beam_out.stations(modes, &[shaker_position.clamp(0.0, l)]),
        ));
        // diag(M_i) − M_h(0), with a_i = (0, φ_i) at rest
        let mut m0 = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                let mut v = 0.0;
                for k in 0..total {
                    v += beam_out.weight_mass[k]
                        * beam_out.phi[i * total + k]
                        * beam_out.phi[j * total + k];
                }
                for &(node, mass) in &beam_out.point_masses {
                    v += mass * beam_out.phi[i * total + node] * beam_out.phi[j * total + node];
                }
                m0[i * n + j] = v;
            }
        }
        for i in 0..n {
            for j in 0..n {
                let d = if i == j {
                    modes.generalized_masses[i]
                } else {
                    0.0
                };
                beam_out.mass_shift[i * n + j] = d - m0[i * n + j];
            }
        }
        beam_out
    }

    /// The beam with a curved cross-section: its bending energy beyond ½∫EI κ² joins the
    /// internal forces ([`ExactBeam::subtract_section_forces`]).
    pub fn with_cross_section(mut self, section: CrossSection) -> Self {
        self.cross_section = Some(section);
        self
    }

    /// The curved cross-section, if any.
    pub fn cross_section(&self) -> Option<&CrossSection> {
        self.cross_section.as_ref()
    }

    /// Subtract the curved section's bending forces ∂ΔV/∂q at q from rhs (nothing for a flat
    /// section).
    pub fn subtract_section_forces(&self, q: &[f64], rhs: &mut [f64]) {
        if let Some(cs) = &self.cross_section {
            cs.subtract_forces(q, rhs);
        }
    }

    /// The curved section's bending energy beyond ½∫EI κ² at q, J (0 for a flat section).
    pub fn section_energy(&self, q: &[f64]) -> f64 {
        self.cross_section.as_ref().map_or(0.0, |cs| cs.energy(q))
    }

    /// Number of modes n.
    pub fn mode_count(&self) -> usize {
        self.n
    }

    /// Number of quadrature nodes N.
    pub fn node_count(&self) -> usize {
        self.s.len()
    }

    /// Node positions s_k, m.
    pub fn node_positions(&self) -> &[f64] {
        &self.s
    }

    /// Kinematics on the grid for modal state (q, q̇): θ, θ̇, a_i and c at every node.
    pub fn evaluate(&self, q: &[f64], qd: &[f64], w: &mut ExactWork) {
        let n = self.n;
        if w.state[..n] == q[..n] && w.state[n..] == qd[..n] {
            return;
        }
        w.state[..n].copy_from_slice(&q[..n]);
        w.state[n..].copy_from_slice(&qd[..n]);
        kernels::evaluate(self, q, qd, w);
    }

    /// The mass matrix M(q) (n × n, row-major) of the state last given to `evaluate`:
    /// M_ij = Σ_k μ_k a_i·a_j + Σ_p M_p a_i·a_j(s_p) + (diag(M_i) − M_h(0))_ij, μ_k = W_k m_k.
    pub fn mass_matrix(&self, w: &ExactWork, m: &mut [f64]) {
        kernels::mass(self, w, m);
    }

    /// Subtract the velocity-dependent inertial forces ∫ m a_i·c ds (+ point masses) from rhs.
    pub fn subtract_inertial_forces(&self, w: &mut ExactWork, rhs: &mut [f64]) {
        self.inertial_and_drag(&[], None, true, w, rhs);
    }

    /// The inertial forces of [`ExactBeam::subtract_inertial_forces`] and, for `Some(drag)`,
    /// the drag of [`ExactBeam::add_drag_forces`] in one pass: the two nodal force densities are
    /// summed before their one projection on the a_i. Returns the drag power Σ_k F_k n·ṙ (W),
    /// which equals Σ Q_i q̇_i of the drag's generalised forces since ṙ = Σ a_i q̇_i.
    pub fn add_inertial_and_drag_forces(
        &self,
        qd: &[f64],
        drag: Option<DragParameters>,
        w: &mut ExactWork,
        rhs: &mut [f64],
    ) -> f64 {
        self.inertial_and_drag(qd, drag, true, w, rhs)
    }

    /// The one kernel behind [`ExactBeam::subtract_inertial_forces`],
    /// [`ExactBeam::add_inertial_and_drag_forces`] and [`ExactBeam::add_drag_forces`].
    fn inertial_and_drag(
        &self,
        qd: &[f64],
        drag: Option<DragParameters>,
        inertia: bool,
        w: &mut ExactWork,
        rhs: &mut [f64],
    ) -> f64 {
        kernels::inertial_drag(self, qd, drag, inertia, w, rhs)
    }

    /// a_{i,y} at the shaker, φ_i(x_f) + ∫₀^{x_f} ψ_i (cos θ − 1): the generalised force of a
    /// unit vertical force there, for the state of the last `evaluate`.
    pub fn shaker_vector(&self, w: &mut ExactWork, out: &mut [f64]) {
        let Some(st) = self.shaker.as_deref() else {
            return;
        };
        let nn = self.s.len();
        let row = &st.rows[..nn];
        for i in 0..self.n {
            let psi = &self.psi[i * nn..(i + 1) * nn];
            for k in 0..nn {
                w.f[k] = psi[k] * (w.cos[k] - 1.0);
            }
            out[i] = st.phi[i] + dot(row, &w.f);
        }
    }

    /// Position, velocity (and acceleration for given q̈) of the tip s = L.
    pub fn tip(
        &self,
        q: &[f64],
        qd: &[f64],
        qdd: Option<&[f64]>,
        w: &ExactWork,
    ) -> PointKinematics {
        let nn = self.s.len();
        let k = nn - 1;
        let n = self.n;
        // r = (s + ∫(cos θ − 1), Σ q φ + ∫(sin θ − θ)) at the tip: the integrals over whole
        // panels, each the last row of its integration matrix (the node weights) against the
        // nodal values, as the cumulative integral's last node has them
        let ix = quadrature::integral_to_end(&self.segments, |j| w.cos[j] - 1.0);
        let iy = quadrature::integral_to_end(&self.segments, |j| w.sin[j] - w.theta[j]);
        let mut y = iy;
        let (mut vx, mut vy) = (0.0, 0.0);
        let [mut axx, mut ayy] = self.c(w, k);
        for i in 0..n {
            y += q[i] * self.phi[i * nn + k];
            vx += self.ax(w, k, i) * qd[i];
            vy += self.ay(w, k, i) * qd[i];
            if let Some(a) = qdd {
                axx += self.ax(w, k, i) * a[i];
                ayy += self.ay(w, k, i) * a[i];
            }
        }
        if qdd.is_none() {
            axx = 0.0;
            ayy = 0.0;
        }
        PointKinematics {
            position: [self.s[k] + ix, y],
            velocity: [vx, vy],
            acceleration: [axx, ayy],
            rotation: w.theta[k],
        }
    }

    /// Add the cross-flow drag's generalised forces to rhs and return their power Σ Q_i q̇_i (W):
    /// f = −½ρC_d b |v_n| v_n n on every section, v_n = (ṙ − U e_x)·n, n = (−sin θ, cos θ).
    pub fn add_drag_forces(
        &self,
        qd: &[f64],
        drag: DragParameters,
        w: &mut ExactWork,
        rhs: &mut [f64],
    ) -> f64 {
        self.inertial_and_drag(qd, Some(drag), false, w, rhs)
    }

    /// The cross-flow drag with small-slope kinematics (for the cubic beam): v_n = ẏ + U θ with
    /// y = Σ q_i φ_i, θ = Σ q_i φ′_i, force −½ρC_d b |v_n| v_n along e_y, Q_i = ∫ f φ_i ds on this
    /// grid. Adds Q to rhs and returns the power Σ Q_i q̇_i (W). Needs no `evaluate`.
    pub fn add_linear_drag_forces(
        &self,
        q: &[f64],
        qd: &[f64],
        drag: DragParameters,
        w: &mut ExactWork,
        rhs: &mut [f64],
    ) -> f64 {
        let nn = self.s.len();
        let n = self.n;
        for k in 0..nn {
            let (mut vy, mut th) = (0.0, 0.0);
            for i in 0..n {
                vy += self.phi[i * nn + k] * qd[i];
                th += self.psi[i * nn + k] * q[i];
            }
            let vn = vy + drag.flow_speed * th;
            w.f[k] = drag.force_per_length(vn) * self.weight[k];
        }
        let mut power = 0.0;
        for i in 0..n {
            let s = dot(&w.f, &self.phi[i * nn..(i + 1) * nn]);
            rhs[i] += s;
            power += s * qd[i];
        }
        power
    }

    /// Stations s* (m, in [0, L]) for [`ExactBeam::station_velocities`] and
    /// [`ExactBeam::project_station_forces`].
    pub fn stations(&self, modes: &ModeSet, positions: &[f64]) -> StationRows {
        let nn = self.s.len();
        let n = self.n;
        let count = positions.len();
        let mut rows = vec![0.0; count * nn];
        let mut psi = vec![0.0; count * n];
        let mut phi = vec![0.0; count * n];
        for (r, &x) in positions.iter().enumerate() {
            quadrature::station_row(&self.segments, &self.s, x, &mut rows[r * nn..(r + 1) * nn]);
            let v = modes.eval(x);
            for i in 0..n {
                psi[i * count + r] = v.slope[i];
                phi[i * count + r] = v.phi[i];
            }
        }
        StationRows {
            count,
            nodes: nn,
            rows,
            psi,
            phi,
            s: positions.to_vec(),
        }
    }

    /// θ and ṙ = (ẋ, ẏ) at the stations for (q, q̇), using the nodal θ of the last `evaluate`:
    /// ṙ(s*) = (−∫₀^{s*} θ̇ sin θ, Σ q̇_i φ_i(s*) + ∫₀^{s*} θ̇ (cos θ − 1)).
    pub fn station_velocities(
        &self,
        st: &StationRows,
        q: &[f64],
        qd: &[f64],
        w: &mut ExactWork,
        theta: &mut [f64],
        velocity: &mut [[f64; 2]],
    ) {
        kernels::station_velocities(self, st, q, qd, w, theta, velocity)
    }

    /// Positions r(s*) = (s* + ∫₀^{s*} (cos θ − 1), Σ q_i φ_i(s*) + ∫₀^{s*} (sin θ − θ)) (m) at the
    /// stations, into `position`, for the nodal θ of the last `evaluate` at these q.
    pub fn station_positions(
        &self,
        st: &StationRows,
        q: &[f64],
        w: &mut ExactWork,
        position: &mut [[f64; 2]],
    ) {
        let nn = st.nodes;
        for k in 0..nn {
            w.f[k] = w.cos[k] - 1.0;
            w.f2[k] = w.sin[k] - w.theta[k];
        }
        let count = st.count;
        for (r, p) in position[..count].iter_mut().enumerate() {
            let row = &st.rows[r * nn..(r + 1) * nn];
            let mut y = dot(row, &w.f2[..nn]);
            for (i, &a) in q.iter().enumerate().take(self.n) {
                y += a * st.phi[i * count + r];
            }
            *p = [st.s[r] + dot(row, &w.f[..nn]), y];
        }
    }

    /// Generalised forces Q_i = Σ_r F_r n(s_r)·a_i(s_r) of forces F_r (N) acting along the
    /// deformed normal n = (−sin θ, cos θ) at the stations, into out (n), for the stations'
    /// sin θ* and cos θ* (θ* from [`StationRows::rotations`] at the state of the last
    /// `evaluate`; the caller computes their sine and cosine, with those of other stations).
    pub fn project_station_forces(
        &self,
        st: &StationRows,
        sin: &[f64],
        cos: &[f64],
        forces: &[f64],
        w: &mut ExactWork,
        out: &mut [f64],
    ) {
        kernels::project_station_forces(self, st, sin, cos, forces, w, out)
    }
}
