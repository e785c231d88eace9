//! The right-hand side of the coupled equations: [`Dynamics`] borrows the model, the inputs and
//! the state layout and evaluates dy/dt (mechanics, sheet voltages, port equations, ledger
//! powers), the port outputs and the stored energies.
#![allow(clippy::needless_range_loop)] // index loops mirror the equations' sums

use super::state::{Inputs, Work};
use super::{CoupledModel, PortMode, PortOutputs};
use crate::electric::{PortInfo, PortMember};
use crate::numeric::dot;
use crate::spec::Wiring;
use crate::structure::exact::DragParameters;
use crate::structure::large_amplitude::MassMatrix;

/// The right-hand side, borrowing what it needs.
pub(super) struct Dynamics<'a> {
    pub(super) model: &'a CoupledModel,
    pub(super) mode: PortMode,
    pub(super) n: usize,
    pub(super) ne: usize,
    pub(super) offsets: &'a [usize],
    pub(super) inputs: &'a Inputs,
    pub(super) charge_offsets: &'a [f64],
}

/// A pivot of the Cholesky factorisation was not positive (or NaN): the matrix is not
/// positive definite.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct NotPositiveDefinite;

/// Solve A x = b in place for a small SPD matrix (row-major n×n); b becomes x. A non-positive
/// or NaN pivot stops the factorisation with an error (A and b partly overwritten). The common
/// sizes are compiled with n fixed (loops unrolled, no bounds checks): the same operations in
/// the same order.
#[inline(always)]
fn cholesky_solve(a: &mut [f64], b: &mut [f64], n: usize) -> Result<(), NotPositiveDefinite> {
    match n {
        1 => cholesky_solve_sized(a, b, 1),
        2 => cholesky_solve_sized(a, b, 2),
        3 => cholesky_solve_sized(a, b, 3),
        4 => cholesky_solve_sized(a, b, 4),
        5 => cholesky_solve_sized(a, b, 5),
        6 => cholesky_solve_sized(a, b, 6),
        7 => cholesky_solve_sized(a, b, 7),
        8 => cholesky_solve_sized(a, b, 8),
        _ => cholesky_solve_sized(a, b, n),
    }
}

/// [`cholesky_solve`]'s body, inlined where n is a constant.
#[inline(always)]
fn cholesky_solve_sized(a: &mut [f64], b: &mut [f64], n: usize) -> Result<(), NotPositiveDefinite> {
    let (a, b) = (&mut a[..n * n], &mut b[..n]);
    // the reciprocals of the pivots: one division per column instead of one per entry
    let mut inv = [0.0f64; 16];
    let inv = if n <= 16 {
        &mut inv[..n]
    } else {
        &mut vec![0.0; n][..]
    };
    for j in 0..n {
        let row_j = &mut a[j * n..(j + 1) * n];
        let mut d = row_j[j];
        for k in 0..j {
            d -= row_j[k] * row_j[k];
        }
        if d.is_nan() || d <= 0.0 {
            return Err(NotPositiveDefinite);
        }
        let d = d.sqrt();
        row_j[j] = d;
        inv[j] = 1.0 / d;
        for i in j + 1..n {
            let (upper, lower) = a.split_at_mut(i * n);
            let row_j = &upper[j * n..j * n + j];
            let row_i = &mut lower[..n];
            let mut s = row_i[j];
            for k in 0..j {
                s -= row_i[k] * row_j[k];
            }
            row_i[j] = s * inv[j];
        }
    }
    for i in 0..n {
        let row = &a[i * n..i * n + i];
        let mut s = b[i];
        for k in 0..i {
            s -= row[k] * b[k];
        }
        b[i] = s * inv[i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= a[k * n + i] * b[k];
        }
        b[i] = s * inv[i];
    }
    Ok(())
}

