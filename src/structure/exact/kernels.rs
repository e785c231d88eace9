//! The exact beam's kernels: the flat buffers of one state and the vector code that fills and
//! reads them. The equations they implement are the physics' (the parent module); this module
//! owns only the memory layout, the order of the sums and the instruction set.
//!
//! # Contract with the physics
//!
//! **Given once per beam** (by [`ExactBeam::new`] and the grid of `quadrature`): N nodes s_k
//! numbered from the clamp in panels of at most `PANEL_NODES` contiguous nodes; each panel's
//! cumulative-integration matrix also stored by columns, padded with zeros to its `stride` (8, 12
//! or 16); the weights W_k and μ_k = W_k m_k; ψ_i(s_k) = φ′_i(s_k) and φ_i(s_k) mode-major
//! (i·N + k); the point masses as (node, M_p); the constant shift diag(M_i) − M_h(0) (n × n).
//!
//! **Per state**, in an [`ExactWork`] of the beam's [`ExactBeam::work`]:
//!
//! | kernel (dispatch) | computes | reads | writes |
//! |---|---|---|---|
//! | [`evaluate`] | θ = Σ q_i ψ_i, θ̇ = Σ q̇_i ψ_i; a_i = (−∫ψ_i sin θ, φ_i + ∫ψ_i (cos θ − 1)); c = −∫θ̇² (cos θ, sin θ) | q, q̇ | `theta`, `theta_dot`, `sin`, `cos`, `kin`, `weighted` |
//! | [`mass`] | M_ij = Σ_k μ_k a_i·a_j + Σ_p M_p a_i·a_j(s_p) + (diag(M_i) − M_h(0))_ij | `kin`, `weighted` | M |
//! | [`inertial_drag`] | rhs_i += Σ_k a_i(s_k)·g_k, g_k = −μ_k c_k − [M_p c at point masses] + F_k n_k with F_k = W_k f(v_n), v_n = (ṙ − U e_x)·n, ṙ = Σ a_i q̇_i; returns Σ_k F_k n·ṙ | `kin`, `sin`, `cos`, q̇ | rhs; scratch `f`, `f2` |
//! | [`station_velocities`] | θ(s*) and ṙ(s*) = (−∫₀^{s*} θ̇ sin θ, Σ q̇_i φ_i(s*) + ∫₀^{s*} θ̇ (cos θ − 1)) | `theta_dot`, `sin`, `cos`, station rows | θ*, ṙ*; scratch `f`, `f2`, `station_*` |
//! | [`project_station_forces`] | Q_i = Σ_r F_r n(s_r)·a_i(s_r) | `sin`, `cos`, station rows, F_r, sin θ*, cos θ* | Q; scratch `f`, `f2`, `station_*` |
//!
//! Every kernel but [`evaluate`] reads the results of the last [`evaluate`]: the caller keeps
//! them of the same state. The integrals ∫ are cumulative from the clamp on the grid, by
//! [`cumulative_kernel`] (every row of a buffer at once); the tip's integrals over the whole
//! grid by `quadrature::integral_to_end` (scalar).
//!
//! **Layout of `kin`** (and of `integrand`, its integrands before integration): function-major,
//! 2n + 2 rows of N nodal values, a_{i,x} in row i, a_{i,y} in row n + i, c_x in row 2n, c_y in
//! row 2n + 1; `weighted` holds rows 0..2n of `kin` times μ_k. The physics reads them only
//! through [`ExactBeam::ax`], [`ExactBeam::ay`] and [`ExactBeam::c`].
//!
//! **Round-off.** The sums run in a fixed order with fused multiply-adds on the CPU's vectors
//! (4 lanes of f64 where the CPU has them); a change of order changes the last bits of every
//! result, not the equations.
//!
//! # Dispatch
//!
//! Each kernel is a `pulp::WithSimd` operation next to its body: `with_simd` is inlined into
//! pulp's `#[target_feature]` entry point together with the `#[inline(always)]` kernel, so the
//! whole loop nest is compiled for the instruction set detected at construction (a closure
//! would be compiled for the baseline).
#![allow(clippy::needless_range_loop)] // index loops mirror the equations' sums

use super::quadrature::{Segment, StationRows};
use super::{DragParameters, ExactBeam};
use crate::numeric::sin_cos_slice;

