//! The coupled modal + electric system and its RK4 integrator.
//!
//! Equations of motion (docs/model.md §2–§4), from Lagrange's equations in the modal coordinates
//! q of tip-normalised modes φ_i (φ_i(L) = 1) with generalised masses M_i:
//!
//! ```text
//! M(q) q̈ = F(t) a_y(x_f; q) + Q − C q̇ − K (q − q₀) − f(q, q̇) − Σ_m Θ_m V_m ∂g_m/∂q
//! K = diag(M_i ω_i²),   C = diag(2ζ ω_i M_i)
//! ```
//!
//! plus the port equations of [`crate::electric`]. The mass matrix M(q), the nonlinear forces f and
//! the kinematics come from the large-amplitude beam
//! ([`crate::structure::large_amplitude::LargeAmplitudeBeam`]):
//!
//! - the exact beam (default): M_ij = ∫ m a_i·a_j ds, f_i = ∫ m a_i·c ds (+ point masses), plus
//!   the bending forces of a curved cross-section; the shaker acts through a_y(x_f; q), the
//!   aerodynamic and drag loads along the deformed normal;
//! - the cubic beam: M = diag(M_i) + N(q), N_il = Σ_jk M_ijkl q_j q_k,
//!   f = F^BN(q) + Σ_jkl M_ijkl q_j q̇_k q̇_l (with `nonlinear.inertia = printed` the extra term
//!   Σ_jkl M_ijkl q̇_j q_k q̇_l of the paper's eq. 9, which breaks energy conservation), a_y = φ.
//!
//! M(q) is factorised (Cholesky) at every RK4 stage; a non-positive pivot stops the run as a
//! divergence.
//!
//! Energy: E = T(q, q̇) + ½ Σ M_i ω_i² (q_i − q₀_i)² + V_nl(q) + ½ Σ C_m V_m² obeys
//! dE/dt = F ẏ(x_f) + Q·q̇ − q̇ᵀC q̇ − Σ V²/R − Σ V i (voltage-port mode; current-port mode
//! below), with the drag's power one of the Q·q̇ terms. The [`EnergyLedger`] integrates each
//! power with the same RK4 steps, so its residual measures the integrator's error.
//!
//! # Port modes
//!
//! In voltage-port mode ([`PortMode::Voltage`]) the sheet voltages are states (one per parallel
//! port, one per sheet of a series port). In current-port mode ([`PortMode::Current`]) the host
//! imposes the terminal voltage V of each port and holds the port capacitance; the FMU has no
//! electric states and returns the port's Norton source current. A parallel port has V_m = p_m V
//! and the source Σ p_m Θ_m ġ_m.
//!
//! **Series ports in current-port mode.** The sheets of a string carry one current I (leaving
//! the terminals), `C_m V̇_m = Θ_m ġ_m − p_m I`, V = Σ p_m V_m, so every
//! u_m = p_m (Θ_m g_m − C_m V_m) obeys u̇_m = I: the u_m differ only by constants, the charges
//! left on the string's internal nodes. With 1/C_eq = Σ 1/C_m, the C_eq-weighted mean
//! ū = C_eq Σ u_m / C_m and the offsets d_m = u_m − ū (Σ d_m / C_m = 0, constant), and
//! S = Σ_j p_j Θ_j g_j / C_j (the open-circuit voltage), one finds V = S − ū / C_eq, hence
//!
//! ```text
//! ū = C_eq (S − V),   V_m = (Θ_m g_m − p_m (C_eq (S − V) + d_m)) / C_m,
//! I = C_eq Ṡ − C_eq V̇ = C_eq Σ_j p_j Θ_j ġ_j / C_j − C_eq V̇:
//! ```
//!
//! the host sees a Norton source C_eq Σ p_j Θ_j ġ_j / C_j in parallel with C_eq
//! ([`PortInfo::capacitance`], the FMU's `port[k].C`), and the sheet voltages the structure
//! feels are algebraic in V and g — no extra states. Here g_m = G(s_aft) − G(s_fore) at the sheet's edge slopes s, G(s) = s + s³/6 with
//! `nonlinear.electric = on` (G(s) = s otherwise), whose rate is the (1 + s²/2) ṡ of
//! [`crate::electric`]. The offsets d_m are fixed by the initial state: V_m = 0 at t = 0 (as in
//! voltage mode), so d_m = p_m Θ_m g_m(q₀) − C_eq S(q₀), zero for a string starting at rest or
//! of identical sheets bent alike (a patch pair); [`Simulator::set_modal_state`] recomputes them
//! so that the sheet voltages stay what they were, as the voltage-mode states do.
//!
//! Energy in current-port mode: the host holds ½ C_eq V² (and the Norton current's power
//! V·i_src reaches it); the FMU keeps the energy of the internal distribution
//!
//! ```text
//! E_int = ½ Σ C_m V_m² − ½ C_eq V² = ½ Σ_m (C_m V_m − p_m C_eq V)² / C_m
//!       = ½ Σ_m (Θ_m g_m − p_m (C_eq S + d_m))² / C_m,
//! ```
//!
//! a function of q alone (so a jump of the host's V at a communication point changes nothing
//! in it), with dE_int/dt = Σ Θ_m V_m ġ_m − V C_eq Ṡ. It is the ledger's electric energy in
//! current mode (zero for parallel ports), and with host power V·(C_eq Ṡ − V/R) and load
//! power V²/R the ledger closes to the integrator's precision.
//!
//! Time marching: classical RK4 with steps no longer than `simulation.max_time_step`, landing
//! exactly on every requested time.
#![allow(clippy::needless_range_loop)] // index loops mirror the equations' sums

mod integrator;
mod ledger;
mod rhs;
mod state;

pub use ledger::EnergyLedger;
pub use state::SimState;

use crate::aero::deforming::DeformingLattice;
use crate::aero::unsteady::UnsteadyLattice;
use crate::aero::{AeroError, AeroModel};
use crate::electric::{self, PortInfo, SheetElectric};
use crate::spec::{AeroKinematics, BeamKinematics, LatticeMotion, ModelDefinition, Switch, Wiring};
use crate::structure::cross_section::{CrossSection, SectionCurvature};
use crate::structure::cubic::{CubicBeam, CubicSwitches};
use crate::structure::exact::{ExactBeam, StationRows};
use crate::structure::large_amplitude::{BendingMeasure, LargeAmplitudeBeam};
use crate::structure::{ModeSet, NonlinearCoefficients, StructureError};
use integrator::AeroClock;
use rhs::Dynamics;
use sha2::Digest;
use state::{Inputs, LEDGER, Work};
use std::sync::Arc;