impl Dynamics<'_> {
    pub(super) fn port_outputs(&self, y: &[f64], k: usize, w: &mut Work) -> PortOutputs {
        let src = match self.modal_sources(y, w) {
            Some(source) => source[k],
            None => {
                self.sheet_rates(y, w);
                self.norton_current(&self.model.ports[k], w)
            }
        };
        self.port_outputs_with_source(y, k, src)
    }

    /// Every port's outputs into `out` (one evaluation of the sources for all).
    pub(super) fn all_port_outputs(&self, y: &[f64], w: &mut Work, out: &mut Vec<PortOutputs>) {
        out.clear();
        let ports = 0..self.model.ports.len();
        if let Some(source) = self.modal_sources(y, w) {
            out.extend(ports.map(|k| self.port_outputs_with_source(y, k, source[k])));
            return;
        }
        self.sheet_rates(y, w);
        let source = |k| self.norton_current(&self.model.ports[k], w);
        out.extend(ports.map(|k| self.port_outputs_with_source(y, k, source(k))));
    }

    /// When the right-hand side takes the ports' source currents from the modal map χ (voltage
    /// ports that are all parallel groups without bridges, a bending measure linear in the edge
    /// slopes): I = χᵀ q̇ into `w.port_source`, summed as the right-hand side sums it (so the
    /// outputs' current is the equations' to the bit).
    #[inline]
    fn modal_sources<'w>(&self, y: &[f64], w: &'w mut Work) -> Option<&'w [f64]> {
        let chi = match self.mode {
            PortMode::Voltage => self.model.parallel_ports.as_ref()?.modal_map.as_deref()?,
            PortMode::Current => return None,
        };
        let (n, np) = (self.n, self.model.ports.len());
        let source = &mut w.port_source[..np];
        crate::numeric::transpose_rows(chi, &y[n..2 * n], source);
        Some(source)
    }

    /// The outputs of port k for its Norton source current `src` (A).
    #[inline(always)]
    fn port_outputs_with_source(&self, y: &[f64], k: usize, src: f64) -> PortOutputs {
        let n = self.n;
        let p = &self.model.ports[k];
        let v = self.port_voltage(y, k);
        let load_i = self.inputs.conductance[k] * v;
        let bridge = p.bridge.as_ref().map(|b| {
            let vdc = y[2 * n + self.offsets[k] + p.state_count() - 1];
            (vdc, vdc * vdc / b.load_resistance)
        });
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
    #[inline(always)]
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
    #[inline(always)]
    fn bending(&self, s_fore: f64, s_aft: f64) -> f64 {
        self.model.beam.bending_measure().g(s_fore, s_aft)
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
    pub(super) fn charge_offsets(&self, y: &[f64], sheet_v: Option<&[f64]>) -> Vec<f64> {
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
    #[inline(always)]
    pub(super) fn port_voltage(&self, y: &[f64], k: usize) -> f64 {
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
    #[inline(always)]
    pub(super) fn sheet_rates(&self, y: &[f64], w: &mut Work) {
        let m = &self.model;
        self.edge_rates(y, w);
        for (j, link) in m.links.iter().enumerate() {
            w.dg[j] = w.slope_rates[link.aft] - w.slope_rates[link.fore];
        }
    }

    /// Slopes and the rates Ġ_e = G′(s_e) ṡ_e at the edge points: fills w.slopes, w.slope_rates.
    #[inline(always)]
    fn edge_rates(&self, y: &[f64], w: &mut Work) {
        let n = self.n;
        let m = &self.model;
        let measure = m.beam.bending_measure();
        let (q, qd) = (&y[..n], &y[n..2 * n]);
        for ((edge, s_out), r_out) in m
            .edges
            .iter()
            .zip(w.slopes.iter_mut())
            .zip(w.slope_rates.iter_mut())
        {
            let s = dot(&edge.slope, q);
            let sd = dot(&edge.slope, qd);
            *s_out = s;
            *r_out = measure.slope_factor(s) * sd;
        }
    }

    /// Electric energy held by port k in voltage-port mode: ½ C V² of its sheets (½ Σ C_m V_m²
    /// for a series string) plus ½ C₀ V_dc² of a bridge load, J.
    pub(super) fn port_electric_energy(&self, y: &[f64], k: usize) -> f64 {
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
    pub(super) fn add_port_charge(&self, y: &mut [f64], k: usize, dq: f64) {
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
    pub(super) fn energies(&self, y: &[f64]) -> (f64, f64, f64, f64) {
        let n = self.n;
        let m = &self.model;
        let q = &y[..n];
        let qd = &y[n..2 * n];
        let mut strain = 0.0;
        for i in 0..n {
            let dq = q[i] - m.rest_shape[i];
            strain += 0.5 * m.stiffness[i] * dq * dq;
        }
        let kin = m.beam.kinetic_energy(q, qd);
        strain += m.beam.nonlinear_strain_energy(q);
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
    #[inline(always)]
    pub(super) fn point_force(&self, t: f64) -> f64 {
        let i = &self.inputs;
        if i.shaker_amplitude == 0.0 {
            return i.external_force;
        }
        i.external_force
            + i.shaker_amplitude * (2.0 * std::f64::consts::PI * i.shaker_frequency * t).sin()
    }

    /// dy/dt at (t, y), compiled for the CPU's vector instructions (the model's
    /// [`pulp::Arch`]): the body and every helper it calls are inlined into one entry point per
    /// instruction set. Rust never fuses a multiply and an add it was not told to, so the
    /// results are the same on every instruction set, to the bit.
    pub(super) fn derivative(&self, t: f64, y: &[f64], dy: &mut [f64], w: &mut Work) {
        struct Op<'a, 'b> {
            dynamics: &'a Dynamics<'b>,
            t: f64,
            y: &'a [f64],
            dy: &'a mut [f64],
            w: &'a mut Work,
        }
        impl pulp::WithSimd for Op<'_, '_> {
            type Output = ();
            #[inline(always)]
            fn with_simd<S: pulp::Simd>(self, _: S) {
                self.dynamics
                    .derivative_body(self.t, self.y, self.dy, self.w)
            }
        }
        self.model.arch.dispatch(Op {
            dynamics: self,
            t,
            y,
            dy,
            w,
        });
    }

    /// [`Self::derivative`] on the instruction set of its caller.
    #[inline(always)]
    fn derivative_body(&self, t: f64, y: &[f64], dy: &mut [f64], w: &mut Work) {
        let n = self.n;
        let m = self.model;
        let inp = &self.inputs;
        let f = self.point_force(t);
        m.beam.evaluate(&y[..n], &y[n..2 * n], &mut w.beam);
        if f != 0.0 {
            m.beam.shaker_vector(&mut w.beam, &mut w.shaker);
        }

        // electric: sheet voltages and the edge charges
        let fast = match self.mode {
            PortMode::Voltage => m.parallel_ports.as_ref(),
            PortMode::Current => None,
        };
        let np = m.ports.len();
        match fast {
            Some(pp) if pp.modal_map.is_some() => {}
            Some(pp) => {
                // parallel groups on voltage ports: the edge charges are the coupling map times
                // the port voltages (the map is empty without sheets: the chunk size 1 then
                // meets no chunk)
                self.edge_rates(y, w);
                let v = &y[2 * n..2 * n + np];
                let edges = (pp.coupling_map.len() / np.max(1)).min(w.edge_charge.len());
                crate::numeric::dot_rows(&pp.coupling_map, v, &mut w.edge_charge[..edges]);
            }
            None => {
                self.sheet_rates(y, w);
                self.sheet_voltages(y, w);
                w.edge_charge.iter_mut().for_each(|x| *x = 0.0);
                for (j, link) in m.links.iter().enumerate() {
                    let cv = link.coupling * w.sheet_v[j];
                    w.edge_charge[link.aft] += cv;
                    w.edge_charge[link.fore] -= cv;
                }
            }
        }
        let modal = fast.and_then(|pp| pp.modal_map.as_deref());
        self.electric_forces(y, w, f, modal);
        self.mechanics(y, dy, w);
        if let Some(pp) = fast {
            // dV_k/dt = (I_k − G_k V_k − i_k) / C_k with the source current I_k = Σ_i χ_ik q̇_i
            // (modal map) or Σ_e B_ek Ġ_e (edge map)
            let v = &y[2 * n..2 * n + np];
            let dv = &mut dy[2 * n..2 * n + np];
            let (map, rates) = match modal {
                Some(chi) => (chi, &y[n..2 * n]),
                None => (&pp.coupling_map[..], &w.slope_rates[..]),
            };
            crate::numeric::transpose_rows(map, rates, dv);
            let (g, i_host) = (&inp.conductance[..np], &inp.port_input[..np]);
            for ((((d, &v), &g), &i), &inv_c) in dv
                .iter_mut()
                .zip(v)
                .zip(g)
                .zip(i_host)
                .zip(&pp.inverse_capacitance[..np])
            {
                *d = (*d - g * v - i) * inv_c;
            }
            let mut p_load = 0.0;
            for (&v, &g) in v.iter().zip(g) {
                p_load += v * g * v;
            }
            let p_host = dot(v, i_host);
            self.ledger(y, dy, w, f, p_load, p_host);
        } else {
            self.general_ports(y, dy, w, f);
        }
    }

    #[inline(always)]
    pub(super) fn sheet_voltages(&self, y: &[f64], w: &mut Work) {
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
    /// point force, aerodynamic force, linear damping and stiffness, electric force (from the
    /// port voltages through the modal map χ (n × ports) when given, else from the edge charges).
    #[inline(always)]
    fn electric_forces(&self, y: &[f64], w: &mut Work, f: f64, modal: Option<&[f64]>) {
        let n = self.n;
        let m = self.model;
        let (q, qd) = (&y[..n], &y[n..2 * n]);
        let inp = &self.inputs;
        // generalised electric force: Σ_m Θ_m V_m [φ′_i (1 + ½ w′²)], from the edge charges
        let measure = m.beam.bending_measure();
        for i in 0..n {
            w.rhs[i] = f * w.shaker[i] + inp.aero_force[i]
                - m.damping[i] * qd[i]
                - m.stiffness[i] * (q[i] - m.rest_shape[i]);
        }
        if let Some(chi) = modal {
            let np = m.ports.len();
            let v = &y[2 * n..2 * n + np];
            crate::numeric::sub_dot_rows(chi, v, &mut w.rhs[..n]);
            return;
        }
        for (e, edge) in m.edges.iter().enumerate() {
            let ce = w.edge_charge[e];
            if ce == 0.0 {
                continue;
            }
            let s = w.slopes[e];
            let fac = measure.slope_factor(s);
            for i in 0..n {
                w.rhs[i] -= ce * fac * edge.slope[i];
            }
        }
    }

    /// Nonlinear structural terms, drag, the mass-matrix solve, and dy[..2n]: M(q) q̈ = rhs −
    /// the beam's nonlinear forces + drag, for the kinematics evaluated in `derivative`.
    #[inline(always)]
    fn mechanics(&self, y: &[f64], dy: &mut [f64], w: &mut Work) {
        let n = self.n;
        let m = self.model;
        let beam = &m.beam;
        let (q, qd) = (&y[..n], &y[n..2 * n]);
        let drag = DragParameters {
            factor: m.drag_factor,
            flow_speed: self.inputs.flow_speed,
        };
        w.drag_power = beam.nonlinear_and_drag_forces(q, qd, drag, &mut w.beam, &mut w.rhs);
        // solve M(q) q̈ = rhs: by Cholesky, or by division when M is diagonal
        match beam.mass_matrix(&w.beam, &mut w.mass) {
            MassMatrix::Diagonal(masses) => {
                for i in 0..n {
                    w.rhs[i] /= masses[i];
                }
            }
            MassMatrix::Full => {
                if cholesky_solve(&mut w.mass, &mut w.rhs, n).is_err() {
                    // reported by the integrator's check; the NaN stops any further use
                    w.mass_failed = true;
                    w.rhs.iter_mut().for_each(|v| *v = f64::NAN);
                }
            }
        }
        dy[..n].copy_from_slice(qd);
        dy[n..2 * n].copy_from_slice(&w.rhs);
    }

    /// Port equations for any wiring and port mode, then the ledger.
    #[inline(always)]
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
                        // source current seen at the terminals (Norton: Σ p Θ ġ parallel,
                        // C_eq Σ p Θ ġ / C_m series); then the ideal-diode bridge
                        let i_s = self.norton_current(p, w);
                        let dc = base + p.state_count() - 1;
                        let vdc = y[dc];
                        let (i_b, dvdc) =
                            bridge.ideal_conduction(v, vdc, i_s - i_load - i_host, p.capacitance);
                        dy[dc] = dvdc;
                        p_load += vdc * vdc / bridge.load_resistance + 2.0 * vf * i_b.abs();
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
    #[inline(always)]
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_spd_and_refuses_indefinite_or_nan_matrices() {
        let mut a = vec![4.0, 2.0, 2.0, 3.0];
        let mut b = vec![2.0, 1.0];
        assert_eq!(cholesky_solve(&mut a, &mut b, 2), Ok(()));
        assert!((b[0] - 0.5).abs() < 1e-15 && b[1].abs() < 1e-15, "{b:?}");
        let mut a = vec![1.0, 2.0, 2.0, 1.0];
        let mut b = vec![1.0, 1.0];
        assert_eq!(cholesky_solve(&mut a, &mut b, 2), Err(NotPositiveDefinite));
        let mut a = vec![f64::NAN, 0.0, 0.0, 1.0];
        assert_eq!(cholesky_solve(&mut a, &mut b, 2), Err(NotPositiveDefinite));
    }
}
