//! The deforming vortex lattice: the nonlinear unsteady vortex-lattice method (Katz & Plotkin,
//! *Low-Speed Aerodynamics*, 2nd ed., ch. 13; Murua, Palacios & Graham, Prog. Aerosp. Sci. 55,
//! 2012) on the plate as it is, with a wake shed from where the trailing edge is.
//!
//! # Geometry
//!
//! The rings are those of the flat lattice ([`super::lattice::Lattice`]) laid on the deformed
//! plate: with arclength s along the beam and Δs = L/N_x, ring i (0 ≤ i < N_x) spans
//! s = (i + ¼)Δs … (i + 1 + ¼)Δs and its collocation point sits at s_c = (i + ¾)Δs. The beam is
//! uniform across the span, so the ring vertices of chordwise line i are
//!
//! ```text
//! P_ij = (x(s_i), y_j, z(s_i)),   s_i = (i + ¼)Δs,  i < N_x;   j = 0 … N_y (the strip edges)
//! P_{N_x, j} = r(L) + ¼Δs (cos θ_L, sin θ_L)      (the last ring's trailing line, ¼Δs beyond
//!                                                   the trailing edge along its tangent)
//! ```
//!
//! with (x, z) = r(s) the deformed beam and the spanwise coordinate unchanged. The collocation
//! points are c_ij = (x(s_c), y_c,j, z(s_c)), with the beam's normal n = (−sin θ, 0, cos θ), its
//! tangent τ = (cos θ, 0, sin θ) and its velocity v_s = (ẋ, 0, ż) at s_c.
//!
//! # Wake
//!
//! N_w + 1 spanwise wake lines W_0 … W_{N_w} (N_y + 1 vertices each) bound the N_w wake rows;
//! row r lies between W_r and W_{r+1}, the last row is the far-wake accumulator. At every
//! lattice update (Δt = Δs/U):
//!
//! ```text
//! W_r^{k+1} = W_{r−1}^k + (U x̂ + v_ind(W_{r−1}^k)) Δt,   r = 1 … N_w
//! W_0^{k+1} = P_{N_x}^{k+1}                               (shed from where the trailing edge is)
//! Γw_0^{k+1} = Γ_TE^k,   Γw_r^{k+1} = Γw_{r−1}^k,   Γw_{N_w−1}^{k+1} = Γw_{N_w−2}^k + α Γw_{N_w−1}^k
//! ```
//!
//! with v_ind = 0 for the prescribed wake (`aero.wake = "prescribed"`: every row moves by Δs
//! along x per step, as in the flat lattice) and, for the free wake, the Biot–Savart velocity of
//! every plate and wake ring at the geometry and circulations of step k (explicit Euler), with
//! the Vatistas n = 2 core v_θ = Γ/(2π) · h/√(r_c⁴ + h⁴) at distance h from a segment (Vatistas,
//! Kozel & Mih, Exp. Fluids 11, 1991). The circulation recursion is the flat lattice's.
//!
//! # Circulation
//!
//! No flow through the collocation points in the frame of the moving plate:
//!
//! ```text
//! Σ_rings A_c,ring Γ_ring = −(U x̂ + v_wake(c) − v_s(c))·n_c = (U − ẋ) sin θ + ż cos θ − v_wake·n
//! ```
//!
//! A (the normal velocity at c of a unit ring) is re-assembled from the current geometry and
//! LU-factorised at every update. The flow is symmetric about mid-span: the unknowns are the
//! N_s = ⌈N_y/2⌉ strips of one half (each the ring and its mirror), the collocation points those
//! of that half.
//!
//! # Loads
//!
//! The unsteady Bernoulli equation per panel (Katz & Plotkin §13.12, eq. 13.162), with the
//! velocity V = U x̂ + v_wake − v_s at the collocation point:
//!
//! ```text
//! F_ij = ρ ΔA_ij [ V·τ (Γ_ij − Γ_{i−1,j})/Δc_i + V·ŷ (Γ_{i,j+1} − Γ_{i,j−1})/(2Δy_j) + ∂Γ_ij/∂t ]
//! ΔA_ij = Δc_i Δy_j,   Δc_i = |P_{i+1} − P_i|,   ∂Γ_ij/∂t = (Γ_ij^{k+1} − Γ_ij^k)/Δt
//! ```
//!
//! along n (the spanwise derivative centred, Γ = 0 beyond the side edges, so that the mirror
//! strips carry equal loads). The row forces f_i = Σ_j F_ij act at the load stations (the
//! bound segments, s_i) along the deformed normal there, as the flat lattice's do. At small
//! amplitude every term reduces to the flat lattice's (V·τ → U, V·ŷ Γ → 0, Δc → Δs): the
//! difference of the two lattices is of second order in the amplitude, and the linearisation
//! (flutter) is the flat lattice's.
//!
//! Cost per update: the influence matrix (N_x N_s collocation points × the (N_x + 1)(N_y + 1)
//! vertices and 2N_xN_y + N_x + N_y segments of the plate), its LU factorisation, and the wake's
//! velocity at the collocation points; the free wake adds the velocity of every plate and wake
//! segment at the N_w (⌊N_y/2⌋ + 1) wake vertices of one half.

