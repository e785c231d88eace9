//! Aerodynamics: the discrete-time vortex lattice of Hall (AIAA J. 32, 1994) as used for flags
//! by Tang, Yamamoto & Dowell (J. Fluids Struct. 17, 2003); see also docs/model.md §5–§6.
//!
//! # Model
//!
//! The plate 0 ≤ x ≤ L (x along the flow U, from the clamped leading edge), |y| ≤ b/2, carries
//! N_x × N_y vortex rings of equal length Δx = L/N_x; ring i's leading segment lies on the panel's
//! ¼ point x = (i + ¼)Δx and its collocation point on the ¾ point (the lumped-vortex rule, exact for
//! the steady flat plate). N_w wake rows of the same Δx follow the trailing edge. With the time step
//!
//! ```text
//! Δt = Δx / U
//! ```
//!
//! the wake convects exactly one row per step. At step k+1 (Hall's \[A\]Γ^{k+1} + \[B\]Γ^k = w^{k+1}):
//!
//! ```text
//! Γw_0^{k+1} = Γ_TE^k                                (Kelvin: the TE ring's previous strength)
//! Γw_r^{k+1} = Γw_{r−1}^k,          r = 1 … N_w−2    (shift register)
//! Γw_{N_w−1}^{k+1} = Γw_{N_w−2}^k + α Γw_{N_w−1}^k   (last row accumulates, relaxed by α)
//! A_pp Γ^{k+1} = w^{k+1} − A_pw Γw^{k+1}             (no flow through the collocation points)
//! w = ∂w/∂t + U ∂w/∂x = Σ_m φ_m(x_c) q̇_m + U φ′_m(x_c) q_m
//! ```
//!
//! Loads from the linearised unsteady Bernoulli equation, Δp = ρ (U γ + ∂/∂t ∫₀ˣ γ dξ), per ring
//!
//! ```text
//! Δp_ij ΔA_ij = ρ [U (Γ_ij − Γ_{i−1,j}) + Δx (Γ_ij^{k+1} − Γ_ij^k)/Δt] Δy_j
//!             = ρ U [(Γ_ij − Γ_{i−1,j}) + (Γ_ij^{k+1} − Γ_ij^k)] Δy_j        (Δx/Δt = U)
//! Q_m = Σ_ij Δp_ij ΔA_ij φ_m(x_i^v),   lift = Σ_ij Δp_ij ΔA_ij
//! ```
//!
//! with the **load point x_i^v = (i + ¼)Δx, the ring's leading (bound-vortex) segment**, for both
//! terms: the steady part is exactly the Kutta–Joukowski force of the bound vortex Γ_ij − Γ_{i−1,j}
//! that sits there, which puts the steady flat plate's centre of pressure at c/4 exactly.
//!
//! Assumptions: linearised (small-disturbance) flow, planar wake convecting at U, structural
//! motion uniform across the span (a beam), hence circulation symmetric in y. The 2-D mode
//! (`AeroOptions::two_dimensional`) replaces the rings by pairs of point vortices of an infinite-span
//! flow; its forces are those of a span b of that flow (per unit span × b).
//!
//! # Fast stepping
//!
//! The problem is linear and time-invariant for a given U, and only a few outputs are needed
//! each step: the n modal forces and the lift (through EΓ^{k+1} and FΓ^{k+1}, the two sums above)
//! and the N_s trailing-edge circulations to shed. With G = [E; F; T] (r = 2(n+1) + N_s rows) we
//! precompute once per lattice `Z = G A_pp⁻¹`, `ZΦ`, `ZΦ′` and `M_w = Z A_pw`, so that
//!
//! ```text
//! G Γ^{k+1} = U (ZΦ′) q + (ZΦ) q̇ − M_w Γw^{k+1}
//! ```
//!
//! costs r × (2n + N_w N_s) multiply-adds per step — never a solve over all rings. The span
//! symmetry halves the unknowns (N_s = ⌈N_y/2⌉ strips: each symmetric unknown is the ring and its
//! mirror). The wake rows 0…N_w−2 are a ring buffer of shed TE circulations; the shift is a
//! pointer move. The dense reference [`dense::DenseAero`] solves the full (unsymmetrised) system
//! every step and agrees to round-off (tests).
//!
//! # Station form
//!
//! For a structure that computes its own downwash and projects the loads itself,
//! [`AeroModel::stations`] builds the same lattice with chordwise *station* inputs and outputs
//! instead of modal ones ([`AeroOutputs::Stations`]). The input is the downwash w_i (m/s) at the
//! N_x collocation stations x_i^c = (i + ¾)Δx, span-uniform (the same at every strip's
//! collocation point of row i); the outputs are the N_x chordwise row forces f_i (N, along +w) at
//! the load stations x_i^v = (i + ¼)Δx. With the row sums S_i = Σ_s Δy_s Γ_is (m²/s):
//!
//! ```text
//! A_pp Γ^{k+1} = B w^{k+1} − A_pw Γw^{k+1},        (B w)_{is} = w_i
//! f_i^{k+1} = ρ U Σ_s Δy_s [(Γ_is − Γ_{i−1,s}) + (Γ_is^{k+1} − Γ_is^k)]
//!           = ρ U [2 S_i^{k+1} − S_{i−1}^{k+1} − S_i^k],     S_{−1} = 0
//! lift = Σ_i f_i
//! ```
//!
//! the same Bernoulli load as the modal form, summed over the span instead of weighted by the
//! modes: with w_i = Σ_m φ_m(x_i^c) q̇_m + U φ′_m(x_i^c) q_m the two forms give
//! Q_m = Σ_i f_i φ_m(x_i^v) to round-off. The wake recursion is the one above. The output rows
//! are G_S = [S; T] (N_x + N_s rows), precomputed as Z_S = G_S A_pp⁻¹, Z_S B and M_w = Z_S A_pw:
//!
//! ```text
//! [S; Γ_TE]^{k+1} = (Z_S B) w^{k+1} − M_w Γw^{k+1}
//! ```
//!
//! costs (N_x + N_s) × (N_x + N_w N_s) multiply-adds per step. The modal rows E, F are linear
//! combinations of the S rows (E_m = Σ_i (2φ_m(x_i^v) − φ_m(x_{i+1}^v)) S_i, F_m = Σ_i φ_m(x_i^v) S_i),
//! which the modal form keeps precombined for its smaller r.
//!
//! # Changing U
//!
//! Nothing in A_pp, A_pw, Z, ZΦ, ZΦ′ depends on U (the geometry, including Δx, is fixed), so
//! [`AeroModel::set_speed`] only rescales: Δt = Δx/U_new, and the forces use the new ρU. **The
//! wake rows keep their circulations and their positions**: the row length Δx does not depend on U,
//! so the shed vortex sheet is kept exactly as it is in space — total circulation, every row's
//! strength and location are conserved. What changes is its interpretation in time: row r, shed
//! r·Δt_old ago, now convects at U_new, i.e. the wake is resampled in time-of-shedding (row r counts
//! as shed r·Δt_new before the present). The stored F̂Γ^k (S^k in the station form, for the
//! ∂Γ/∂t difference) is kept without its ρU factor, so the first step after the change
//! differentiates over the new Δt.
//!
//! # Start
//!
//! [`AeroModel::start`] (and [`AeroModel::start_stations`]) empties the wake, solves the plate
//! for the given motion (impulsive start: the TE ring's trailing segment acts as the starting
//! vortex) and takes Γ^{−1} = Γ^0, i.e. the first loads have no ∂Γ/∂t impulse (the added-mass
//! delta of an impulsive start is omitted).
//!
//! References: K.C. Hall, AIAA J. 32(12), 1994; D.M. Tang, H. Yamamoto, E.H. Dowell, J. Fluids
//! Struct. 17, 2003; J. Katz & A. Plotkin, *Low-Speed Aerodynamics*, 2nd ed., ch. 12–13.

