//! The large-amplitude beam the coupled system integrates: the geometrically exact beam
//! ([`ExactBeam`]) or the cubic beam ([`CubicBeam`]) behind one interface.
//!
//! Both share the linear modal part (generalised masses M_i, stiffness ω_i² M_i, damping, the
//! stress-free shape q₀), which the coupled system applies itself; the beam supplies what goes
//! beyond it: the kinematics of a state, the mass matrix M(q), the internal and inertial
//! nonlinear forces, the cross-flow drag, the generalised force of the shaker, the energies,
//! the tip's motion, the stations of the aerodynamic coupling, and the bending measure the
//! piezoelectric sheets see at their edges.

use super::ModeSet;
use super::cubic::{CubicBeam, CubicWork};
use super::exact::{DragParameters, ExactBeam, ExactWork, StationRows};
use crate::numeric::dot;

/// The large-amplitude beam.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)] // one per model, never moved in a loop
pub enum LargeAmplitudeBeam {
    /// The geometrically exact inextensible beam (`structure.kinematics = "exact"`).
    Exact(ExactBeam),
    /// The cubic (Tang–Dowell) beam (`structure.kinematics = "cubic"`).
    Cubic(CubicBeam),
}

/// Scratch and kinematics of one state, for [`LargeAmplitudeBeam`].
#[derive(Debug, Clone)]
pub enum BeamWork {
    /// Of the exact beam.
    Exact(ExactWork),
    /// Of the cubic beam.
    Cubic(CubicWork),
}

/// The mass matrix of a state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MassMatrix<'a> {
    /// diag(M_i): nothing was written, solve by division.
    Diagonal(&'a [f64]),
    /// The full n × n matrix was written (symmetric, positive definite in exact arithmetic).
    Full,
}

/// Vertical motion of the tip.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TipMotion {
    /// Deflection y(L) (exact) or w(L) (cubic), m.
    pub deflection: f64,
    /// Its rate, m/s.
    pub velocity: f64,
    /// Its second rate (zero unless q̈ was given), m/s².
    pub acceleration: f64,
}

/// The bending measure of a sheet, g = G(s_aft) − G(s_fore) at its edges' slopes s, and its
/// rate ġ = G′(s_aft) ṡ_aft − G′(s_fore) ṡ_fore.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BendingMeasure {
    /// G(s) = s: the exact beam's g = Δθ (θ = Σ q_i φ′_i is the Ritz variable), and the cubic
    /// beam with `nonlinear.electric = off`.
    Linear,
    /// G(s) = s + s³/6: the cubic beam with `nonlinear.electric = on`.
    Cubic,
}

impl BendingMeasure {
    /// g of edge slopes (s_fore, s_aft).
    #[inline(always)]
    pub fn g(self, s_fore: f64, s_aft: f64) -> f64 {
        match self {
            BendingMeasure::Cubic => {
                (s_aft + s_aft * s_aft * s_aft / 6.0) - (s_fore + s_fore * s_fore * s_fore / 6.0)
            }
            BendingMeasure::Linear => s_aft - s_fore,
        }
    }
    /// G′(s).
    #[inline(always)]
    pub fn slope_factor(self, s: f64) -> f64 {
        match self {
            BendingMeasure::Cubic => 1.0 + 0.5 * s * s,
            BendingMeasure::Linear => 1.0,
        }
    }
}

impl LargeAmplitudeBeam {
    /// Scratch for [`LargeAmplitudeBeam::evaluate`].
    pub fn work(&self) -> BeamWork {
        match self {
            LargeAmplitudeBeam::Exact(b) => BeamWork::Exact(b.work()),
            LargeAmplitudeBeam::Cubic(b) => BeamWork::Cubic(b.work()),
        }
    }

    /// Evaluate the kinematics of the state (q, q̇) into `w`; the methods below taking `w`
    /// use it.
    #[inline(always)]
    pub fn evaluate(&self, q: &[f64], qd: &[f64], w: &mut BeamWork) {
        match (self, w) {
            (LargeAmplitudeBeam::Exact(b), BeamWork::Exact(w)) => b.evaluate(q, qd, w),
            (LargeAmplitudeBeam::Cubic(b), BeamWork::Cubic(w)) => b.evaluate(q, qd, w),
            _ => mismatch(),
        }
    }