use super::AeroError;
use super::lattice::Lattice;
use crate::spec::{AeroOptions, WakeModel};
use faer::Mat;
use faer::linalg::solvers::Solve;
use nalgebra::Vector3;
use std::f64::consts::PI;
use std::sync::Arc;

/// Below this |r₁ × r₂|² (relative to |r₀|² (|r₁|² + |r₂|²)) a point lies on the segment's line:
/// no induced velocity (the flat lattice's rule).
const ON_LINE: f64 = 1e-20;

/// The deformed plate at one instant, from the structure: positions (x, z) in m, rotations θ in
/// rad and velocities (ẋ, ż) in m/s.
#[derive(Debug, Clone, Copy)]
pub struct PlateKinematics<'a> {
    /// r(s) at the N_x load stations s_i = (i + ¼)Δs, then at the trailing edge s = L
    /// (N_x + 1 entries).
    pub vertex_positions: &'a [[f64; 2]],
    /// θ at the trailing edge, rad.
    pub trailing_edge_rotation: f64,
    /// r(s) at the N_x collocation stations (i + ¾)Δs.
    pub collocation_positions: &'a [[f64; 2]],
    /// sin θ and cos θ at the collocation stations (N_x each).
    pub collocation_sin: &'a [f64],
    /// See `collocation_sin`.
    pub collocation_cos: &'a [f64],
    /// ṙ at the collocation stations.
    pub collocation_velocities: &'a [[f64; 2]],
}

/// The speed-independent data of one lattice (shared between clones).
#[derive(Debug)]
struct Layout {
    lat: Lattice,
    relaxation: f64,
    wake: WakeModel,
    /// Core radius r_c, m.
    core: f64,
}

/// The deforming (nonlinear) vortex lattice; see the module docs. `Clone + Send`; no global
/// state.
#[derive(Debug)]
pub struct DeformingLattice {
    layout: Arc<Layout>,
    density: f64,
    speed: f64,
    /// Wake lines W_0 … W_{N_w}, (N_w + 1) × (N_y + 1) vertices (line-major), m.
    wake_lines: Vec<Vector3<f64>>,
    /// Induced velocity at the wake vertices of lines 0 … N_w − 1 at the last update (free wake;
    /// zero for the prescribed wake), m/s.
    wake_velocity: Vec<Vector3<f64>>,
    /// Wake ring circulations, N_w × N_s (row-major; the last row is the accumulator), m²/s.
    wake_gamma: Vec<f64>,
    /// Plate ring circulations Γ^k, N_x × N_s (index i·N_s + s), m²/s.
    gamma: Vec<f64>,
    /// Row forces f_i of the last update (N_x, N), then the lift (N).
    forces: Vec<f64>,
    /// The plate's vertex lines (N_x + 1) × (N_y + 1) of the last update, m.
    plate_lines: Vec<Vector3<f64>>,
    /// Scratch: the wake's velocity at the N_x N_s collocation points, m/s.
    wake_at_collocation: Vec<Vector3<f64>>,
}

clone_fieldwise!(DeformingLattice {
    layout,
    density,
    speed,
    wake_lines,
    wake_velocity,
    wake_gamma,
    gamma,
    forces,
    plate_lines,
    wake_at_collocation,
});