/// Scratch and results of [`ExactBeam::evaluate`] for one state.
#[derive(Debug, Clone)]
pub struct ExactWork {
    /// θ at the nodes, rad.
    pub theta: Vec<f64>,
    /// θ̇ at the nodes, rad/s.
    pub theta_dot: Vec<f64>,
    pub(super) sin: Vec<f64>,
    pub(super) cos: Vec<f64>,
    /// Function-major block of 2n + 2 rows of N nodal values: a_{i,x} (row i < n), a_{i,y}
    /// (row n + i), c_x (row 2n), c_y (row 2n + 1).
    kin: Vec<f64>,
    /// The integrands of `kin`, same layout.
    integrand: Vec<f64>,
    /// μ_k a_{i,x} and μ_k a_{i,y} (rows i < 2n of `kin` times W_k m_k), for the mass matrix.
    weighted: Vec<f64>,
    /// Scratch, one value per node.
    pub(super) f: Vec<f64>,
    pub(super) f2: Vec<f64>,
    /// Scratch of the drag: F_k n·ṙ per node, summed in node order.
    drag_power: Vec<f64>,
    /// Scratch of [`ExactBeam::station_velocities`] and [`ExactBeam::project_station_forces`],
    /// one value per station.
    station_sin: Vec<f64>,
    station_cos: Vec<f64>,
    /// The (q, q̇) the results above belong to (NaN before the first `evaluate`): a repeated
    /// evaluation of the same state (the lattice update and the next RK4 stage) is skipped.
    pub(super) state: Vec<f64>,
}

impl ExactBeam {
    /// Scratch for [`ExactBeam::evaluate`].
    pub fn work(&self) -> ExactWork {
        let nn = self.s.len();
        let z = vec![0.0; nn];
        let zn = vec![0.0; nn * (2 * self.n + 2)];
        ExactWork {
            theta: z.clone(),
            theta_dot: z.clone(),
            sin: z.clone(),
            cos: z.clone(),
            kin: zn.clone(),
            integrand: zn,
            weighted: vec![0.0; nn * 2 * self.n],
            f: z.clone(),
            f2: z.clone(),
            drag_power: z,
            station_sin: Vec::new(),
            station_cos: Vec::new(),
            state: vec![f64::NAN; 2 * self.n],
        }
    }

    /// a_{i,x}(s_k).
    #[inline]
    pub(super) fn ax(&self, w: &ExactWork, k: usize, i: usize) -> f64 {
        w.kin[i * self.s.len() + k]
    }
    /// a_{i,y}(s_k).
    #[inline]
    pub(super) fn ay(&self, w: &ExactWork, k: usize, i: usize) -> f64 {
        w.kin[(self.n + i) * self.s.len() + k]
    }
    /// c(s_k).
    #[inline]
    pub(super) fn c(&self, w: &ExactWork, k: usize) -> [f64; 2] {
        let nn = self.s.len();
        let b = 2 * self.n * nn + k;
        [w.kin[b], w.kin[b + nn]]
    }
    /// The rows a_{i,x} and a_{i,y} over the nodes.
    #[inline(always)]
    fn rows<'a>(&self, w: &'a ExactWork, i: usize) -> (&'a [f64], &'a [f64]) {
        let nn = self.s.len();
        (
            &w.kin[i * nn..(i + 1) * nn],
            &w.kin[(self.n + i) * nn..(self.n + i + 1) * nn],
        )
    }
}

/// The kinematics of (q, q̇) at every node, into `w` (see the table above).
#[inline]
pub(super) fn evaluate(beam: &ExactBeam, q: &[f64], qd: &[f64], w: &mut ExactWork) {
    beam.arch.dispatch(Evaluate { beam, q, qd, w });
}

struct Evaluate<'a> {
    beam: &'a ExactBeam,
    q: &'a [f64],
    qd: &'a [f64],
    w: &'a mut ExactWork,
}
impl pulp::WithSimd for Evaluate<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        self.beam.evaluate_kernel(simd, self.q, self.qd, self.w)
    }
}