    /// Subtract the internal and inertial nonlinear forces from rhs and add the cross-flow drag's
    /// generalised forces; returns the drag power (W; 0 when `drag.factor` is 0). Exact beam:
    /// ∫ m a_i·c, the curved section's forces, and the drag along the deformed normal, inertia and
    /// drag in one pass over the nodes. Cubic beam: F^BN and the axial inertia's velocity terms,
    /// and the small-slope drag.
    #[inline(always)]
    pub fn nonlinear_and_drag_forces(
        &self,
        q: &[f64],
        qd: &[f64],
        drag: DragParameters,
        w: &mut BeamWork,
        rhs: &mut [f64],
    ) -> f64 {
        let drag = (drag.factor > 0.0).then_some(drag);
        match (self, w) {
            (LargeAmplitudeBeam::Exact(b), BeamWork::Exact(w)) => {
                let power = b.add_inertial_and_drag_forces(qd, drag, w, rhs);
                b.subtract_section_forces(q, rhs);
                power
            }
            (LargeAmplitudeBeam::Cubic(b), BeamWork::Cubic(w)) => {
                b.subtract_internal_forces(q, qd, w, rhs);
                drag.map_or(0.0, |d| b.add_drag_forces(q, qd, d, w, rhs))
            }
            _ => mismatch(),
        }
    }

