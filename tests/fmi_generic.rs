//! The generic FMI 2.0 CS layer driven with a toy model (a damped oscillator) through the
//! generic C-ABI functions: state machine, access rules, panics caught at the boundary.

mod fmi_common;
use fmi_common::{ERROR, Log, OK, callbacks};
use piezoflag::fmi2::ffi::generic as g;
use piezoflag::fmi2::{
    Call, Causality, Initial, InstantiateArgs, Slave, SlaveError, VarType, Variability,
    VariableInfo,
};
use std::ffi::CString;

#[derive(Clone)]
struct Toy {
    vars: Vec<VariableInfo>,
    x: f64,
    v: f64,
    u: f64,
    omega: f64,
    t: f64,
}

fn var(name: &str, vr: u32, c: Causality, var: Variability, init: Option<Initial>) -> VariableInfo {
    VariableInfo {
        name: name.into(),
        vr,
        ty: VarType::Real,
        causality: c,
        variability: var,
        initial: init,
    }
}

impl Slave for Toy {
    type Snapshot = Toy;
    fn instantiate(args: &InstantiateArgs) -> Result<Self, SlaveError> {
        if args.guid != "{toy}" {
            return Err(SlaveError::Failed {
                message: format!("fmuGUID {} is not {{toy}}", args.guid),
            });
        }
        Ok(Toy {
            vars: vec![
                var("u", 1, Causality::Input, Variability::Continuous, None),
                var(
                    "x",
                    2,
                    Causality::Output,
                    Variability::Continuous,
                    Some(Initial::Calculated),
                ),
                var(
                    "v",
                    3,
                    Causality::Output,
                    Variability::Continuous,
                    Some(Initial::Calculated),
                ),
                var(
                    "omega",
                    4,
                    Causality::Parameter,
                    Variability::Fixed,
                    Some(Initial::Exact),
                ),
                var(
                    "boom",
                    5,
                    Causality::Output,
                    Variability::Continuous,
                    Some(Initial::Calculated),
                ),
            ],
            x: 1.0,
            v: 0.0,
            u: 0.0,
            omega: 2.0,
            t: 0.0,
        })
    }
    fn variable(&self, ty: VarType, vr: u32) -> Option<&VariableInfo> {
        self.vars.iter().find(|v| v.ty == ty && v.vr == vr)
    }
    fn setup_experiment(
        &mut self,
        _: Option<f64>,
        start: f64,
        _: Option<f64>,
    ) -> Result<(), SlaveError> {
        self.t = start;
        Ok(())
    }
    fn enter_initialization(&mut self) -> Result<(), SlaveError> {
        Ok(())
    }
    fn exit_initialization(&mut self) -> Result<(), SlaveError> {
        Ok(())
    }
    fn time(&self) -> f64 {
        self.t
    }
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), SlaveError> {
        let n = (h / 1e-4).ceil() as usize;
        let dt = h / n as f64;
        for _ in 0..n {
            let a = self.u - 0.1 * self.omega * self.v - self.omega * self.omega * self.x;
            self.v += dt * a;
            self.x += dt * self.v;
        }
        self.t = t + h;
        if self.x.abs() > 10.0 {
            return Err(SlaveError::Discard {
                message: format!("|x| = {} > 10", self.x.abs()),
            });
        }
        Ok(())
    }
    fn reset(&mut self) -> Result<(), SlaveError> {
        *self = Toy::instantiate(&InstantiateArgs {
            instance_name: String::new(),
            guid: "{toy}".into(),
            resource_dir: None,
            interface: Default::default(),
        })?;
        Ok(())
    }
    fn get_real(&mut self, vr: u32) -> Result<f64, SlaveError> {
        Ok(match vr {
            1 => self.u,
            2 => self.x,
            3 => self.v,
            4 => self.omega,
            _ => panic!("boom: reading vr {vr} panics"),
        })
    }
    fn set_real(&mut self, vr: u32, value: f64) -> Result<(), SlaveError> {
        if !value.is_finite() {
            return Err(SlaveError::InvalidValue {
                name: "u".into(),
                value: value.to_string(),
                expected: "finite".into(),
            });
        }
        match vr {
            1 => self.u = value,
            4 => self.omega = value,
            _ => unreachable!(),
        }
        Ok(())
    }
    fn get_integer(&mut self, _: u32) -> Result<i32, SlaveError> {
        unreachable!()
    }
    fn set_integer(&mut self, _: u32, _: i32) -> Result<(), SlaveError> {
        unreachable!()
    }
    fn get_boolean(&mut self, _: u32) -> Result<bool, SlaveError> {
        unreachable!()
    }
    fn set_boolean(&mut self, _: u32, _: bool) -> Result<(), SlaveError> {
        unreachable!()
    }
    fn get_string(&mut self, _: u32) -> Result<String, SlaveError> {
        unreachable!()
    }
    fn set_string(&mut self, _: u32, _: &str) -> Result<(), SlaveError> {
        unreachable!()
    }
    fn snapshot(&self) -> Toy {
        self.clone()
    }
    fn restore(&mut self, s: &Toy) -> Result<(), SlaveError> {
        *self = s.clone();
        Ok(())
    }
    fn serialize(&self, s: &Toy) -> Vec<u8> {
        [s.x, s.v, s.u, s.omega, s.t]
            .iter()
            .flat_map(|x| x.to_le_bytes())
            .collect()
    }
    fn deserialize(&self, b: &[u8]) -> Result<Toy, SlaveError> {
        if b.len() != 40 {
            return Err(SlaveError::InvalidValue {
                name: "state".into(),
                value: format!("{} bytes", b.len()),
                expected: "40 bytes".into(),
            });
        }
        let f = |i: usize| f64::from_le_bytes(b[8 * i..8 * i + 8].try_into().unwrap());
        let mut s = self.clone();
        (s.x, s.v, s.u, s.omega, s.t) = (f(0), f(1), f(2), f(3), f(4));
        Ok(s)
    }
}