impl DeformingLattice {
    /// The lattice for a plate of `length` L (m) and `span` b (m) with the ring layout of `opts`
    /// (`aero.chordwise`, `spanwise`, `wake_rows`, `relaxation`, `spanwise_spacing`, `tip_inset`,
    /// `wake`, `core_radius`), air `density` ρ (kg/m³) and flow `speed` U (m/s).
    pub fn new(
        length: f64,
        span: f64,
        opts: &AeroOptions,
        density: f64,
        speed: f64,
    ) -> Result<Self, AeroError> {
        super::check_speed(speed)?;
        if !(density.is_finite() && density > 0.0) {
            return Err(AeroError::InvalidDensity { density });
        }
        if opts.two_dimensional {
            return Err(AeroError::InvalidOption {
                name: "aero.two_dimensional",
                value: 1.0,
                expected: "false with aero.lattice = \"deforming\" (a 3-D lattice)".into(),
            });
        }
        if !(opts.core_radius.is_finite() && opts.core_radius > 0.0 && opts.core_radius <= 10.0) {
            return Err(AeroError::InvalidOption {
                name: "aero.core_radius",
                value: opts.core_radius,
                expected: "a multiple of the ring length in (0, 10]".into(),
            });
        }
        let lat = Lattice::new(length, span, opts)?;
        super::check_size(&lat)?;
        let (nx, ny, ns, nw) = (lat.nx, lat.ny, lat.ns, lat.nw);
        let core = opts.core_radius * lat.dx;
        let layout = Layout {
            lat,
            relaxation: opts.relaxation,
            wake: opts.wake,
            core,
        };
        let mut model = DeformingLattice {
            layout: Arc::new(layout),
            density,
            speed,
            wake_lines: vec![Vector3::zeros(); (nw + 1) * (ny + 1)],
            wake_velocity: vec![Vector3::zeros(); nw * (ny + 1)],
            wake_gamma: vec![0.0; nw * ns],
            gamma: vec![0.0; nx * ns],
            forces: vec![0.0; nx + 1],
            plate_lines: vec![Vector3::zeros(); (nx + 1) * (ny + 1)],
            wake_at_collocation: vec![Vector3::zeros(); nx * ns],
        };
        model.flat_plate_lines();
        model.flat_wake_lines();
        Ok(model)
    }

    /// The ring layout.
    pub fn lattice(&self) -> &Lattice {
        &self.layout.lat
    }

    /// The wake's convection model.
    pub fn wake_model(&self) -> WakeModel {
        self.layout.wake
    }

    /// Flow speed U, m/s.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// The lattice step Δt = Δs/U, s.
    pub fn time_step(&self) -> f64 {
        self.layout.lat.dx / self.speed
    }

    /// Arclength of the N_x load stations (the bound segments, (i + ¼)Δs), m.
    pub fn load_stations(&self) -> Vec<f64> {
        (0..self.layout.lat.nx)
            .map(|i| self.layout.lat.x_vortex(i))
            .collect()
    }

    /// Arclength of the N_x collocation stations ((i + ¾)Δs), m.
    pub fn collocation_stations(&self) -> Vec<f64> {
        (0..self.layout.lat.nx)
            .map(|i| self.layout.lat.x_colloc(i))
            .collect()
    }

    /// Change U (finite, > 0): Δt = Δs/U. The wake keeps its vertices and circulations (the
    /// shed sheet stays where it is in space); the next convection uses the new U.
    pub fn set_speed(&mut self, speed: f64) -> Result<(), AeroError> {
        super::check_speed(speed)?;
        self.speed = speed;
        Ok(())
    }

    /// Row forces f_i of the last update (N_x entries, N, along the deformed normal at the load
    /// stations).
    pub fn row_forces(&self) -> &[f64] {
        &self.forces[..self.layout.lat.nx]
    }

    /// Vertical (z) resultant of the last update's row forces, Σ_i f_i cos θ_c,i, N.
    pub fn lift(&self) -> f64 {
        self.forces[self.layout.lat.nx]
    }

    /// Plate ring circulations of the last update, N_x × N_s (index i·N_s + s), m²/s.
    pub fn circulation(&self) -> &[f64] {
        &self.gamma
    }

    /// Wake lines W_0 … W_{N_w} ((N_w + 1) × (N_y + 1) vertices, line-major), m.
    pub fn wake_lines(&self) -> &[Vector3<f64>] {
        &self.wake_lines
    }

    /// Wake ring circulations, N_w × N_s (the last row is the accumulator), m²/s.
    pub fn wake_circulation(&self) -> &[f64] {
        &self.wake_gamma
    }

    /// Empty the wake, solve the plate for its motion and return the row forces (N_x, N;
    /// impulsive start: no ∂Γ/∂t term, as the flat lattice's start).
    pub fn start(&mut self, k: &PlateKinematics) -> Result<&[f64], AeroError> {
        self.check(k)?;
        self.wake_gamma.fill(0.0);
        self.wake_velocity.fill(Vector3::zeros());
        self.set_plate_lines(k);
        self.flat_wake_lines();
        self.solve(k)?;
        let previous = self.gamma.clone();
        self.loads(k, &previous);
        self.free_wake_velocities();
        Ok(self.row_forces())
    }

    /// Advance one Δt with the plate's motion at the new time: convect and shed the wake, solve
    /// the plate, and return the row forces (N_x, N). Errors leave the model untouched.
    pub fn advance(&mut self, k: &PlateKinematics) -> Result<&[f64], AeroError> {
        self.check(k)?;
        let saved = (self.wake_lines.clone(), self.wake_gamma.clone());
        self.set_plate_lines(k);
        self.convect_and_shed();
        let previous = self.gamma.clone();
        if let Err(e) = self.solve(k) {
            (self.wake_lines, self.wake_gamma) = saved;
            self.gamma = previous;
            return Err(e);
        }
        self.loads(k, &previous);
        self.free_wake_velocities();
        Ok(self.row_forces())
    }