pub mod deforming;
pub mod dense;
pub mod lattice;
pub mod unsteady;

use crate::spec::AeroOptions;
use crate::structure::ModeSet;
use faer::Mat;
use faer::linalg::solvers::Solve;
use lattice::Lattice;
use std::sync::Arc;

/// Errors building or driving the aerodynamic model. Every variant carries the offending numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AeroError {
    /// U ≤ 0 or not finite.
    #[error(
        "flow speed U = {speed} m/s: the vortex lattice needs a finite U > 0 (still air, U = 0, has no aerodynamic force)"
    )]
    InvalidSpeed { speed: f64 },
    /// Air density ≤ 0 or not finite.
    #[error("air density ρ = {density} kg/m³: must be finite and > 0")]
    InvalidDensity { density: f64 },
    /// Plate length or span ≤ 0 or not finite.
    #[error("{name} = {value} m: must be finite and > 0")]
    InvalidGeometry { name: &'static str, value: f64 },
    /// The mode shapes are defined on a different length than the lattice.
    #[error("the modes are defined on L = {modes_length} m but the lattice has L = {length} m")]
    LengthMismatch { length: f64, modes_length: f64 },
    /// A lattice option out of range.
    #[error("{name} = {value}: expected {expected}")]
    InvalidOption {
        name: &'static str,
        value: f64,
        expected: String,
    },
    /// A state vector of the wrong length.
    #[error("aerodynamic state has {got} entries, expected {expected}")]
    StateLength { expected: usize, got: usize },
    /// A state vector with a non-finite entry.
    #[error("aerodynamic state entry {index} is not finite ({value})")]
    NonFiniteState { index: usize, value: f64 },
    /// The influence matrices would not fit in memory.
    #[error(
        "lattice too large: {plate} plate × ({plate} + {wake}) wake influence coefficients exceed {limit}"
    )]
    TooLarge {
        plate: usize,
        wake: usize,
        limit: usize,
    },
    /// The influence matrix could not be inverted.
    #[error("the lattice influence matrix is singular or ill-conditioned ({reason})")]
    Singular { reason: String },
    /// A station downwash vector of the wrong length (one entry per chordwise row, N_x).
    #[error("downwash has {got} entries, the lattice has {expected} chordwise stations")]
    DownwashLength { expected: usize, got: usize },
    /// A station downwash vector with a non-finite entry.
    #[error("downwash at station {index} is not finite ({value} m/s)")]
    NonFiniteDownwash { index: usize, value: f64 },
    /// Plate kinematics of the deforming lattice with the wrong number of entries.
    #[error("plate kinematics: {name} has {got} entries, the lattice needs {expected}")]
    KinematicsLength {
        name: &'static str,
        expected: usize,
        got: usize,
    },
    /// Plate kinematics of the deforming lattice with a non-finite entry.
    #[error("plate kinematics entry {index} is not finite ({value})")]
    NonFiniteKinematics { index: usize, value: f64 },
    /// A call of one form on a model built for the other.
    #[error(
        "this aerodynamic model was built for {built:?} outputs; the call needs one built for {called:?}"
    )]
    WrongOutputs {
        built: AeroOutputs,
        called: AeroOutputs,
    },
}

/// Mode shapes seen by the lattice: φ_m(x) and φ′_m(x) on 0 ≤ x ≤ L.
pub trait ModeShapes {
    /// Number of modes n.
    fn count(&self) -> usize;
    /// Length L on which the shapes are defined, m.
    fn length(&self) -> f64;
    /// (φ_m(x), φ′_m(x)) of every mode (φ′ in 1/m).
    fn shapes(&self, x: f64) -> (Vec<f64>, Vec<f64>);
}

impl ModeShapes for ModeSet {
    fn count(&self) -> usize {
        ModeSet::count(self)
    }
    fn length(&self) -> f64 {
        ModeSet::length(self)
    }
    fn shapes(&self, x: f64) -> (Vec<f64>, Vec<f64>) {
        let v = self.eval(x);
        (v.phi, v.slope)
    }
}

/// Rigid-plate modes for the classical checks: mode 0 plunge w = 1 (up), mode 1 pitch nose-up
/// about x = `pivot`, w = −(x − pivot) (so q₁ is the angle of attack in rad).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidModes {
    /// Chord L, m.
    pub length: f64,
    /// Pitch axis, m from the leading edge.
    pub pivot: f64,
}

impl ModeShapes for RigidModes {
    fn count(&self) -> usize {
        2
    }
    fn length(&self) -> f64 {
        self.length
    }
    fn shapes(&self, x: f64) -> (Vec<f64>, Vec<f64>) {
        (vec![1.0, -(x - self.pivot)], vec![0.0, -1.0])
    }
}

/// Which inputs and outputs an [`AeroModel`] is built for (one form per instance).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AeroOutputs {
    /// Modal form: inputs (q, q̇) of the n modes, outputs the generalised forces Q_m
    /// ([`AeroModel::start`], [`AeroModel::advance`], [`AeroModel::forces`]).
    Modal,
    /// Station form: input the downwash w_i at the N_x chordwise collocation stations, outputs
    /// the N_x chordwise row forces f_i at the load stations ([`AeroModel::start_stations`],
    /// [`AeroModel::advance_stations`], [`AeroModel::row_forces`]).
    Stations,
}

