//! One FMI 3 instance: the [core instance](crate::fmi_core::Instance) with the FMI 3 calls of
//! its own (initialization with the experiment, get/set with arrays, variable dependencies,
//! output derivatives, the step that rolls back on `fmi3Discard`). Entirely safe code; the C
//! layer converts pointers and calls these methods.

use super::model::{Dependency, Model};
use super::state::{Call, Fmi3, Phase};
use super::types::Status;
use super::variables::{Access, Causality, Initial, VarType3, Variability, VariableInfo};
use crate::fmi_core::{self, FmiError, model_err};
use crate::fmi2::SlaveError;

/// Errors of the FMI 3 layer (the core's).
pub type Fmi3Error = FmiError;
/// An FMU state (`fmi3FMUState`).
pub type FmuState<S> = fmi_core::FmuState<Fmi3, S>;
/// One FMI 3 instance.
pub type Instance<S> = fmi_core::Instance<Fmi3, S>;

impl<S: Model> fmi_core::Instance<Fmi3, S> {
    /// `fmi3EnterInitializationMode` (the experiment's tolerance, start and stop time; FMI 2's
    /// `fmi2SetupExperiment` folded in).
    pub fn enter_initialization_mode(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Status {
        let call = Call::EnterInitializationMode;
        let f = call.name();
        self.debug("logCalls", || {
            format!("{f}(tolerance={tolerance:?}, startTime={start}, stopTime={stop:?})")
        });
        let st = self.run(call, |i| {
            i.experiment(f, tolerance, start, stop)?;
            i.slave.enter_initialization().map_err(model_err(f))
        });
        if st == Status::Ok {
            self.phase = Phase::InitializationMode;
        }
        st
    }

    /// `fmi3ExitInitializationMode`: into Step Mode (no event mode).
    pub fn exit_initialization_mode(&mut self) -> Status {
        self.transition(Call::ExitInitializationMode, Phase::StepMode, |s| {
            s.exit_initialization()
        })
    }

    /// A function that is never allowed here (its mode or interface is not declared): an
    /// illegal call with the reason, or `fmi3Error` naming the capability.
    pub fn refuse(&mut self, call: Call) -> Status {
        let e = match self.check(call) {
            Err(e) => e,
            Ok(()) => Fmi3Error::Unsupported {
                function: call.name(),
                reason: "not provided",
            },
        };
        self.fail(e)
    }

    /// The variables behind `vrs` for a function of type `access`, and the element total,
    /// checked against `n_values`.
    fn resolve(
        &self,
        call: Call,
        access: Access,
        vrs: &[u32],
        n_values: usize,
    ) -> Result<Vec<VariableInfo>, Fmi3Error> {
        let function = call.name();
        let mut out = Vec::with_capacity(vrs.len());
        for &vr in vrs {
            match self.slave.variable3(vr) {
                Some(v) if access.serves(v.ty) => out.push(v.clone()),
                other => {
                    return Err(Fmi3Error::UnknownReference {
                        function,
                        vr,
                        ty: access.to_string(),
                        what: other.map(|v| format!("it is the {} variable {}", v.ty, v.name)),
                    });
                }
            }
        }
        let expected: usize = out.iter().map(|v| v.elements.len()).sum();
        if expected != n_values {
            let detail = out
                .iter()
                .map(|v| format!("{} (vr {}): {}", v.name, v.vr, v.elements.len()))
                .collect::<Vec<_>>()
                .join(", ");
            return Err(Fmi3Error::CountMismatch {
                function,
                n_values,
                n_vrs: vrs.len(),
                expected,
                detail: if detail.is_empty() {
                    "no value references".into()
                } else {
                    detail
                },
            });
        }
        Ok(out)
    }

    /// `fmi3Get{access}`: the values of the elements of every variable in `vrs`, flattened
    /// (`out.len()` is `nValues`, checked against the element total first); `read` gets one
    /// element of a variable from the model by its model value reference.
    pub fn get_values<T>(
        &mut self,
        access: Access,
        vrs: &[u32],
        out: &mut [T],
        read: impl Fn(&mut S, &VariableInfo, u32) -> Result<T, SlaveError>,
    ) -> Status {
        let call = Call::Get(access);
        let r = self.check(call).and_then(|()| {
            let vars = self.resolve(call, access, vrs, out.len())?;
            let mut slots = out.iter_mut();
            for v in &vars {
                for &e in &v.elements {
                    let o = slots.next().expect("counted");
                    *o = read(&mut self.slave, v, e).map_err(model_err(call.name()))?;
                }
            }
            Ok(())
        });
        self.finish(r)
    }

    /// `fmi3Set{access}`: as [`Instance::get_values`], each variable checked to be settable now
    /// before any of its elements is written; `write` sets one element.
    pub fn set_values<T: Copy + std::fmt::Debug>(
        &mut self,
        access: Access,
        vrs: &[u32],
        vals: &[T],
        write: impl Fn(&mut S, &VariableInfo, u32, T) -> Result<(), SlaveError>,
    ) -> Status {
        let call = Call::Set(access);
        self.debug("logCalls", || {
            format!("{}(vr={vrs:?}, value={vals:?})", call.name())
        });
        let r = self.check(call).and_then(|()| {
            let vars = self.resolve(call, access, vrs, vals.len())?;
            let mut values = vals.iter();
            for v in &vars {
                if !v.settable_in(self.phase) {
                    return Err(Fmi3Error::NotSettable {
                        function: call.name(),
                        name: v.name.clone(),
                        vr: v.vr,
                        causality: v.causality.as_str(),
                        variability: v.variability.as_str(),
                        state: self.phase.to_string(),
                    });
                }
                for &e in &v.elements {
                    let x = *values.next().expect("counted");
                    write(&mut self.slave, v, e, x).map_err(model_err(call.name()))?;
                }
            }
            Ok(())
        });
        self.finish(r)
    }

    /// `fmi3GetFloat64`; the independent variable reads the model's time.
    pub fn get_float64(&mut self, vrs: &[u32], out: &mut [f64]) -> Status {
        self.get_values(Access::Float64, vrs, out, |s, v, e| {
            if v.causality == Causality::Independent {
                Ok(s.time())
            } else {
                s.get_real(e)
            }
        })
    }
    /// `fmi3SetFloat64`.
    pub fn set_float64(&mut self, vrs: &[u32], vals: &[f64]) -> Status {
        self.set_values(Access::Float64, vrs, vals, |s, _, e, x| s.set_real(e, x))
    }
    /// `fmi3GetInt32`.
    pub fn get_int32(&mut self, vrs: &[u32], out: &mut [i32]) -> Status {
        self.get_values(Access::Int32, vrs, out, |s, _, e| s.get_integer(e))
    }
    /// `fmi3SetInt32`.
    pub fn set_int32(&mut self, vrs: &[u32], vals: &[i32]) -> Status {
        self.set_values(Access::Int32, vrs, vals, |s, _, e, x| s.set_integer(e, x))
    }
    /// `fmi3GetInt64` (the enumerations).
    pub fn get_int64(&mut self, vrs: &[u32], out: &mut [i64]) -> Status {
        self.get_values(Access::Int64, vrs, out, |s, _, e| {
            s.get_integer(e).map(i64::from)
        })
    }
    /// `fmi3SetInt64` (the enumerations): values outside the model's 32-bit codes are refused,
    /// naming the variable and the value.
    pub fn set_int64(&mut self, vrs: &[u32], vals: &[i64]) -> Status {
        self.set_values(Access::Int64, vrs, vals, |s, v, e, x| {
            let x = i32::try_from(x).map_err(|_| SlaveError::InvalidValue {
                name: format!("{} (vr {})", v.name, v.vr),
                value: x.to_string(),
                expected: "one of the codes of its EnumerationType".into(),
            })?;
            s.set_integer(e, x)
        })
    }
    /// `fmi3GetBoolean`.
    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> Status {
        self.get_values(Access::Boolean, vrs, out, |s, _, e| s.get_boolean(e))
    }
    /// `fmi3SetBoolean` with the C values: an `fmi3Boolean` is `fmi3True` (1) or `fmi3False`
    /// (0); any other byte is refused, naming the variable and the value.
    pub fn set_boolean_c(&mut self, vrs: &[u32], vals: &[u8]) -> Status {
        self.set_values(Access::Boolean, vrs, vals, |s, v, e, x| {
            let value = match x {
                0 => false,
                1 => true,
                _ => {
                    return Err(SlaveError::InvalidValue {
                        name: format!("{} (vr {})", v.name, v.vr),
                        value: x.to_string(),
                        expected: "fmi3True (1) or fmi3False (0)".into(),
                    });
                }
            };
            s.set_boolean(e, value)
        })
    }
    /// `fmi3GetString`.
    pub fn get_string(&mut self, vrs: &[u32], out: &mut [String]) -> Status {
        self.get_values(Access::String, vrs, out, |s, _, e| s.get_string(e))
    }
    /// `fmi3SetString`.
    pub fn set_string(&mut self, vrs: &[u32], vals: &[&str]) -> Status {
        self.set_values(Access::String, vrs, vals, |s, _, e, x| s.set_string(e, x))
    }
    /// `fmi3Get/Set{access}` of a type no variable of this layer has (`Float32`, `Int8`, …,
    /// `Binary`, `Clock`): `fmi3OK` for an empty call, else `fmi3Error` naming the first value
    /// reference (and what it is, if it names a variable of another type).
    pub fn unserved(&mut self, call: Call, access: Access, vrs: &[u32], n_values: usize) -> Status {
        let r = self
            .check(call)
            .and_then(|()| self.resolve(call, access, vrs, n_values).map(|_| ()));
        self.finish(r)
    }

    /// The dependencies of variable `vr` as `fmi3GetVariableDependencies` gives them (FMI 3.0,
    /// dependencies of variables): before `fmi3ExitInitializationMode` the initial dependencies
    /// of an `<InitialUnknown>` (an output with initial calculated or approx, a calculated
    /// parameter) on every known of Initialization Mode (the independent variable, the inputs
    /// and the variables with initial exact, element index 0 = all elements), as the
    /// description's `<InitialUnknown>` without a `dependencies` list declares; afterwards the
    /// per-element dependencies of an `<Output>`. A variable that is no unknown in the current
    /// state has none.
    fn output(&self, call: Call, vr: u32) -> Result<Vec<Dependency>, Fmi3Error> {
        let f = call.name();
        let v = self.slave.variable3(vr).ok_or(Fmi3Error::InvalidArgument {
            function: f,
            name: "dependent",
            value: vr.to_string(),
            expected: "the value reference of a variable".into(),
        })?;
        if matches!(self.phase, Phase::Instantiated | Phase::InitializationMode) {
            let initial_unknown = (v.causality == Causality::Output
                && !matches!(v.initial, Some(Initial::Exact)))
                || v.causality == Causality::CalculatedParameter;
            if !initial_unknown {
                return Ok(Vec::new());
            }
            return Ok(self
                .slave
                .variables3()
                .into_iter()
                .filter(|w| {
                    matches!(w.causality, Causality::Independent | Causality::Input)
                        || (w.initial == Some(Initial::Exact)
                            && w.variability != Variability::Constant)
                })
                .map(|w| Dependency {
                    element: 0,
                    independent: w.vr,
                    independent_element: 0,
                    kind: super::types::dependency_kind::DEPENDENT,
                })
                .collect());
        }
        Ok(self.slave.dependencies3(vr).unwrap_or_default())
    }

    /// `fmi3GetNumberOfVariableDependencies`.
    pub fn number_of_dependencies(&mut self, vr: u32) -> Result<usize, Status> {
        let call = Call::GetNumberOfVariableDependencies;
        match self.check(call).and_then(|()| self.output(call, vr)) {
            Ok(d) => Ok(d.len()),
            Err(e) => Err(self.fail(e)),
        }
    }

    /// `fmi3GetVariableDependencies`: `n` must be what
    /// `fmi3GetNumberOfVariableDependencies` returned.
    pub fn dependencies(&mut self, vr: u32, n: usize) -> Result<Vec<Dependency>, Status> {
        let call = Call::GetVariableDependencies;
        let r = self.check(call).and_then(|()| self.output(call, vr));
        match r {
            Ok(d) if d.len() == n => Ok(d),
            Ok(d) => Err(self.fail(Fmi3Error::InvalidArgument {
                function: call.name(),
                name: "nDependencies",
                value: n.to_string(),
                expected: format!(
                    "{} (fmi3GetNumberOfVariableDependencies of vr {vr})",
                    d.len()
                ),
            })),
            Err(e) => Err(self.fail(e)),
        }
    }

    /// `fmi3GetOutputDerivatives` (FMI 3.0 §4.2.x): per value reference of a continuous Float64
    /// output, the `orders[i]`-th time derivative of each of its elements, flattened into
    /// `out` (`nValues` elements).
    pub fn get_output_derivatives(
        &mut self,
        vrs: &[u32],
        orders: &[i32],
        out: &mut [f64],
    ) -> Status {
        let call = Call::GetOutputDerivatives;
        let function = call.name();
        let max = self.slave.max_output_derivative_order();
        let r = self.check(call).and_then(|()| {
            if max <= 0 {
                return Err(Fmi3Error::Unsupported {
                    function,
                    reason: "maxOutputDerivativeOrder is 0 in modelDescription.xml",
                });
            }
            let vars = self.resolve(call, Access::Float64, vrs, out.len())?;
            let mut slots = out.iter_mut();
            for (v, &order) in vars.iter().zip(orders) {
                if v.causality != Causality::Output || v.variability != Variability::Continuous {
                    return Err(Fmi3Error::InvalidArgument {
                        function,
                        name: "valueReferences",
                        value: format!(
                            "{} ({}, causality {}, variability {})",
                            v.vr, v.name, v.causality, v.variability
                        ),
                        expected: "a Float64 output of variability continuous".into(),
                    });
                }
                if !(1..=max).contains(&order) {
                    return Err(Fmi3Error::InvalidArgument {
                        function,
                        name: "orders",
                        value: format!("{order} (for {}, vr {})", v.name, v.vr),
                        expected: format!("1..={max} (maxOutputDerivativeOrder)"),
                    });
                }
                for &e in &v.elements {
                    *slots.next().expect("counted") = self
                        .slave
                        .get_real_output_derivative(e, order)
                        .map_err(model_err(function))?;
                }
            }
            Ok(())
        });
        self.finish(r)
    }

    /// `fmi3DoStep`: the core's checks ([`fmi_core::Instance::step_checks`]), then the
    /// model's step. Returns the status and `lastSuccessfulTime`. `fmi3Discard` leaves the FMU
    /// as it was before the call (FMI 3.0: the FMU is in the same state as before the call), in
    /// Step Mode at t (`lastSuccessfulTime` = t): the host may repeat the step from t, e.g. with
    /// a smaller h.
    pub fn do_step(&mut self, t: f64, h: f64) -> (Status, f64) {
        self.debug("logCalls", || format!("fmi3DoStep(t={t}, h={h})"));
        let f = Call::DoStep.name();
        if let Err(e) = self
            .check(Call::DoStep)
            .and_then(|()| self.step_checks(t, h))
        {
            return (self.fail(e), self.slave.time());
        }
        let now = self.slave.time();
        let r = match self.slave.do_step(t, h) {
            Err(SlaveError::Discard { message }) => {
                // back to the state at t; if even that fails the step is an error
                self.slave
                    .step_rollback()
                    .map_err(model_err(f))
                    .and(Err(FmiError::Model {
                        function: f,
                        source: SlaveError::Discard {
                            message: format!(
                                "{message}; the FMU is back at t = {now} s, as before the call"
                            ),
                        },
                    }))
            }
            r => r.map_err(model_err(f)),
        };
        (self.finish(r), self.slave.time())
    }
}

impl VarType3 {
    /// The FMI 2 (model) type of the elements.
    pub fn slave_type(self) -> crate::fmi2::VarType {
        use crate::fmi2::VarType;
        match self {
            VarType3::Float64 => VarType::Real,
            VarType3::Int32 | VarType3::Enumeration => VarType::Integer,
            VarType3::Boolean => VarType::Boolean,
            VarType3::String => VarType::String,
        }
    }
}