/// Errors building a coupled model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// The structural model could not be built.
    #[error(transparent)]
    Structure(#[from] StructureError),
    /// The aerodynamic model could not be built.
    #[error(transparent)]
    Aero(#[from] AeroError),
    /// A feature combination that is not supported.
    #[error("{0}")]
    Unsupported(String),
}

/// Errors while marching or setting inputs.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// An input value is outside its range.
    #[error("{name} = {value}: expected {expected}")]
    InvalidInput {
        name: String,
        value: f64,
        expected: String,
    },
    /// The response left the model's range; the state is left at the last good step.
    #[error("{kind}: diverged at t = {time:.6} s, |w_tip|/L = {tip_ratio:.4} ({reason})")]
    Diverged {
        time: f64,
        tip_ratio: f64,
        reason: String,
        /// Unbounded growth, or a bounded state outside the flat lattice's range.
        kind: ResponseKind,
    },
    /// A serialized state that does not belong to this model.
    #[error("cannot restore state: {reason}")]
    BadState { reason: String },
}

/// Why a run stopped: the response grew without bound, or it left the range in which the
/// model is physical (the flat vortex lattice past `aero.max_rotation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ResponseKind {
    /// State not finite or past `simulation.max_tip_deflection_ratio`.
    #[default]
    Unbounded,
    /// |θ| at a collocation station beyond `aero.max_rotation`.
    Unphysical,
}

impl std::fmt::Display for ResponseKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ResponseKind::Unbounded => "no bounded response",
            ResponseKind::Unphysical => "no physical response",
        })
    }
}

/// The lattice's stations on the beam (the exact coupling).
#[derive(Debug, Clone)]
struct AeroStations {
    /// Collocation stations (downwash).
    collocation: StationRows,
    /// Load stations (row forces).
    load: StationRows,
    /// The deforming lattice's vertex stations: the load stations and the trailing edge s = L.
    vertices: Option<StationRows>,
}

/// How the host is connected to a port.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PortMode {
    /// The FMU integrates the sheet capacitance: input host current i (A), output voltage V.
    #[default]
    Voltage,
    /// The host holds the port capacitance: input voltage V (V), output the Norton source
    /// current minus the built-in load's V/R (A): Σ p_m Θ_m ġ_m (parallel) or
    /// C_eq Σ p_m Θ_m ġ_m / C_m (series; see the module doc).
    Current,
}

/// Distinct sheet-edge position with the slopes of all modes there.
#[derive(Debug, Clone)]
struct EdgePoint {
    slope: Vec<f64>,
}

/// Sheet coupling data referencing edge points.
#[derive(Debug, Clone)]
struct SheetLink {
    fore: usize,
    aft: usize,
    coupling: f64,
}

/// The immutable part of the model: modes, coefficients, sheets and ports.
#[derive(Debug, Clone)]
pub struct CoupledModel {
    def: ModelDefinition,
    modes: ModeSet,
    /// The cubic model's coefficients, computed when first asked for (the exact beam does not
    /// need them: a millisecond saved on every model build).
    coefficients: std::sync::OnceLock<NonlinearCoefficients>,
    sheets: Vec<SheetElectric>,
    ports: Vec<PortInfo>,
    edges: Vec<EdgePoint>,
    links: Vec<SheetLink>,
    shaker_phi: Vec<f64>,
    damping: Vec<f64>,
    stiffness: Vec<f64>,
    hash: u64,
    /// The large-amplitude beam (`structure.kinematics`).
    beam: LargeAmplitudeBeam,
    /// The lattice's stations on the beam, present with the exact coupling.
    stations: Option<AeroStations>,
    /// Stress-free modal offsets q₀ (tip offsets of `structure.initial_shape.modal`), m.
    rest_shape: Vec<f64>,
    /// ½ ρ C_d b of the cross-flow drag, kg/m² (0: off).
    drag_factor: f64,
    /// Flat per-sheet data when every port is a parallel group (the common case's fast path).
    parallel_ports: Option<ParallelPorts>,
    /// The vortex lattice with its U-independent precomputation (at U = 1 m/s) in modal form
    /// (linearisation, linear coupling); each simulator clones it and sets its own U.
    aero: AeroModel,
    /// The same lattice in station form, for the exact coupling.
    aero_stations: Option<AeroModel>,
    /// The deforming lattice (`aero.lattice = "deforming"`, at U = 1 m/s), which the
    /// simulators run instead of the station form.
    deforming: Option<DeformingLattice>,
    /// The CPU's vector instruction set, detected once: the right-hand side is compiled for it.
    arch: pulp::Arch,
}

/// The electric coupling as one dense map when all ports are parallel groups without bridges
/// (V_m = p_m V_{port(m)}): it gives the edge charges from the port voltages and, transposed,
/// the ports' source currents Σ p_m Θ_m ġ_m from the edge slope rates.
#[derive(Debug, Clone)]
struct ParallelPorts {
    inverse_capacitance: Vec<f64>,
    /// B, edges × ports row-major: B_ek = Σ ±p_m Θ_m over the sheets m of port k whose aft (+)
    /// or fore (−) edge is e. The edge charges are Σ_k B_ek V_k (C) and the port source currents
    /// Σ_e B_ek Ġ_e (A): the same coupling Θ turns voltage into force and bending rate into
    /// current.
    coupling_map: Vec<f64>,
    /// With a bending measure linear in the edge slopes (G(s) = s: the exact beam, or the cubic
    /// beam with `nonlinear.electric = off`), the map folded onto the modes, n × ports
    /// mode-major: χ_ik = Σ_e φ′_i(s_e) B_ek, port k's [`CoupledModel::port_modal_coupling`]
    /// (N/V, and C/m for the currents), so the electric force is −Σ_k χ_ik V_k and the source
    /// current Σ_i χ_ik q̇_i; `None` otherwise.
    modal_map: Option<Vec<f64>>,
}

/// [`CoupledModel::port_modal_coupling`] of port p: χ_i = Σ_m w_m p_m Θ_m (φ′_i(s_aft) −
/// φ′_i(s_fore)), w_m = 1 (parallel) or C_eq/C_m (series).
fn port_modal_coupling(
    p: &PortInfo,
    links: &[SheetLink],
    edges: &[EdgePoint],
    sheets: &[SheetElectric],
) -> Vec<f64> {
    let n = edges.first().map_or(0, |e| e.slope.len());
    let mut out = vec![0.0; n];
    for m in &p.members {
        let link = &links[m.sheet];
        // Norton weight: the series string's short-circuit current is C_eq Σ p Θ ġ / C_m
        let weight = match p.wiring {
            Wiring::Parallel => 1.0,
            Wiring::Series => p.capacitance / sheets[m.sheet].capacitance,
        };
        for (i, o) in out.iter_mut().enumerate() {
            *o += weight
                * m.polarity
                * link.coupling
                * (edges[link.aft].slope[i] - edges[link.fore].slope[i]);
        }
    }
    out
}