/// The speed-independent precomputation (shared between clones).
///
/// Each step forms the output rows G Γ^{k+1} of the form's row set G (r rows): modal
/// G = [E; F; T] (E and F: n modal rows and the lift row each, T: the N_s trailing-edge strips),
/// stations G_S = [S; T] (S: the N_x row sums). Within G, the *rate rows* D are the rows whose
/// one-step difference is the ∂Γ/∂t term of the loads: D = F (modal, n + 1 rows) or D = S
/// (stations, N_x rows).
#[derive(Debug)]
struct Pre {
    lat: Lattice,
    /// Modes n (0 in the station form).
    n: usize,
    /// Output rows r: 2(n+1) + N_s (modal) or N_x + N_s (stations).
    nr: usize,
    /// First rate row D in G.
    rate_at: usize,
    /// Rate rows: n + 1 (modal) or N_x (stations).
    nd: usize,
    /// First TE row (N_s rows).
    te_at: usize,
    /// Loads per step before the lift: n (modal) or N_x (stations).
    nl: usize,
    /// How the step's input enters G Γ^{k+1} (the one matrix whose shape differs by form).
    inputs: InputRows,
    /// M_w = Z A_pw, r × (N_w N_s) row-major, wake column k·N_s + s (logical row order).
    mw: Vec<f64>,
    relaxation: f64,
    /// Collocation stations (i + ¾)Δx, m.
    x_col: Vec<f64>,
    /// Load stations (i + ¼)Δx, m.
    x_load: Vec<f64>,
}

/// The input matrices of the output rows, one type per form (Z = G A_pp⁻¹).
#[derive(Debug)]
enum InputRows {
    /// G Γ^{k+1} ← U (ZΦ′) q + (ZΦ) q̇: ZΦ′ in `z_slope` and ZΦ in `z_phi`, r × n row-major
    /// each (Φ, Φ′ the shapes and slopes at the collocation points).
    Modal { z_slope: Vec<f64>, z_phi: Vec<f64> },
    /// G_S Γ^{k+1} ← (Z_S B) w: Z_S B in `z_downwash`, r × N_x row-major ((B w)_{is} = w_i, the
    /// span-uniform downwash of row i).
    Stations { z_downwash: Vec<f64> },
}

impl Pre {
    /// The form the rows were built for.
    fn outputs(&self) -> AeroOutputs {
        match self.inputs {
            InputRows::Modal { .. } => AeroOutputs::Modal,
            InputRows::Stations { .. } => AeroOutputs::Stations,
        }
    }
}

/// Linear discrete-time aerodynamics at fixed U: `a_{k+1} = A a_k + B y_{k+1}`,
/// `Q_k = C a_k + D y_k`, with the state a laid out as the first `a.nrows()` entries of
/// [`AeroModel::state`]. Modal form: y = [q; q̇] (2n), outputs the n generalised forces Q (N).
/// Station form: y = w (N_x collocation downwashes, m/s), outputs the N_x row forces f (N).
#[derive(Debug, Clone)]
pub struct DiscreteAero {
    /// State transition, na × na.
    pub a: Mat<f64>,
    /// Input matrix, na × n_y (n_y = 2n modal, N_x stations).
    pub b: Mat<f64>,
    /// Output (generalised forces, N for tip-normalised modes; or row forces, N), n_o × na.
    pub c: Mat<f64>,
    /// Feed-through, n_o × n_y.
    pub d: Mat<f64>,
    /// The step Δt = Δx/U, s.
    pub time_step: f64,
}

/// The fast discrete-time vortex-lattice model. `Clone + Send`; no global state.
///
/// Built for one [`AeroOutputs`] form: [`AeroModel::new`] / [`AeroModel::with_shapes`] give the
/// modal form, [`AeroModel::stations`] the station form. The wake, [`AeroModel::set_speed`],
/// [`AeroModel::state`] / [`AeroModel::set_state`] and [`AeroModel::linear_system`] are shared
/// and describe the form's own memory. The two forms do not mix on one instance: the station
/// calls on a modal model return [`AeroError::WrongOutputs`], and the modal calls on a station
/// model (which has no modes, `mode_count() == 0`) do nothing and return an empty slice.
#[derive(Debug)]
pub struct AeroModel {
    pre: Arc<Pre>,
    density: f64,
    speed: f64,
    /// Ring buffer of wake rows 0..N_w−2 (each N_s), row r in slot (head + r) mod (N_w−1).
    ring: Vec<f64>,
    head: usize,
    /// Last wake row (the accumulator), N_s.
    acc: Vec<f64>,
    /// Γ_TE^k, N_s.
    te: Vec<f64>,
    /// D Γ of the last step k (the rate rows of G Γ, see `Pre`), without the ρU factor:
    /// F̂Γ^k (modal, n + 1) or S^k (stations, N_x).
    rate_rows: Vec<f64>,
    /// D Γ of step k − 1, the same rows.
    rate_rows_old: Vec<f64>,
    /// The loads of the last step (Q_m, n, modal; f_i, N_x, stations) and the lift (last
    /// entry), N.
    loads: Vec<f64>,
    /// G Γ^{k+1}, the output rows of the step being formed (r entries; scratch).
    output_rows: Vec<f64>,
    /// Scratch: the wake in logical order, N_w N_s.
    gather: Vec<f64>,
    /// The vector instruction set of the wake's matrix–vector products, detected once.
    arch: pulp::Arch,
}

clone_fieldwise!(AeroModel {
    pre,
    density,
    speed,
    ring,
    head,
    acc,
    te,
    rate_rows,
    rate_rows_old,
    loads,
    output_rows,
    gather,
    arch,
});

/// Largest number of influence coefficients (symmetric plate × (plate + wake)) accepted:
/// 1.5e8 (1.2 GB of f64), far above the default 150 × 300.
pub const MAX_INFLUENCE: usize = 150_000_000;

fn check_size(lat: &Lattice) -> Result<(), AeroError> {
    let plate = lat.nx * lat.ns;
    let wake = lat.nw * lat.ns;
    if plate.saturating_mul(plate.saturating_add(wake)) > MAX_INFLUENCE {
        return Err(AeroError::TooLarge {
            plate,
            wake,
            limit: MAX_INFLUENCE,
        });
    }
    Ok(())
}

/// A lattice state of `expected` values, all finite.
fn check_state(s: &[f64], expected: usize) -> Result<(), AeroError> {
    if s.len() != expected {
        return Err(AeroError::StateLength {
            expected,
            got: s.len(),
        });
    }
    if let Some((index, &value)) = s.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(AeroError::NonFiniteState { index, value });
    }
    Ok(())
}

