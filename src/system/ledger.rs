//! The energy ledger: stored energies and the integrated powers of a run.

use super::Simulator;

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

impl Simulator {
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
}
