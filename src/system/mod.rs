//! The coupled modal + electric system and its RK4 integrator.
//!
//! Equations of motion (spec §3), from Lagrange's equations of the energies of spec §2, for
//! tip-normalised modes φ_i (φ_i(L) = 1) with generalised masses M_i:
//!
//! ```text
//! (M_i δ_il + N_il(q)) q̈_l = F(t) φ_i(x_f) + Q_i − M_i (2ζ ω_i q̇_i + ω_i² q_i)
//!                            − F^BN_i(q) − Σ_jkl M_ijkl q_j q̇_k q̇_l − Σ_m Θ_m V_m ∂g_m/∂q_i
//! N_il(q) = Σ_jk M_ijkl q_j q_k
//! ```
//!
//! plus the port equations of [`crate::electric`]. With `nonlinear.inertia = printed` the extra
//! term Σ_jkl M_ijkl q̇_j q_k q̇_l of the paper's eq. 9 is added (it breaks energy conservation;
//! see the tests). The state-dependent mass matrix is factorised (Cholesky) at every RK4 stage.
//!
//! Energy: E = ½ q̇ᵀ(M + N(q))q̇ + ½ Σ M_i ω_i² q_i² + ¼ q·F^BN(q) + ½ Σ C_m V_m² obeys
//! dE/dt = F ẇ(x_f) + Q·q̇ − Σ 2ζω_i M_i q̇_i² − Σ V²/R − Σ V i (voltage-port mode; current-port
//! mode below). The [`EnergyLedger`] integrates each power with the same RK4 steps, so its
//! residual measures the integrator's error.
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

use crate::aero::{AeroError, AeroModel};
use crate::electric::{self, PortInfo, PortMember, SheetElectric};
use crate::spec::{
    AeroKinematics, BeamKinematics, InertiaVariant, ModelDefinition, Switch, Wiring,
};
use crate::structure::exact::{DragParameters, ExactBeam, ExactWork, StationRows};
use crate::structure::{ModeSet, NonlinearCoefficients, StructureError};
use sha2::Digest;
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

/// The exact beam with its aerodynamic stations.
#[derive(Debug, Clone)]
struct ExactParts {
    beam: ExactBeam,
    /// Collocation stations of the lattice (downwash), present with the exact coupling.
    collocation: Option<StationRows>,
    /// Load stations of the lattice (row forces).
    load: Option<StationRows>,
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
    coefficients: NonlinearCoefficients,
    sheets: Vec<SheetElectric>,
    ports: Vec<PortInfo>,
    edges: Vec<EdgePoint>,
    links: Vec<SheetLink>,
    shaker_phi: Vec<f64>,
    damping: Vec<f64>,
    stiffness: Vec<f64>,
    hash: u64,
    kernels: NonlinearKernels,
    /// The geometrically exact beam (`structure.kinematics = "exact"`).
    exact: Option<ExactParts>,
    /// Stress-free modal offsets q₀ (tip offsets of `structure.initial_shape.modal`), m.
    rest_shape: Vec<f64>,
    /// ½ ρ C_d b of the cross-flow drag, kg/m² (0: off).
    drag_factor: f64,
    /// The quadrature grid of the cubic beam's small-slope drag (cubic beam with C_d > 0).
    drag_grid: Option<ExactBeam>,
    /// The cubic piezo coupling g = [w′ + w′³/6] (cubic beam with `nonlinear.electric = on`).
    electric_nonlinear: bool,
    /// Flat per-sheet data when every port is a parallel group (the common case's fast path).
    parallel_ports: Option<ParallelPorts>,
    /// The vortex lattice with its U-independent precomputation (at U = 1 m/s) in modal form
    /// (linearisation, linear coupling); each simulator clones it and sets its own U.
    aero: AeroModel,
    /// The same lattice in station form, for the exact coupling.
    aero_stations: Option<AeroModel>,
}

/// Flat per-sheet port data when all ports are parallel groups: V_m = p_m V_{port(m)} and
/// the port's source current Σ p_m Θ_m ġ_m.
#[derive(Debug, Clone)]
struct ParallelPorts {
    sheet_port: Vec<usize>,
    sheet_polarity: Vec<f64>,
    sheet_ptheta: Vec<f64>,
    inverse_capacitance: Vec<f64>,
}

impl ParallelPorts {
    fn new(ports: &[PortInfo], links: &[SheetLink]) -> Option<Self> {
        if ports
            .iter()
            .any(|p| p.wiring != Wiring::Parallel || p.bridge.is_some())
        {
            return None;
        }
        let ns = links.len();
        let mut pp = ParallelPorts {
            sheet_port: vec![usize::MAX; ns],
            sheet_polarity: vec![0.0; ns],
            sheet_ptheta: vec![0.0; ns],
            inverse_capacitance: ports.iter().map(|p| 1.0 / p.capacitance).collect(),
        };
        for (k, p) in ports.iter().enumerate() {
            for m in &p.members {
                pp.sheet_port[m.sheet] = k;
                pp.sheet_polarity[m.sheet] = m.polarity;
                pp.sheet_ptheta[m.sheet] = m.polarity * links[m.sheet].coupling;
            }
        }
        // sheets in no port (cannot happen for validated definitions) disable the fast path
        if pp.sheet_port.contains(&usize::MAX) {
            return None;
        }
        Some(pp)
    }
}

/// The nonlinear forces rewritten over distinct monomials, so that each is one dense mat-vec:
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