fn check_speed(speed: f64) -> Result<(), AeroError> {
    if speed.is_finite() && speed > 0.0 {
        Ok(())
    } else {
        Err(AeroError::InvalidSpeed { speed })
    }
}

impl AeroModel {
    /// Build the lattice for a plate of `length` L (m, along the flow) and `span` b (m), air
    /// `density` ρ (kg/m³) and flow `speed` U (m/s, finite and > 0), with the modes of `modes`
    /// (the modal form, [`AeroOutputs::Modal`]).
    pub fn new(
        length: f64,
        span: f64,
        opts: &AeroOptions,
        density: f64,
        speed: f64,
        modes: &ModeSet,
    ) -> Result<Self, AeroError> {
        Self::with_shapes(length, span, opts, density, speed, modes)
    }

    /// As [`AeroModel::new`] for any [`ModeShapes`] (e.g. [`RigidModes`]).
    pub fn with_shapes<S: ModeShapes + ?Sized>(
        length: f64,
        span: f64,
        opts: &AeroOptions,
        density: f64,
        speed: f64,
        modes: &S,
    ) -> Result<Self, AeroError> {
        let lat = Self::checked_lattice(length, span, opts, density, speed)?;
        check_modes_length(length, modes.length())?;
        let influence = symmetric_influence(&lat);
        let pre = precompute_modal(lat, &influence, modes, opts.relaxation)?;
        Ok(Self::from_pre(pre, density, speed))
    }

    /// The modal form ([`AeroModel::new`]) and the station form ([`AeroModel::stations`]) of one
    /// lattice, with its influence matrices computed once for both.
    pub fn modal_and_stations(
        length: f64,
        span: f64,
        opts: &AeroOptions,
        density: f64,
        speed: f64,
        modes: &ModeSet,
    ) -> Result<(Self, Self), AeroError> {
        let lat = Self::checked_lattice(length, span, opts, density, speed)?;
        check_modes_length(length, modes.length())?;
        let influence = symmetric_influence(&lat);
        let stations = precompute_stations(lat.clone(), &influence, opts.relaxation)?;
        let modal = precompute_modal(lat, &influence, modes, opts.relaxation)?;
        Ok((
            Self::from_pre(modal, density, speed),
            Self::from_pre(stations, density, speed),
        ))
    }

    /// Build the station form ([`AeroOutputs::Stations`]) of the lattice for a plate of
    /// `length` L (m) and `span` b (m), air `density` ρ (kg/m³) and flow `speed` U (m/s, finite
    /// and > 0): input the downwash at the [`AeroModel::collocation_stations`], output the row
    /// forces at the [`AeroModel::load_stations`]. No mode shapes are involved.
    pub fn stations(
        length: f64,
        span: f64,
        opts: &AeroOptions,
        density: f64,
        speed: f64,
    ) -> Result<Self, AeroError> {
        let lat = Self::checked_lattice(length, span, opts, density, speed)?;
        let influence = symmetric_influence(&lat);
        let pre = precompute_stations(lat, &influence, opts.relaxation)?;
        Ok(Self::from_pre(pre, density, speed))
    }

    fn checked_lattice(
        length: f64,
        span: f64,
        opts: &AeroOptions,
        density: f64,
        speed: f64,
    ) -> Result<Lattice, AeroError> {
        check_speed(speed)?;
        if !(density.is_finite() && density > 0.0) {
            return Err(AeroError::InvalidDensity { density });
        }
        let lat = Lattice::new(length, span, opts)?;
        check_size(&lat)?;
        Ok(lat)
    }

    fn from_pre(pre: Pre, density: f64, speed: f64) -> Self {
        let (ns, nw) = (pre.lat.ns, pre.lat.nw);
        AeroModel {
            density,
            speed,
            ring: vec![0.0; (nw - 1) * ns],
            head: 0,
            acc: vec![0.0; ns],
            te: vec![0.0; ns],
            rate_rows: vec![0.0; pre.nd],
            rate_rows_old: vec![0.0; pre.nd],
            loads: vec![0.0; pre.nl + 1],
            output_rows: vec![0.0; pre.nr],
            gather: vec![0.0; nw * ns],
            pre: Arc::new(pre),
            arch: pulp::Arch::new(),
        }
    }

    /// The form this model was built for.
    pub fn outputs(&self) -> AeroOutputs {
        self.pre.outputs()
    }

    /// Number of modes n (0 in the station form).
    pub fn mode_count(&self) -> usize {
        self.pre.n
    }

    /// The lattice geometry.
    pub fn lattice(&self) -> &Lattice {
        &self.pre.lat
    }

    /// Flow speed U, m/s.
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Air density ρ, kg/m³.
    pub fn density(&self) -> f64 {
        self.density
    }

    /// The aerodynamic step Δt = Δx/U, s.
    pub fn time_step(&self) -> f64 {
        self.pre.lat.dx / self.speed
    }

    /// x of the N_x chordwise collocation stations (¾ points, (i + ¾)Δx), m. Either form.
    pub fn collocation_stations(&self) -> &[f64] {
        &self.pre.x_col
    }

    /// x of the N_x load stations (bound-vortex ¼ points, (i + ¼)Δx), m. Either form.
    pub fn load_stations(&self) -> &[f64] {
        &self.pre.x_load
    }

    /// Empty the wake, solve the plate for the motion (q, q̇) and return Q_0 (n entries, N).
    /// Missing entries of q, q̇ count as 0, extra ones are ignored. On a station-form model:
    /// does nothing and returns an empty slice.
    pub fn start(&mut self, q: &[f64], qdot: &[f64]) -> &[f64] {
        if self.pre.outputs() != AeroOutputs::Modal {
            return &[];
        }
        self.clear_wake();
        self.modal_inputs(q, qdot);
        self.end_step(true);
        &self.loads[..self.pre.n]
    }

    /// Advance one Δt with the structure's state (q, q̇) at the new time; returns Q_{k+1}.
    /// On a station-form model: does nothing and returns an empty slice.
    pub fn advance(&mut self, q: &[f64], qdot: &[f64]) -> &[f64] {
        if self.pre.outputs() != AeroOutputs::Modal {
            return &[];
        }
        self.shed();
        self.modal_inputs(q, qdot);
        self.subtract_wake();
        self.end_step(false);
        &self.loads[..self.pre.n]
    }

