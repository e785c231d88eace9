//! Time marching: the classical RK4 step, [`Simulator::advance_to`] with the lattice's event
//! clock ([`AeroClock`]) and the aerodynamic update, the divergence checks, and the split steps
//! of the diode bridges.
#![allow(clippy::needless_range_loop)] // index loops mirror the equations' sums

use super::state::StepAhead;
use super::{PortMode, ResponseKind, SimError, Simulator};
use crate::aero::deforming::PlateKinematics;
use crate::aero::unsteady::UnsteadyLattice;

/// The running lattice and its event clock: aerodynamic updates happen at
/// t0 + k Δt, Δt = Δx/U; t0 restarts at the last update whenever U changes.
#[derive(Debug)]
pub(super) struct AeroClock {
    pub(super) model: UnsteadyLattice,
    pub(super) t0: f64,
    pub(super) k: u64,
}

clone_fieldwise!(AeroClock { model, t0, k });

impl AeroClock {
    pub(super) fn next_event(&self) -> f64 {
        self.t0 + (self.k + 1) as f64 * self.model.time_step()
    }
    pub(super) fn last_event(&self) -> f64 {
        self.t0 + self.k as f64 * self.model.time_step()
    }
    /// Two times within this of each other near t are one instant for the clock, s
    /// ([`round_off_slack`] of Δt).
    pub(super) fn coincidence(&self, t: f64) -> f64 {
        round_off_slack(self.model.time_step(), t)
    }
}

/// An RK4 stage's state y + a k into `out`.
#[inline]
fn stage(out: &mut [f64], y: &[f64], a: f64, k: &[f64]) {
    for ((o, &y), &k) in out.iter_mut().zip(y).zip(k) {
        *o = y + a * k;
    }
}

/// Two times near `t` closer than this are one instant on a grid of spacing `step`, s:
/// 10⁻⁹ of the spacing plus 8 ulp of |t| (the round-off of a host's t + h, which grows with |t|).
fn round_off_slack(step: f64, t: f64) -> f64 {
    1e-9 * step + 8.0 * f64::EPSILON * t.abs()
}