impl ParallelPorts {
    fn new(
        ports: &[PortInfo],
        links: &[SheetLink],
        edges: &[EdgePoint],
        sheets: &[SheetElectric],
        measure: BendingMeasure,
    ) -> Option<Self> {
        if ports
            .iter()
            .any(|p| p.wiring != Wiring::Parallel || p.bridge.is_some())
        {
            return None;
        }
        let ns = links.len();
        let np = ports.len();
        let ne = links
            .iter()
            .map(|l| l.fore.max(l.aft) + 1)
            .max()
            .unwrap_or(0);
        let mut assigned = vec![false; ns];
        let mut pp = ParallelPorts {
            inverse_capacitance: ports.iter().map(|p| 1.0 / p.capacitance).collect(),
            coupling_map: vec![0.0; ne * np],
            modal_map: None,
        };
        for (k, p) in ports.iter().enumerate() {
            for m in &p.members {
                let link = &links[m.sheet];
                let ptheta = m.polarity * link.coupling;
                assigned[m.sheet] = true;
                // V_m = p_m V_k; the sheet's charge Θ_m V_m enters its aft edge +, fore edge −,
                // and ġ_m = Ġ_aft − Ġ_fore
                pp.coupling_map[link.aft * np + k] += ptheta;
                pp.coupling_map[link.fore * np + k] -= ptheta;
            }
        }
        // sheets in no port (cannot happen for validated definitions) disable the fast path
        if assigned.contains(&false) {
            return None;
        }
        if measure == BendingMeasure::Linear {
            // χ mode-major: column k is port k's modal coupling
            let n = edges.first().map_or(0, |e| e.slope.len());
            let mut chi = vec![0.0; n * np];
            for (k, p) in ports.iter().enumerate() {
                let col = port_modal_coupling(p, links, edges, sheets);
                for (i, c) in col.into_iter().enumerate() {
                    chi[i * np + k] = c;
                }
            }
            pp.modal_map = Some(chi);
        }
        Some(pp)
    }
}

impl CoupledModel {
    /// Build modes, nonlinear coefficients, sheets and ports of a definition.
    pub fn new(def: &ModelDefinition) -> Result<Self, BuildError> {
        let modes = ModeSet::from_definition(def)?;
        let modes_for_aero = modes.clone();
        let coefficients = std::sync::OnceLock::new();
        let sheets = electric::sheets(def);
        let ports = electric::ports(def, &sheets);
        let l = def.substrate.length;
        let mut xs: Vec<f64> = Vec::new();
        let mut links = Vec::new();
        let mut find = |x: f64| -> usize {
            match xs.iter().position(|&p| (p - x).abs() <= 1e-12 * l) {
                Some(i) => i,
                None => {
                    xs.push(x);
                    xs.len() - 1
                }
            }
        };
        for s in &sheets {
            let fore = find(s.fore);
            let aft = find(s.aft);
            links.push(SheetLink {
                fore,
                aft,
                coupling: s.coupling,
            });
        }
        let edges: Vec<EdgePoint> = xs
            .iter()
            .map(|&x| EdgePoint {
                slope: modes.eval(x).slope,
            })
            .collect();
        let shaker_phi = modes.eval(def.shaker.position).phi;
        let zeta = def.modes.damping;
        let damping = modes
            .omegas
            .iter()
            .zip(&modes.generalized_masses)
            .map(|(w, m)| 2.0 * zeta * w * m)
            .collect();
        let stiffness = modes
            .omegas
            .iter()
            .zip(&modes.generalized_masses)
            .map(|(w, m)| w * w * m)
            .collect();
        let mut hasher = sha2::Sha256::new();
        hasher.update(env!("CARGO_PKG_VERSION").as_bytes());
        hasher.update(def.to_toml().as_bytes());
        let digest = hasher.finalize();
        let hash = u64::from_le_bytes(digest[..8].try_into().unwrap());
        let exact_coupling = def.structure.kinematics == BeamKinematics::Exact
            && def.aero_kinematics() == AeroKinematics::Exact;
        // the modal form (linearisation, linear coupling) and, for the exact coupling, the
        // station form of the same lattice, at U = 1 m/s
        let (l, b, rho) = (def.substrate.length, def.substrate.width, def.flow.density);
        let (aero, aero_stations) = if exact_coupling {
            let (modal, stations) =
                AeroModel::modal_and_stations(l, b, &def.aero, rho, 1.0, &modes_for_aero)?;
            (modal, Some(stations))
        } else {
            (
                AeroModel::new(l, b, &def.aero, rho, 1.0, &modes_for_aero)?,
                None,
            )
        };
        let drag_factor = 0.5 * def.flow.density * def.drag_coefficient() * def.substrate.width;
        let nodes = def.structure.quadrature_nodes;
        let beam = match def.structure.kinematics {
            BeamKinematics::Exact => {
                let beam = ExactBeam::new(&modes, nodes, def.shaker.position);
                LargeAmplitudeBeam::Exact(match SectionCurvature::of(def) {
                    Some(section) => beam.with_cross_section(CrossSection::new(
                        &modes,
                        section,
                        &def.structure.initial_shape.modal,
                    )),
                    None => beam,
                })
            }
            BeamKinematics::Cubic => LargeAmplitudeBeam::Cubic(CubicBeam::new(
                &modes,
                coefficients.get_or_init(|| NonlinearCoefficients::new(&modes)),
                CubicSwitches {
                    stiffness: def.nonlinear.stiffness == Switch::On,
                    inertia: def.nonlinear.inertia,
                    electric: def.nonlinear.electric == Switch::On,
                },
                def.shaker.position,
                (drag_factor > 0.0).then(|| ExactBeam::new(&modes, nodes, def.shaker.position)),
            )),
        };
        let parallel_ports =
            ParallelPorts::new(&ports, &links, &edges, &sheets, beam.bending_measure());
        let deforming = match (def.aero.lattice, exact_coupling) {
            (LatticeMotion::Deforming, true) => {
                Some(DeformingLattice::new(l, b, &def.aero, rho, 1.0)?)
            }
            _ => None,
        };
        let stations = aero_stations.as_ref().and_then(|st| {
            let vertices = match &deforming {
                Some(_) => {
                    let mut s = st.load_stations().to_vec();
                    s.push(l);
                    Some(beam.stations(&modes, &s)?)
                }
                None => None,
            };
            Some(AeroStations {
                collocation: beam.stations(&modes, st.collocation_stations())?,
                load: beam.stations(&modes, st.load_stations())?,
                vertices,
            })
        });
        let mut rest_shape = vec![0.0; modes.count()];
        for (r, d) in rest_shape
            .iter_mut()
            .zip(&def.structure.initial_shape.modal)
        {
            *r = *d;
        }
        Ok(CoupledModel {
            arch: pulp::Arch::new(),
            beam,
            stations,
            rest_shape,
            drag_factor,
            parallel_ports,
            def: def.clone(),
            modes,
            coefficients,
            sheets,
            ports,
            edges,
            links,
            shaker_phi,
            damping,
            stiffness,
            hash,
            aero,
            aero_stations,
            deforming,
        })
    }