    /// Empty the wake, solve the plate for the downwash w_i (m/s, N_x entries, applied at every
    /// strip's collocation point of chordwise row i: span-uniform) and return the N_x row forces
    /// f_i (N) at the load stations (impulsive start: no ∂Γ/∂t term, as [`AeroModel::start`]).
    ///
    /// Errors, with the model left untouched: [`AeroError::WrongOutputs`] on a modal-form model,
    /// [`AeroError::DownwashLength`] unless `downwash.len() == N_x`,
    /// [`AeroError::NonFiniteDownwash`] for a NaN or infinite entry.
    pub fn start_stations(&mut self, downwash: &[f64]) -> Result<&[f64], AeroError> {
        self.check_downwash(downwash)?;
        self.clear_wake();
        self.station_inputs(downwash);
        self.end_step(true);
        Ok(&self.loads[..self.pre.nl])
    }

    /// Advance one Δt with the downwash w_i (m/s, N_x entries) at the new time; returns the N_x
    /// row forces at the load stations, f_i = ρU Σ_s Δy_s [(Γ_is − Γ_{i−1,s}) + (Γ_is^{k+1} −
    /// Γ_is^k)] (N, positive along +w; the Bernoulli load of the modal form summed over the span).
    /// Errors as [`AeroModel::start_stations`], with the model left untouched.
    pub fn advance_stations(&mut self, downwash: &[f64]) -> Result<&[f64], AeroError> {
        self.check_downwash(downwash)?;
        self.shed();
        self.station_inputs(downwash);
        self.subtract_wake();
        self.end_step(false);
        Ok(&self.loads[..self.pre.nl])
    }