    /// The mass matrix M(q) into `mass` (n × n, row-major), or diag(M_i) without writing.
    #[inline(always)]
    pub fn mass_matrix<'a>(&'a self, w: &BeamWork, mass: &mut [f64]) -> MassMatrix<'a> {
        match (self, w) {
            (LargeAmplitudeBeam::Exact(b), BeamWork::Exact(w)) => {
                b.mass_matrix(w, mass);
                MassMatrix::Full
            }
            (LargeAmplitudeBeam::Cubic(b), BeamWork::Cubic(w)) => {
                if b.diagonal_mass() {
                    MassMatrix::Diagonal(b.masses())
                } else {
                    b.mass_matrix(w, mass);
                    MassMatrix::Full
                }
            }
            _ => mismatch(),
        }
    }

    /// The generalised force of a unit vertical force at the shaker into `out`: a_{i,y}(x_f)
    /// (exact), φ_i(x_f) (cubic).
    #[inline(always)]
    pub fn shaker_vector(&self, w: &mut BeamWork, out: &mut [f64]) {
        match (self, w) {
            (LargeAmplitudeBeam::Exact(b), BeamWork::Exact(w)) => b.shaker_vector(w, out),
            (LargeAmplitudeBeam::Cubic(b), BeamWork::Cubic(_)) => {
                out.copy_from_slice(b.shaker_vector())
            }
            _ => mismatch(),
        }
    }

    /// The kinetic energy ½ q̇ᵀ M(q) q̇, J.
    pub fn kinetic_energy(&self, q: &[f64], qd: &[f64]) -> f64 {
        match self {
            LargeAmplitudeBeam::Exact(b) => {
                // ½ q̇ᵀ M(q) q̇ (bending energy exactly quadratic)
                let n = q.len();
                let mut ew = b.work();
                b.evaluate(q, qd, &mut ew);
                let mut mm = vec![0.0; n * n];
                b.mass_matrix(&ew, &mut mm);
                let mut kin = 0.0;
                for i in 0..n {
                    kin += 0.5 * qd[i] * dot(&mm[i * n..(i + 1) * n], qd);
                }
                kin
            }
            LargeAmplitudeBeam::Cubic(b) => b.kinetic_energy(q, qd),
        }
    }

    /// The strain energy beyond the linear modal ½ Σ K_i (q_i − q₀_i)², J: for the exact beam
    /// that of a curved cross-section (0 for a flat one: the bending energy is then exactly
    /// quadratic), ¼ q·F^BN(q) for the cubic beam.
    pub fn nonlinear_strain_energy(&self, q: &[f64]) -> f64 {
        match self {
            LargeAmplitudeBeam::Exact(b) => b.section_energy(q),
            LargeAmplitudeBeam::Cubic(b) => b.nonlinear_strain_energy(q),
        }
    }

    /// The tip's vertical motion for the state of the last `evaluate` (and q̈ if given).
    #[inline]
    pub fn tip(&self, q: &[f64], qd: &[f64], qdd: Option<&[f64]>, w: &BeamWork) -> TipMotion {
        match (self, w) {
            (LargeAmplitudeBeam::Exact(b), BeamWork::Exact(w)) => {
                let k = b.tip(q, qd, qdd, w);
                TipMotion {
                    deflection: k.position[1],
                    velocity: k.velocity[1],
                    acceleration: k.acceleration[1],
                }
            }
            (LargeAmplitudeBeam::Cubic(_), BeamWork::Cubic(_)) => TipMotion {
                deflection: q.iter().sum(),
                velocity: qd.iter().sum(),
                acceleration: qdd.map_or(0.0, |a| a.iter().sum()),
            },
            _ => mismatch(),
        }
    }

    /// The tip's deflection at q, evaluating the kinematics into `w` where needed (not for the
    /// cubic beam, whose tip is Σ q_i).
    #[inline]
    pub fn tip_deflection(&self, q: &[f64], qd: &[f64], w: &mut BeamWork) -> f64 {
        match (self, w) {
            (LargeAmplitudeBeam::Exact(b), BeamWork::Exact(w)) => {
                b.evaluate(q, qd, w);
                b.tip(q, qd, None, w).position[1]
            }
            (LargeAmplitudeBeam::Cubic(_), BeamWork::Cubic(_)) => q.iter().sum::<f64>(),
            _ => mismatch(),
        }
    }

    /// The tip can never leave |y| < L (the exact beam is inextensible).
    pub fn tip_within_length(&self) -> bool {
        matches!(self, LargeAmplitudeBeam::Exact(_))
    }

    /// The first modal coordinate q₁ that puts the tip at deflection `target` (m) with the other
    /// coordinates zero: Newton on y(L; q₁) for the exact beam (∂y(L)/∂q₁ = a_{1,y}(L)), q₁ =
    /// `target` for the cubic beam; `length` is L (m), for the tolerance.
    pub fn first_mode_for_tip(&self, n: usize, target: f64, length: f64) -> f64 {
        match self {
            LargeAmplitudeBeam::Exact(b) => {
                let mut ew = b.work();
                let mut q = vec![0.0; n];
                let mut e1 = vec![0.0; n];
                e1[0] = 1.0;
                q[0] = target;
                for _ in 0..50 {
                    b.evaluate(&q, &e1, &mut ew);
                    let k = b.tip(&q, &e1, None, &ew);
                    let step = (k.position[1] - target) / k.velocity[1];
                    if !step.is_finite() {
                        break;
                    }
                    q[0] -= step;
                    if step.abs() <= 1e-15 * length {
                        break;
                    }
                }
                q[0]
            }
            LargeAmplitudeBeam::Cubic(_) => target,
        }
    }

    /// The bending measure of the sheets.
    #[inline(always)]
    pub fn bending_measure(&self) -> BendingMeasure {
        match self {
            LargeAmplitudeBeam::Cubic(b) if b.electric_nonlinear() => BendingMeasure::Cubic,
            _ => BendingMeasure::Linear,
        }
    }

    /// Rows for the aerodynamic stations s* (m) of a coupling that exchanges kinematics and
    /// forces at stations: the exact beam's (see [`ExactBeam::stations`]); `None` for the cubic
    /// beam, whose aerodynamic coupling is modal.
    pub fn stations(&self, modes: &ModeSet, positions: &[f64]) -> Option<StationRows> {
        match self {
            LargeAmplitudeBeam::Exact(b) => Some(b.stations(modes, positions)),
            LargeAmplitudeBeam::Cubic(_) => None,
        }
    }

    /// θ and ṙ at the stations for (q, q̇), for the state of the last `evaluate` (see
    /// [`ExactBeam::station_velocities`]).
    pub fn station_velocities(
        &self,
        st: &StationRows,
        q: &[f64],
        qd: &[f64],
        w: &mut BeamWork,
        theta: &mut [f64],
        velocity: &mut [[f64; 2]],
    ) {
        match (self, w) {
            (LargeAmplitudeBeam::Exact(b), BeamWork::Exact(w)) => {
                b.station_velocities(st, q, qd, w, theta, velocity)
            }
            _ => no_stations(),
        }
    }

    /// Positions r(s*) at the stations for q, for the state of the last `evaluate` (see
    /// [`ExactBeam::station_positions`]).
    pub fn station_positions(
        &self,
        st: &StationRows,
        q: &[f64],
        w: &mut BeamWork,
        position: &mut [[f64; 2]],
    ) {
        match (self, w) {
            (LargeAmplitudeBeam::Exact(b), BeamWork::Exact(w)) => {
                b.station_positions(st, q, w, position)
            }
            _ => no_stations(),
        }
    }

    /// Generalised forces of forces along the deformed normal at the stations, into `out`, for
    /// the stations' sin θ* and cos θ* (see [`ExactBeam::project_station_forces`]).
    pub fn project_station_forces(
        &self,
        st: &StationRows,
        sin: &[f64],
        cos: &[f64],
        forces: &[f64],
        w: &mut BeamWork,
        out: &mut [f64],
    ) {
        match (self, w) {
            (LargeAmplitudeBeam::Exact(b), BeamWork::Exact(w)) => {
                b.project_station_forces(st, sin, cos, forces, w, out)
            }
            _ => no_stations(),
        }
    }
}

#[cold]
fn mismatch() -> ! {
    panic!("scratch of one beam used with another")
}

#[cold]
fn no_stations() -> ! {
    panic!("station rows exist only for the exact beam (LargeAmplitudeBeam::stations)")
}