impl ExactBeam {
    #[inline(always)]
    fn evaluate_kernel<S: pulp::Simd>(&self, simd: S, q: &[f64], qd: &[f64], w: &mut ExactWork) {
        let n = self.n;
        let nn = self.s.len();
        // θ = Σ q_i ψ_i, θ̇ = Σ q̇_i ψ_i: the first mode sets them, the others add
        let (theta, theta_dot) = (&mut w.theta[..nn], &mut w.theta_dot[..nn]);
        for ((t, td), &p) in theta
            .iter_mut()
            .zip(theta_dot.iter_mut())
            .zip(&self.psi[..nn])
        {
            *t = q[0] * p;
            *td = qd[0] * p;
        }
        for ((psi, &a), &b) in self.psi.chunks_exact(nn).zip(q).zip(qd).take(n).skip(1) {
            saxpy2(simd, a, b, psi, theta, theta_dot);
        }
        sin_cos_slice(&w.theta, &mut w.sin, &mut w.cos);
        let (sin, cos) = (&w.sin[..nn], &w.cos[..nn]);
        // −sin θ and cos θ − 1 once, in f and f2
        for (((ns, cm), &s), &c) in w.f[..nn]
            .iter_mut()
            .zip(w.f2[..nn].iter_mut())
            .zip(sin)
            .zip(cos)
        {
            *ns = -s;
            *cm = c - 1.0;
        }
        let (fx, rest) = w.integrand.split_at_mut(n * nn);
        let (fy, fc) = rest.split_at_mut(n * nn);
        for ((psi, fx), fy) in self
            .psi
            .chunks_exact(nn)
            .zip(fx.chunks_exact_mut(nn))
            .zip(fy.chunks_exact_mut(nn))
        {
            mul_into(simd, psi, &w.f[..nn], fx);
            mul_into(simd, psi, &w.f2[..nn], fy);
        }
        let (cx, cy) = fc.split_at_mut(nn);
        for ((((cx, cy), &td), &s), &c) in cx
            .iter_mut()
            .zip(cy.iter_mut())
            .zip(&w.theta_dot[..nn])
            .zip(sin)
            .zip(cos)
        {
            let t2 = td * td;
            *cx = -t2 * c;
            *cy = -t2 * s;
        }
        cumulative_kernel(simd, &self.segments, nn, &w.integrand, &mut w.kin);
        let ay = &mut w.kin[n * nn..2 * n * nn];
        for (a, &p) in ay.iter_mut().zip(&self.phi[..n * nn]) {
            *a += p;
        }
        for (wa, a) in w
            .weighted
            .chunks_exact_mut(nn)
            .zip(w.kin.chunks_exact(nn))
            .take(2 * n)
        {
            mul_into(simd, &self.weight_mass, a, wa);
        }
    }
}

/// The mass matrix M(q) (n × n, row-major) of the last [`evaluate`].
#[inline]
pub(super) fn mass(beam: &ExactBeam, w: &ExactWork, m: &mut [f64]) {
    beam.arch.dispatch(Mass { beam, w, m });
}

struct Mass<'a> {
    beam: &'a ExactBeam,
    w: &'a ExactWork,
    m: &'a mut [f64],
}
impl pulp::WithSimd for Mass<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        self.beam.mass_kernel(simd, self.w, self.m)
    }
}

impl ExactBeam {
    /// M_ij = Σ_k μ_k a_i·a_j over the nodes (μ_k = W_k m_k) and the point masses, plus the
    /// constant shift diag(M_i) − M_h(0).
    #[inline(always)]
    fn mass_kernel<S: pulp::Simd>(&self, simd: S, w: &ExactWork, m: &mut [f64]) {
        let n = self.n;
        let nn = self.s.len();
        let (wx, wy) = w.weighted.split_at(n * nn);
        for i in 0..n {
            let (xi, yi) = self.rows(w, i);
            let (wxi, wyi) = (&wx[i * nn..(i + 1) * nn], &wy[i * nn..(i + 1) * nn]);
            for j in i..n {
                let (xj, yj) = self.rows(w, j);
                let mut v = dot2(simd, wxi, xj, wyi, yj);
                for &(node, mass) in &self.point_masses {
                    v += mass * (xi[node] * xj[node] + yi[node] * yj[node]);
                }
                m[i * n + j] = v + self.mass_shift[i * n + j];
                m[j * n + i] = v + self.mass_shift[j * n + i];
            }
        }
    }
}

/// The inertial forces (weighted by 0 unless `inertia`) and, for `Some(drag)`, the drag, added
/// to rhs in one pass; returns the drag power (W).
#[inline]
pub(super) fn inertial_drag(
    beam: &ExactBeam,
    qd: &[f64],
    drag: Option<DragParameters>,
    inertia: bool,
    w: &mut ExactWork,
    rhs: &mut [f64],
) -> f64 {
    beam.arch.dispatch(InertialDrag {
        beam,
        qd,
        drag,
        inertia,
        w,
        rhs,
    })
}