    fn check(&self, k: &PlateKinematics) -> Result<(), AeroError> {
        let nx = self.layout.lat.nx;
        let lens = [
            ("vertex positions", k.vertex_positions.len(), nx + 1),
            ("collocation positions", k.collocation_positions.len(), nx),
            ("collocation sin θ", k.collocation_sin.len(), nx),
            ("collocation cos θ", k.collocation_cos.len(), nx),
            ("collocation velocities", k.collocation_velocities.len(), nx),
        ];
        for (name, got, expected) in lens {
            if got != expected {
                return Err(AeroError::KinematicsLength {
                    name,
                    expected,
                    got,
                });
            }
        }
        let values = k
            .vertex_positions
            .iter()
            .chain(k.collocation_positions)
            .chain(k.collocation_velocities)
            .flatten()
            .chain(k.collocation_sin)
            .chain(k.collocation_cos)
            .chain(std::iter::once(&k.trailing_edge_rotation));
        if let Some((index, &value)) = values.enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(AeroError::NonFiniteKinematics { index, value });
        }
        Ok(())
    }

    /// The undeformed plate's vertex lines.
    fn flat_plate_lines(&mut self) {
        let lat = &self.layout.lat;
        let ny1 = lat.ny + 1;
        for i in 0..=lat.nx {
            for j in 0..ny1 {
                self.plate_lines[i * ny1 + j] = Vector3::new(lat.x_vortex(i), lat.y_edges[j], 0.0);
            }
        }
    }

    /// Ghost wake lines (zero circulation) straight behind the plate's trailing line.
    fn flat_wake_lines(&mut self) {
        let lat = &self.layout.lat;
        let (nx, ny1) = (lat.nx, lat.ny + 1);
        for r in 0..=lat.nw {
            for j in 0..ny1 {
                self.wake_lines[r * ny1 + j] =
                    self.plate_lines[nx * ny1 + j] + Vector3::new(r as f64 * lat.dx, 0.0, 0.0);
            }
        }
    }

    fn set_plate_lines(&mut self, k: &PlateKinematics) {
        let lat = &self.layout.lat;
        let (nx, ny1) = (lat.nx, lat.ny + 1);
        for i in 0..=nx {
            let [x, z] = if i < nx {
                k.vertex_positions[i]
            } else {
                let [x, z] = k.vertex_positions[nx];
                let (s, c) = k.trailing_edge_rotation.sin_cos();
                [x + 0.25 * lat.dx * c, z + 0.25 * lat.dx * s]
            };
            for j in 0..ny1 {
                self.plate_lines[i * ny1 + j] = Vector3::new(x, lat.y_edges[j], z);
            }
        }
    }

    /// Convect the wake lines one step, attach W_0 to the trailing line, shift the circulations
    /// and shed Γ_TE^k.
    fn convect_and_shed(&mut self) {
        let lay = &*self.layout;
        let lat = &lay.lat;
        let (nx, ny1, ns, nw) = (lat.nx, lat.ny + 1, lat.ns, lat.nw);
        let dt = self.time_step();
        let free = lay.wake == WakeModel::Free;
        for r in (1..=nw).rev() {
            for j in 0..ny1 {
                let from = self.wake_lines[(r - 1) * ny1 + j];
                let mut to = from + Vector3::new(lat.dx, 0.0, 0.0);
                if free {
                    to += self.wake_velocity[(r - 1) * ny1 + j] * dt;
                }
                self.wake_lines[r * ny1 + j] = to;
            }
        }
        self.wake_lines[..ny1].copy_from_slice(&self.plate_lines[nx * ny1..]);
        let alpha = lay.relaxation;
        let te = &self.gamma[(nx - 1) * ns..];
        if nw >= 2 {
            for s in 0..ns {
                let leaving = self.wake_gamma[(nw - 2) * ns + s];
                self.wake_gamma[(nw - 1) * ns + s] =
                    leaving + alpha * self.wake_gamma[(nw - 1) * ns + s];
            }
            self.wake_gamma.copy_within(0..(nw - 2) * ns, ns);
            self.wake_gamma[..ns].copy_from_slice(te);
        } else {
            for (w, &t) in self.wake_gamma[..ns].iter_mut().zip(te) {
                *w = t + alpha * *w;
            }
        }
    }

    /// The collocation point of symmetric unknown (i, s) and its normal.
    fn collocation(&self, k: &PlateKinematics, i: usize, s: usize) -> (Vector3<f64>, Vector3<f64>) {
        let lat = &self.layout.lat;
        let [x, z] = k.collocation_positions[i];
        let p = Vector3::new(x, lat.y_colloc(s), z);
        let n = Vector3::new(-k.collocation_sin[i], 0.0, k.collocation_cos[i]);
        (p, n)
    }

    /// Assemble and solve the plate's circulation for the current geometry and wake into
    /// `gamma` (left as it was on an error), keeping the wake's velocity at the collocation
    /// points for the loads.
    fn solve(&mut self, k: &PlateKinematics) -> Result<(), AeroError> {
        let lat = &self.layout.lat;
        let (nx, ny, ns) = (lat.nx, lat.ny, lat.ns);
        let nc = nx * ns;
        let mut a = Mat::<f64>::zeros(nc, nc);
        let mut rhs = Mat::<f64>::zeros(nc, 1);
        let mut corners = vec![Corner::default(); self.plate_lines.len()];
        let mut span = vec![0.0; (nx + 1) * ny];
        let mut chord = vec![0.0; nx * (ny + 1)];
        let wake = Rings {
            lines: &self.wake_lines,
            gamma: &self.wake_gamma,
            rows: lat.nw,
            ny,
            ns,
            straight: self.layout.wake == WakeModel::Prescribed,
        };
        let u = Vector3::new(self.speed, 0.0, 0.0);
        // the free wake's vertices can pass close to the plate: its segments carry the core
        // there too; the prescribed wake stays a plane sheet behind the trailing edge, as the
        // flat lattice's (no core)
        let wake_core = match self.layout.wake {
            WakeModel::Free => self.layout.core,
            WakeModel::Prescribed => 0.0,
        };
        for i in 0..nx {
            for s in 0..ns {
                let c = i * ns + s;
                let (p, n) = self.collocation(k, i, s);
                unit_ring_normals(
                    &self.plate_lines,
                    nx,
                    ny,
                    p,
                    n,
                    &mut corners,
                    &mut span,
                    &mut chord,
                );
                for ii in 0..nx {
                    for j in 0..ny {
                        let w = span[ii * ny + j] - span[(ii + 1) * ny + j]
                            + chord[ii * (ny + 1) + j + 1]
                            - chord[ii * (ny + 1) + j];
                        a[(c, ii * ns + lat.sym(j))] += w;
                    }
                }
                let [vx, vz] = k.collocation_velocities[i];
                let vs = Vector3::new(vx, 0.0, vz);
                let vw = wake.velocity(p, wake_core);
                self.wake_at_collocation[c] = vw;
                rhs[(c, 0)] = -(u + vw - vs).dot(&n);
            }
        }
        let lu = a.partial_piv_lu();
        let g = lu.solve(&rhs);
        let solved: Vec<f64> = (0..nc).map(|r| g[(r, 0)]).collect();
        if let Some(r) = solved.iter().position(|v| !v.is_finite()) {
            return Err(AeroError::Singular {
                reason: format!("deforming lattice: circulation {r} of {nc} not finite"),
            });
        }
        // residual check: the deformed geometry can make A ill-conditioned (a plate folded
        // onto itself)
        let res = &a * &g - &rhs;
        let scale = rhs.norm_max() + a.norm_max() * g.norm_max();
        let residual = res.norm_max();
        if residual.is_nan() || residual > 1e-8 * scale.max(f64::MIN_POSITIVE) {
            return Err(AeroError::Singular {
                reason: format!("deforming lattice: residual {residual:e}"),
            });
        }
        self.gamma.copy_from_slice(&solved);
        Ok(())
    }

    /// Row forces and lift from Γ^{k+1} (`gamma`) and Γ^k (`previous`).
    fn loads(&mut self, k: &PlateKinematics, previous: &[f64]) {
        let lat = &self.layout.lat;
        let (nx, ny, ns) = (lat.nx, lat.ny, lat.ns);
        let dt = self.time_step();
        let rho = self.density;
        let u = Vector3::new(self.speed, 0.0, 0.0);
        let ny1 = ny + 1;
        let g = |i: usize, j: isize| -> f64 {
            if j < 0 || j as usize >= ny {
                0.0
            } else {
                self.gamma[i * ns + lat.sym(j as usize)]
            }
        };
        let mut lift = 0.0;
        let mut forces = vec![0.0; nx];
        for i in 0..nx {
            let dc = (self.plate_lines[(i + 1) * ny1] - self.plate_lines[i * ny1]).norm();
            let tau = Vector3::new(k.collocation_cos[i], 0.0, k.collocation_sin[i]);
            let [vx, vz] = k.collocation_velocities[i];
            let vs = Vector3::new(vx, 0.0, vz);
            let mut f = 0.0;
            for j in 0..ny {
                let s = lat.sym(j);
                // the mirror strip's point: its velocity is the mirror image
                let mut vw = self.wake_at_collocation[i * ns + s];
                if j != s {
                    vw.y = -vw.y;
                }
                let v = u + vw - vs;
                let dy = lat.strip_width(j);
                let gij = g(i, j as isize);
                let up = if i > 0 { g(i - 1, j as isize) } else { 0.0 };
                let chordwise = v.dot(&tau) * (gij - up) * dy;
                let spanwise = v.y * (g(i, j as isize + 1) - g(i, j as isize - 1)) * 0.5 * dc;
                let unsteady = (gij - previous[i * ns + s]) / dt * dc * dy;
                f += rho * (chordwise + spanwise + unsteady);
            }
            forces[i] = f;
            lift += f * k.collocation_cos[i];
        }
        self.forces[..nx].copy_from_slice(&forces);
        self.forces[nx] = lift;
    }

    /// Free wake: the induced velocity at the wake lines 0 … N_w − 1 (one half of each line,
    /// mirrored) from every plate and wake ring, with the Vatistas core.
    fn free_wake_velocities(&mut self) {
        let lay = &*self.layout;
        if lay.wake != WakeModel::Free {
            return;
        }
        let lat = &lay.lat;
        let (nx, ny, ns, nw) = (lat.nx, lat.ny, lat.ns, lat.nw);
        let ny1 = ny + 1;
        let plate = Rings {
            lines: &self.plate_lines,
            gamma: &self.gamma,
            rows: nx,
            ny,
            ns,
            straight: true,
        };
        let wake = Rings {
            lines: &self.wake_lines,
            gamma: &self.wake_gamma,
            rows: nw,
            ny,
            ns,
            straight: false,
        };
        for r in 0..nw {
            for j in 0..=ny / 2 {
                let p = self.wake_lines[r * ny1 + j];
                let mut v = plate.velocity(p, lay.core) + wake.velocity(p, lay.core);
                let mirror = ny - j;
                if mirror == j {
                    v.y = 0.0;
                }
                self.wake_velocity[r * ny1 + j] = v;
                self.wake_velocity[r * ny1 + mirror] = Vector3::new(v.x, -v.y, v.z);
            }
        }
    }

    /// Length of [`DeformingLattice::state`]: N_w N_s + 6 (N_w + 1)(N_y + 1) − 3 (N_y + 1)
    /// + N_x N_s + N_x + 1.
    pub fn state_len(&self) -> usize {
        let lat = &self.layout.lat;
        let (nx, ny1, ns, nw) = (lat.nx, lat.ny + 1, lat.ns, lat.nw);
        nw * ns + 3 * (nw + 1) * ny1 + 3 * nw * ny1 + nx * ns + nx + 1
    }

    /// The aerodynamic memory (U is not part of it): [wake circulations (N_w N_s); wake vertices
    /// ((N_w + 1)(N_y + 1) × (x, y, z), m); their induced velocities (N_w (N_y + 1) × 3, m/s);
    /// plate circulations Γ^k (N_x N_s); row forces (N_x); lift].
    pub fn state(&self) -> Vec<f64> {
        let mut s = Vec::with_capacity(self.state_len());
        s.extend_from_slice(&self.wake_gamma);
        for v in self.wake_lines.iter().chain(&self.wake_velocity) {
            s.extend_from_slice(v.as_slice());
        }
        s.extend_from_slice(&self.gamma);
        s.extend_from_slice(&self.forces);
        s
    }

    /// Restore a state of [`DeformingLattice::state`] (same lattice).
    pub fn set_state(&mut self, s: &[f64]) -> Result<(), AeroError> {
        super::check_state(s, self.state_len())?;
        let mut o = 0;
        let mut take = |len: usize| {
            let part = &s[o..o + len];
            o += len;
            part
        };
        let n = self.wake_gamma.len();
        self.wake_gamma.copy_from_slice(take(n));
        for v in self.wake_lines.iter_mut() {
            *v = Vector3::from_column_slice(take(3));
        }
        for v in self.wake_velocity.iter_mut() {
            *v = Vector3::from_column_slice(take(3));
        }
        let n = self.gamma.len();
        self.gamma.copy_from_slice(take(n));
        let n = self.forces.len();
        self.forces.copy_from_slice(take(n));
        Ok(())
    }
}