    fn check_downwash(&self, downwash: &[f64]) -> Result<(), AeroError> {
        if self.pre.outputs() != AeroOutputs::Stations {
            return Err(AeroError::WrongOutputs {
                built: self.pre.outputs(),
                called: AeroOutputs::Stations,
            });
        }
        let expected = self.pre.lat.nx;
        if downwash.len() != expected {
            return Err(AeroError::DownwashLength {
                expected,
                got: downwash.len(),
            });
        }
        if let Some((index, &value)) = downwash.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(AeroError::NonFiniteDownwash { index, value });
        }
        Ok(())
    }

    /// Empty wake (start).
    fn clear_wake(&mut self) {
        self.ring.iter_mut().for_each(|v| *v = 0.0);
        self.acc.iter_mut().for_each(|v| *v = 0.0);
        self.head = 0;
    }

    /// Wake at k+1: accumulate what leaves, then shift (pointer move) and shed Γ_TE^k.
    #[inline(always)]
    fn shed(&mut self) {
        let (ns, nw) = (self.pre.lat.ns, self.pre.lat.nw);
        let alpha = self.pre.relaxation;
        if nw >= 2 {
            let slots = nw - 1;
            let oldest = (self.head + slots - 1) % slots;
            let leaving = &self.ring[oldest * ns..(oldest + 1) * ns];
            for (a, l) in self.acc.iter_mut().zip(leaving) {
                *a = l + alpha * *a;
            }
            self.ring[oldest * ns..(oldest + 1) * ns].copy_from_slice(&self.te);
            self.head = oldest;
        } else {
            for (a, l) in self.acc.iter_mut().zip(&self.te) {
                *a = l + alpha * *a;
            }
        }
    }

    /// Keep the rate rows D Γ^{k+1} of `output_rows` (start: also as the previous step's), form
    /// the loads from `output_rows` and the previous rate rows, store Γ_TE.
    #[inline(always)]
    fn end_step(&mut self, start: bool) {
        let pre = &*self.pre;
        let (da, nd, ns) = (pre.rate_at, pre.nd, pre.lat.ns);
        std::mem::swap(&mut self.rate_rows_old, &mut self.rate_rows);
        self.rate_rows
            .copy_from_slice(&self.output_rows[da..da + nd]);
        if start {
            self.rate_rows_old.copy_from_slice(&self.rate_rows);
        }
        let rho_u = self.density * self.speed;
        match pre.outputs() {
            AeroOutputs::Modal => {
                // Q_m = ρU [E_m Γ^{k+1} − F̂_m Γ^k] (and the lift row m = n)
                for m in 0..=pre.n {
                    self.loads[m] = rho_u * (self.output_rows[m] - self.rate_rows_old[m]);
                }
            }
            AeroOutputs::Stations => {
                // f_i = ρU [2 S_i^{k+1} − S_{i−1}^{k+1} − S_i^k].
                let mut lift = 0.0;
                let mut up = 0.0;
                for i in 0..nd {
                    let s = self.output_rows[i];
                    let f = rho_u * ((2.0 * s - up) - self.rate_rows_old[i]);
                    self.loads[i] = f;
                    lift += f;
                    up = s;
                }
                self.loads[nd] = lift;
            }
        }
        self.te
            .copy_from_slice(&self.output_rows[pre.te_at..pre.te_at + ns]);
    }

    /// output_rows = U ZΦ′ q + ZΦ q̇ (modal form; nothing on a station-form model).
    #[inline(always)]
    fn modal_inputs(&mut self, q: &[f64], qdot: &[f64]) {
        let pre = &*self.pre;
        let InputRows::Modal { z_slope, z_phi } = &pre.inputs else {
            return;
        };
        let (n, nr) = (pre.n, pre.nr);
        let u = self.speed;
        // modes beyond the given q or q̇ count as 0
        let full = q.len() >= n && qdot.len() >= n;
        let get = |v: &[f64], m: usize| v.get(m).copied().unwrap_or(0.0);
        for ((zs, zp), out) in z_slope
            .chunks_exact(n.max(1))
            .zip(z_phi.chunks_exact(n.max(1)))
            .zip(&mut self.output_rows[..nr])
        {
            let mut s = 0.0;
            if full {
                for (((&zs, &zp), &q), &qd) in zs.iter().zip(zp).zip(&q[..n]).zip(&qdot[..n]) {
                    s += u * zs * q + zp * qd;
                }
            } else {
                for m in 0..n {
                    s += u * zs[m] * get(q, m) + zp[m] * get(qdot, m);
                }
            }
            *out = s;
        }
    }

    /// output_rows = Z_S B w (station form, `w` has N_x entries; nothing on a modal-form model).
    #[inline(always)]
    fn station_inputs(&mut self, w: &[f64]) {
        let InputRows::Stations { z_downwash } = &self.pre.inputs else {
            return;
        };
        crate::numeric::matrix_rows_with(self.arch, z_downwash, w, &mut self.output_rows, false);
    }

    /// output_rows −= M_w Γw (current wake).
    #[inline(always)]
    fn subtract_wake(&mut self) {
        let pre = &*self.pre;
        let (ns, nw) = (pre.lat.ns, pre.lat.nw);
        // Gather the wake in logical row order (two copies out of the ring buffer), then one
        // contiguous dot product per output row.
        let g = &mut self.gather;
        let w = (nw - 1) * ns;
        let h = self.head * ns;
        g[..w - h].copy_from_slice(&self.ring[h..]);
        g[w - h..w].copy_from_slice(&self.ring[..h]);
        g[w..].copy_from_slice(&self.acc);
        crate::numeric::matrix_rows_with(self.arch, &pre.mw, g, &mut self.output_rows, true);
    }

    /// Generalised forces Q_k of the last step (n entries, N; empty in the station form).
    pub fn forces(&self) -> &[f64] {
        match self.pre.outputs() {
            AeroOutputs::Modal => &self.loads[..self.pre.n],
            AeroOutputs::Stations => &[],
        }
    }

    /// Row forces f_i of the last step (N_x entries, N, at the load stations; empty in the
    /// modal form).
    pub fn row_forces(&self) -> &[f64] {
        match self.pre.outputs() {
            AeroOutputs::Modal => &[],
            AeroOutputs::Stations => &self.loads[..self.pre.nl],
        }
    }

    /// Total lift of the last step (upward, N); Σ_i f_i in the station form.
    pub fn lift(&self) -> f64 {
        self.loads[self.pre.nl]
    }

    /// Change U (finite, > 0): Δt = Δx/U; the wake keeps every row's circulation and position
    /// (see the module docs). The loads and lift of the last step are left as they were.
    pub fn set_speed(&mut self, speed: f64) -> Result<(), AeroError> {
        check_speed(speed)?;
        self.speed = speed;
        Ok(())
    }

    /// Length of [`AeroModel::state`]: N_w N_s + N_s + 3(n + 1) (modal) or
    /// N_w N_s + N_s + 3 N_x + 1 (stations).
    pub fn state_len(&self) -> usize {
        self.linear_state_len() + self.pre.nl + 1
    }

    /// Length of the linear-system state (a prefix of [`AeroModel::state`]).
    pub fn linear_state_len(&self) -> usize {
        let (ns, nw) = (self.pre.lat.ns, self.pre.lat.nw);
        nw * ns + ns + 2 * self.pre.nd
    }

    /// The aerodynamic memory (U is not part of it: restore the speed with `set_speed`),
    /// independent of the ring-buffer position:
    ///
    /// - modal form: [wake rows 0..N_w−1 (N_s each, last = accumulator); Γ_TE (N_s);
    ///   F̂Γ^k (n+1); F̂Γ^{k−1} (n+1); Q_k (n); lift_k];
    /// - station form: [wake rows 0..N_w−1 (N_s each, last = accumulator); Γ_TE (N_s);
    ///   S^k (N_x); S^{k−1} (N_x); f_k (N_x); lift_k], with S_i = Σ_s Δy_s Γ_is in m²/s.
    pub fn state(&self) -> Vec<f64> {
        let (ns, nw) = (self.pre.lat.ns, self.pre.lat.nw);
        let mut s = Vec::with_capacity(self.state_len());
        if nw >= 2 {
            let slots = nw - 1;
            for k in 0..slots {
                let slot = (self.head + k) % slots;
                s.extend_from_slice(&self.ring[slot * ns..(slot + 1) * ns]);
            }
        }
        s.extend_from_slice(&self.acc);
        s.extend_from_slice(&self.te);
        s.extend_from_slice(&self.rate_rows);
        s.extend_from_slice(&self.rate_rows_old);
        s.extend_from_slice(&self.loads);
        s
    }

    /// Restore a state from [`AeroModel::state`] (same lattice, form and mode count).
    pub fn set_state(&mut self, s: &[f64]) -> Result<(), AeroError> {
        check_state(s, self.state_len())?;
        let w = self.ring.len();
        self.ring.copy_from_slice(&s[..w]);
        self.head = 0;
        let mut o = w;
        let mut take = |dst: &mut [f64]| {
            dst.copy_from_slice(&s[o..o + dst.len()]);
            o += dst.len();
        };
        take(&mut self.acc);
        take(&mut self.te);
        take(&mut self.rate_rows);
        take(&mut self.rate_rows_old);
        take(&mut self.loads);
        debug_assert_eq!(o, self.state_len());
        Ok(())
    }

    /// The exact linear discrete-time system of the model's form at the current U: of
    /// [`AeroModel::advance`] (y = [q; q̇], outputs Q) or of [`AeroModel::advance_stations`]
    /// (y = w, outputs the row forces f).
    pub fn linear_system(&self) -> DiscreteAero {
        let pre = &*self.pre;
        let (nr, ns, nw, nd) = (pre.nr, pre.lat.ns, pre.lat.nw, pre.nd);
        let na = self.linear_state_len();
        // state offsets: Γ_TE, D Γ^k, D Γ^{k−1}
        let (o_te, o_d, o_dold) = (nw * ns, nw * ns + ns, nw * ns + ns + nd);
        let alpha = pre.relaxation;
        // P: Γw^{k+1} = P a_k.
        let nwake = nw * ns;
        let mut p = Mat::<f64>::zeros(nwake, na);
        for s in 0..ns {
            if nw >= 2 {
                p[(s, o_te + s)] = 1.0;
                for r in 1..nw - 1 {
                    p[(r * ns + s, (r - 1) * ns + s)] = 1.0;
                }
                p[((nw - 1) * ns + s, (nw - 2) * ns + s)] = 1.0;
            } else {
                p[(s, o_te + s)] = 1.0;
            }
            p[((nw - 1) * ns + s, (nw - 1) * ns + s)] += alpha;
        }
        // M_w as a dense r × (N_w N_s) matrix.
        let mw = Mat::<f64>::from_fn(nr, nwake, |r, c| pre.mw[r * nwake + c]);
        let mwp = &mw * &p;
        let u = self.speed;
        // Input matrix of the output rows: G Γ^{k+1} = M_y y − M_w Γw.
        let my = match &pre.inputs {
            InputRows::Modal { z_slope, z_phi } => {
                let n = pre.n;
                Mat::<f64>::from_fn(nr, 2 * n, |r, c| {
                    if c < n {
                        u * z_slope[r * n + c]
                    } else {
                        z_phi[r * n + c - n]
                    }
                })
            }
            InputRows::Stations { z_downwash } => {
                let nx = pre.lat.nx;
                Mat::<f64>::from_fn(nr, nx, |r, c| z_downwash[r * nx + c])
            }
        };
        let ny = my.ncols();
        let mut a = Mat::<f64>::zeros(na, na);
        let mut b = Mat::<f64>::zeros(na, ny);
        for i in 0..nwake {
            for j in 0..na {
                a[(i, j)] = p[(i, j)];
            }
        }
        // TE rows and rate rows.
        for (row_a, row_out) in (o_te..o_te + ns)
            .zip(pre.te_at..pre.te_at + ns)
            .chain((o_d..o_d + nd).zip(pre.rate_at..pre.rate_at + nd))
        {
            for j in 0..na {
                a[(row_a, j)] = -mwp[(row_out, j)];
            }
            for j in 0..ny {
                b[(row_a, j)] = my[(row_out, j)];
            }
        }
        for m in 0..nd {
            a[(o_dold + m, o_d + m)] = 1.0;
        }
        // Load l = ρU (Σ_r e_lr (G Γ)_r − (D Γ^{k−1})_l) with e = I (modal: the E rows) or
        // e = 2I − (shift by one row) (stations: 2S_i − S_{i−1}).
        let rho_u = self.density * u;
        let nl = pre.nl;
        let e = |l: usize, r: usize| -> f64 {
            match pre.outputs() {
                AeroOutputs::Modal => {
                    if l == r {
                        1.0
                    } else {
                        0.0
                    }
                }
                AeroOutputs::Stations => {
                    if l == r {
                        2.0
                    } else if l == r + 1 {
                        -1.0
                    } else {
                        0.0
                    }
                }
            }
        };
        let mut c = Mat::<f64>::zeros(nl, na);
        let mut d = Mat::<f64>::zeros(nl, ny);
        for l in 0..nl {
            for r in l.saturating_sub(1)..=l {
                let coef = e(l, r);
                if coef == 0.0 {
                    continue;
                }
                for j in 0..nwake {
                    c[(l, j)] -= rho_u * coef * mw[(r, j)];
                }
                for j in 0..ny {
                    d[(l, j)] += rho_u * coef * my[(r, j)];
                }
            }
            c[(l, o_dold + l)] = -rho_u;
        }
        DiscreteAero {
            a,
            b,
            c,
            d,
            time_step: self.time_step(),
        }
    }

    /// Steady loads for a frozen shape q (q̇ = 0) with the converged (semi-infinite, constant
    /// strength) wake: returns (Q (n), lift) in N. Uses the same lattice and kernels with the TE
    /// rings' wakes replaced by semi-infinite horseshoe legs.
    pub fn steady(&self, modes: &dyn ModeShapes, q: &[f64]) -> Result<(Vec<f64>, f64), AeroError> {
        let (g, _) = steady_circulation(&self.pre.lat, modes, q, self.speed)?;
        let lat = &self.pre.lat;
        let n = modes.count();
        let mut qf = vec![0.0; n];
        let mut lift = 0.0;
        for i in 0..lat.nx {
            let (phi, _) = modes.shapes(lat.x_vortex(i));
            for s in 0..lat.ns {
                let gam = g[i * lat.ns + s] - if i > 0 { g[(i - 1) * lat.ns + s] } else { 0.0 };
                let f = self.density * self.speed * gam * lat.sym_width(s);
                lift += f;
                for m in 0..n {
                    qf[m] += f * phi[m];
                }
            }
        }
        Ok((qf, lift))
    }
}

