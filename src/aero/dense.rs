//! Dense reference implementation of the same discrete-time step as [`super::AeroModel`]:
//! every step solves A Γ^{k+1} = w^{k+1} − A_w Γw^{k+1} for all N_x × N_y rings (no span symmetry,
//! no precomputed outputs; the LU factors of A are computed once), shifts the wake by copying,
//! and sums the ring pressures Δp_ij = ρ[U(Γ_ij − Γ_{i−1,j}) + Δx ∂Γ_ij/∂t]/Δx with
//! ∂Γ/∂t = (Γ^{k+1} − Γ^k)/Δt literally. Used by the tests to prove that the fast path gives the
//! same forces, and by the benchmark for comparison. Same conventions (load point, start,
//! relaxation, `set_speed`) as the fast model.

use super::lattice::Lattice;
use super::{AeroError, ModeShapes};
use crate::spec::AeroOptions;
use faer::Mat;
use faer::linalg::solvers::{PartialPivLu, Solve};

/// Dense reference lattice.
#[derive(Debug, Clone)]
pub struct DenseAero {
    lat: Lattice,
    n: usize,
    density: f64,
    speed: f64,
    relaxation: f64,
    lu: PartialPivLu<f64>,
    /// Wake-on-plate influence, (N_x N_y) × (N_w N_y).
    aw: Mat<f64>,
    /// φ, φ′ at collocation rows i.
    at_c: Vec<(Vec<f64>, Vec<f64>)>,
    /// φ at load points (¼ of panel i).
    at_v: Vec<Vec<f64>>,
    gamma: Mat<f64>,
    gamma_old: Mat<f64>,
    wake: Mat<f64>,
    forces: Vec<f64>,
    lift: f64,
}

impl DenseAero {
    /// Same arguments as [`super::AeroModel::with_shapes`].
    pub fn new<S: ModeShapes + ?Sized>(
        length: f64,
        span: f64,
        opts: &AeroOptions,
        density: f64,
        speed: f64,
        modes: &S,
    ) -> Result<Self, AeroError> {
        if !(speed.is_finite() && speed > 0.0) {
            return Err(AeroError::InvalidSpeed { speed });
        }
        if !(density.is_finite() && density > 0.0) {
            return Err(AeroError::InvalidDensity { density });
        }
        let lat = Lattice::new(length, span, opts)?;
        let (nx, ny, nw) = (lat.nx, lat.ny, lat.nw);
        let np = nx * ny;
        if np.saturating_mul(np.saturating_add(nw * ny)) > super::MAX_INFLUENCE {
            return Err(AeroError::TooLarge {
                plate: np,
                wake: nw * ny,
                limit: super::MAX_INFLUENCE,
            });
        }
        let colloc = |r: usize| (lat.x_colloc(r / ny), lat.y_colloc(r % ny));
        let a = Mat::<f64>::from_fn(np, np, |r, c| {
            let (px, py) = colloc(r);
            let (i, j) = (c / ny, c % ny);
            lat.ring(lat.x_vortex(i), lat.x_vortex(i + 1), j, px, py)
        });
        let aw = Mat::<f64>::from_fn(np, nw * ny, |r, c| {
            let (px, py) = colloc(r);
            let (k, j) = (c / ny, c % ny);
            lat.ring(lat.x_wake(k), lat.x_wake(k + 1), j, px, py)
        });
        let lu = a.partial_piv_lu();
        let at_c = (0..nx).map(|i| modes.shapes(lat.x_colloc(i))).collect();
        let at_v = (0..nx).map(|i| modes.shapes(lat.x_vortex(i)).0).collect();
        Ok(DenseAero {
            n: modes.count(),
            density,
            speed,
            relaxation: opts.relaxation,
            lu,
            aw,
            at_c,
            at_v,
            gamma: Mat::zeros(np, 1),
            gamma_old: Mat::zeros(np, 1),
            wake: Mat::zeros(nw * ny, 1),
            forces: vec![0.0; modes.count()],
            lift: 0.0,
            lat,
        })
    }