/// A lattice of rings between spanwise lines 0 … rows (each N_y + 1 vertices) with the
/// mirror-symmetric circulations `gamma` (rows × N_s).
struct Rings<'a> {
    lines: &'a [Vector3<f64>],
    gamma: &'a [f64],
    rows: usize,
    ny: usize,
    ns: usize,
    /// Every line is straight along y (all its vertices share x and z: the plate, and the
    /// prescribed wake): its spanwise segments take the closed form of [`spanwise_segment`].
    straight: bool,
}

impl Rings<'_> {
    /// Ring circulation of row r, full strip j (0 outside the lattice).
    #[inline]
    fn ring(&self, r: isize, j: isize) -> f64 {
        if r < 0 || r as usize >= self.rows || j < 0 || j as usize >= self.ny {
            0.0
        } else {
            let j = j as usize;
            self.gamma[r as usize * self.ns + j.min(self.ny - 1 - j)]
        }
    }

    /// Velocity induced at p, m/s, segment by segment: a spanwise segment of line l, strip j
    /// carries Γ_{l,j} − Γ_{l−1,j} (along +y), a chordwise segment of edge j from line l to
    /// l + 1 carries Γ_{l,j−1} − Γ_{l,j}. `core` > 0: the Vatistas n = 2 core radius, m.
    fn velocity(&self, p: Vector3<f64>, core: f64) -> Vector3<f64> {
        let ny1 = self.ny + 1;
        let mut corners = Vec::with_capacity(ny1 * 2);
        let mut v = Vector3::zeros();
        let corner_row = |l: usize, out: &mut Vec<Corner>| {
            out.clear();
            out.extend(
                self.lines[l * ny1..(l + 1) * ny1]
                    .iter()
                    .map(|a| Corner::new(p - a)),
            );
        };
        let mut next = Vec::with_capacity(ny1);
        corner_row(0, &mut corners);
        for l in 0..=self.rows {
            if l < self.rows {
                corner_row(l + 1, &mut next);
            }
            let line = self
                .straight
                .then(|| StraightLine::new(p, self.lines[l * ny1]));
            for j in 0..self.ny {
                let g = self.ring(l as isize, j as isize) - self.ring(l as isize - 1, j as isize);
                if g != 0.0 {
                    v += match &line {
                        Some(line) => line.segment(&corners[j], &corners[j + 1], core),
                        None => segment(&corners[j], &corners[j + 1], core),
                    } * g;
                }
            }
            if l < self.rows {
                for j in 0..ny1 {
                    let (l, ji) = (l as isize, j as isize);
                    let g = self.ring(l, ji - 1) - self.ring(l, ji);
                    if g != 0.0 {
                        v += segment(&corners[j], &next[j], core) * g;
                    }
                }
                std::mem::swap(&mut corners, &mut next);
            }
        }
        v
    }
}