struct InertialDrag<'a> {
    beam: &'a ExactBeam,
    qd: &'a [f64],
    drag: Option<DragParameters>,
    inertia: bool,
    w: &'a mut ExactWork,
    rhs: &'a mut [f64],
}
impl pulp::WithSimd for InertialDrag<'_> {
    type Output = f64;
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> f64 {
        self.beam
            .inertial_drag_kernel(simd, self.qd, self.drag, self.inertia, self.w, self.rhs)
    }
}

impl ExactBeam {
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn inertial_drag_kernel<S: pulp::Simd>(
        &self,
        simd: S,
        qd: &[f64],
        drag: Option<DragParameters>,
        inertia: bool,
        w: &mut ExactWork,
        rhs: &mut [f64],
    ) -> f64 {
        // the inertial force density −μ c, weighted by 0 without inertia
        let inertia = if inertia { 1.0 } else { 0.0 };
        let n = self.n;
        let nn = self.s.len();
        let (a, c) = w.kin.split_at(2 * n * nn);
        let (ax, ay) = a.split_at(n * nn);
        let (cx, cy) = (&c[..nn], &c[nn..2 * nn]);
        let (gx, gy) = (&mut w.f[..nn], &mut w.f2[..nn]);
        let mut power = 0.0;
        match drag {
            Some(drag) => {
                // ṙ = Σ a_i q̇_i at the nodes, into gx, gy
                gx.fill(0.0);
                gy.fill(0.0);
                for ((x, y), &v) in ax.chunks_exact(nn).zip(ay.chunks_exact(nn)).zip(qd) {
                    saxpy(simd, v, x, gx);
                    saxpy(simd, v, y, gy);
                }
                let u = drag.flow_speed;
                // per node: n·ṙ and v_n = (ṙ − U e_x)·n, n = (−sin θ, cos θ); the force
                // F_k = W_k f(v_n) (f = −½ρC_d b |v_n| v_n, as DragParameters::force_per_length)
                // and the force density g; on the CPU's vectors, each lane the scalar tail's
                // operations in its order (no fused multiply-add)
                let p = &mut w.drag_power[..nn];
                let lanes = S::F64_LANES;
                let head = nn / lanes * lanes;
                {
                    let (gxv, _) = S::as_mut_simd_f64s(&mut gx[..head]);
                    let (gyv, _) = S::as_mut_simd_f64s(&mut gy[..head]);
                    let (pv, _) = S::as_mut_simd_f64s(&mut p[..head]);
                    let (sv, _) = S::as_simd_f64s(&w.sin[..head]);
                    let (cov, _) = S::as_simd_f64s(&w.cos[..head]);
                    let (wv, _) = S::as_simd_f64s(&self.weight[..head]);
                    let (muv, _) = S::as_simd_f64s(&self.weight_mass[..head]);
                    let (cxv, _) = S::as_simd_f64s(&cx[..head]);
                    let (cyv, _) = S::as_simd_f64s(&cy[..head]);
                    let (uu, minus_factor, inertia_v) = (
                        simd.splat_f64s(u),
                        simd.splat_f64s(-drag.factor),
                        simd.splat_f64s(inertia),
                    );
                    for k in 0..gxv.len() {
                        let (s, co) = (sv[k], cov[k]);
                        let nr = simd.add_f64s(
                            simd.mul_f64s(simd.neg_f64s(gxv[k]), s),
                            simd.mul_f64s(gyv[k], co),
                        );
                        let vn = simd.add_f64s(nr, simd.mul_f64s(uu, s));
                        let f = simd.mul_f64s(simd.mul_f64s(minus_factor, simd.abs_f64s(vn)), vn);
                        let fk = simd.mul_f64s(f, wv[k]);
                        let im = simd.mul_f64s(inertia_v, muv[k]);
                        gxv[k] = simd.sub_f64s(
                            simd.mul_f64s(simd.neg_f64s(fk), s),
                            simd.mul_f64s(im, cxv[k]),
                        );
                        gyv[k] = simd.sub_f64s(simd.mul_f64s(fk, co), simd.mul_f64s(im, cyv[k]));
                        pv[k] = simd.mul_f64s(fk, nr);
                    }
                }
                for k in head..nn {
                    let (s, co) = (w.sin[k], w.cos[k]);
                    let (wk, mu) = (self.weight[k], self.weight_mass[k]);
                    let nr = -gx[k] * s + gy[k] * co;
                    let fk = drag.force_per_length(nr + u * s) * wk;
                    gx[k] = -fk * s - inertia * mu * cx[k];
                    gy[k] = fk * co - inertia * mu * cy[k];
                    p[k] = fk * nr;
                }
                // the power in node order
                for &pk in p.iter() {
                    power += pk;
                }
            }
            None => {
                for (((gx, gy), &mu), (&cx, &cy)) in gx
                    .iter_mut()
                    .zip(gy.iter_mut())
                    .zip(&self.weight_mass[..nn])
                    .zip(cx.iter().zip(cy))
                {
                    *gx = -inertia * mu * cx;
                    *gy = -inertia * mu * cy;
                }
            }
        }
        for &(node, mass) in &self.point_masses {
            gx[node] -= inertia * mass * cx[node];
            gy[node] -= inertia * mass * cy[node];
        }
        let (gx, gy) = (&*gx, &*gy);
        for ((r, x), y) in rhs
            .iter_mut()
            .zip(ax.chunks_exact(nn))
            .zip(ay.chunks_exact(nn))
            .take(n)
        {
            *r += dot2(simd, x, gx, y, gy);
        }
        power
    }
}