    /// The definition the model was built from.
    pub fn definition(&self) -> &ModelDefinition {
        &self.def
    }
    /// Natural modes.
    pub fn modes(&self) -> &ModeSet {
        &self.modes
    }
    /// Nonlinear modal coefficients.
    pub fn coefficients(&self) -> &NonlinearCoefficients {
        self.coefficients
            .get_or_init(|| NonlinearCoefficients::new(&self.modes))
    }
    /// Sheets' electrical constants.
    pub fn sheets(&self) -> &[SheetElectric] {
        &self.sheets
    }
    /// Ports.
    pub fn ports(&self) -> &[PortInfo] {
        &self.ports
    }
    /// The vortex lattice with its precomputation (built at U = 1 m/s; clone it and
    /// [`AeroModel::set_speed`] to use it at another speed).
    pub fn aero(&self) -> &AeroModel {
        &self.aero
    }
    /// The lattice a simulator runs: the station form with the exact coupling, else the modal.
    /// The lattice a simulator runs (at U = 1 m/s): the deforming one, the station form or the
    /// modal form.
    fn running_lattice(&self) -> UnsteadyLattice {
        match &self.deforming {
            Some(d) => UnsteadyLattice::Deforming(d.clone()),
            None => {
                UnsteadyLattice::Flat(self.aero_stations.as_ref().unwrap_or(&self.aero).clone())
            }
        }
    }

    /// Identifies the model and the library version (for serialized states).
    pub fn state_hash(&self) -> u64 {
        self.hash
    }
    /// Number of modes.
    pub fn mode_count(&self) -> usize {
        self.modes.count()
    }

    /// Linear modal coupling χ_i of port k to mode i (C/m = N/V for tip-normalised q): the
    /// port's linear short-circuit current is Σ_i χ_i q̇_i, χ_i = Σ_m w_m p_m Θ_m G1_im with the
    /// Norton weight w_m = 1 (parallel; χ is then also the modal force per port volt) or
    /// C_eq/C_m (series).
    pub fn port_modal_coupling(&self, k: usize) -> Vec<f64> {
        port_modal_coupling(&self.ports[k], &self.links, &self.edges, &self.sheets)
    }

    /// The factor on the modal stiffness of the linearisation: 1 + β²κ₀² with a curved
    /// cross-section (see [`crate::structure::cross_section`]), 1 for a flat one.
    pub fn linear_stiffness_factor(&self) -> f64 {
        SectionCurvature::of(&self.def).map_or(1.0, |s| s.linear_stiffness_factor())
    }

    /// Linearisation about rest in voltage-port mode (all nonlinear terms dropped, host currents
    /// zero, built-in resistors kept): ẋ = A x + B Q with x = [q, q̇, electric states] in the
    /// simulator's layout and Q the aerodynamic generalised forces. Returns (A, B).
    pub fn linear_matrices(&self) -> (faer::Mat<f64>, faer::Mat<f64>) {
        let n = self.mode_count();
        let ne = self.electric_states(PortMode::Voltage);
        let nx = 2 * n + ne;
        let mut a = faer::Mat::<f64>::zeros(nx, nx);
        let mut b = faer::Mat::<f64>::zeros(nx, n);
        let mass = &self.modes.generalized_masses;
        for i in 0..n {
            a[(i, n + i)] = 1.0;
            a[(n + i, i)] = -self.stiffness[i] * self.linear_stiffness_factor() / mass[i];
            a[(n + i, n + i)] = -self.damping[i] / mass[i];
            b[(n + i, i)] = 1.0 / mass[i];
        }
        let g1 = |sheet: usize, i: usize| {
            let l = &self.links[sheet];
            self.edges[l.aft].slope[i] - self.edges[l.fore].slope[i]
        };
        let mut off = 2 * n;
        for p in &self.ports {
            let r = p.load.resistance();
            match p.wiring {
                Wiring::Parallel => {
                    for mm in &p.members {
                        let theta = mm.polarity * self.links[mm.sheet].coupling;
                        for i in 0..n {
                            let chi = theta * g1(mm.sheet, i);
                            a[(n + i, off)] -= chi / mass[i];
                            a[(off, n + i)] += chi / p.capacitance;
                        }
                    }
                    if let Some(r) = r {
                        a[(off, off)] -= 1.0 / (r * p.capacitance);
                    }
                    off += 1;
                }
                Wiring::Series => {
                    for (j, mm) in p.members.iter().enumerate() {
                        let theta = self.links[mm.sheet].coupling;
                        let c = self.sheets[mm.sheet].capacitance;
                        for i in 0..n {
                            let chi = theta * g1(mm.sheet, i);
                            a[(n + i, off + j)] -= chi / mass[i];
                            a[(off + j, n + i)] += chi / c;
                        }
                        if let Some(r) = r {
                            for (jj, m2) in p.members.iter().enumerate() {
                                a[(off + j, off + jj)] -= mm.polarity * m2.polarity / (r * c);
                            }
                        }
                    }
                    off += p.members.len();
                }
            }
            // an ideal bridge is not conducting at rest (|V| < 2V_f): open port, C₀ discharging
            // through R. A Shockley bridge at rest is the conductance g₀ = f′(0) of one diode
            // across the port (the balanced bridge decouples the port from C₀, see
            // electric::bridge) and g₀ across C₀.
            if let Some(bridge) = &p.bridge {
                let g0 = bridge
                    .shockley()
                    .map_or(0.0, |b| b.diode.zero_bias_conductance());
                if g0 > 0.0 {
                    let base = off - p.state_count() + 1;
                    match p.wiring {
                        Wiring::Parallel => a[(base, base)] -= g0 / p.capacitance,
                        Wiring::Series => {
                            for (j, mm) in p.members.iter().enumerate() {
                                let c = self.sheets[mm.sheet].capacitance;
                                for (jj, m2) in p.members.iter().enumerate() {
                                    a[(base + j, base + jj)] -= mm.polarity * m2.polarity * g0 / c;
                                }
                            }
                        }
                    }
                }
                a[(off, off)] = -(1.0 / bridge.load_resistance + g0) / bridge.storage_capacitance;
                off += 1;
            }
        }
        (a, b)
    }

    /// Electric state count for a port mode.
    fn electric_states(&self, mode: PortMode) -> usize {
        match mode {
            PortMode::Current => 0,
            PortMode::Voltage => self.ports.iter().map(PortInfo::state_count).sum(),
        }
    }
}

/// Tip outputs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TipOutputs {
    /// w(L), m.
    pub deflection: f64,
    /// ẇ(L), m/s.
    pub velocity: f64,
    /// ẅ(L), m/s².
    pub acceleration: f64,
}

/// Outputs of one port.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PortOutputs {
    /// Terminal voltage, V.
    pub voltage: f64,
    /// Norton source current minus the built-in load's, A: Σ p Θ ġ − V/R for a parallel port,
    /// C_eq Σ p Θ ġ / C_m − V/R for a series port (the current the host receives in current-port
    /// mode, into its own copy of the port capacitance).
    pub source_current: f64,
    /// Power delivered to the host's network V·i, W.
    pub host_power: f64,
    /// Power dissipated in the built-in load (V²/R of a resistor; V_dc²/R of a bridge's load
    /// resistor, diode losses excluded), W.
    pub load_power: f64,
    /// DC voltage across C₀ of a bridge load, V (0 without a bridge).
    pub dc_voltage: f64,
}