/// The normal velocity at p (along n) of a unit circulation on every segment of a plate
/// lattice of `nx` rows: spanwise segments `span[l·N_y + j]` (line l, strip j, along +y) and
/// chordwise segments `chord[l·(N_y + 1) + j]` (edge j, line l to l + 1). The corners of every
/// vertex are computed once into `corners`.
#[allow(clippy::too_many_arguments)]
fn unit_ring_normals(
    lines: &[Vector3<f64>],
    nx: usize,
    ny: usize,
    p: Vector3<f64>,
    n: Vector3<f64>,
    corners: &mut [Corner],
    span: &mut [f64],
    chord: &mut [f64],
) {
    let ny1 = ny + 1;
    for (c, a) in corners.iter_mut().zip(lines) {
        *c = Corner::new(p - a);
    }
    for l in 0..=nx {
        let line = StraightLine::new(p, lines[l * ny1]);
        let along = line.direction.dot(&n);
        for j in 0..ny {
            span[l * ny + j] =
                along * line.factor(&corners[l * ny1 + j], &corners[l * ny1 + j + 1]);
        }
    }
    for l in 0..nx {
        for j in 0..ny1 {
            chord[l * ny1 + j] =
                segment(&corners[l * ny1 + j], &corners[(l + 1) * ny1 + j], 0.0).dot(&n);
        }
    }
}