impl CoupledModel {
    /// Build modes, nonlinear coefficients, sheets and ports of a definition.
    pub fn new(def: &ModelDefinition) -> Result<Self, BuildError> {
        let modes = ModeSet::from_definition(def)?;
        let modes_for_aero = modes.clone();
        let coefficients = NonlinearCoefficients::new(&modes);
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
        let edges = xs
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
        let parallel_ports = ParallelPorts::new(&ports, &links);
        let aero = AeroModel::new(
            def.substrate.length,
            def.substrate.width,
            &def.aero,
            def.flow.density,
            1.0,
            &modes_for_aero,
        )?;
        let exact_coupling = def.structure.kinematics == BeamKinematics::Exact
            && def.aero_kinematics() == AeroKinematics::Exact;
        let aero_stations = if exact_coupling {
            Some(AeroModel::stations(
                def.substrate.length,
                def.substrate.width,
                &def.aero,
                def.flow.density,
                1.0,
            )?)
        } else {
            None
        };
        let exact = (def.structure.kinematics == BeamKinematics::Exact).then(|| {
            let beam = ExactBeam::new(&modes, def.structure.quadrature_nodes, def.shaker.position);
            let (collocation, load) = match &aero_stations {
                Some(st) => (
                    Some(beam.stations(&modes, st.collocation_stations())),
                    Some(beam.stations(&modes, st.load_stations())),
                ),
                None => (None, None),
            };
            ExactParts {
                beam,
                collocation,
                load,
            }
        });
        let mut rest_shape = vec![0.0; modes.count()];
        for (r, d) in rest_shape
            .iter_mut()
            .zip(&def.structure.initial_shape.modal)
        {
            *r = *d;
        }
        let drag_factor = 0.5 * def.flow.density * def.drag_coefficient() * def.substrate.width;
        let electric_nonlinear = def.structure.kinematics == BeamKinematics::Cubic
            && def.nonlinear.electric == Switch::On;
        let drag_grid = (exact.is_none() && drag_factor > 0.0)
            .then(|| ExactBeam::new(&modes, def.structure.quadrature_nodes, def.shaker.position));
        Ok(CoupledModel {
            drag_grid,
            exact,
            rest_shape,
            drag_factor,
            electric_nonlinear,
            parallel_ports,
            def: def.clone(),
            modes,
            coefficients: coefficients.clone(),
            sheets,
            ports,
            edges,
            links,
            shaker_phi,
            damping,
            stiffness,
            hash,
            kernels: NonlinearKernels::new(&coefficients),
            aero,
            aero_stations,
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
        &self.coefficients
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
    fn running_aero(&self) -> &AeroModel {
        self.aero_stations.as_ref().unwrap_or(&self.aero)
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
        let n = self.mode_count();
        let mut out = vec![0.0; n];
        let p = &self.ports[k];
        for m in &p.members {
            let link = &self.links[m.sheet];
            // Norton weight: the series string's short-circuit current is C_eq Σ p Θ ġ / C_m
            let weight = match p.wiring {
                Wiring::Parallel => 1.0,
                Wiring::Series => p.capacitance / self.sheets[m.sheet].capacitance,
            };
            for (i, o) in out.iter_mut().enumerate() {
                *o += weight
                    * m.polarity
                    * link.coupling
                    * (self.edges[link.aft].slope[i] - self.edges[link.fore].slope[i]);
            }
        }
        out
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
            a[(n + i, i)] = -self.stiffness[i] / mass[i];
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

/// Energies (J) at the current time and the integrated powers since t = 0.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnergyLedger {
    /// ½ q̇ᵀ(M + N(q))q̇.
    pub kinetic: f64,
    /// ½ Σ K_i q_i² + ¼ q·F^BN(q).
    pub strain: f64,
    /// ½ Σ C_m V_m² (and ½ C₀ V_dc² of bridge loads) in voltage-port mode; in current-port mode
    /// only what stays inside the FMU, ½ Σ C_m V_m² − ½ C_eq V² of each series port (0 for
    /// parallel ports: the host holds ½ C V²).
    pub electric: f64,
    /// ∫ Σ 2ζω_i M_i q̇_i² dt.
    pub damping_dissipated: f64,
    /// ∫ Σ V²/R dt in the built-in loads.
    pub load_dissipated: f64,
    /// ∫ Σ V i dt delivered to the host (in current-port mode i is the source current, which
    /// also charges the host's copy of the port capacitance).
    pub host_delivered: f64,
    /// ∫ F ẇ(x_f) dt by the shaker and external force.
    pub force_work: f64,
    /// ∫ Q·q̇ dt by the air (the vortex lattice).
    pub aero_work: f64,
    /// ∫ Q_d·q̇ dt by the cross-flow drag (not purely dissipative: its U sin θ part can feed
    /// energy in).
    pub drag_work: f64,
    /// Stored energy at t = 0.
    pub initial: f64,
}

impl EnergyLedger {
    /// Stored energy now.
    pub fn stored(&self) -> f64 {
        self.kinetic + self.strain + self.electric
    }
    /// (E − E₀) − (work in − dissipated − delivered), J: zero for an exact integration.
    pub fn residual(&self) -> f64 {
        (self.stored() - self.initial)
            - (self.force_work + self.aero_work + self.drag_work
                - self.damping_dissipated
                - self.load_dissipated
                - self.host_delivered)
    }
    /// |residual| relative to the largest energy scale of the run.
    pub fn relative_residual(&self) -> f64 {
        let scale = [
            self.stored(),
            self.initial,
            self.force_work.abs(),
            self.aero_work.abs(),
            self.drag_work.abs(),
            self.damping_dissipated,
            self.load_dissipated,
            self.host_delivered.abs(),
        ]
        .into_iter()
        .fold(0.0_f64, f64::max);
        if scale > 0.0 {
            self.residual().abs() / scale
        } else {
            0.0
        }
    }
}

const LEDGER: usize = 6; // damping, load, host, force, aero, drag

/// Everything that changes during a run (inputs included), for save/restore.
#[derive(Debug, Clone)]
pub struct SimState {
    time: f64,
    y: Vec<f64>,
    inputs: Inputs,
    initial_energy: f64,
    /// Per sheet: the internal-node charge offset d_m of a series string in current-port mode
    /// (module doc; 0 otherwise).
    charge_offsets: Vec<f64>,
    aero: Option<AeroClock>,
}

/// The running lattice and its event clock: aerodynamic updates happen at
/// t0 + k Δt, Δt = Δx/U; t0 restarts at the last update whenever U changes.
#[derive(Debug, Clone)]
struct AeroClock {
    model: AeroModel,
    t0: f64,
    k: u64,
}

impl AeroClock {
    fn next_event(&self) -> f64 {
        self.t0 + (self.k + 1) as f64 * self.model.time_step()
    }
    fn last_event(&self) -> f64 {
        self.t0 + self.k as f64 * self.model.time_step()
    }
}

#[derive(Debug, Clone, PartialEq)]
struct Inputs {
    flow_speed: f64,
    port_input: Vec<f64>,
    resistance: Vec<Option<f64>>,
    /// 1/R (0 when open), kept with `resistance`.
    conductance: Vec<f64>,
    external_force: f64,
    shaker_amplitude: f64,
    shaker_frequency: f64,
    aero_force: Vec<f64>,
}

/// Scratch buffers for the right-hand side (no allocation per step).
#[derive(Debug, Clone)]
struct Work {
    port_src: Vec<f64>,
    zpair: Vec<f64>,
    mono: Vec<f64>,
    mono2: Vec<f64>,
    mass: Vec<f64>,
    rhs: Vec<f64>,
    slopes: Vec<f64>,
    slope_rates: Vec<f64>,
    edge_charge: Vec<f64>,
    dg: Vec<f64>,
    sheet_v: Vec<f64>,
    /// Generalised force of a unit vertical force at the shaker (φ_i(x_f) for the cubic beam).
    shaker: Vec<f64>,
    /// Power of the cross-flow drag at the last evaluation, W.
    drag_power: f64,
    /// Kinematics of the exact beam.
    exact: Option<ExactWork>,
    /// θ, ṙ and the normal wash at the lattice's collocation stations (exact coupling).
    station_theta: Vec<f64>,
    station_velocity: Vec<[f64; 2]>,
    downwash: Vec<f64>,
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
    /// Scratch for the `&self` output methods (tip, port): no allocation per query.
    output_scratch: std::cell::RefCell<(Work, Vec<f64>)>,
}

/// The right-hand side, borrowing what it needs.
struct Dynamics<'a> {
    model: &'a CoupledModel,
    mode: PortMode,
    n: usize,
    ne: usize,
    offsets: &'a [usize],
    inputs: &'a Inputs,
    charge_offsets: &'a [f64],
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
        y[0] = match &model.exact {
            // the exact tip: solve y(L; q₁) = w₀ (Newton, ∂y(L)/∂q₁ = a_{1,y}(L))
            Some(ex) => {
                let target = def.initial.tip_deflection;
                let mut ew = ex.beam.work();
                let mut q = vec![0.0; n];
                let mut e1 = vec![0.0; n];
                e1[0] = 1.0;
                q[0] = target;
                for _ in 0..50 {
                    ex.beam.evaluate(&q, &e1, &mut ew);
                    let k = ex.beam.tip(&q, &e1, None, &ew);
                    let step = (k.position[1] - target) / k.velocity[1];
                    if !step.is_finite() {
                        break;
                    }
                    q[0] -= step;
                    if step.abs() <= 1e-15 * def.substrate.length {
                        break;
                    }
                }
                q[0]
            }
            None => def.initial.tip_deflection,
        };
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
        let nmono = n * (n + 1) * (n + 2) / 6;
        let work = Work {
            port_src: vec![0.0; np],
            zpair: vec![0.0; n * (n + 1) / 2],
            mono: vec![0.0; nmono],
            mono2: vec![0.0; nmono],
            mass: vec![0.0; n * n],
            rhs: vec![0.0; n],
            slopes: vec![0.0; nedges],
            slope_rates: vec![0.0; nedges],
            edge_charge: vec![0.0; nedges],
            dg: vec![0.0; nsheets],
            sheet_v: vec![0.0; nsheets],
            shaker: model.shaker_phi.clone(),
            drag_power: 0.0,
            exact: model
                .exact
                .as_ref()
                .map(|e| e.beam.work())
                .or_else(|| model.drag_grid.as_ref().map(|g| g.work())),
            station_theta: Vec::new(),
            station_velocity: Vec::new(),
            downwash: Vec::new(),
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
        let mut sim = Simulator {
            model,
            mode,
            n,
            ne,
            offsets,
            stages: std::array::from_fn(|_| vec![0.0; len]),
            backup: vec![0.0; len],
            has_shockley,
            output_scratch: std::cell::RefCell::new((work.clone(), vec![0.0; len])),
            state: SimState {
                time: 0.0,
                y,
                inputs,
                initial_energy: 0.0,
                charge_offsets: vec![0.0; nsheets],
                aero: None,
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
            let mut model = self.model.running_aero().clone();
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
        self.state.inputs.port_input[k] = value;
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
        self.state.inputs.external_force = newtons;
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
        self.state.inputs.shaker_amplitude = amplitude;
        self.state.inputs.shaker_frequency = frequency_hz;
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
        self.state.inputs.resistance[k] = ohms;
        self.state.inputs.conductance[k] = ohms.map_or(0.0, |r| 1.0 / r);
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
        self.state.inputs.aero_force.copy_from_slice(q);
    }

    /// Tip deflection, velocity and acceleration.
    pub fn tip(&self) -> TipOutputs {
        let n = self.n;
        let y = &self.state.y;
        let mut scratch = self.output_scratch.borrow_mut();
        let (w, dy) = &mut *scratch;
        self.dynamics().derivative(self.state.time, y, dy, w);
        if let (Some(ex), Some(ew)) = (&self.model.exact, w.exact.as_ref()) {
            let k = ex.beam.tip(&y[..n], &y[n..2 * n], Some(&dy[n..2 * n]), ew);
            return TipOutputs {
                deflection: k.position[1],
                velocity: k.velocity[1],
                acceleration: k.acceleration[1],
            };
        }
        TipOutputs {
            deflection: y[..n].iter().sum(),
            velocity: y[n..2 * n].iter().sum(),
            acceleration: dy[n..2 * n].iter().sum(),
        }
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

    /// Outputs of port k.
    pub fn port(&self, k: usize) -> PortOutputs {
        let mut scratch = self.output_scratch.borrow_mut();
        self.dynamics()
            .port_outputs(&self.state.y, k, &mut scratch.0)
    }

    fn energy_now(&self) -> (f64, f64, f64, f64) {
        self.dynamics().energies(&self.state.y)
    }

    /// The energy ledger now.
    pub fn energy(&self) -> EnergyLedger {
        let (_, kinetic, strain, electric) = self.energy_now();
        let l = &self.state.y[2 * self.n + self.ne..];
        EnergyLedger {
            kinetic,
            strain,
            electric,
            damping_dissipated: l[0],
            load_dissipated: l[1],
            host_delivered: l[2],
            force_work: l[3],
            aero_work: l[4],
            drag_work: l[5],
            initial: self.state.initial_energy,
        }
    }

    /// One classical RK4 step of length h.
    fn rk4_step(&mut self, h: f64) {
        let t = self.state.time;
        let (dynamics, y, w, [k1, k2, k3, k4, yt]) = self.parts();
        let len = y.len();
        dynamics.derivative(t, y, k1, w);
        for i in 0..len {
            yt[i] = y[i] + 0.5 * h * k1[i];
        }
        dynamics.derivative(t + 0.5 * h, yt, k2, w);
        for i in 0..len {
            yt[i] = y[i] + 0.5 * h * k2[i];
        }
        dynamics.derivative(t + 0.5 * h, yt, k3, w);
        for i in 0..len {
            yt[i] = y[i] + h * k3[i];
        }
        dynamics.derivative(t + h, yt, k4, w);
        for i in 0..len {
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            // a response decaying at rest would reach subnormal numbers, whose arithmetic is
            // ~100× slower: flush them (1e-250 of any unit is physically zero)
            if y[i].abs() < 1e-250 {
                y[i] = 0.0;
            }
        }
        self.state.time = t + h;
    }

    /// Keep each bridge on its conduction constraint |V| ≤ V_dc + 2V_f: an overshoot left by a
    /// step is the charge the ideal diodes pass at once into C₀ (charge conserving); the energy
    /// that costs goes to the load's ledger.
    fn project_bridges(&mut self) {
        if self.mode != PortMode::Voltage {
            return;
        }
        let n = self.n;
        for k in 0..self.model.ports.len() {
            let p = &self.model.ports[k];
            let Some(bridge) = &p.bridge else {
                continue;
            };
            let Some(vf) = bridge.forward_drop() else {
                continue; // Shockley bridges: see relax_bridges
            };
            let c0 = bridge.storage_capacitance;
            let base = 2 * n + self.offsets[k];
            let dc = base + p.state_count() - 1;
            let v = self.dynamics().port_voltage(&self.state.y, k);
            let vdc = self.state.y[dc];
            let excess = v.abs() - (vdc + 2.0 * vf);
            if excess <= 0.0 {
                continue;
            }
            let cp = p.capacitance;
            let dq = cp * c0 / (cp + c0) * excess; // charge through the bridge
            let sigma = v.signum();
            let lo = 2 * n + self.ne;
            let (dynamics, y, _, _) = self.parts();
            let before = dynamics.port_electric_energy(y, k);
            dynamics.add_port_charge(y, k, -sigma * dq);
            y[dc] += dq / c0;
            let after = dynamics.port_electric_energy(y, k);
            y[lo + 1] += before - after;
        }
    }

    /// Advance the network of every Shockley-diode bridge by `tau` seconds with the sheets'
    /// and host's currents frozen out (they belong to the RK4 part): the stiff half of the
    /// Strang splitting (see [`crate::electric::bridge`]). The charge the bridge takes from the
    /// port is spread over series members like a current through all of them; the electric
    /// energy the network loses (diodes and R) goes to the load's ledger.
    fn relax_bridges(&mut self, tau: f64) -> Result<(), String> {
        if self.mode != PortMode::Voltage || !self.has_shockley {
            return Ok(());
        }
        let lo = 2 * self.n + self.ne;
        let (dynamics, y, _, _) = self.parts();
        for (k, p) in dynamics.model.ports.iter().enumerate() {
            let Some(bridge) = p.bridge.as_ref().and_then(|b| b.shockley()) else {
                continue;
            };
            let dc = 2 * dynamics.n + dynamics.offsets[k] + p.state_count() - 1;
            let v = dynamics.port_voltage(y, k);
            let vdc = y[dc];
            let before = dynamics.port_electric_energy(y, k);
            let (v_new, vdc_new) = bridge
                .relax(p.capacitance, v, vdc, tau)
                .map_err(|e| format!("port {}: {e}", p.name))?;
            // the charge added at the terminals
            dynamics.add_port_charge(y, k, p.capacitance * (v_new - v));
            y[dc] = vdc_new;
            let after = dynamics.port_electric_energy(y, k);
            y[lo + 1] += before - after;
        }
        Ok(())
    }

    /// Advance the lattice (or start it) with the structure's state now and hold its
    /// generalised forces: modal for the linear coupling; for the exact coupling the normal wash
    /// (U − ẋ) sin θ + ẏ cos θ at the collocation stations in, the row forces along the deformed
    /// normal projected on a_i(s) out. The exact coupling also checks the flat lattice's range
    /// |θ| ≤ `aero.max_rotation` at the collocation stations.
    fn aero_update(&mut self, start: bool) -> Result<(), SimError> {
        let n = self.n;
        let t = self.state.time;
        let u = self.state.inputs.flow_speed;
        let tip_ratio = self.tip_ratio();
        let model = &self.model;
        let Some(clock) = &mut self.state.aero else {
            return Ok(());
        };
        let (q, qd) = self.state.y.split_at(n);
        let qd = &qd[..n];
        let diverged = |reason: String, kind: ResponseKind| SimError::Diverged {
            time: t,
            tip_ratio,
            reason,
            kind,
        };
        let exact = model.exact.as_ref().filter(|e| e.collocation.is_some());
        let forces = &mut self.state.inputs.aero_force;
        match (exact, self.work.exact.as_mut()) {
            (Some(ex), Some(ew)) => {
                let (col, load) = (ex.collocation.as_ref().unwrap(), ex.load.as_ref().unwrap());
                ex.beam.evaluate(q, qd, ew);
                let w = &mut self.work;
                let nc = col.count();
                w.station_theta.resize(nc, 0.0);
                w.station_velocity.resize(nc, [0.0; 2]);
                w.downwash.resize(nc, 0.0);
                ex.beam.station_velocities(
                    col,
                    q,
                    qd,
                    w.exact.as_mut().unwrap(),
                    &mut w.station_theta,
                    &mut w.station_velocity,
                );
                let limit = model.def.aero.max_rotation;
                if let Some((i, th)) = w
                    .station_theta
                    .iter()
                    .enumerate()
                    .find(|(_, th)| th.abs() > limit)
                {
                    return Err(diverged(
                        format!(
                            "|θ| = {:.4} rad at s = {:.4} m exceeds aero.max_rotation = {limit:.4} rad, the flat lattice's range",
                            th.abs(),
                            col.positions()[i]
                        ),
                        ResponseKind::Unphysical,
                    ));
                }
                for r in 0..nc {
                    let (s, c) = w.station_theta[r].sin_cos();
                    let [vx, vy] = w.station_velocity[r];
                    w.downwash[r] = (u - vx) * s + vy * c;
                }
                let rows = if start {
                    clock.model.start_stations(&w.downwash)
                } else {
                    clock.model.advance_stations(&w.downwash)
                }
                .map_err(|e| diverged(e.to_string(), ResponseKind::Unbounded))?;
                if rows.iter().any(|v| !v.is_finite()) {
                    return Err(diverged(
                        "aerodynamic forces not finite".into(),
                        ResponseKind::Unbounded,
                    ));
                }
                let ew = w.exact.as_mut().unwrap();
                ex.beam.project_station_forces(load, q, rows, ew, forces);
            }
            _ => {
                let f = if start {
                    clock.model.start(q, qd)
                } else {
                    clock.model.advance(q, qd)
                };
                if f.iter().any(|v| !v.is_finite()) {
                    return Err(diverged(
                        "aerodynamic forces not finite".into(),
                        ResponseKind::Unbounded,
                    ));
                }
                forces.copy_from_slice(f);
            }
        }
        Ok(())
    }

    /// |w_tip|/L: the exact tip's vertical position, or Σ q_i for the cubic beam.
    fn tip_ratio(&self) -> f64 {
        let n = self.n;
        let l = self.model.def.substrate.length;
        match &self.model.exact {
            Some(ex) => {
                let mut scratch = self.output_scratch.borrow_mut();
                let ew = scratch.0.exact.as_mut().unwrap();
                let (q, qd) = (&self.state.y[..n], &self.state.y[n..2 * n]);
                ex.beam.evaluate(q, qd, ew);
                ex.beam.tip(q, qd, None, ew).position[1].abs() / l
            }
            None => self.state.y[..n].iter().sum::<f64>().abs() / l,
        }
    }

    fn check(&self) -> Result<(), (f64, String)> {
        let lim = self.model.def.simulation.max_tip_deflection_ratio;
        // the exact beam's tip never leaves |y| < L: its ratio is worth computing only for a
        // stricter limit
        let ratio = if self.model.exact.is_some() && lim >= 1.0 {
            0.0
        } else {
            self.tip_ratio()
        };
        if !self.state.y.iter().all(|v| v.is_finite()) {
            return Err((f64::INFINITY, "state not finite".into()));
        }
        if ratio > lim {
            return Err((
                ratio,
                format!("beyond simulation.max_tip_deflection_ratio = {lim}"),
            ));
        }
        Ok(())
    }

    /// March to `t_end` (s), landing exactly on it. On divergence the state stays at the last
    /// good step and [`SimError::Diverged`] is returned.
    pub fn advance_to(&mut self, t_end: f64) -> Result<(), SimError> {
        let t0 = self.state.time;
        if !(t_end.is_finite() && t_end >= t0) {
            return Err(SimError::InvalidInput {
                name: "end time".into(),
                value: t_end,
                expected: format!("a finite time ≥ the current time {t0} s"),
            });
        }
        // scalar code ahead: drop any dirty vector-register state left by the host or by
        // linear algebra (crate::simd; costs a nanosecond)
        crate::simd::clear_upper_vector_state();
        let hmax = self.model.def.simulation.max_time_step;
        let scale = t_end.abs().max(1.0);
        let _n = self.n;
        loop {
            let t = self.state.time;
            // aerodynamic update due now: advance the lattice with (q, q̇)(t)
            if let Some(clock) = &mut self.state.aero {
                let dt = clock.model.time_step();
                if clock.next_event() <= t + 1e-9 * dt {
                    self.aero_update(false)?;
                    if let Some(clock) = &mut self.state.aero {
                        clock.k += 1;
                    }
                }
            }
            if t_end - t <= 1e-14 * scale {
                self.state.time = t_end;
                return Ok(());
            }
            // integrate to the next boundary (end or aerodynamic update) in equal sub-steps
            let (mut boundary, nominal) = match &self.state.aero {
                Some(clock) => {
                    let dt = clock.model.time_step();
                    let m = (dt / hmax * (1.0 - 1e-12)).ceil().max(1.0);
                    let next = clock.next_event();
                    (next.min(t_end), dt / m)
                }
                None => (t_end, hmax),
            };
            if (boundary - t_end).abs() <= 1e-9 * nominal {
                boundary = t_end;
            }
            let span = boundary - t;
            // round-off in `span` grows with |t|: allow it before adding a sub-step
            let slack = 1e-9 * nominal + 8.0 * f64::EPSILON * boundary.abs();
            let steps = ((span - slack) / nominal).ceil().max(1.0) as usize;
            let h = span / steps as f64;
            for s in 0..steps {
                self.backup.copy_from_slice(&self.state.y);
                let saved_t = self.state.time;
                // Strang splitting: stiff bridge networks over h/2, RK4 over h, bridges h/2
                let mut relaxed = self.relax_bridges(0.5 * h);
                self.rk4_step(h);
                self.project_bridges();
                if relaxed.is_ok() {
                    relaxed = self.relax_bridges(0.5 * h);
                }
                if s + 1 == steps {
                    self.state.time = boundary;
                }
                let status = match relaxed {
                    Ok(()) => self.check(),
                    Err(reason) => Err((self.tip_ratio(), reason)),
                };
                if let Err((ratio, reason)) = status {
                    let time = self.state.time;
                    self.state.y.copy_from_slice(&self.backup);
                    self.state.time = saved_t;
                    return Err(SimError::Diverged {
                        time,
                        tip_ratio: ratio,
                        reason,
                        kind: ResponseKind::Unbounded,
                    });
                }
            }
        }
    }

    /// Save the whole state (inputs included).
    pub fn snapshot(&self) -> SimState {
        self.state.clone()
    }

    /// Restore a state taken from a simulator of the same model and port mode.
    pub fn restore(&mut self, s: &SimState) -> Result<(), SimError> {
        if s.y.len() != self.state.y.len()
            || s.inputs.port_input.len() != self.model.ports.len()
            || s.charge_offsets.len() != self.state.charge_offsets.len()
        {
            return Err(SimError::BadState {
                reason: format!(
                    "state has {} values, this model needs {}",
                    s.y.len(),
                    self.state.y.len()
                ),
            });
        }
        self.state = s.clone();
        Ok(())
    }

    /// Serialize the state to bytes: magic, format version, model hash, port mode, values
    /// (time, initial energy, y, inputs, aerodynamic forces, charge offsets, lattice).
    pub fn serialize_state(&self) -> Vec<u8> {
        let s = &self.state;
        let mut out = Vec::new();
        out.extend_from_slice(STATE_MAGIC);
        out.extend_from_slice(&STATE_VERSION.to_le_bytes());
        out.extend_from_slice(&self.model.hash.to_le_bytes());
        out.push(match self.mode {
            PortMode::Voltage => 0,
            PortMode::Current => 1,
        });
        let mut vals: Vec<f64> = vec![s.time, s.initial_energy];
        vals.extend_from_slice(&s.y);
        let i = &s.inputs;
        vals.push(i.flow_speed);
        vals.extend_from_slice(&i.port_input);
        vals.extend(i.resistance.iter().map(|r| r.unwrap_or(f64::NAN)));
        vals.push(i.external_force);
        vals.push(i.shaker_amplitude);
        vals.push(i.shaker_frequency);
        vals.extend_from_slice(&i.aero_force);
        vals.extend_from_slice(&s.charge_offsets);
        match &s.aero {
            None => vals.push(0.0),
            Some(c) => {
                vals.push(1.0);
                vals.push(c.t0);
                vals.push(c.k as f64);
                vals.extend(c.model.state());
            }
        }
        out.extend_from_slice(&(vals.len() as u64).to_le_bytes());
        for v in vals {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out
    }

    /// Restore a state serialized by [`Simulator::serialize_state`] of the same model.
    pub fn deserialize_state(&mut self, bytes: &[u8]) -> Result<(), SimError> {
        let bad = |reason: String| SimError::BadState { reason };
        let head = STATE_MAGIC.len() + 4 + 8 + 1 + 8;
        if bytes.len() < head || &bytes[..4] != STATE_MAGIC {
            return Err(bad("not a piezoflag state (bad magic or too short)".into()));
        }
        let version = u32::from_le_bytes(bytes[4..8].try_into().unwrap());
        if version != STATE_VERSION {
            return Err(bad(format!(
                "state format version {version}, this library reads {STATE_VERSION}"
            )));
        }
        let hash = u64::from_le_bytes(bytes[8..16].try_into().unwrap());
        if hash != self.model.hash {
            return Err(bad(format!(
                "state belongs to another model or library version (hash {hash:016x}, this model {:016x})",
                self.model.hash
            )));
        }
        let mode = match bytes[16] {
            0 => PortMode::Voltage,
            1 => PortMode::Current,
            b => return Err(bad(format!("unknown port mode byte {b}"))),
        };
        if mode != self.mode {
            return Err(bad(format!(
                "state is for port mode {mode:?}, this instance uses {:?}",
                self.mode
            )));
        }
        let count = u64::from_le_bytes(bytes[17..25].try_into().unwrap()) as usize;
        let np = self.model.ports.len();
        let n = self.n;
        let ylen = self.state.y.len();
        let ns = self.state.charge_offsets.len();
        let base = 2 + ylen + 1 + 2 * np + 3 + n + ns;
        let aero_len = self.model.running_aero().state_len();
        let expect_still = base + 1;
        let expect_flow = base + 3 + aero_len;
        if (count != expect_still && count != expect_flow) || bytes.len() != head + 8 * count {
            let expect = if count > expect_still {
                expect_flow
            } else {
                expect_still
            };
            return Err(bad(format!(
                "state holds {count} values in {} bytes, this model needs {expect} values",
                bytes.len()
            )));
        }
        let vals: Vec<f64> = bytes[head..]
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
            .collect();
        let mut it = vals.into_iter();
        let mut take = |k: usize| -> Vec<f64> { (&mut it).take(k).collect() };
        let tv = take(2);
        let y = take(ylen);
        let u = take(1)[0];
        let port_input = take(np);
        let resistance: Vec<Option<f64>> = take(np)
            .into_iter()
            .map(|r| if r.is_nan() { None } else { Some(r) })
            .collect();
        let conductance = resistance
            .iter()
            .map(|r| r.map_or(0.0, |r| 1.0 / r))
            .collect();
        let rest = take(3);
        let aero_force = take(n);
        let charge_offsets = take(ns);
        let flag = take(1)[0];
        let aero = match (flag == 1.0, count == expect_flow) {
            (false, false) if flag == 0.0 => None,
            (true, true) => {
                let clock = take(2);
                let state = take(aero_len);
                let mut model = self.model.running_aero().clone();
                model.set_speed(u).map_err(|e| bad(e.to_string()))?;
                model.set_state(&state).map_err(|e| bad(e.to_string()))?;
                Some(AeroClock {
                    model,
                    t0: clock[0],
                    k: clock[1] as u64,
                })
            }
            _ => return Err(bad(format!("inconsistent aerodynamic flag {flag}"))),
        };
        if !(y.iter().chain(&charge_offsets).all(|v| v.is_finite()) && u.is_finite() && u >= 0.0) {
            return Err(bad("state holds non-finite values".into()));
        }
        self.state = SimState {
            aero,
            time: tv[0],
            initial_energy: tv[1],
            charge_offsets,
            y,
            inputs: Inputs {
                flow_speed: u,
                port_input,
                resistance,
                conductance,
                external_force: rest[0],
                shaker_amplitude: rest[1],
                shaker_frequency: rest[2],
                aero_force,
            },
        };
        Ok(())
    }
}

const STATE_MAGIC: &[u8; 4] = b"PZFS";
/// 2: the series strings' charge offsets (current-port mode) after the aerodynamic forces.
const STATE_VERSION: u32 = 2;

/// Ideal full-wave bridge with forward drop V_f per diode charging C₀ across R, fed from a
/// port of capacitance C_p at voltage v whose net source current (before the bridge) is i_net.
/// Returns (current drawn by the bridge from the port, with the sign of v; dV_dc/dt).
///
/// The bridge conducts when |v| ≥ V_dc + 2V_f and the current it would take,
/// i_b = (C₀ σ i_net + C_p V_dc/R)/(C₀ + C_p) with σ = sign v, is positive; |v| then moves with
/// V_dc: dV_dc/dt = (σ i_net − V_dc/R)/(C₀ + C_p). Otherwise C₀ discharges through R.
fn bridge_current(v: f64, vdc: f64, i_net: f64, cp: f64, c0: f64, r: f64, vf: f64) -> (f64, f64) {
    let sigma = if v > 0.0 || (v == 0.0 && i_net >= 0.0) {
        1.0
    } else {
        -1.0
    };
    let threshold = vdc + 2.0 * vf;
    if v.abs() >= threshold * (1.0 - 1e-12) {
        let ib = (c0 * sigma * i_net + cp * vdc / r) / (c0 + cp);
        if ib > 0.0 {
            return (sigma * ib, (sigma * i_net - vdc / r) / (c0 + cp));
        }
    }
    (0.0, -vdc / (r * c0))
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

#[inline]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    // four independent accumulators over exact chunks: no bounds checks, vectorisable
    let mut acc = [0.0; 4];
    let ca = a.chunks_exact(4);
    let cb = b.chunks_exact(4);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        acc[0] += x[0] * y[0];
        acc[1] += x[1] * y[1];
        acc[2] += x[2] * y[2];
        acc[3] += x[3] * y[3];
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// Solve A x = b in place for a small SPD matrix (row-major n×n); b becomes x.
fn cholesky_solve(a: &mut [f64], b: &mut [f64], n: usize) {
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i * n + k] * b[k];
        }
        b[i] = s / a[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= a[k * n + i] * b[k];
        }
        b[i] = s / a[i * n + i];
    }
}

impl Dynamics<'_> {
    fn port_outputs(&self, y: &[f64], k: usize, w: &mut Work) -> PortOutputs {
        let n = self.n;
        self.sheet_rates(y, w);
        let p = &self.model.ports[k];
        let v = self.port_voltage(y, k);
        let load_i = self.inputs.conductance[k] * v;
        let bridge = p.bridge.as_ref().map(|b| {
            let vdc = y[2 * n + self.offsets[k] + p.state_count() - 1];
            (vdc, vdc * vdc / b.load_resistance)
        });
        let src = self.norton_current(p, w);
        let host_i = match self.mode {
            PortMode::Voltage => self.inputs.port_input[k],
            PortMode::Current => src - load_i,
        };
        PortOutputs {
            voltage: v,
            source_current: src - load_i,
            host_power: v * host_i,
            load_power: bridge.map_or(v * load_i, |b| b.1),
            dc_voltage: bridge.map_or(0.0, |b| b.0),
        }
    }

    /// Norton source current of port p from the sheets' ġ_m in `w.dg`: Σ p_m Θ_m ġ_m
    /// (parallel) or C_eq Σ p_m Θ_m ġ_m / C_m (series; module doc).
    fn norton_current(&self, p: &PortInfo, w: &Work) -> f64 {
        let m = self.model;
        let source = |mm: &PortMember| mm.polarity * m.links[mm.sheet].coupling * w.dg[mm.sheet];
        match p.wiring {
            Wiring::Parallel => p.members.iter().map(source).sum(),
            Wiring::Series => {
                p.capacitance
                    * p.members
                        .iter()
                        .map(|mm| source(mm) / m.sheets[mm.sheet].capacitance)
                        .sum::<f64>()
            }
        }
    }

    /// Bending measure g = G(s_aft) − G(s_fore) of a sheet from its edge slopes, G(s) = s + s³/6
    /// with `nonlinear.electric = on`, G(s) = s otherwise (the rate is [`Self::sheet_rates`]'s).
    fn bending(&self, s_fore: f64, s_aft: f64) -> f64 {
        if self.model.electric_nonlinear {
            (s_aft + s_aft * s_aft * s_aft / 6.0) - (s_fore + s_fore * s_fore * s_fore / 6.0)
        } else {
            s_aft - s_fore
        }
    }

    /// g of sheet j at modal displacements q.
    fn bending_at(&self, q: &[f64], j: usize) -> f64 {
        let m = self.model;
        let l = &m.links[j];
        self.bending(
            dot(&m.edges[l.fore].slope, q),
            dot(&m.edges[l.aft].slope, q),
        )
    }

    /// Sheet voltages of series port p in current-port mode at terminal voltage v (module doc):
    /// V_m = (Θ_m g_m − p_m (C_eq (S − v) + d_m)) / C_m with S = Σ p_j Θ_j g_j / C_j and
    /// `g(j)` the bending measure of sheet j; calls `out(j, V_j)` for each member.
    fn series_voltages(
        &self,
        p: &PortInfo,
        v: f64,
        g: impl Fn(usize) -> f64,
        mut out: impl FnMut(usize, f64),
    ) {
        let m = self.model;
        let open: f64 = p
            .members
            .iter()
            .map(|mm| {
                mm.polarity * m.links[mm.sheet].coupling * g(mm.sheet)
                    / m.sheets[mm.sheet].capacitance
            })
            .sum();
        let common = p.capacitance * (open - v);
        for mm in &p.members {
            let j = mm.sheet;
            let charge =
                m.links[j].coupling * g(j) - mm.polarity * (common + self.charge_offsets[j]);
            out(j, charge / m.sheets[j].capacitance);
        }
    }

    /// Internal-node charge offsets d_m (per sheet) of the series strings in current-port mode
    /// for the modal state of y and sheet voltages `sheet_v` (`None`: uncharged sheets), with
    /// u_m = p_m (Θ_m g_m − C_m V_m) and d_m = u_m − C_eq Σ_j u_j / C_j; 0 for other sheets.
    fn charge_offsets(&self, y: &[f64], sheet_v: Option<&[f64]>) -> Vec<f64> {
        let m = self.model;
        let mut d = vec![0.0; m.sheets.len()];
        if self.mode != PortMode::Current {
            return d;
        }
        let q = &y[..self.n];
        for p in m.ports.iter().filter(|p| p.wiring == Wiring::Series) {
            let u = |mm: &PortMember| {
                let v = sheet_v.map_or(0.0, |v| v[mm.sheet]);
                mm.polarity
                    * (m.links[mm.sheet].coupling * self.bending_at(q, mm.sheet)
                        - m.sheets[mm.sheet].capacitance * v)
            };
            let mean = p.capacitance
                * p.members
                    .iter()
                    .map(|mm| u(mm) / m.sheets[mm.sheet].capacitance)
                    .sum::<f64>();
            for mm in &p.members {
                d[mm.sheet] = u(mm) - mean;
            }
        }
        d
    }

    /// Terminal voltage of port k from a state vector.
    pub(crate) fn port_voltage(&self, y: &[f64], k: usize) -> f64 {
        if self.mode == PortMode::Current {
            return self.inputs.port_input[k];
        }
        let base = 2 * self.n + self.offsets[k];
        let p = &self.model.ports[k];
        match p.wiring {
            Wiring::Parallel => y[base],
            Wiring::Series => p
                .members
                .iter()
                .enumerate()
                .map(|(j, m)| m.polarity * y[base + j])
                .sum(),
        }
    }

    /// Slopes and ġ_m at the sheet edges for state y: fills w.slopes, w.slope_rates, w.dg (ġ_m).
    pub(crate) fn sheet_rates(&self, y: &[f64], w: &mut Work) {
        let n = self.n;
        let m = &self.model;
        let nl = m.electric_nonlinear;
        let (q, qd) = (&y[..n], &y[n..2 * n]);
        for (e, edge) in m.edges.iter().enumerate() {
            let s = dot(&edge.slope, q);
            let sd = dot(&edge.slope, qd);
            let f = if nl { 1.0 + 0.5 * s * s } else { 1.0 };
            w.slopes[e] = s;
            w.slope_rates[e] = f * sd;
        }
        for (j, link) in m.links.iter().enumerate() {
            w.dg[j] = w.slope_rates[link.aft] - w.slope_rates[link.fore];
        }
    }

    /// Electric energy held by port k in voltage-port mode: ½ C V² of its sheets (½ Σ C_m V_m²
    /// for a series string) plus ½ C₀ V_dc² of a bridge load, J.
    pub(crate) fn port_electric_energy(&self, y: &[f64], k: usize) -> f64 {
        let m = self.model;
        let p = &m.ports[k];
        let base = 2 * self.n + self.offsets[k];
        let own = match p.wiring {
            Wiring::Parallel => 0.5 * p.capacitance * y[base] * y[base],
            Wiring::Series => p
                .members
                .iter()
                .enumerate()
                .map(|(j, mm)| 0.5 * m.sheets[mm.sheet].capacitance * y[base + j] * y[base + j])
                .sum(),
        };
        let bridge = p.bridge.as_ref().map_or(0.0, |b| {
            let vdc = y[base + p.state_count() - 1];
            0.5 * b.storage_capacitance * vdc * vdc
        });
        own + bridge
    }

    /// Move the charge `dq` (C) into port k's terminals in voltage-port mode: V += dq/C for a
    /// parallel group; for a series string the charge flows through every sheet,
    /// V_m += p_m dq/C_m (so V changes by dq/C_eq).
    pub(crate) fn add_port_charge(&self, y: &mut [f64], k: usize, dq: f64) {
        let m = self.model;
        let p = &m.ports[k];
        let base = 2 * self.n + self.offsets[k];
        match p.wiring {
            Wiring::Parallel => y[base] += dq / p.capacitance,
            Wiring::Series => {
                for (j, mm) in p.members.iter().enumerate() {
                    y[base + j] += mm.polarity * dq / m.sheets[mm.sheet].capacitance;
                }
            }
        }
    }

    /// Energies of state y: (stored total, kinetic, strain, electric).
    pub(crate) fn energies(&self, y: &[f64]) -> (f64, f64, f64, f64) {
        let n = self.n;
        let m = &self.model;
        let q = &y[..n];
        let qd = &y[n..2 * n];
        let c = &m.coefficients;
        let mut kin = 0.0;
        let mut strain = 0.0;
        for i in 0..n {
            kin += 0.5 * m.modes.generalized_masses[i] * qd[i] * qd[i];
            let dq = q[i] - m.rest_shape[i];
            strain += 0.5 * m.stiffness[i] * dq * dq;
        }
        if let Some(ex) = &m.exact {
            // ½ q̇ᵀ M(q) q̇ (bending energy exactly quadratic)
            let mut ew = ex.beam.work();
            ex.beam.evaluate(q, qd, &mut ew);
            let mut mm = vec![0.0; n * n];
            ex.beam.mass_matrix(&ew, &mut mm);
            kin = 0.0;
            for i in 0..n {
                kin += 0.5 * qd[i] * dot(&mm[i * n..(i + 1) * n], qd);
            }
        } else if m.def.nonlinear.inertia != InertiaVariant::Off {
            // ½ Σ M_ijkl q_i q̇_j q_k q̇_l
            kin += 0.5 * contract4(&c.inertia, n, [q, qd, q, qd]);
        }
        if m.exact.is_none() && m.def.nonlinear.stiffness == Switch::On {
            // ¼ Σ P_ijkl q_i q_j q_k q_l
            strain += 0.25 * contract4(&c.stiffness, n, [q, q, q, q]);
        }
        let mut el = 0.0;
        if self.mode == PortMode::Current {
            // what the FMU holds of the series strings: E_int = ½ Σ C_m V_m² − ½ C_eq V², the
            // string's energy with its terminals shorted (module doc)
            for p in m.ports.iter().filter(|p| p.wiring == Wiring::Series) {
                let g = |j: usize| self.bending_at(q, j);
                self.series_voltages(p, 0.0, g, |j, vm| {
                    el += 0.5 * m.sheets[j].capacitance * vm * vm;
                });
            }
        } else {
            for k in 0..m.ports.len() {
                el += self.port_electric_energy(y, k);
            }
        }
        (kin + strain + el, kin, strain, el)
    }

    /// Total point force at x_f at time t, N.
    pub(crate) fn point_force(&self, t: f64) -> f64 {
        let i = &self.inputs;
        if i.shaker_amplitude == 0.0 {
            return i.external_force;
        }
        i.external_force
            + i.shaker_amplitude * (2.0 * std::f64::consts::PI * i.shaker_frequency * t).sin()
    }

    /// dy/dt at (t, y).
    pub(crate) fn derivative(&self, t: f64, y: &[f64], dy: &mut [f64], w: &mut Work) {
        let n = self.n;
        let m = self.model;
        let inp = &self.inputs;
        let f = self.point_force(t);
        if let (Some(ex), Some(ew)) = (&m.exact, w.exact.as_mut()) {
            ex.beam.evaluate(&y[..n], &y[n..2 * n], ew);
            if f != 0.0 {
                ex.beam.shaker_vector(ew, &mut w.shaker);
            }
        }

        // electric: sheet voltages
        self.sheet_rates(y, w);
        let fast = match self.mode {
            PortMode::Voltage => m.parallel_ports.as_ref(),
            PortMode::Current => None,
        };
        if let Some(pp) = fast {
            let v = &y[2 * n..2 * n + m.ports.len()];
            for j in 0..pp.sheet_port.len() {
                w.sheet_v[j] = pp.sheet_polarity[j] * v[pp.sheet_port[j]];
            }
        } else {
            self.sheet_voltages(y, w);
        }
        self.electric_forces(y, w, f);
        self.mechanics(y, dy, w);
        if let Some(pp) = fast {
            let np = m.ports.len();
            let (mut p_load, mut p_host) = (0.0, 0.0);
            let src = &mut w.port_src;
            src.iter_mut().for_each(|x| *x = 0.0);
            for j in 0..pp.sheet_port.len() {
                src[pp.sheet_port[j]] += pp.sheet_ptheta[j] * w.dg[j];
            }
            for k in 0..np {
                let v = y[2 * n + k];
                let i_load = inp.conductance[k] * v;
                let i_host = inp.port_input[k];
                dy[2 * n + k] = (src[k] - i_load - i_host) * pp.inverse_capacitance[k];
                p_load += v * i_load;
                p_host += v * i_host;
            }
            self.ledger(y, dy, w, f, p_load, p_host);
        } else {
            self.general_ports(y, dy, w, f);
        }
    }

    fn sheet_voltages(&self, y: &[f64], w: &mut Work) {
        let n = self.n;
        let m = self.model;
        for (k, p) in m.ports.iter().enumerate() {
            let v = self.port_voltage(y, k);
            match p.wiring {
                Wiring::Parallel => {
                    for mm in &p.members {
                        w.sheet_v[mm.sheet] = mm.polarity * v;
                    }
                }
                Wiring::Series if self.mode == PortMode::Current => {
                    let g = |j: usize| {
                        let l = &m.links[j];
                        self.bending(w.slopes[l.fore], w.slopes[l.aft])
                    };
                    self.series_voltages(p, v, g, |j, vm| w.sheet_v[j] = vm);
                }
                Wiring::Series => {
                    let base = 2 * n + self.offsets[k];
                    for (j, mm) in p.members.iter().enumerate() {
                        w.sheet_v[mm.sheet] = y[base + j];
                    }
                }
            }
        }
    }

    /// Right-hand side of the modal equations before the nonlinear structural terms:
    /// point force, aerodynamic force, linear damping and stiffness, electric force.
    fn electric_forces(&self, y: &[f64], w: &mut Work, f: f64) {
        let n = self.n;
        let m = self.model;
        let (q, qd) = (&y[..n], &y[n..2 * n]);
        let inp = &self.inputs;
        // generalised electric force: Σ_m Θ_m V_m [φ′_i (1 + ½ w′²)]
        w.edge_charge.iter_mut().for_each(|x| *x = 0.0);
        for (j, link) in m.links.iter().enumerate() {
            let cv = link.coupling * w.sheet_v[j];
            w.edge_charge[link.aft] += cv;
            w.edge_charge[link.fore] -= cv;
        }
        let nl_el = m.electric_nonlinear;
        for i in 0..n {
            w.rhs[i] = f * w.shaker[i] + inp.aero_force[i]
                - m.damping[i] * qd[i]
                - m.stiffness[i] * (q[i] - m.rest_shape[i]);
        }
        for (e, edge) in m.edges.iter().enumerate() {
            let ce = w.edge_charge[e];
            if ce == 0.0 {
                continue;
            }
            let s = w.slopes[e];
            let fac = if nl_el { 1.0 + 0.5 * s * s } else { 1.0 };
            for i in 0..n {
                w.rhs[i] -= ce * fac * edge.slope[i];
            }
        }
    }

    /// Nonlinear structural terms, the mass-matrix solve, and dy[..2n].
    fn mechanics(&self, y: &[f64], dy: &mut [f64], w: &mut Work) {
        let n = self.n;
        let m = self.model;
        if let (Some(ex), Some(ew)) = (&m.exact, w.exact.as_mut()) {
            // exact beam: M(q) q̈ = rhs − ∫ m a_i·c (+ drag), state evaluated in `derivative`
            let qd = &y[n..2 * n];
            ex.beam.subtract_inertial_forces(ew, &mut w.rhs);
            w.drag_power = if m.drag_factor > 0.0 {
                let drag = DragParameters {
                    factor: m.drag_factor,
                    flow_speed: self.inputs.flow_speed,
                };
                ex.beam.add_drag_forces(qd, drag, ew, &mut w.rhs)
            } else {
                0.0
            };
            ex.beam.mass_matrix(ew, &mut w.mass);
            cholesky_solve(&mut w.mass, &mut w.rhs, n);
            dy[..n].copy_from_slice(qd);
            dy[n..2 * n].copy_from_slice(&w.rhs);
            return;
        }
        let c = &m.coefficients;
        let (q, qd) = (&y[..n], &y[n..2 * n]);
        // cubic stiffness over distinct triples
        let kn = &m.kernels;
        if m.def.nonlinear.stiffness == Switch::On {
            let nt = kn.triples.len();
            for (t, &[a, b, d]) in kn.triples.iter().enumerate() {
                w.mono[t] = q[a] * q[b] * q[d];
            }
            for i in 0..n {
                let row = &kn.stiffness[i * nt..(i + 1) * nt];
                w.rhs[i] -= dot(row, &w.mono[..nt]);
            }
        }
        if m.def.nonlinear.inertia != InertiaVariant::Off {
            // mass matrix M + N(q)
            for i in 0..n {
                for l in 0..n {
                    w.mass[i * n + l] = if i == l {
                        m.modes.generalized_masses[i]
                    } else {
                        0.0
                    };
                }
            }
            let np = kn.pairs.len();
            for (p, &[a, b]) in kn.pairs.iter().enumerate() {
                w.mono[p] = q[a] * q[b];
                w.mono2[p] = qd[a] * qd[b];
            }
            for (p, &[i, l]) in kn.pairs.iter().enumerate() {
                let v = dot(&kn.mass[p * np..(p + 1) * np], &w.mono[..np]);
                w.mass[i * n + l] += v;
                if i != l {
                    w.mass[l * n + i] += v;
                }
            }
            for p in 0..np {
                w.zpair[p] = dot(&kn.velocity[p * np..(p + 1) * np], &w.mono2[..np]);
            }
            for i in 0..n {
                let mut vel = 0.0;
                for j in 0..n {
                    vel += q[j] * w.zpair[kn.pair_index[i * n + j]];
                }
                w.rhs[i] -= vel;
            }
            let mi = &c.inertia;
            if m.def.nonlinear.inertia == InertiaVariant::Printed {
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
                    w.rhs[i] -= s;
                }
            }
        }
        w.drag_power = match (&m.drag_grid, w.exact.as_mut()) {
            (Some(grid), Some(ew)) => {
                let drag = DragParameters {
                    factor: m.drag_factor,
                    flow_speed: self.inputs.flow_speed,
                };
                grid.add_linear_drag_forces(q, qd, drag, ew, &mut w.rhs)
            }
            _ => 0.0,
        };
        // solve (M + N) q̈ = rhs by Cholesky (diagonal without axial inertia)
        if m.def.nonlinear.inertia == InertiaVariant::Off {
            for i in 0..n {
                w.rhs[i] /= m.modes.generalized_masses[i];
            }
        } else {
            cholesky_solve(&mut w.mass, &mut w.rhs, n);
        }
        dy[..n].copy_from_slice(qd);
        dy[n..2 * n].copy_from_slice(&w.rhs);
    }

    /// Port equations for any wiring and port mode, then the ledger.
    fn general_ports(&self, y: &[f64], dy: &mut [f64], w: &mut Work, f: f64) {
        let n = self.n;
        let m = self.model;
        let inp = &self.inputs;
        // port equations and ledger powers
        let mut p_load = 0.0;
        let mut p_host = 0.0;
        for (k, p) in m.ports.iter().enumerate() {
            let v = self.port_voltage(y, k);
            let mut i_load = inp.conductance[k] * v;
            p_load += v * i_load;
            match self.mode {
                PortMode::Voltage => {
                    let i_host = inp.port_input[k];
                    let base = 2 * n + self.offsets[k];
                    if let Some(bridge) = &p.bridge
                        && let Some(vf) = bridge.forward_drop()
                    {
                        let (c0, r) = (bridge.storage_capacitance, bridge.load_resistance);
                        // source current seen at the terminals (Norton: Σ p Θ ġ parallel,
                        // C_eq Σ p Θ ġ / C_m series); then the ideal-diode bridge (module doc)
                        let i_s = self.norton_current(p, w);
                        let dc = base + p.state_count() - 1;
                        let vdc = y[dc];
                        let (i_b, dvdc) =
                            bridge_current(v, vdc, i_s - i_load - i_host, p.capacitance, c0, r, vf);
                        dy[dc] = dvdc;
                        p_load += vdc * vdc / r + 2.0 * vf * i_b.abs();
                        i_load += i_b;
                    }
                    if let Some(bridge) = &p.bridge
                        && bridge.forward_drop().is_none()
                    {
                        // Shockley bridge: its stiff network is advanced by relax_bridges
                        // around each RK4 step (Strang splitting); C₀ is frozen here
                        dy[base + p.state_count() - 1] = 0.0;
                    }
                    match p.wiring {
                        Wiring::Parallel => {
                            let src: f64 = p
                                .members
                                .iter()
                                .map(|mm| mm.polarity * m.links[mm.sheet].coupling * w.dg[mm.sheet])
                                .sum();
                            dy[base] = (src - i_load - i_host) / p.capacitance;
                        }
                        Wiring::Series => {
                            let current = i_load + i_host;
                            for (j, mm) in p.members.iter().enumerate() {
                                let sheet = &m.sheets[mm.sheet];
                                dy[base + j] = (m.links[mm.sheet].coupling * w.dg[mm.sheet]
                                    - mm.polarity * current)
                                    / sheet.capacitance;
                            }
                        }
                    }
                    p_host += v * i_host;
                }
                PortMode::Current => p_host += v * (self.norton_current(p, w) - i_load),
            }
        }
        self.ledger(y, dy, w, f, p_load, p_host);
    }

    /// Ledger powers: damping, loads, host, point force, air.
    fn ledger(&self, y: &[f64], dy: &mut [f64], w: &Work, f: f64, p_load: f64, p_host: f64) {
        let n = self.n;
        let m = self.model;
        let inp = &self.inputs;
        let qd = &y[n..2 * n];
        let lo = 2 * n + self.ne;
        let mut p_damp = 0.0;
        let mut p_aero = 0.0;
        let mut wdot_f = 0.0;
        for i in 0..n {
            p_damp += m.damping[i] * qd[i] * qd[i];
            p_aero += inp.aero_force[i] * qd[i];
            wdot_f += w.shaker[i] * qd[i];
        }
        dy[lo] = p_damp;
        dy[lo + 1] = p_load;
        dy[lo + 2] = p_host;
        dy[lo + 3] = f * wdot_f;
        dy[lo + 4] = p_aero;
        dy[lo + 5] = w.drag_power;
    }
}