/// θ and ṙ at the stations of `st` from the nodal values of the last [`evaluate`].
#[inline]
pub(super) fn station_velocities(
    beam: &ExactBeam,
    st: &StationRows,
    q: &[f64],
    qd: &[f64],
    w: &mut ExactWork,
    theta: &mut [f64],
    velocity: &mut [[f64; 2]],
) {
    beam.arch.dispatch(StationVelocities {
        beam,
        st,
        q,
        qd,
        w,
        theta,
        velocity,
    })
}

struct StationVelocities<'a> {
    beam: &'a ExactBeam,
    st: &'a StationRows,
    q: &'a [f64],
    qd: &'a [f64],
    w: &'a mut ExactWork,
    theta: &'a mut [f64],
    velocity: &'a mut [[f64; 2]],
}
impl pulp::WithSimd for StationVelocities<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        self.beam.station_velocities_kernel(
            simd,
            self.st,
            self.q,
            self.qd,
            self.w,
            self.theta,
            self.velocity,
        )
    }
}

impl ExactBeam {
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn station_velocities_kernel<S: pulp::Simd>(
        &self,
        simd: S,
        st: &StationRows,
        q: &[f64],
        qd: &[f64],
        w: &mut ExactWork,
        theta: &mut [f64],
        velocity: &mut [[f64; 2]],
    ) {
        let nn = st.nodes;
        let n = self.n;
        for ((((f, f2), &td), &s), &c) in w.f[..nn]
            .iter_mut()
            .zip(w.f2[..nn].iter_mut())
            .zip(&w.theta_dot[..nn])
            .zip(&w.sin[..nn])
            .zip(&w.cos[..nn])
        {
            *f = -td * s;
            *f2 = td * (c - 1.0);
        }
        // the station rows times f and f2, two rows at a time sharing the loads
        let count = st.count;
        w.station_sin.resize(count, 0.0);
        w.station_cos.resize(count, 0.0);
        let rows = &st.rows[..count * nn];
        crate::numeric::matrix_rows2(
            simd,
            rows,
            [&w.f[..nn], &w.f2[..nn]],
            [&mut w.station_sin, &mut w.station_cos],
        );
        // θ* = Σ q_i ψ_i(s*), ẏ* = Σ q̇_i φ_i(s*) + ∫θ̇(cos θ − 1)
        st.rotations(q, theta);
        for (phi, &b) in st.phi.chunks_exact(count.max(1)).zip(qd).take(n) {
            saxpy(simd, b, phi, &mut w.station_cos);
        }
        for ((v, &vx), &vy) in velocity[..count]
            .iter_mut()
            .zip(&w.station_sin)
            .zip(&w.station_cos)
        {
            *v = [vx, vy];
        }
    }
}