/// A running simulation of one coupled model.
#[derive(Debug, Clone)]
pub struct Simulator {
    model: Arc<CoupledModel>,
    mode: PortMode,
    n: usize,
    ne: usize,
    /// Offset of each port's electric states after q, q̇.
    offsets: Vec<usize>,
    /// State layout: q (n), q̇ (n), electric (ne), ledger (LEDGER).
    state: SimState,
    work: Work,
    stages: [Vec<f64>; 5],
    backup: Vec<f64>,
    /// Some port has a Shockley-diode bridge (split stiff step needed).
    has_shockley: bool,
    /// Some port has a bridge load (voltage-port mode).
    has_bridges: bool,
    /// [`Simulator::advance_to`] may end inside an RK4 step ([`Simulator::set_dense_output`]).
    dense_output: bool,
    /// The buffers of the last step ahead, for the next one (no allocation per step).
    spare_ahead: Option<state::StepAhead>,
    /// Scratch for the `&self` output methods (tip, port): no allocation per query.
    output_scratch: std::cell::RefCell<(Work, Vec<f64>)>,
    /// Polynomial host inputs over the current march ([`Simulator::set_input_ramp`]).
    ramp: Option<InputRamp>,
    /// RK4 steps taken since construction ([`Simulator::time_steps`]).
    time_steps: u64,
    /// Lattice updates since construction ([`Simulator::lattice_updates`]).
    lattice_updates: u64,
}

impl Simulator {
    /// A simulator at t = 0 with the definition's initial condition and inputs.
    pub fn new(model: Arc<CoupledModel>, mode: PortMode) -> Result<Self, SimError> {
        if mode == PortMode::Current && model.ports.iter().any(|p| p.bridge.is_some()) {
            return Err(SimError::InvalidInput {
                name: "port mode".into(),
                value: f64::NAN,
                expected: "voltage ports when a port has a built-in bridge load (in current-port mode the host holds the network)".into(),
            });
        }
        let n = model.mode_count();
        let ne = model.electric_states(mode);
        let def = &model.def;
        let np = model.ports.len();
        let mut y = vec![0.0; 2 * n + ne + LEDGER];
        // the tip at w₀ (Newton on the exact beam's y(L; q₁))
        y[0] = model
            .beam
            .first_mode_for_tip(n, def.initial.tip_deflection, def.substrate.length);
        let inputs = Inputs {
            flow_speed: def.flow.speed,
            port_input: vec![0.0; np],
            resistance: model.ports.iter().map(|p| p.load.resistance()).collect(),
            conductance: model
                .ports
                .iter()
                .map(|p| p.load.resistance().map_or(0.0, |r| 1.0 / r))
                .collect(),
            external_force: 0.0,
            shaker_amplitude: def.shaker.amplitude,
            shaker_frequency: def.shaker.frequency,
            aero_force: vec![0.0; n],
        };
        let nsheets = model.sheets.len();
        let nedges = model.edges.len();
        let len = y.len();
        let work = Work {
            mass: vec![0.0; n * n],
            rhs: vec![0.0; n],
            slopes: vec![0.0; nedges],
            slope_rates: vec![0.0; nedges],
            edge_charge: vec![0.0; nedges],
            dg: vec![0.0; nsheets],
            port_source: vec![0.0; model.ports.len()],
            sheet_v: vec![0.0; nsheets],
            shaker: model.shaker_phi.clone(),
            drag_power: 0.0,
            beam: model.beam.work(),
            mass_failed: false,
            station_theta: Vec::new(),
            station_velocity: Vec::new(),
            downwash: Vec::new(),
            station_sin: Vec::new(),
            station_cos: Vec::new(),
            vertex_position: Vec::new(),
            collocation_position: Vec::new(),
            vertex_theta: Vec::new(),
        };
        let mut offsets = Vec::with_capacity(np);
        let mut acc = 0;
        for p in &model.ports {
            offsets.push(acc);
            acc += match mode {
                PortMode::Current => 0,
                PortMode::Voltage => p.state_count(),
            };
        }
        let has_shockley = model
            .ports
            .iter()
            .any(|p| p.bridge.is_some_and(|b| b.shockley().is_some()));
        let has_bridges =
            mode == PortMode::Voltage && model.ports.iter().any(|p| p.bridge.is_some());
        let mut sim = Simulator {
            model,
            mode,
            n,
            ne,
            offsets,
            stages: std::array::from_fn(|_| vec![0.0; len]),
            backup: vec![0.0; len],
            has_shockley,
            has_bridges,
            dense_output: true,
            spare_ahead: None,
            output_scratch: std::cell::RefCell::new((work.clone(), vec![0.0; len])),
            ramp: None,
            time_steps: 0,
            lattice_updates: 0,
            state: SimState {
                time: 0.0,
                y,
                inputs,
                initial_energy: 0.0,
                charge_offsets: vec![0.0; nsheets],
                aero: None,
                ahead: None,
            },
            work,
        };
        // the sheets start uncharged (V_m = 0), as in voltage mode
        sim.state.charge_offsets = sim.dynamics().charge_offsets(&sim.state.y, None);
        sim.state.initial_energy = sim.energy_now().0;
        let u = sim.state.inputs.flow_speed;
        sim.state.inputs.flow_speed = 0.0;
        sim.set_flow_speed(u)?;
        Ok(sim)
    }

    /// The right-hand side beside the pieces a step writes: state vector, scratch, RK4 stages
    /// (field-wise borrows of `self`).
    fn parts(&mut self) -> (Dynamics<'_>, &mut [f64], &mut Work, &mut [Vec<f64>; 5]) {
        let Simulator {
            model,
            mode,
            n,
            ne,
            offsets,
            state,
            work,
            stages,
            ..
        } = self;
        let SimState {
            y,
            inputs,
            charge_offsets,
            ..
        } = state;
        let dynamics = Dynamics {
            model,
            mode: *mode,
            n: *n,
            ne: *ne,
            offsets,
            inputs,
            charge_offsets,
        };
        (dynamics, y, work, stages)
    }