/// A line of vertices straight along y (common x and z) seen from the field point p: with
/// (Δx, Δz) = p − a in the xz-plane, h² = Δx² + Δz² and t = (p_y − a_y)/|p − a| at each vertex,
/// the general segment formula ([`segment`]) reduces to
///
/// ```text
/// v = (Δz, 0, −Δx) (t₁ − t₂) / (4π h²)
/// ```
///
/// (r₁ × r₂ = (e₁ − e₂)(Δz, 0, −Δx), r₀·(r̂₁ − r̂₂) = (e₁ − e₂)(t₁ − t₂), |r₁ × r₂|² = (e₁ − e₂)² h²).
struct StraightLine {
    /// (Δz, 0, −Δx) / (4π h²).
    direction: Vector3<f64>,
    h2: f64,
}

impl StraightLine {
    #[inline(always)]
    fn new(p: Vector3<f64>, a: Vector3<f64>) -> Self {
        let (dx, dz) = (p.x - a.x, p.z - a.z);
        let h2 = dx * dx + dz * dz;
        let direction = if h2 > 0.0 {
            Vector3::new(dz, 0.0, -dx) / (4.0 * PI * h2)
        } else {
            Vector3::zeros()
        };
        StraightLine { direction, h2 }
    }

    /// (t₁ − t₂) of the segment a→b, 0 on its line and at its ends (the rule of [`segment`]).
    #[inline(always)]
    fn factor(&self, a: &Corner, b: &Corner) -> f64 {
        if a.length == 0.0
            || b.length == 0.0
            || self.h2 <= ON_LINE * (a.length * a.length + b.length * b.length)
        {
            return 0.0;
        }
        a.unit.y - b.unit.y
    }