/// The generalised forces of normal forces at the stations of `st`.
#[inline]
#[allow(clippy::too_many_arguments)]
pub(super) fn project_station_forces(
    beam: &ExactBeam,
    st: &StationRows,
    sin: &[f64],
    cos: &[f64],
    forces: &[f64],
    w: &mut ExactWork,
    out: &mut [f64],
) {
    beam.arch.dispatch(ProjectStationForces {
        beam,
        st,
        sin,
        cos,
        forces,
        w,
        out,
    })
}

struct ProjectStationForces<'a> {
    beam: &'a ExactBeam,
    st: &'a StationRows,
    sin: &'a [f64],
    cos: &'a [f64],
    forces: &'a [f64],
    w: &'a mut ExactWork,
    out: &'a mut [f64],
}
impl pulp::WithSimd for ProjectStationForces<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        self.beam.project_station_forces_kernel(
            simd,
            self.st,
            self.sin,
            self.cos,
            self.forces,
            self.w,
            self.out,
        )
    }
}

impl ExactBeam {
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn project_station_forces_kernel<S: pulp::Simd>(
        &self,
        simd: S,
        st: &StationRows,
        sin: &[f64],
        cos: &[f64],
        forces: &[f64],
        w: &mut ExactWork,
        out: &mut [f64],
    ) {
        let nn = st.nodes;
        let n = self.n;
        // n·a_i(s*) = −sin θ* a_ix + cos θ* a_iy, a_ix = −∫ψ_i sin θ, a_iy = φ_i + ∫ψ_i(cos θ − 1):
        // accumulate ᾱ = Σ_r F_r (−sin θ_r) R_r and β̄ = Σ_r F_r cos θ_r R_r over the nodes first
        let count = st.count;
        w.f[..nn].fill(0.0);
        w.f2[..nn].fill(0.0);
        w.station_sin.resize(count, 0.0);
        w.station_cos.resize(count, 0.0);
        // F_r (−sin θ_r) and F_r cos θ_r
        for ((((a, b), &s), &c), &fr) in w
            .station_sin
            .iter_mut()
            .zip(w.station_cos.iter_mut())
            .zip(&sin[..count])
            .zip(&cos[..count])
            .zip(&forces[..count])
        {
            *a = -fr * s;
            *b = fr * c;
        }
        for ((row, &alpha), &beta) in st
            .rows
            .chunks_exact(nn)
            .zip(&w.station_sin)
            .zip(&w.station_cos)
        {
            saxpy2(simd, alpha, beta, row, &mut w.f[..nn], &mut w.f2[..nn]);
        }
        for (((f, &f2), &s), &c) in w.f[..nn]
            .iter_mut()
            .zip(&w.f2[..nn])
            .zip(&w.sin[..nn])
            .zip(&w.cos[..nn])
        {
            *f = -s * *f + (c - 1.0) * f2;
        }
        for ((o, psi), phi) in out
            .iter_mut()
            .zip(self.psi.chunks_exact(nn))
            .zip(st.phi.chunks_exact(count.max(1)))
            .take(n)
        {
            *o = sdot(simd, phi, &w.station_cos) + sdot(simd, psi, &w.f[..nn]);
        }
    }
}

/// Most rows (functions) [`cumulative_kernel`] integrates at once: 2n + 2 for n ≤ 12 modes.
const MAX_ROWS: usize = 26;

/// Cumulative integrals from the clamp of the rows of nodal values f (function-major, `nn`
/// values a row) into out, panel by panel: each panel's integral is the sum of its (padded)
/// integration columns weighted by f (fused multiply-adds on the CPU's vectors, two to four rows
/// at a time sharing the column loads), plus the row's value at the end of the previous panel.
#[inline(always)]
fn cumulative_kernel<S: pulp::Simd>(
    simd: S,
    segments: &[Segment],
    nn: usize,
    f: &[f64],
    out: &mut [f64],
) {
    let rows = f.len() / nn;
    assert!(rows <= MAX_ROWS && out.len() == f.len());
    let mut base = [0.0f64; MAX_ROWS];
    for sg in segments {
        match sg.stride {
            8 => panel_rows::<S, 8, 2>(simd, sg, nn, rows, f, out, &mut base),
            12 => panel_rows::<S, 12, 3>(simd, sg, nn, rows, f, out, &mut base),
            _ => panel_rows::<S, 16, 4>(simd, sg, nn, rows, f, out, &mut base),
        }
    }
}