fn instantiate(log: &Log, guid: &str) -> *mut std::ffi::c_void {
    let cb = Box::leak(Box::new(callbacks(log)));
    let n = CString::new("toy").unwrap();
    let gd = CString::new(guid).unwrap();
    unsafe { g::instantiate::<Toy>(n.as_ptr(), 1, gd.as_ptr(), std::ptr::null(), cb, 0, 1) }
}

fn get(c: *mut std::ffi::c_void, vr: u32) -> (i32, f64) {
    let mut v = f64::NAN;
    let st = unsafe { g::get_real::<Toy>(c, &vr, 1, &mut v) };
    (st, v)
}

#[test]
fn toy_model_through_the_generic_layer() {
    let log = Box::leak(Box::<Log>::default());
    assert!(instantiate(log, "{other}").is_null());
    assert!(
        log.contains("fmi2Instantiate: fmuGUID {other} is not {toy}"),
        "{}",
        log.text()
    );
    let c = instantiate(log, "{toy}");
    assert!(!c.is_null());
    unsafe {
        // Setting the fixed parameter is allowed before initialization, not after.
        assert_eq!(g::set_real::<Toy>(c, &4, 1, &3.0), OK);
        assert_eq!(g::setup_experiment::<Toy>(c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!(g::simple::<Toy>(c, Call::EnterInitializationMode), OK);
        assert_eq!(g::simple::<Toy>(c, Call::ExitInitializationMode), OK);
        assert_eq!(g::set_real::<Toy>(c, &4, 1, &4.0), ERROR);
        assert!(log.contains("fmi2SetReal: variable omega (vr 4, causality parameter, variability fixed) cannot be set in state stepComplete"));
        // Outputs can never be set.
        assert_eq!(g::set_real::<Toy>(c, &2, 1, &4.0), ERROR);
        // Error state: only get/reset/free; reset brings it back.
        assert_eq!(g::do_step::<Toy>(c, 0.0, 0.1, 0), ERROR);
        assert!(log.contains("fmi2DoStep: illegal call sequence (state error)"));
        assert_eq!(g::simple::<Toy>(c, Call::Reset), OK);
        g::setup_experiment::<Toy>(c, 0, 0.0, 0.0, 0, 0.0);
        g::simple::<Toy>(c, Call::EnterInitializationMode);
        g::simple::<Toy>(c, Call::ExitInitializationMode);
        assert_eq!(get(c, 4), (OK, 2.0), "reset restored omega");
        // March; the result is the toy's own integration.
        let mut t = 0.0;
        for _ in 0..10 {
            assert_eq!(g::do_step::<Toy>(c, t, 0.1, 0), OK);
            t += 0.1;
        }
        let (st, x) = get(c, 2);
        assert_eq!(st, OK);
        assert!(x.abs() < 1.0 && x != 1.0);
        // A panic inside the model is caught, logged and reported as fmi2Error.
        let (st, _) = get(c, 5);
        assert_eq!(st, ERROR);
        assert!(
            log.contains("fmi2GetReal: internal error (panic): boom: reading vr 5 panics"),
            "{}",
            log.text()
        );
        // Still queryable, resettable, freeable.
        assert_eq!(get(c, 2).0, OK);
        assert_eq!(g::simple::<Toy>(c, Call::Reset), OK);
        // Large input drives |x| > 10: fmi2Discard, stepFailed.
        g::simple::<Toy>(c, Call::EnterInitializationMode);
        g::simple::<Toy>(c, Call::ExitInitializationMode);
        assert_eq!(g::set_real::<Toy>(c, &1, 1, &1e4), OK);
        assert_eq!(g::do_step::<Toy>(c, 0.0, 1.0, 0), 2);
        assert!(log.contains("fmi2DoStep: |x| = "));
        assert_eq!(get(c, 2).0, OK);
        assert_eq!(g::simple::<Toy>(c, Call::Terminate), OK);
        g::free_instance::<Toy>(c);
    }
    assert!(!*log.bad_format.lock().unwrap());
}
