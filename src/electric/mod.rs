//! Electric: piezo sheets, their grouping into ports, and the built-in loads.
//!
//! Sheet m (after Stanton et al. 2010 and Dunnmon et al. 2011; see docs/model.md §4) has
//! capacitance C_m = ε33 b_m l_m / t_m and coupling
//! Θ_m = ±½ e31 b_m (t_s + t_m) (C/m; + on the top surface, − on the bottom: the lever arm of the
//! layer from the substrate mid-plane). Its bending measure is the slope jump over the sheet: for
//! the geometrically exact beam (the default) the rotation difference
//! g_m = θ(s_aft) − θ(s_fore), linear in q; for the cubic beam
//!
//! ```text
//! g_m(q) = [w′ + w′³/6]_fore^aft,   ∂g_m/∂q_i = [φ′_i (1 + ½ w′²)]_fore^aft
//! ```
//!
//! (the cubic part only with `nonlinear.electric = on`). A **port** groups sheets:
//!
//! - parallel: one voltage V across all, `Σ C_m V̇ + V/R + i = Σ p_m Θ_m ġ_m`;
//! - series: one current I = V/R + i through all, `C_m V̇_m = Θ_m ġ_m − p_m I`, V = Σ p_m V_m;
//!
//! with p_m = ±1 the sheet's polarity in the group. Seen from the terminals a port is a Norton
//! source in parallel with [`PortInfo::capacitance`]: Σ p_m Θ_m ġ_m with Σ C_m (parallel),
//! C_eq Σ p_m Θ_m ġ_m / C_m with 1/C_eq = Σ 1/C_m (series) — what the host holds in
//! current-port mode (see [`crate::system`]). The force on the beam is
//! −Σ_m Θ_m V_m ∂g_m/∂q_i, so the mechanical power Σ Θ_m V_m ġ_m leaving the beam is exactly
//! the electrical power entering the sheets.

pub mod bridge;

pub use bridge::{BridgeCircuit, DiodeLaw, ShockleyBridge, ShockleyDiode};

use crate::spec::{Load, ModelDefinition, Wiring};
use crate::structure::surface_sign;

/// Electrical constants of one sheet.
#[derive(Debug, Clone, PartialEq)]
pub struct SheetElectric {
    /// Sheet name.
    pub name: String,
    /// Capacitance C_m = ε33 b l / t, F.
    pub capacitance: f64,
    /// Coupling Θ_m = ±½ e31 b (t_s + t), C/m.
    pub coupling: f64,
    /// Fore edge x, m.
    pub fore: f64,
    /// Aft edge x, m.
    pub aft: f64,
}

/// One member of a port: sheet index and polarity ±1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PortMember {
    /// Index into the model's sheets.
    pub sheet: usize,
    /// +1 or −1.
    pub polarity: f64,
}

/// An electrical port as built from the definition.
#[derive(Debug, Clone, PartialEq)]
pub struct PortInfo {
    /// Port name.
    pub name: String,
    /// Member sheets.
    pub members: Vec<PortMember>,
    /// Parallel or series.
    pub wiring: Wiring,
    /// Built-in load.
    pub load: Load,
    /// The diode bridge of a bridge load (from `load`).
    pub bridge: Option<BridgeCircuit>,
    /// Effective capacitance seen at the terminals, F (Σ C_m parallel, 1/Σ(1/C_m) series).
    pub capacitance: f64,
    /// Norton coupling of the port, C/m: its short-circuit current is Σ p_m Θ_m ġ_m (parallel)
    /// or C_eq Σ p_m Θ_m ġ_m / C_m (series), so this is Σ p_m Θ_m or C_eq Σ p_m Θ_m / C_m (for
    /// a single sheet: its Θ; for a series pair of equal sheets: one sheet's Θ).
    pub coupling: f64,
}

impl PortInfo {
    /// Electric states this port owns in voltage-port mode: its voltage (parallel) or its
    /// sheets' voltages (series), plus V_dc of a bridge load.
    pub fn state_count(&self) -> usize {
        let own = match self.wiring {
            Wiring::Parallel => 1,
            Wiring::Series => self.members.len(),
        };
        own + usize::from(self.bridge.is_some())
    }
}

/// Build the sheets' electrical constants.
pub fn sheets(def: &ModelDefinition) -> Vec<SheetElectric> {
    let ts = def.substrate.thickness;
    def.sheets
        .iter()
        .map(|s| {
            let mat = &def.materials[&s.material];
            SheetElectric {
                name: s.name.clone(),
                capacitance: mat.permittivity * s.width * s.length / mat.thickness,
                coupling: surface_sign(s.surface) * 0.5 * mat.e31 * s.width * (ts + mat.thickness),
                fore: s.x_start,
                aft: s.x_start + s.length,
            }
        })
        .collect()
}

/// Build the ports (one per sheet when the definition names none).
pub fn ports(def: &ModelDefinition, sheets: &[SheetElectric]) -> Vec<PortInfo> {
    def.effective_ports()
        .iter()
        .map(|p| {
            let members: Vec<PortMember> = p
                .sheets
                .iter()
                .map(|n| {
                    let (bare, pol) = match n.strip_prefix('-') {
                        Some(b) => (b, -1.0),
                        None => (n.as_str(), 1.0),
                    };
                    PortMember {
                        sheet: sheets
                            .iter()
                            .position(|s| s.name == bare)
                            .expect("validated"),
                        polarity: pol,
                    }
                })
                .collect();
            let capacitance: f64 = match p.wiring {
                Wiring::Parallel => members.iter().map(|m| sheets[m.sheet].capacitance).sum(),
                Wiring::Series => {
                    1.0 / members
                        .iter()
                        .map(|m| 1.0 / sheets[m.sheet].capacitance)
                        .sum::<f64>()
                }
            };
            let load = p.load.unwrap_or(def.default_load);
            // the short-circuit current of a series string is C_eq Σ p Θ ġ / C_m
            let norton_weight = |m: &PortMember| match p.wiring {
                Wiring::Parallel => 1.0,
                Wiring::Series => capacitance / sheets[m.sheet].capacitance,
            };
            PortInfo {
                name: p.name.clone(),
                coupling: members
                    .iter()
                    .map(|m| m.polarity * sheets[m.sheet].coupling * norton_weight(m))
                    .sum(),
                members,
                wiring: p.wiring,
                load,
                bridge: BridgeCircuit::from_load(&load),
                capacitance,
            }
        })
        .collect()
}