/// One panel of [`cumulative_kernel`] for every row, columns padded to P = 4V.
#[inline(always)]
fn panel_rows<S: pulp::Simd, const P: usize, const V: usize>(
    simd: S,
    sg: &Segment,
    nn: usize,
    rows: usize,
    f: &[f64],
    out: &mut [f64],
    base: &mut [f64; MAX_ROWS],
) {
    // R rows at a time: R·V accumulators and V column vectors fit the 16 vector registers
    let mut r0 = 0;
    if V <= 2 {
        while r0 + 4 <= rows {
            panel_block::<S, P, V, 4>(simd, sg, nn, r0, f, out, base);
            r0 += 4;
        }
    } else if V == 3 {
        while r0 + 3 <= rows {
            panel_block::<S, P, V, 3>(simd, sg, nn, r0, f, out, base);
            r0 += 3;
        }
    } else {
        while r0 + 2 <= rows {
            panel_block::<S, P, V, 2>(simd, sg, nn, r0, f, out, base);
            r0 += 2;
        }
    }
    while r0 < rows {
        panel_block::<S, P, V, 1>(simd, sg, nn, r0, f, out, base);
        r0 += 1;
    }
}

/// Rows r0..r0 + R of one panel: out = base + Σ_c f_c column_c, on V vectors of 4 lanes (a
/// plain loop where the CPU's vectors are not 4 wide). Every slice is cut to its length before
/// the loops, so the loops carry no bounds checks.
#[inline(always)]
fn panel_block<S: pulp::Simd, const P: usize, const V: usize, const R: usize>(
    simd: S,
    sg: &Segment,
    nn: usize,
    r0: usize,
    f: &[f64],
    out: &mut [f64],
    base: &mut [f64; MAX_ROWS],
) {
    let p = sg.len.min(P);
    let (cols, _) = sg.columns.as_chunks::<P>();
    let cols = &cols[..p];
    let rows: [&[f64]; R] = std::array::from_fn(|r| &f[(r0 + r) * nn + sg.first..][..p]);
    let mut acc = [[0.0f64; P]; R];
    if S::F64_LANES * V == P {
        let zero = simd.splat_f64s(0.0);
        let mut vacc = [[zero; V]; R];
        for (c, col) in cols.iter().enumerate() {
            let (col, _) = S::as_simd_f64s(col);
            let col: &[S::f64s; V] = col.try_into().expect("V vectors");
            for r in 0..R {
                let fc = simd.splat_f64s(rows[r][c]);
                for v in 0..V {
                    vacc[r][v] = simd.mul_add_f64s(fc, col[v], vacc[r][v]);
                }
            }
        }
        if p == P {
            // whole vectors: out = base + acc, stored directly
            for r in 0..R {
                let o = &mut out[(r0 + r) * nn + sg.first..][..P];
                let b = simd.splat_f64s(base[r0 + r]);
                let (ov, _) = S::as_mut_simd_f64s(o);
                for (o, &a) in ov.iter_mut().zip(&vacc[r]) {
                    *o = simd.add_f64s(b, a);
                }
                base[r0 + r] = o[P - 1];
            }
            return;
        }
        for r in 0..R {
            let (dst, _) = S::as_mut_simd_f64s(&mut acc[r]);
            dst[..V].copy_from_slice(&vacc[r]);
        }
    } else {
        for (c, col) in cols.iter().enumerate() {
            for r in 0..R {
                let fc = rows[r][c];
                for k in 0..P {
                    acc[r][k] = fc.mul_add(col[k], acc[r][k]);
                }
            }
        }
    }
    for r in 0..R {
        let o = &mut out[(r0 + r) * nn + sg.first..][..p];
        let b = base[r0 + r];
        for (o, &a) in o.iter_mut().zip(&acc[r]) {
            *o = b + a;
        }
        base[r0 + r] = o[p - 1];
    }
}

/// Σ_k a_k b_k on the CPU's vectors (fused multiply-adds, two vector accumulators).
#[inline(always)]
fn sdot<S: pulp::Simd>(simd: S, a: &[f64], b: &[f64]) -> f64 {
    let len = a.len().min(b.len());
    let (av, at) = S::as_simd_f64s(&a[..len]);
    let (bv, bt) = S::as_simd_f64s(&b[..len]);
    let (mut acc0, mut acc1) = (simd.splat_f64s(0.0), simd.splat_f64s(0.0));
    let mut k = 0;
    while k + 2 <= av.len() {
        acc0 = simd.mul_add_f64s(av[k], bv[k], acc0);
        acc1 = simd.mul_add_f64s(av[k + 1], bv[k + 1], acc1);
        k += 2;
    }
    if k < av.len() {
        acc0 = simd.mul_add_f64s(av[k], bv[k], acc0);
    }
    let mut s = simd.reduce_sum_f64s(simd.add_f64s(acc0, acc1));
    for (x, y) in at.iter().zip(bt) {
        s = x.mul_add(*y, s);
    }
    s
}