impl Simulator {
    /// One classical RK4 step of length h; the stages see the host inputs of a ramp
    /// ([`Simulator::set_input_ramp`]) at their own times t, t + h/2, t + h.
    fn rk4_step(&mut self, h: f64) {
        self.time_steps += 1;
        let t = self.state.time;
        self.work.mass_failed = false;
        self.apply_ramp(t);
        let (dynamics, y, w, [k1, _, _, _, yt]) = self.parts();
        dynamics.derivative(t, y, k1, w);
        stage(yt, y, 0.5 * h, k1);
        self.apply_ramp(t + 0.5 * h);
        let (dynamics, y, w, [_, k2, k3, _, yt]) = self.parts();
        dynamics.derivative(t + 0.5 * h, yt, k2, w);
        stage(yt, y, 0.5 * h, k2);
        dynamics.derivative(t + 0.5 * h, yt, k3, w);
        stage(yt, y, h, k3);
        self.apply_ramp(t + h);
        let (dynamics, y, w, [k1, k2, k3, k4, yt]) = self.parts();
        dynamics.derivative(t + h, yt, k4, w);
        let c = h / 6.0;
        for ((((y, &k1), &k2), &k3), &k4) in y.iter_mut().zip(&*k1).zip(&*k2).zip(&*k3).zip(&*k4) {
            let next = *y + c * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            // a response decaying at rest would reach subnormal numbers, whose arithmetic is
            // ~100× slower: flush them (1e-250 of any unit is physically zero)
            *y = if next.abs() < 1e-250 { 0.0 } else { next };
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
            if bridge.forward_drop().is_none() {
                continue; // Shockley bridges: see relax_bridges
            }
            let c0 = bridge.storage_capacitance;
            let base = 2 * n + self.offsets[k];
            let dc = base + p.state_count() - 1;
            let v = self.dynamics().port_voltage(&self.state.y, k);
            let vdc = self.state.y[dc];
            let dq = bridge.ideal_overshoot_charge(v, vdc, p.capacitance);
            if dq <= 0.0 {
                continue;
            }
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
    /// normal projected on a_i(s) out. The exact coupling (either lattice) also checks the range of attached flow
    /// |θ| ≤ `aero.max_rotation` at the collocation stations.
    pub(super) fn aero_update(&mut self, start: bool) -> Result<(), SimError> {
        if !start {
            self.lattice_updates += 1;
        }
        // the tip ratio only for a report: the update changes neither q nor q̇
        self.lattice_update(start)
            .map_err(|(reason, kind)| SimError::Diverged {
                time: self.state.time,
                tip_ratio: self.tip_ratio(),
                reason,
                kind,
            })
    }

    /// [`Simulator::aero_update`] without the report's tip ratio.
    fn lattice_update(&mut self, start: bool) -> Result<(), (String, ResponseKind)> {
        let n = self.n;
        let u = self.state.inputs.flow_speed;
        let model = &self.model;
        let Some(clock) = &mut self.state.aero else {
            return Ok(());
        };
        let (q, qd) = self.state.y.split_at(n);
        let qd = &qd[..n];
        let diverged = |reason: String, kind: ResponseKind| (reason, kind);
        let forces = &mut self.state.inputs.aero_force;
        let beam = &model.beam;
        match (&model.stations, &mut clock.model) {
            (Some(st), lattice) => {
                let (col, load) = (&st.collocation, &st.load);
                let w = &mut self.work;
                beam.evaluate(q, qd, &mut w.beam);
                let nc = col.count();
                w.station_theta.resize(nc, 0.0);
                w.station_velocity.resize(nc, [0.0; 2]);
                w.downwash.resize(nc, 0.0);
                beam.station_velocities(
                    col,
                    q,
                    qd,
                    &mut w.beam,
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
                            "|θ| = {:.4} rad at s = {:.4} m exceeds aero.max_rotation = {limit:.4} rad, the range of attached flow (beyond it the section faces the flow from behind)",
                            th.abs(),
                            col.positions()[i]
                        ),
                        ResponseKind::Unphysical,
                    ));
                }
                // θ at the load stations after the collocation ones: one sin/cos pass for both
                let nl = load.count();
                w.station_theta.resize(nc + nl, 0.0);
                load.rotations(q, &mut w.station_theta[nc..]);
                w.station_sin.resize(nc + nl, 0.0);
                w.station_cos.resize(nc + nl, 0.0);
                crate::numeric::sin_cos_slice_with(
                    pulp::Arch::new(),
                    &w.station_theta,
                    &mut w.station_sin,
                    &mut w.station_cos,
                );
                let rows = match lattice {
                    UnsteadyLattice::Flat(flat) => {
                        for r in 0..nc {
                            let [vx, vy] = w.station_velocity[r];
                            w.downwash[r] = (u - vx) * w.station_sin[r] + vy * w.station_cos[r];
                        }
                        if start {
                            flat.start_stations(&w.downwash)
                        } else {
                            flat.advance_stations(&w.downwash)
                        }
                    }
                    UnsteadyLattice::Deforming(lattice) => {
                        let vertices = st
                            .vertices
                            .as_ref()
                            .expect("the deforming lattice has vertex stations");
                        let nv = vertices.count();
                        w.vertex_position.resize(nv, [0.0; 2]);
                        w.collocation_position.resize(nc, [0.0; 2]);
                        w.vertex_theta.resize(nv, 0.0);
                        beam.station_positions(vertices, q, &mut w.beam, &mut w.vertex_position);
                        beam.station_positions(col, q, &mut w.beam, &mut w.collocation_position);
                        vertices.rotations(q, &mut w.vertex_theta);
                        let kinematics = PlateKinematics {
                            vertex_positions: &w.vertex_position,
                            trailing_edge_rotation: w.vertex_theta[nv - 1],
                            collocation_positions: &w.collocation_position,
                            collocation_sin: &w.station_sin[..nc],
                            collocation_cos: &w.station_cos[..nc],
                            collocation_velocities: &w.station_velocity,
                        };
                        if start {
                            lattice.start(&kinematics)
                        } else {
                            lattice.advance(&kinematics)
                        }
                    }
                }
                .map_err(|e| diverged(e.to_string(), ResponseKind::Unbounded))?;
                if rows.iter().any(|v| !v.is_finite()) {
                    return Err(diverged(
                        "aerodynamic forces not finite".into(),
                        ResponseKind::Unbounded,
                    ));
                }
                beam.project_station_forces(
                    load,
                    &w.station_sin[nc..],
                    &w.station_cos[nc..],
                    rows,
                    &mut w.beam,
                    forces,
                );
            }
            (None, UnsteadyLattice::Deforming(_)) => {
                unreachable!("the deforming lattice runs on the exact coupling's stations")
            }
            (None, UnsteadyLattice::Flat(flat)) => {
                let f = if start {
                    flat.start(q, qd)
                } else {
                    flat.advance(q, qd)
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
    pub(super) fn tip_ratio(&self) -> f64 {
        let n = self.n;
        let l = self.model.def.substrate.length;
        let mut scratch = self.output_scratch.borrow_mut();
        let (q, qd) = (&self.state.y[..n], &self.state.y[n..2 * n]);
        self.model
            .beam
            .tip_deflection(q, qd, &mut scratch.0.beam)
            .abs()
            / l
    }

    fn check(&self) -> Result<(), (f64, String)> {
        if self.work.mass_failed {
            return Err((self.tip_ratio(), "mass matrix not positive definite".into()));
        }
        let lim = self.model.def.simulation.max_tip_deflection_ratio;
        // the exact beam's tip never leaves |y| < L: its ratio is worth computing only for a
        // stricter limit
        let ratio = if self.model.beam.tip_within_length() && lim >= 1.0 {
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

    /// One sub-step of length `h` from the present state: Strang splitting (stiff bridge
    /// networks over h/2, RK4 over h, bridges h/2), then the divergence checks; the time lands
    /// on `land` when given. On divergence the state is put back and [`SimError::Diverged`]
    /// returned.
    fn substep(&mut self, h: f64, land: Option<f64>) -> Result<(), SimError> {
        self.backup.copy_from_slice(&self.state.y);
        let saved_t = self.state.time;
        let mut relaxed = self.relax_bridges(0.5 * h);
        self.rk4_step(h);
        self.project_bridges();
        if relaxed.is_ok() {
            relaxed = self.relax_bridges(0.5 * h);
        }
        if let Some(t) = land {
            self.state.time = t;
        }
        let status = match relaxed {
            Ok(()) => self.check(),
            Err(reason) => Err((self.tip_ratio(), reason)),
        };
        if let Err((ratio, reason)) = status {
            let time = self.state.time;
            self.state.y.copy_from_slice(&self.backup);
            self.state.time = saved_t;
            self.apply_ramp(saved_t);
            return Err(SimError::Diverged {
                time,
                tip_ratio: ratio,
                reason,
                kind: ResponseKind::Unbounded,
            });
        }
        Ok(())
    }

    /// The continuous extension may stand for the state inside a step: a pure RK4 step (no
    /// bridge load, whose split stiff half and projection are not polynomial in time) with the
    /// lattice running, and not switched off by [`Simulator::set_dense_output`].
    fn dense_allowed(&self) -> bool {
        self.dense_output && !self.has_bridges && self.state.aero.is_some()
    }

    /// Take the sub-step of length `h` that holds `t_end` in full (ending at `end_time`), keep
    /// it as the step ahead, and set the present state to its continuous extension at `t_end`.
    /// On divergence the state is put back at the step's start.
    fn step_past(&mut self, h: f64, end_time: f64, t_end: f64) -> Result<(), SimError> {
        let start_time = self.state.time;
        self.substep(h, Some(end_time))?;
        let mut ahead = self.spare_ahead.take().unwrap_or_default();
        ahead.start_time = start_time;
        ahead.step = h;
        ahead.end_time = end_time;
        ahead.start.clone_from(&self.backup);
        for (k, stage) in ahead.stages.iter_mut().zip(&self.stages) {
            k.clone_from(stage);
        }
        ahead.end.clone_from(&self.state.y);
        self.state.ahead = Some(ahead);
        self.show_ahead(t_end);
        Ok(())
    }

    /// The present state at `t` (s, inside the step ahead): the step's continuous extension
    /// ([`StepAhead::extension_weights`]), and the host inputs of a ramp at t.
    fn show_ahead(&mut self, t: f64) {
        let Some(a) = &self.state.ahead else {
            return;
        };
        let [b1, b23, b4] = StepAhead::extension_weights((t - a.start_time) / a.step);
        let h = a.step;
        let [k1, k2, k3, k4] = &a.stages;
        for (i, y) in self.state.y.iter_mut().enumerate() {
            *y = a.start[i] + h * (b1 * k1[i] + b23 * (k2[i] + k3[i]) + b4 * k4[i]);
        }
        self.state.time = t;
        self.apply_ramp(t);
    }

    /// Drop the step ahead: the present (interpolated) state becomes the state the march goes
    /// on from. Every change of an input or of the state calls it, so that the change takes
    /// effect from the present time.
    pub(super) fn settle(&mut self) {
        if let Some(a) = self.state.ahead.take() {
            self.spare_ahead = Some(a);
        }
    }

    /// March to `t_end` (s), landing on it. On divergence the state stays at the last good
    /// step and [`SimError::Diverged`] is returned.
    ///
    /// While the lattice runs and no bridge load is fitted, the march keeps the sub-steps of
    /// the lattice's interval: a `t_end` inside a sub-step is reached by taking that sub-step
    /// in full and evaluating its continuous extension at `t_end` (the classical RK4's dense
    /// output, third order: Hairer, Nørsett & Wanner, *Solving Ordinary Differential Equations
    /// I*, §II.6); the next call ends inside the same step again or goes on from its end.
    /// The trajectory then does not depend on where the calls end, and a host stepping every
    /// 1 ms pays one RK4 step per lattice update, not two. Any change of an input or of the
    /// state (every setter, [`Simulator::set_input_ramp`]; a restored state brings its own) restarts
    /// the march from the present, interpolated, state. With a bridge load, or with
    /// [`Simulator::set_dense_output`] off, the march steps to every `t_end` instead.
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
        // a step taken past the last call's end: end inside it again, or go on from its end
        if let Some(a) = &self.state.ahead {
            let end_time = a.end_time;
            if t_end < end_time - round_off_slack(a.step, end_time) {
                self.show_ahead(t_end);
                return Ok(());
            }
            self.state.y.copy_from_slice(&a.end);
            self.state.time = end_time;
            self.settle();
            self.apply_ramp(end_time);
        }
        let hmax = self.model.def.simulation.max_time_step;
        let scale = t_end.abs().max(1.0);
        let mut dense = self.dense_allowed();
        loop {
            let t = self.state.time;
            // aerodynamic update due now: advance the lattice with (q, q̇)(t)
            if let Some(clock) = &self.state.aero {
                let next = clock.next_event();
                if next <= t + clock.coincidence(t) {
                    self.aero_update(false)?;
                    if let Some(clock) = &mut self.state.aero {
                        if next == t {
                            clock.k += 1;
                        } else {
                            // the update ran at t, a hair off the clock's event: the clock
                            // follows, so that a host stepping t + Δt + Δt + … (whose round-off
                            // drifts without bound from t0 + kΔt) keeps meeting its events
                            clock.t0 = t;
                            clock.k = 0;
                        }
                    }
                }
            }
            if t_end - t <= 1e-14 * scale {
                self.state.time = t_end;
                return Ok(());
            }
            // integrate to the next boundary (end or aerodynamic update) in equal sub-steps
            let (mut boundary, nominal, next) = match &self.state.aero {
                Some(clock) => {
                    let dt = clock.model.time_step();
                    let m = (dt / hmax * (1.0 - 1e-12)).ceil().max(1.0);
                    let next = clock.next_event();
                    (next.min(t_end), dt / m, Some(next))
                }
                None => (t_end, hmax, None),
            };
            if let Some(clock) = &self.state.aero
                && (boundary - t_end).abs() <= clock.coincidence(t_end)
            {
                boundary = t_end;
            }
            // `t_end` inside the lattice's interval: its sub-steps up to the one holding t_end,
            // that one taken in full (the step ahead), unless t_end is on a sub-step's end
            if let Some(next) = next
                && boundary == t_end
                && t_end < next
                && dense
            {
                let span = next - t;
                let slack = round_off_slack(nominal, next);
                let steps = ((span - slack) / nominal).ceil().max(1.0);
                let h = span / steps;
                let r = (t_end - t) / h;
                let j = r.floor();
                if (r - j) * h > slack && (j + 1.0 - r) * h > slack && j < steps {
                    for _ in 0..j as usize {
                        self.substep(h, None)?;
                    }
                    let end_time = if j + 1.0 == steps {
                        next
                    } else {
                        self.state.time + h
                    };
                    if self.step_past(h, end_time, t_end).is_ok() {
                        return Ok(());
                    }
                    // diverged past t_end (the state is back at the step's start): step to
                    // t_end itself
                    dense = false;
                    continue;
                }
            }
            let span = boundary - t;
            // round-off in `span` grows with |t|: allow it before adding a sub-step
            let slack = round_off_slack(nominal, boundary);
            let steps = ((span - slack) / nominal).ceil().max(1.0) as usize;
            let h = span / steps as f64;
            for s in 0..steps {
                self.substep(h, (s + 1 == steps).then_some(boundary))?;
            }
        }
    }
}