    /// Δt = Δx/U, s.
    pub fn time_step(&self) -> f64 {
        self.lat.dx / self.speed
    }

    fn solve(&mut self, q: &[f64], qdot: &[f64]) {
        let (nx, ny) = (self.lat.nx, self.lat.ny);
        let get = |v: &[f64], m: usize| v.get(m).copied().unwrap_or(0.0);
        let mut rhs = Mat::<f64>::zeros(nx * ny, 1);
        for i in 0..nx {
            let (phi, slope) = &self.at_c[i];
            let w: f64 = (0..self.n)
                .map(|m| phi[m] * get(qdot, m) + self.speed * slope[m] * get(q, m))
                .sum();
            for j in 0..ny {
                rhs[(i * ny + j, 0)] = w;
            }
        }
        let rhs = rhs - &self.aw * &self.wake;
        self.gamma = self.lu.solve(&rhs);
    }

    fn loads(&mut self) {
        let (nx, ny) = (self.lat.nx, self.lat.ny);
        let (rho, u, dx, dt) = (self.density, self.speed, self.lat.dx, self.time_step());
        self.forces.iter_mut().for_each(|f| *f = 0.0);
        self.lift = 0.0;
        for i in 0..nx {
            for j in 0..ny {
                let g = self.gamma[(i * ny + j, 0)];
                let g_up = if i > 0 {
                    self.gamma[((i - 1) * ny + j, 0)]
                } else {
                    0.0
                };
                let dgdt = (g - self.gamma_old[(i * ny + j, 0)]) / dt;
                let dp = rho * (u * (g - g_up) + dx * dgdt) / dx;
                let f = dp * dx * self.lat.strip_width(j);
                self.lift += f;
                for m in 0..self.n {
                    self.forces[m] += f * self.at_v[i][m];
                }
            }
        }
    }

    /// Empty wake, Γ^{−1} = Γ^0; returns Q_0.
    pub fn start(&mut self, q: &[f64], qdot: &[f64]) -> &[f64] {
        self.wake.fill(0.0);
        self.solve(q, qdot);
        self.gamma_old = self.gamma.clone();
        self.loads();
        &self.forces
    }

    /// One step: shed, shift, relax, solve, loads.
    pub fn advance(&mut self, q: &[f64], qdot: &[f64]) -> &[f64] {
        let (nx, ny, nw) = (self.lat.nx, self.lat.ny, self.lat.nw);
        let old = self.wake.clone();
        for j in 0..ny {
            let te = self.gamma[((nx - 1) * ny + j, 0)];
            let last = (nw - 1) * ny + j;
            let leaving = if nw >= 2 {
                old[((nw - 2) * ny + j, 0)]
            } else {
                te
            };
            for k in (1..nw.saturating_sub(1)).rev() {
                self.wake[(k * ny + j, 0)] = old[((k - 1) * ny + j, 0)];
            }
            if nw >= 2 {
                self.wake[(j, 0)] = te;
            }
            self.wake[(last, 0)] = leaving + self.relaxation * old[(last, 0)];
        }
        self.gamma_old = self.gamma.clone();
        self.solve(q, qdot);
        self.loads();
        &self.forces
    }

    /// Lift of the last step, N.
    pub fn lift(&self) -> f64 {
        self.lift
    }

    /// Change U; the wake and the plate circulation are kept.
    pub fn set_speed(&mut self, speed: f64) -> Result<(), AeroError> {
        if !(speed.is_finite() && speed > 0.0) {
            return Err(AeroError::InvalidSpeed { speed });
        }
        self.speed = speed;
        Ok(())
    }

    /// Wake circulation of row k, full strip j.
    pub fn wake(&self, k: usize, j: usize) -> f64 {
        self.wake[(k * self.lat.ny + j, 0)]
    }
}