/// Σ_k (a_k b_k + c_k d_k) on the CPU's vectors (two accumulators).
#[inline(always)]
fn dot2<S: pulp::Simd>(simd: S, a: &[f64], b: &[f64], c: &[f64], d: &[f64]) -> f64 {
    let len = a.len();
    let (av, at) = S::as_simd_f64s(a);
    let (bv, bt) = S::as_simd_f64s(&b[..len]);
    let (cv, ct) = S::as_simd_f64s(&c[..len]);
    let (dv, dt) = S::as_simd_f64s(&d[..len]);
    let (mut acc0, mut acc1) = (simd.splat_f64s(0.0), simd.splat_f64s(0.0));
    for (((&a, &b), &c), &d) in av.iter().zip(bv).zip(cv).zip(dv) {
        acc0 = simd.mul_add_f64s(a, b, acc0);
        acc1 = simd.mul_add_f64s(c, d, acc1);
    }
    let mut s = simd.reduce_sum_f64s(simd.add_f64s(acc0, acc1));
    for (((&a, &b), &c), &d) in at.iter().zip(bt).zip(ct).zip(dt) {
        s = a.mul_add(b, c.mul_add(d, s));
    }
    s
}

/// y₁ += α x and y₂ += β x on the CPU's vectors, in one pass over x.
#[inline(always)]
fn saxpy2<S: pulp::Simd>(
    simd: S,
    alpha: f64,
    beta: f64,
    x: &[f64],
    y1: &mut [f64],
    y2: &mut [f64],
) {
    let len = x.len().min(y1.len()).min(y2.len());
    let (xv, xt) = S::as_simd_f64s(&x[..len]);
    let (y1v, y1t) = S::as_mut_simd_f64s(&mut y1[..len]);
    let (y2v, y2t) = S::as_mut_simd_f64s(&mut y2[..len]);
    let (a, b) = (simd.splat_f64s(alpha), simd.splat_f64s(beta));
    for ((y1, y2), &x) in y1v.iter_mut().zip(y2v.iter_mut()).zip(xv) {
        *y1 = simd.mul_add_f64s(a, x, *y1);
        *y2 = simd.mul_add_f64s(b, x, *y2);
    }
    for ((y1, y2), &x) in y1t.iter_mut().zip(y2t.iter_mut()).zip(xt) {
        *y1 = alpha.mul_add(x, *y1);
        *y2 = beta.mul_add(x, *y2);
    }
}

/// out = a ⊙ b on the CPU's vectors.
#[inline(always)]
fn mul_into<S: pulp::Simd>(simd: S, a: &[f64], b: &[f64], out: &mut [f64]) {
    let len = a.len().min(b.len()).min(out.len());
    let (av, at) = S::as_simd_f64s(&a[..len]);
    let (bv, bt) = S::as_simd_f64s(&b[..len]);
    let (ov, ot) = S::as_mut_simd_f64s(&mut out[..len]);
    for ((o, &a), &b) in ov.iter_mut().zip(av).zip(bv) {
        *o = simd.mul_f64s(a, b);
    }
    for ((o, &a), &b) in ot.iter_mut().zip(at).zip(bt) {
        *o = a * b;
    }
}

/// y += α x on the CPU's vectors.
#[inline(always)]
fn saxpy<S: pulp::Simd>(simd: S, alpha: f64, x: &[f64], y: &mut [f64]) {
    let len = x.len().min(y.len());
    let (xv, xt) = S::as_simd_f64s(&x[..len]);
    let (yv, yt) = S::as_mut_simd_f64s(&mut y[..len]);
    let a = simd.splat_f64s(alpha);
    for (y, &x) in yv.iter_mut().zip(xv) {
        *y = simd.mul_add_f64s(a, x, *y);
    }
    for (y, &x) in yt.iter_mut().zip(xt) {
        *y = alpha.mul_add(x, *y);
    }
}