    fn dynamics(&self) -> Dynamics<'_> {
        Dynamics {
            model: &self.model,
            mode: self.mode,
            n: self.n,
            ne: self.ne,
            offsets: &self.offsets,
            inputs: &self.state.inputs,
            charge_offsets: &self.state.charge_offsets,
        }
    }

    /// The model.
    pub fn model(&self) -> &Arc<CoupledModel> {
        &self.model
    }
    /// The port mode.
    pub fn port_mode(&self) -> PortMode {
        self.mode
    }
    /// RK4 steps taken since construction: a statistic of the march (not part of the state:
    /// a restored snapshot keeps the count). With the lattice running, the march takes one
    /// step per lattice step (more sub-steps when `simulation.max_time_step` < Δt) wherever
    /// its calls end, as long as the inputs do not change ([`Simulator::advance_to`]); with
    /// dense output off, or a bridge load fitted, an end time between two lattice updates
    /// splits that lattice step in two.
    pub fn time_steps(&self) -> u64 {
        self.time_steps
    }

    /// Lattice updates since construction (the lattice's start at U > 0 not counted): a
    /// statistic of the march, not part of the state.
    pub fn lattice_updates(&self) -> u64 {
        self.lattice_updates
    }

    /// Whether [`Simulator::advance_to`] may end inside an RK4 step and give the state there
    /// from the step's continuous extension (default `true`). `false` steps to every end time,
    /// splitting the lattice's steps there (the march of earlier versions; for comparisons).
    /// Switching it drops a step taken ahead.
    pub fn set_dense_output(&mut self, enabled: bool) {
        if !enabled {
            self.settle();
        }
        self.dense_output = enabled;
    }
    /// Current time, s.
    pub fn time(&self) -> f64 {
        self.state.time
    }
    /// Modal coordinates q_i (m, tip-normalised modes).
    pub fn modal_coordinates(&self) -> &[f64] {
        &self.state.y[..self.n]
    }
    /// Modal velocities q̇_i, m/s.
    pub fn modal_velocities(&self) -> &[f64] {
        &self.state.y[self.n..2 * self.n]
    }
    /// Flow speed U, m/s.
    pub fn flow_speed(&self) -> f64 {
        self.state.inputs.flow_speed
    }

    /// Set the flow speed U (m/s, finite, ≥ 0).
    pub fn set_flow_speed(&mut self, u: f64) -> Result<(), SimError> {
        if !(u.is_finite() && u >= 0.0) {
            return Err(SimError::InvalidInput {
                name: "U".into(),
                value: u,
                expected: "a finite flow speed ≥ 0 m/s".into(),
            });
        }
        if u == self.state.inputs.flow_speed {
            return Ok(());
        }
        self.settle();
        let t = self.state.time;
        let n = self.n;
        if u == 0.0 {
            // still air: no aerodynamic force; the wake is dropped
            self.state.aero = None;
            self.state
                .inputs
                .aero_force
                .iter_mut()
                .for_each(|f| *f = 0.0);
        } else if let Some(clock) = &mut self.state.aero {
            // keep the shed wake (see AeroModel::set_speed); restart the clock at the last update
            let t_last = clock.last_event();
            clock
                .model
                .set_speed(u)
                .map_err(|e| SimError::InvalidInput {
                    name: "U".into(),
                    value: u,
                    expected: e.to_string(),
                })?;
            clock.t0 = t_last;
            clock.k = 0;
            if clock.next_event() < t {
                clock.t0 = t - clock.model.time_step();
            }
        } else {
            let mut model = self.model.running_lattice();
            model.set_speed(u).map_err(|e| SimError::InvalidInput {
                name: "U".into(),
                value: u,
                expected: e.to_string(),
            })?;
            self.state.aero = Some(AeroClock { model, t0: t, k: 0 });
            self.state.inputs.flow_speed = u;
            if let Err(e) = self.aero_update(true) {
                self.state.aero = None;
                self.state.inputs.flow_speed = 0.0;
                return Err(e);
            }
            let _ = n;
        }
        self.state.inputs.flow_speed = u;
        Ok(())
    }

    /// Host input of port k: current drawn (A) in voltage mode, imposed voltage (V) in current mode.
    pub fn set_port_input(&mut self, k: usize, value: f64) -> Result<(), SimError> {
        let np = self.model.ports.len();
        if k >= np {
            return Err(SimError::InvalidInput {
                name: "port index".into(),
                value: k as f64,
                expected: format!("an index below {np}"),
            });
        }
        if !value.is_finite() {
            return Err(SimError::InvalidInput {
                name: format!("port[{}] input", k + 1),
                value,
                expected: "a finite value".into(),
            });
        }
        if self.state.inputs.port_input[k] != value {
            self.settle();
            self.state.inputs.port_input[k] = value;
        }
        Ok(())
    }

    /// External point force (N) at the shaker position, added to the shaker's.
    pub fn set_external_force(&mut self, newtons: f64) -> Result<(), SimError> {
        if !newtons.is_finite() {
            return Err(SimError::InvalidInput {
                name: "external force".into(),
                value: newtons,
                expected: "a finite force in N".into(),
            });
        }
        if self.state.inputs.external_force != newtons {
            self.settle();
            self.state.inputs.external_force = newtons;
        }
        Ok(())
    }

    /// Shaker amplitude F₀ (N, ≥ 0) and frequency (Hz, ≥ 0).
    pub fn set_shaker(&mut self, amplitude: f64, frequency_hz: f64) -> Result<(), SimError> {
        for (name, v) in [
            ("shaker.amplitude", amplitude),
            ("shaker.frequency", frequency_hz),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SimError::InvalidInput {
                    name: name.into(),
                    value: v,
                    expected: "a finite value ≥ 0".into(),
                });
            }
        }
        let i = &self.state.inputs;
        if (i.shaker_amplitude, i.shaker_frequency) != (amplitude, frequency_hz) {
            self.settle();
            self.state.inputs.shaker_amplitude = amplitude;
            self.state.inputs.shaker_frequency = frequency_hz;
        }
        Ok(())
    }

    /// Built-in resistor of port k (Ω > 0), or `None` for open circuit.
    pub fn set_port_resistance(&mut self, k: usize, ohms: Option<f64>) -> Result<(), SimError> {
        if k >= self.model.ports.len() {
            return Err(SimError::InvalidInput {
                name: "port index".into(),
                value: k as f64,
                expected: format!("an index below {}", self.model.ports.len()),
            });
        }
        if let Some(r) = ohms
            && !(r.is_finite() && r > 0.0)
        {
            {
                return Err(SimError::InvalidInput {
                    name: format!("port[{}].R", k + 1),
                    value: r,
                    expected: "a resistance > 0 Ω".into(),
                });
            }
        }
        if self.state.inputs.resistance[k] != ohms {
            self.settle();
            self.state.inputs.resistance[k] = ohms;
            self.state.inputs.conductance[k] = ohms.map_or(0.0, |r| 1.0 / r);
        }
        Ok(())
    }

    /// Set the modal displacements q (m) and velocities q̇ (m/s), e.g. for an initial condition;
    /// the energy ledger restarts from this state.
    pub fn set_modal_state(&mut self, q: &[f64], qdot: &[f64]) -> Result<(), SimError> {
        let n = self.n;
        if q.len() != n || qdot.len() != n || !q.iter().chain(qdot).all(|v| v.is_finite()) {
            return Err(SimError::InvalidInput {
                name: "modal state".into(),
                value: q.len() as f64,
                expected: format!("{n} finite displacements and {n} finite velocities"),
            });
        }
        self.settle();
        // current ports: keep the sheet voltages (as voltage mode keeps its electric states),
        // i.e. new internal-node charges for the new bending
        let sheet_v = (self.mode == PortMode::Current).then(|| {
            let mut scratch = self.output_scratch.borrow_mut();
            let w = &mut scratch.0;
            let dynamics = self.dynamics();
            dynamics.sheet_rates(&self.state.y, w);
            dynamics.sheet_voltages(&self.state.y, w);
            w.sheet_v.clone()
        });
        self.state.y[..n].copy_from_slice(q);
        self.state.y[n..2 * n].copy_from_slice(qdot);
        if let Some(v) = sheet_v {
            self.state.charge_offsets = self.dynamics().charge_offsets(&self.state.y, Some(&v));
        }
        let lo = 2 * n + self.ne;
        self.state.y[lo..].iter_mut().for_each(|v| *v = 0.0);
        self.state.initial_energy = self.energy_now().0;
        Ok(())
    }

    /// Hold these aerodynamic generalised forces (N) until changed (used by the aero coupling).
    pub fn set_aero_forces(&mut self, q: &[f64]) {
        self.settle();
        self.state.inputs.aero_force.copy_from_slice(q);
    }

    /// Tip deflection, velocity and acceleration.
    pub fn tip(&self) -> TipOutputs {
        self.tip_with(None)
    }

    /// Total aerodynamic lift of the last update, N (0 in still air).
    pub fn lift(&self) -> f64 {
        self.state.aero.as_ref().map_or(0.0, |c| c.model.lift())
    }

    /// Modal accelerations q̈ at the current state into `out` (length n), without allocating.
    pub fn modal_accelerations(&mut self, out: &mut [f64]) {
        let (n, t) = (self.n, self.state.time);
        let (dynamics, y, w, [k1, ..]) = self.parts();
        dynamics.derivative(t, y, k1, w);
        out.copy_from_slice(&k1[n..2 * n]);
    }

    /// Tip deflection, velocity and acceleration, and the modal accelerations q̈ into `qdd`
    /// (length n): [`Simulator::tip`] and [`Simulator::modal_accelerations`] from one
    /// evaluation of the right-hand side.
    pub fn tip_and_accelerations(&self, qdd: &mut [f64]) -> TipOutputs {
        self.tip_with(Some(qdd))
    }

    /// The tip's outputs from one evaluation of the right-hand side, q̈ into `qdd` if given.
    fn tip_with(&self, qdd: Option<&mut [f64]>) -> TipOutputs {
        let n = self.n;
        let y = &self.state.y;
        let mut scratch = self.output_scratch.borrow_mut();
        let (w, dy) = &mut *scratch;
        self.dynamics().derivative(self.state.time, y, dy, w);
        if let Some(qdd) = qdd {
            qdd.copy_from_slice(&dy[n..2 * n]);
        }
        let k = self
            .model
            .beam
            .tip(&y[..n], &y[n..2 * n], Some(&dy[n..2 * n]), &w.beam);
        TipOutputs {
            deflection: k.deflection,
            velocity: k.velocity,
            acceleration: k.acceleration,
        }
    }

    /// Outputs of every port into `out` ([`Simulator::port`] for all, the sheets' rates
    /// evaluated once).
    pub fn ports(&self, out: &mut Vec<PortOutputs>) {
        let mut scratch = self.output_scratch.borrow_mut();
        self.dynamics()
            .all_port_outputs(&self.state.y, &mut scratch.0, out);
    }

    /// Outputs of port k.
    pub fn port(&self, k: usize) -> PortOutputs {
        let mut scratch = self.output_scratch.borrow_mut();
        self.dynamics()
            .port_outputs(&self.state.y, k, &mut scratch.0)
    }

    fn energy_now(&self) -> (f64, f64, f64, f64) {
        self.dynamics().energies(&self.state.y)
    }
}