/// Steady symmetric circulation (index i·N_s + s) and the chordwise load-point positions for
/// shape q at speed U.
pub fn steady_circulation(
    lat: &Lattice,
    modes: &dyn ModeShapes,
    q: &[f64],
    speed: f64,
) -> Result<(Vec<f64>, Vec<f64>), AeroError> {
    let col = lat.sym_colloc();
    let nc = col.len();
    let ns = lat.ns;
    let mut a = Mat::<f64>::zeros(nc, nc);
    for (r, &(_, px, py)) in col.iter().enumerate() {
        for i in 0..lat.nx {
            for s in 0..ns {
                let xa = lat.x_vortex(i);
                let v = if i + 1 == lat.nx {
                    let j2 = lat.ny - 1 - s;
                    let mut v = lat.semi_infinite_ring(xa, s, px, py);
                    if j2 != s {
                        v += lat.semi_infinite_ring(xa, j2, px, py);
                    }
                    v
                } else {
                    lat.sym_ring(xa, lat.x_vortex(i + 1), s, px, py)
                };
                a[(r, i * ns + s)] = v;
            }
        }
    }
    let mut w = Mat::<f64>::zeros(nc, 1);
    for (r, &(_, px, _)) in col.iter().enumerate() {
        let (_, slope) = modes.shapes(px);
        w[(r, 0)] = speed * slope.iter().zip(q).map(|(a, b)| a * b).sum::<f64>();
    }
    let lu = a.partial_piv_lu();
    let g = lu.solve(&w);
    let v: Vec<f64> = (0..nc).map(|r| g[(r, 0)]).collect();
    if v.iter().any(|x| !x.is_finite()) {
        return Err(AeroError::Singular {
            reason: "steady solve gave non-finite circulation".into(),
        });
    }
    Ok((v, (0..lat.nx).map(|i| lat.x_vortex(i)).collect()))
}

/// Influence matrices of the symmetric lattice: plate on plate (N_c × N_c) and wake on plate
/// (N_c × N_w N_s), N_c = N_x N_s, wake column k·N_s + s.
///
/// Every ring, plate row m < N_x or wake row k (m = N_x + k, its leading segment at
/// L + (k + ¼)Δx = (m + ¼)Δx), spans Δx, and the collocation points of row i sit at
/// (i + ¾)Δx: the influence of ring row m on collocation row i depends on i − m only. It is
/// evaluated once per offset i − m (2N_x + N_w − 1 of them, at the pair of rows nearest the
/// clamp) and strip pair, instead of once per pair of rows.
pub fn symmetric_influence(lat: &Lattice) -> (Mat<f64>, Mat<f64>) {
    let (nx, ns, nw) = (lat.nx, lat.ns, lat.nw);
    let nc = nx * ns;
    let rows = nx + nw;
    // ring row m: (leading, trailing) x
    let span = |m: usize| {
        if m < nx {
            (lat.x_vortex(m), lat.x_vortex(m + 1))
        } else {
            (lat.x_wake(m - nx), lat.x_wake(m - nx + 1))
        }
    };
    // offset index o = i − m + rows − 1 ∈ [0, nx + rows − 1); table[(o ns + s′) ns + s]
    let offsets = nx + rows - 1;
    let mut table = vec![0.0; offsets * ns * ns];
    for o in 0..offsets {
        let (i, m) = if o + 1 >= rows {
            (o + 1 - rows, 0)
        } else {
            (0, rows - 1 - o)
        };
        let (xa, xb) = span(m);
        let px = lat.x_colloc(i);
        for sp in 0..ns {
            let py = lat.y_colloc(sp);
            for s in 0..ns {
                table[(o * ns + sp) * ns + s] = lat.sym_ring(xa, xb, s, px, py);
            }
        }
    }
    let at = |r: usize, m: usize, s: usize| {
        let (i, sp) = (r / ns, r % ns);
        table[((i + rows - 1 - m) * ns + sp) * ns + s]
    };
    let app = Mat::<f64>::from_fn(nc, nc, |r, c| at(r, c / ns, c % ns));
    let apw = Mat::<f64>::from_fn(nc, nw * ns, |r, c| at(r, nx + c / ns, c % ns));
    (app, apw)
}