    /// The segment's velocity with the Vatistas core of radius `core` (0: none).
    #[inline(always)]
    fn segment(&self, a: &Corner, b: &Corner, core: f64) -> Vector3<f64> {
        let mut k = self.factor(a, b);
        if core > 0.0 && k != 0.0 {
            let c2 = core * core;
            k *= self.h2 / (c2 * c2 + self.h2 * self.h2).sqrt();
        }
        self.direction * k
    }
}

/// The vector r = p − a from a vortex vertex a to the field point p, its length and r/|r|.
#[derive(Debug, Clone, Copy, Default)]
struct Corner {
    r: Vector3<f64>,
    length: f64,
    unit: Vector3<f64>,
}

impl Corner {
    #[inline(always)]
    fn new(r: Vector3<f64>) -> Self {
        let length = r.norm();
        let inv = if length > 0.0 { 1.0 / length } else { 0.0 };
        Corner {
            r,
            length,
            unit: r * inv,
        }
    }
}

/// Biot–Savart velocity of a unit vortex segment a→b at p from the corners r₁ = p − a,
/// r₂ = p − b (Katz & Plotkin eq. 10.115):
///
/// ```text
/// v = (r₁ × r₂) / (4π |r₁ × r₂|²) · r₀·(r₁/|r₁| − r₂/|r₂|),   r₀ = r₁ − r₂
/// ```
///
/// zero on the segment's line and at its ends; with `core` r_c > 0 multiplied by the Vatistas
/// n = 2 factor h²/√(r_c⁴ + h⁴), h = |r₁ × r₂|/|r₀| the distance from the line.
#[inline(always)]
fn segment(a: &Corner, b: &Corner, core: f64) -> Vector3<f64> {
    let cross = a.r.cross(&b.r);
    let cross2 = cross.norm_squared();
    let r0 = a.r - b.r;
    let r02 = r0.norm_squared();
    if a.length == 0.0
        || b.length == 0.0
        || cross2 <= ON_LINE * r02 * (a.length * a.length + b.length * b.length)
    {
        return Vector3::zeros();
    }
    let mut k = r0.dot(&(a.unit - b.unit)) / (4.0 * PI * cross2);
    if core > 0.0 {
        let h2 = cross2 / r02;
        let c2 = core * core;
        k *= h2 / (c2 * c2 + h2 * h2).sqrt();
    }
    cross * k
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_line_form_equals_the_general_segment() {
        let p = Vector3::new(0.13, 0.021, -0.04);
        for (a, b) in [
            (
                Vector3::new(0.2, -0.05, 0.01),
                Vector3::new(0.2, 0.03, 0.01),
            ),
            (Vector3::new(-0.1, 0.04, 0.3), Vector3::new(-0.1, 0.5, 0.3)),
        ] {
            let (ca, cb) = (Corner::new(p - a), Corner::new(p - b));
            for core in [0.0, 0.05] {
                let general = segment(&ca, &cb, core);
                let straight = StraightLine::new(p, a).segment(&ca, &cb, core);
                assert!(
                    (general - straight).norm() <= 1e-14 * general.norm(),
                    "{general:?} {straight:?}"
                );
            }
        }
    }

    #[test]
    fn long_segment_is_a_line_vortex() {
        // a ±1e4 m segment along +y at distance 0.3 m: v = Γ/(2π h), direction ŷ × (−r̂)
        let p = Vector3::new(0.3, 0.0, 0.0);
        let a = Corner::new(p - Vector3::new(0.0, -1e4, 0.0));
        let b = Corner::new(p - Vector3::new(0.0, 1e4, 0.0));
        let v = segment(&a, &b, 0.0);
        let expected = -1.0 / (2.0 * PI * 0.3);
        assert!((v.z / expected - 1.0).abs() < 1e-6, "{v:?}");
        assert!(v.x.abs() < 1e-12 && v.y.abs() < 1e-12);
        // the Vatistas core at h = r_c halves nothing but scales by 1/√2
        let cored = segment(&a, &b, 0.3);
        assert!((cored.z / v.z - 1.0 / 2f64.sqrt()).abs() < 1e-9);
    }
}