/// Host inputs that follow polynomials in time over a march (co-simulation input
/// interpolation): each input is u(t) = u₀ + u′ (t − t₀) + ½ u″ (t − t₀)², given as
/// `[u₀, u′, u″]`. The RK4 stages see the polynomial's value at their own times.
#[derive(Debug, Clone, PartialEq)]
pub struct InputRamp {
    /// Reference time t₀ (the simulator's time), s.
    pub t0: f64,
    /// External point force: N, N/s, N/s².
    pub force: [f64; 3],
    /// Per port: the host current (A, A/s, A/s²) in voltage-port mode or the imposed voltage
    /// (V, V/s, V/s²) in current-port mode.
    pub port: Vec<[f64; 3]>,
}

impl InputRamp {
    /// u₀ + u′ dt + ½ u″ dt² of coefficients `c` at `dt` = t − t₀ (s).
    pub fn value(c: &[f64; 3], dt: f64) -> f64 {
        c[0] + dt * (c[1] + 0.5 * dt * c[2])
    }
    /// u′ + u″ dt, the rate at `dt` = t − t₀ (s).
    pub fn rate(c: &[f64; 3], dt: f64) -> f64 {
        c[1] + dt * c[2]
    }
}

/// Time derivatives of the outputs at the current state ([`Simulator::output_rates`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct OutputRates {
    /// d/dt of tip deflection (m/s), velocity (m/s²) and acceleration (m/s³).
    pub tip: TipOutputs,
    /// Per port, d/dt of each field of [`PortOutputs`] (V/s, A/s, W/s).
    pub ports: Vec<PortOutputs>,
    /// q̇_i, m/s.
    pub modal: Vec<f64>,
}

impl Simulator {
    /// Let the host's force and port inputs follow `ramp` from now on (`None`: hold them at
    /// their present values). The inputs take the ramp's values at the current time at once,
    /// and every RK4 stage of [`Simulator::advance_to`] sees the values at its own time; the
    /// flow speed is not part of a ramp (a change of U restarts the lattice's clock, see
    /// [`Simulator::set_flow_speed`]).
    pub fn set_input_ramp(&mut self, ramp: Option<InputRamp>) -> Result<(), SimError> {
        if let Some(r) = &ramp {
            let np = self.model.ports.len();
            if r.port.len() != np {
                return Err(SimError::InvalidInput {
                    name: "input ramp ports".into(),
                    value: r.port.len() as f64,
                    expected: format!("{np} port polynomials"),
                });
            }
            let coefficients = std::iter::once(&r.force).chain(&r.port).flatten();
            if let Some(v) = std::iter::once(&r.t0)
                .chain(coefficients)
                .find(|v| !v.is_finite())
            {
                return Err(SimError::InvalidInput {
                    name: "input ramp".into(),
                    value: *v,
                    expected: "finite reference time and coefficients".into(),
                });
            }
        }
        if ramp.is_some() || self.ramp.is_some() {
            self.settle();
        }
        self.ramp = ramp;
        self.apply_ramp(self.state.time);
        Ok(())
    }