/// Z = G A_pp⁻¹ for the output rows whose transpose is `gt` (N_c × r), with a residual check:
/// returns Zᵀ (N_c × r).
fn solve_rows(app: &Mat<f64>, gt: &Mat<f64>) -> Result<Mat<f64>, AeroError> {
    let (nc, nr) = (gt.nrows(), gt.ncols());
    let lu = app.partial_piv_lu();
    let zt = lu.solve_transpose(gt); // A⁻ᵀ Gᵀ = (G A⁻¹)ᵀ, N_c × r
    if (0..nc).any(|i| (0..nr).any(|j| !zt[(i, j)].is_finite())) {
        return Err(AeroError::Singular {
            reason: format!("{nc} plate unknowns"),
        });
    }
    // Residual check of the transposed solve.
    let res = app.transpose() * &zt - gt;
    let scale = gt.norm_max().max(f64::MIN_POSITIVE);
    if res.norm_max() > 1e-8 * scale * (1.0 + zt.norm_max() * app.norm_max()) {
        return Err(AeroError::Singular {
            reason: format!("residual {:e}", res.norm_max()),
        });
    }
    Ok(zt)
}

/// M_w = Z A_pw, r × N_w N_s row-major.
fn wake_rows(zt: &Mat<f64>, apw: &Mat<f64>) -> Vec<f64> {
    let mwt = zt.transpose() * apw; // r × N_w N_s
    let (nr, len) = (mwt.nrows(), mwt.ncols());
    let mut mw = vec![0.0; nr * len];
    for r in 0..nr {
        for c in 0..len {
            mw[r * len + c] = mwt[(r, c)];
        }
    }
    mw
}

/// The modes' beam must be the plate: the same length to 1e-9.
fn check_modes_length(length: f64, modes_length: f64) -> Result<(), AeroError> {
    if (modes_length - length).abs() > 1e-9 * length || modes_length.is_nan() {
        return Err(AeroError::LengthMismatch {
            length,
            modes_length,
        });
    }
    Ok(())
}

/// The modal form's precomputation from the lattice's influence matrices (A_pp, A_pw) of
/// [`symmetric_influence`].
fn precompute_modal<S: ModeShapes + ?Sized>(
    lat: Lattice,
    (app, apw): &(Mat<f64>, Mat<f64>),
    modes: &S,
    relaxation: f64,
) -> Result<Pre, AeroError> {
    let n = modes.count();
    let (nx, ns) = (lat.nx, lat.ns);
    let nc = nx * ns;
    let nr = 2 * (n + 1) + ns;
    // Shapes at load points (¼) and collocation points (¾).
    let at_v: Vec<Vec<f64>> = (0..nx)
        .map(|i| {
            let mut p = modes.shapes(lat.x_vortex(i)).0;
            p.push(1.0); // lift row
            p
        })
        .collect();
    let at_c: Vec<(Vec<f64>, Vec<f64>)> = (0..nx).map(|i| modes.shapes(lat.x_colloc(i))).collect();
    // Gᵀ (N_c × r).
    let mut gt = Mat::<f64>::zeros(nc, nr);
    for i in 0..nx {
        for s in 0..ns {
            let c = i * ns + s;
            let wdt = lat.sym_width(s);
            for m in 0..=n {
                let next = if i + 1 < nx { at_v[i + 1][m] } else { 0.0 };
                gt[(c, m)] = wdt * (2.0 * at_v[i][m] - next);
                gt[(c, n + 1 + m)] = wdt * at_v[i][m];
            }
            if i + 1 == nx {
                gt[(c, 2 * n + 2 + s)] = 1.0;
            }
        }
    }
    let zt = solve_rows(app, &gt)?;
    let mut z_slope = vec![0.0; nr * n];
    let mut z_phi = vec![0.0; nr * n];
    for r in 0..nr {
        for i in 0..nx {
            for s in 0..ns {
                let z = zt[(i * ns + s, r)];
                for m in 0..n {
                    z_slope[r * n + m] += z * at_c[i].1[m];
                    z_phi[r * n + m] += z * at_c[i].0[m];
                }
            }
        }
    }
    let mw = wake_rows(&zt, apw);
    Ok(Pre {
        n,
        nr,
        rate_at: n + 1,
        nd: n + 1,
        te_at: 2 * n + 2,
        nl: n,
        inputs: InputRows::Modal { z_slope, z_phi },
        mw,
        relaxation,
        x_col: (0..nx).map(|i| lat.x_colloc(i)).collect(),
        x_load: (0..nx).map(|i| lat.x_vortex(i)).collect(),
        lat,
    })
}

/// The station form: output rows S_i = Σ_s Δy_s Γ_is (N_x) and the TE strips (N_s); input
/// matrix Z B with (B w)_{is} = w_i.
fn precompute_stations(
    lat: Lattice,
    (app, apw): &(Mat<f64>, Mat<f64>),
    relaxation: f64,
) -> Result<Pre, AeroError> {
    let (nx, ns) = (lat.nx, lat.ns);
    let nc = nx * ns;
    let nr = nx + ns;
    let mut gt = Mat::<f64>::zeros(nc, nr);
    for i in 0..nx {
        for s in 0..ns {
            let c = i * ns + s;
            gt[(c, i)] = lat.sym_width(s);
            if i + 1 == nx {
                gt[(c, nx + s)] = 1.0;
            }
        }
    }
    let zt = solve_rows(app, &gt)?;
    let mut z_downwash = vec![0.0; nr * nx];
    for r in 0..nr {
        for i in 0..nx {
            z_downwash[r * nx + i] = (0..ns).map(|s| zt[(i * ns + s, r)]).sum();
        }
    }
    let mw = wake_rows(&zt, apw);
    Ok(Pre {
        n: 0,
        nr,
        rate_at: 0,
        nd: nx,
        te_at: nx,
        nl: nx,
        inputs: InputRows::Stations { z_downwash },
        mw,
        relaxation,
        x_col: (0..nx).map(|i| lat.x_colloc(i)).collect(),
        x_load: (0..nx).map(|i| lat.x_vortex(i)).collect(),
        lat,
    })
}