    /// The inputs at time t (s) of the ramp, if one is set.
    fn apply_ramp(&mut self, t: f64) {
        if let Some(r) = &self.ramp {
            let dt = t - r.t0;
            self.state.inputs.external_force = InputRamp::value(&r.force, dt);
            for (v, c) in self.state.inputs.port_input.iter_mut().zip(&r.port) {
                *v = InputRamp::value(c, dt);
            }
        }
    }

    /// Time of the next update of the vortex lattice, s (`None` in still air).
    pub fn next_aero_update(&self) -> Option<f64> {
        self.state.aero.as_ref().map(AeroClock::next_event)
    }

    /// dy/dt at (t, y) for `inputs`, with the Shockley bridges' currents that the march applies
    /// in its split stiff step added to the port and C₀ rates (voltage-port mode).
    fn full_derivative(&self, t: f64, y: &[f64], inputs: &Inputs, dy: &mut [f64], w: &mut Work) {
        let dynamics = Dynamics {
            model: &self.model,
            mode: self.mode,
            n: self.n,
            ne: self.ne,
            offsets: &self.offsets,
            inputs,
            charge_offsets: &self.state.charge_offsets,
        };
        dynamics.derivative(t, y, dy, w);
        if self.mode != PortMode::Voltage || !self.has_shockley {
            return;
        }
        for (k, p) in self.model.ports.iter().enumerate() {
            let Some(bridge) = p.bridge.as_ref().and_then(|b| b.shockley()) else {
                continue;
            };
            let dc = 2 * self.n + self.offsets[k] + p.state_count() - 1;
            let st = bridge.state(dynamics.port_voltage(y, k), y[dc]);
            dynamics.add_port_charge(dy, k, -st.port_current);
            dy[dc] = (st.dc_current - y[dc] / bridge.load_resistance) / bridge.storage_capacitance;
        }
    }

    /// The state's time derivative now, from the model's right-hand side at the current inputs:
    /// [q̇ (n), q̈ (n), the electric states' rates] (V/s; the layout of the state vector
    /// without the energy ledger), the Shockley bridges' currents included.
    pub fn state_derivative(&self) -> Vec<f64> {
        let mut scratch = self.output_scratch.borrow_mut();
        let (w, dy) = &mut *scratch;
        self.full_derivative(self.state.time, &self.state.y, &self.state.inputs, dy, w);
        dy[..2 * self.n + self.ne].to_vec()
    }

    /// Time derivatives of the outputs now, for host inputs changing at `force_rate` (N/s) and
    /// `port_rates` (per port, A/s in voltage-port mode, V/s in current-port mode).
    ///
    /// Exact from the right-hand side: q̇, the tip deflection's rate (the tip velocity), the tip
    /// velocity's (the tip acceleration), the terminal voltages and V_dc in voltage-port mode
    /// (the port equations). The others (tip jerk, source currents in current-port mode,
    /// powers) are the derivative of the output along the model's own vector field, a centred
    /// difference over ±ε of (t, y, inputs) moved along (1, ẏ, input rates), with
    /// ε = 1e-4 · `simulation.max_time_step` (truncation error (ε ω)² ≈ 1e-8 relative or less for
    /// every retained mode). The aerodynamic forces are held between lattice updates, so they
    /// do not change along the vector field (lift has no rate between updates).
    pub fn output_rates(
        &self,
        force_rate: f64,
        port_rates: &[f64],
    ) -> Result<OutputRates, SimError> {
        let (n, np) = (self.n, self.model.ports.len());
        if port_rates.len() != np {
            return Err(SimError::InvalidInput {
                name: "port input rates".into(),
                value: port_rates.len() as f64,
                expected: format!("{np} rates"),
            });
        }
        if let Some(v) = std::iter::once(&force_rate)
            .chain(port_rates)
            .find(|v| !v.is_finite())
        {
            return Err(SimError::InvalidInput {
                name: "input rate".into(),
                value: *v,
                expected: "a finite rate".into(),
            });
        }
        let t = self.state.time;
        let y = &self.state.y;
        let mut w = self.work.clone();
        let mut dy = vec![0.0; y.len()];
        self.full_derivative(t, y, &self.state.inputs, &mut dy, &mut w);
        let tip_now = self
            .model
            .beam
            .tip(&y[..n], &y[n..2 * n], Some(&dy[n..2 * n]), &w.beam);
        // outputs at (t + s, y + s ẏ, inputs + s u̇)
        let eps = 1e-4 * self.model.def.simulation.max_time_step;
        let mut eval = |s: f64| {
            let ys: Vec<f64> = y.iter().zip(&dy).map(|(a, b)| a + s * b).collect();
            let mut inputs = self.state.inputs.clone();
            inputs.external_force += s * force_rate;
            for (v, r) in inputs.port_input.iter_mut().zip(port_rates) {
                *v += s * r;
            }
            let mut dys = vec![0.0; ys.len()];
            self.full_derivative(t + s, &ys, &inputs, &mut dys, &mut w);
            let tip = self
                .model
                .beam
                .tip(&ys[..n], &ys[n..2 * n], Some(&dys[n..2 * n]), &w.beam);
            let dynamics = Dynamics {
                model: &self.model,
                mode: self.mode,
                n,
                ne: self.ne,
                offsets: &self.offsets,
                inputs: &inputs,
                charge_offsets: &self.state.charge_offsets,
            };
            let ports: Vec<PortOutputs> = (0..np)
                .map(|k| dynamics.port_outputs(&ys, k, &mut w))
                .collect();
            (tip.acceleration, ports)
        };
        let (jerk_p, ports_p) = eval(eps);
        let (jerk_m, ports_m) = eval(-eps);
        let d = |a: f64, b: f64| (a - b) / (2.0 * eps);
        let ports = (0..np)
            .map(|k| {
                let (a, b) = (&ports_p[k], &ports_m[k]);
                let p = &self.model.ports[k];
                let base = 2 * n + self.offsets[k];
                let voltage = match self.mode {
                    PortMode::Current => port_rates[k],
                    PortMode::Voltage => match p.wiring {
                        Wiring::Parallel => dy[base],
                        Wiring::Series => p
                            .members
                            .iter()
                            .enumerate()
                            .map(|(j, m)| m.polarity * dy[base + j])
                            .sum(),
                    },
                };
                let dc_voltage = match (&p.bridge, self.mode) {
                    (Some(_), PortMode::Voltage) => dy[base + p.state_count() - 1],
                    _ => 0.0,
                };
                PortOutputs {
                    voltage,
                    source_current: d(a.source_current, b.source_current),
                    host_power: d(a.host_power, b.host_power),
                    load_power: d(a.load_power, b.load_power),
                    dc_voltage,
                }
            })
            .collect();
        Ok(OutputRates {
            tip: TipOutputs {
                deflection: tip_now.velocity,
                velocity: tip_now.acceleration,
                acceleration: d(jerk_p, jerk_m),
            },
            ports,
            modal: dy[..n].to_vec(),
        })
    }
}
