//! The FMU's C ABI, called through libloading on the exported `.so`: state machine, bad input,
//! states, threads, resources, unloading.

mod fmi_common;
use common::*;
use fmi_common as common;
use piezoflag::spec::ModelDefinition;
use piezoflag::system::PortMode;
use std::ffi::c_void;
use std::sync::{Arc, OnceLock};

fn fmu() -> &'static Unpacked {
    static F: OnceLock<Unpacked> = OnceLock::new();
    F.get_or_init(|| {
        export_unpacked(
            &small_model(),
            PortMode::Voltage,
            &scratch(&format!("abi_voltage_{}", std::process::id())),
        )
    })
}

fn api() -> Api {
    Api::load(&fmu().lib)
}

struct Inst {
    api: Api,
    c: Comp,
    log: Box<Log>,
    _cb: Box<piezoflag::fmi2::types::CallbackFunctions>,
}

impl Inst {
    fn new(logging: bool) -> Inst {
        let f = fmu();
        let api = api();
        let log = Box::<Log>::default();
        let cb = Box::new(callbacks(&log));
        let c = api.instantiate_with("inst", &f.guid, &f.resource_uri(), &cb, logging);
        assert!(!c.is_null(), "instantiate failed: {}", log.text());
        Inst {
            api,
            c,
            log,
            _cb: cb,
        }
    }
}

impl Drop for Inst {
    fn drop(&mut self) {
        unsafe { (self.api.free)(self.c) };
        assert!(
            !*self.log.bad_format.lock().unwrap(),
            "logger called without \"%s\" or with NULL category"
        );
    }
}

fn outputs(f: &Unpacked) -> Vec<u32> {
    [
        "tip.deflection",
        "tip.velocity",
        "tip.acceleration",
        "port[1].v",
        "port[1].P_load",
        "P_total",
        "q[1]",
        "q[2]",
    ]
    .iter()
    .map(|n| f.vr(n))
    .collect()
}

#[test]
fn exports_all_34_functions_and_nothing_else_of_note() {
    let a = api();
    for name in ALL_FUNCTIONS {
        let s: Result<libloading::Symbol<*const c_void>, _> =
            unsafe { a.lib.get(format!("{name}\0").as_bytes()) };
        assert!(s.is_ok(), "{name} missing");
    }
    let out = std::process::Command::new("nm")
        .args(["-D", "--defined-only"])
        .arg(&fmu().lib)
        .output();
    if let Ok(out) = out {
        let text = String::from_utf8_lossy(&out.stdout);
        let names: Vec<&str> = text
            .lines()
            .filter_map(|l| l.split_whitespace().nth(2))
            .collect();
        assert_eq!(names.iter().filter(|n| n.starts_with("fmi2")).count(), 34);
        // the same library serves FMI 3 (its functions are checked in fmi3_abi.rs)
        let other: Vec<_> = names
            .iter()
            .filter(|n| !n.starts_with("fmi2") && !n.starts_with("fmi3"))
            .collect();
        assert!(other.is_empty(), "other exported symbols: {other:?}");
    }
}

#[test]
fn happy_path_matches_the_engine_bit_for_bit() {
    let f = fmu();
    let i = Inst::new(true);
    i.api.init(i.c);
    // Calculated parameters equal the model's.
    let model = piezoflag::system::CoupledModel::new(&small_model()).unwrap();
    let c1 = i.api.get(
        i.c,
        &[f.vr("port[1].C"), f.vr("port[1].Theta"), f.vr("f[1]")],
    );
    assert_eq!(c1[0], model.ports()[0].capacitance);
    assert_eq!(c1[1], model.ports()[0].coupling);
    assert_eq!(c1[2], model.modes().natural_frequencies()[0]);
    let vrs = [f.vr("tip.deflection"), f.vr("port[1].v")];
    let (t, out) = i.api.run(i.c, 0.0, &[1e-3; 200], &vrs);
    assert!((t - 0.2).abs() < 1e-12);
    // Same numbers as the engine driven directly.
    let mut sim = piezoflag::system::Simulator::new(Arc::new(model), PortMode::Voltage).unwrap();
    let mut t = 0.0;
    for (k, row) in out.iter().enumerate() {
        t += 1e-3;
        sim.advance_to(t).unwrap();
        assert_eq!(row[0].to_bits(), sim.tip().deflection.to_bits(), "step {k}");
        assert_eq!(row[1].to_bits(), sim.port(0).voltage.to_bits(), "step {k}");
    }
    assert!(
        out.last().unwrap()[1].abs() > 0.0,
        "the port produces a voltage"
    );
    assert!(
        i.log.contains("fmi2DoStep(t="),
        "debug log of calls: {}",
        i.log.text()
    );
    unsafe { assert_eq!((i.api.terminate)(i.c), OK) };
}

#[test]
fn no_debug_messages_when_logging_is_off() {
    let i = Inst::new(false);
    i.api.init(i.c);
    i.api.run(i.c, 0.0, &[1e-3; 3], &[]);
    assert!(i.log.lines.lock().unwrap().is_empty(), "{}", i.log.text());
}

#[test]
fn wrong_guid_gives_null_and_a_log_line() {
    let f = fmu();
    let a = api();
    let log = Log::default();
    let cb = callbacks(&log);
    let c = a.instantiate_with(
        "x",
        "{00000000-0000-0000-0000-000000000000}",
        &f.resource_uri(),
        &cb,
        false,
    );
    assert!(c.is_null());
    assert!(
        log.contains("fmuGUID \"{00000000-0000-0000-0000-000000000000}\" does not match"),
        "{}",
        log.text()
    );
    // Missing resources: NULL and a line naming the file.
    log.clear();
    let c = a.instantiate_with("x", &f.guid, "file:///nonexistent/dir", &cb, false);
    assert!(c.is_null());
    assert!(
        log.contains("/nonexistent/dir/model.toml"),
        "{}",
        log.text()
    );
    // Model exchange is refused.
    log.clear();
    let n = std::ffi::CString::new("x").unwrap();
    let g = std::ffi::CString::new(f.guid.clone()).unwrap();
    let u = std::ffi::CString::new(f.resource_uri()).unwrap();
    let c = unsafe { (a.instantiate)(n.as_ptr(), 0, g.as_ptr(), u.as_ptr(), &cb, 0, 0) };
    assert!(c.is_null());
    assert!(log.contains("fmuType = 0"), "{}", log.text());
    // NULL callbacks: NULL, no crash.
    let c = unsafe {
        (a.instantiate)(
            n.as_ptr(),
            1,
            g.as_ptr(),
            u.as_ptr(),
            std::ptr::null(),
            0,
            0,
        )
    };
    assert!(c.is_null());
}

#[test]
fn null_and_zero_length_arrays() {
    let f = fmu();
    let i = Inst::new(false);
    i.api.init(i.c);
    unsafe {
        assert_eq!(
            (i.api.get_real)(i.c, std::ptr::null(), 0, std::ptr::null_mut()),
            OK
        );
        assert_eq!(
            (i.api.set_real)(i.c, std::ptr::null(), 0, std::ptr::null()),
            OK
        );
        let vr = f.vr("tip.deflection");
        assert_eq!((i.api.get_real)(i.c, &vr, 1, std::ptr::null_mut()), ERROR);
        assert!(
            i.log
                .contains("fmi2GetReal: argument value is NULL (n = 1)"),
            "{}",
            i.log.text()
        );
        assert_eq!(
            (i.api.get_real)(std::ptr::null_mut(), &vr, 1, std::ptr::null_mut()),
            ERROR
        );
        assert_eq!((i.api.do_step)(std::ptr::null_mut(), 0.0, 1e-3, 0), ERROR);
        (i.api.free)(std::ptr::null_mut());
        let mut s: *mut c_void = std::ptr::null_mut();
        assert_eq!((i.api.free_state)(i.c, &mut s), OK);
    }
}

#[test]
fn wrong_call_order_names_function_and_state() {
    let i = Inst::new(false);
    unsafe {
        assert_eq!((i.api.do_step)(i.c, 0.0, 1e-3, 0), ERROR);
        assert!(
            i.log
                .contains("fmi2DoStep: illegal call sequence (state instantiated)"),
            "{}",
            i.log.text()
        );
        let vr = fmu().vr("tip.deflection");
        let mut v = 0.0;
        assert_eq!((i.api.get_real)(i.c, &vr, 1, &mut v), ERROR);
        assert!(
            i.log
                .contains("fmi2GetReal: illegal call sequence (state instantiated)")
        );
        assert_eq!((i.api.exit)(i.c), ERROR);
        assert!(
            i.log
                .contains("fmi2ExitInitializationMode: illegal call sequence (state instantiated)")
        );
        // The state was not changed: the normal sequence still works.
        i.api.init(i.c);
        assert_eq!((i.api.enter)(i.c), ERROR);
        assert!(
            i.log.contains(
                "fmi2EnterInitializationMode: illegal call sequence (state stepComplete)"
            )
        );
        assert_eq!((i.api.do_step)(i.c, 0.0, 1e-3, 0), OK);
    }
}

#[test]
fn bad_flow_speed_is_rejected_with_the_value() {
    let f = fmu();
    let u = f.vr("U");
    for (v, text) in [
        (f64::NAN, "U = NaN"),
        (f64::INFINITY, "U = inf"),
        (-1.0, "U = -1"),
    ] {
        let i = Inst::new(false);
        i.api.init(i.c);
        assert_eq!(i.api.set(i.c, u, v), ERROR, "{v}");
        assert!(
            i.log.contains(&format!("fmi2SetReal: {text}")),
            "{v}: {}",
            i.log.text()
        );
        // The instance can still be queried and reset.
        let mut x = 0.0;
        unsafe {
            assert_eq!((i.api.get_real)(i.c, &u, 1, &mut x), OK);
            assert_eq!(x, 0.0);
            assert_eq!((i.api.reset)(i.c), OK);
        }
        i.api.init(i.c);
    }
}

#[test]
fn bad_step_size_and_time() {
    let i = Inst::new(false);
    i.api.init(i.c);
    unsafe {
        assert_eq!((i.api.do_step)(i.c, 0.0, 0.0, 0), ERROR);
        assert!(
            i.log
                .contains("fmi2DoStep: communicationStepSize = 0: expected a finite number > 0")
        );
        (i.api.reset)(i.c);
        i.api.init(i.c);
        assert_eq!((i.api.do_step)(i.c, 0.5, 1e-3, 0), ERROR);
        assert!(
            i.log
                .contains("currentCommunicationPoint = 5e-1 s but the FMU is at t = 0e0 s"),
            "{}",
            i.log.text()
        );
    }
}

#[test]
fn unknown_value_reference() {
    let i = Inst::new(false);
    i.api.init(i.c);
    let vr = 99_999u32;
    let mut v = 0.0;
    unsafe {
        assert_eq!((i.api.get_real)(i.c, &vr, 1, &mut v), ERROR);
    }
    assert!(
        i.log
            .contains("fmi2GetReal: unknown value reference 99999 for type Real"),
        "{}",
        i.log.text()
    );
}

#[test]
fn fixed_parameter_after_initialization_is_refused() {
    let f = fmu();
    let i = Inst::new(false);
    i.api.init(i.c);
    assert_eq!(i.api.set(i.c, f.vr("modal_damping"), 0.02), ERROR);
    assert!(
        i.log.contains("fmi2SetReal: variable modal_damping")
            && i.log.contains("cannot be set in state stepComplete"),
        "{}",
        i.log.text()
    );
    // A tunable one is fine (after reset).
    unsafe { (i.api.reset)(i.c) };
    i.api.init(i.c);
    assert_eq!(i.api.set(i.c, f.vr("port[1].R"), 1e5), OK);
    assert_eq!(i.api.set(i.c, f.vr("port[1].R"), -5.0), ERROR);
    assert!(i.log.contains("port[1].R = -5"));
}

#[test]
fn fixed_parameter_before_initialization_rebuilds_the_model() {
    let f = fmu();
    let i = Inst::new(true);
    assert_eq!(i.api.set(i.c, f.vr("initial.tip_deflection"), 0.02), OK);
    let vr = f.vr("modes");
    unsafe { assert_eq!((i.api.set_integer)(i.c, &vr, 1, &3), OK) };
    i.api.init(i.c);
    let w = i
        .api
        .get(i.c, &[f.vr("tip.deflection"), f.vr("q[4]"), f.vr("f[4]")]);
    assert_eq!(w, vec![0.02, 0.0, 0.0]);
    assert!(i.log.contains("model rebuilt"), "{}", i.log.text());
    unsafe { assert_eq!((i.api.set_integer)(i.c, &vr, 1, &9), ERROR) };
}

/// The physics parameters: the cubic beam with its inertia switch is accepted; the exact beam
/// refuses the cubic model's switch when the model is rebuilt (initialization), naming it.
#[test]
fn kinematics_parameters_switch_the_physics() {
    let f = fmu();
    let (kin, inertia, aero) = (
        f.vr("structure.kinematics"),
        f.vr("nonlinear.inertia"),
        f.vr("aero.kinematics"),
    );
    let i = Inst::new(true);
    // the exact beam is the declared default
    assert!(f.xml.contains("name=\"structure.kinematics\""));
    unsafe {
        assert_eq!((i.api.set_integer)(i.c, &kin, 1, &0), OK);
        assert_eq!((i.api.set_integer)(i.c, &inertia, 1, &0), OK);
        assert_eq!((i.api.setup)(i.c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!((i.api.enter)(i.c), OK, "{}", i.log.text());
        assert_eq!((i.api.exit)(i.c), OK);
    }
    let mut v = -1;
    unsafe { assert_eq!((i.api.get_integer)(i.c, &kin, 1, &mut v), OK) };
    assert_eq!(v, 0);
    let k = Inst::new(true);
    k.api.init(k.c);
    unsafe { assert_eq!((k.api.get_integer)(k.c, &kin, 1, &mut v), OK) };
    assert_eq!(v, 1, "the exact beam is the default");
    let j = Inst::new(true);
    unsafe {
        assert_eq!((j.api.set_integer)(j.c, &inertia, 1, &0), OK);
        assert_eq!((j.api.setup)(j.c, 0, 0.0, 0.0, 0, 0.0), OK);
        assert_eq!((j.api.enter)(j.c), ERROR, "{}", j.log.text());
        // out of range codes
        assert_eq!((i.api.set_integer)(i.c, &aero, 1, &7), ERROR);
    }
    assert!(
        j.log.contains("nonlinear.inertia") && j.log.contains("cubic"),
        "{}",
        j.log.text()
    );
}

/// `structure.cross_section.transverse_radius`: the FMU with a curved section marches exactly
/// like the engine built with the same section; 0 is the flat section; a radius below the width
/// is refused with the value.
#[test]
fn curved_cross_section_parameter_gives_the_engine_with_that_section() {
    let f = fmu();
    let vr = f.vr("structure.cross_section.transverse_radius");
    let r = 3.0;
    let i = Inst::new(true);
    unsafe {
        assert_eq!((i.api.set_real)(i.c, &vr, 1, &r), OK, "{}", i.log.text());
    }
    i.api.init(i.c);
    let vrs = [f.vr("tip.deflection"), f.vr("port[1].v")];
    let (_, out) = i.api.run(i.c, 0.0, &[1e-3; 100], &vrs);
    let mut def = small_model();
    def.structure.cross_section.transverse_radius = Some(r);
    let model = piezoflag::system::CoupledModel::new(&def).unwrap();
    assert!(
        model.linear_stiffness_factor() > 1.5,
        "the section stiffens the plate"
    );
    let mut sim = piezoflag::system::Simulator::new(Arc::new(model), PortMode::Voltage).unwrap();
    let mut flat = piezoflag::system::Simulator::new(
        Arc::new(piezoflag::system::CoupledModel::new(&small_model()).unwrap()),
        PortMode::Voltage,
    )
    .unwrap();
    let mut t = 0.0;
    for (k, row) in out.iter().enumerate() {
        t += 1e-3;
        sim.advance_to(t).unwrap();
        flat.advance_to(t).unwrap();
        assert_eq!(row[0].to_bits(), sim.tip().deflection.to_bits(), "step {k}");
        assert_eq!(row[1].to_bits(), sim.port(0).voltage.to_bits(), "step {k}");
    }
    assert_ne!(
        out.last().unwrap()[0],
        flat.tip().deflection,
        "the curved section changes the response"
    );
    // (an fmi2Error ends what an instance may do: one instance per refused value)
    let j = Inst::new(true);
    let k = Inst::new(true);
    let z = Inst::new(true);
    unsafe {
        assert_eq!((j.api.set_real)(j.c, &vr, 1, &0.05), ERROR);
        assert_eq!((k.api.set_real)(k.c, &vr, 1, &f64::NAN), ERROR);
        assert_eq!((z.api.set_real)(z.c, &vr, 1, &0.0), OK);
    }
    assert!(
        j.log.contains("structure.cross_section.transverse_radius") && j.log.contains("0.05"),
        "{}",
        j.log.text()
    );
}

#[test]
fn diverging_run_discards_and_stays_usable() {
    let f = fmu();
    let i = Inst::new(true);
    assert_eq!(
        i.api
            .set(i.c, f.vr("simulation.max_tip_deflection_ratio"), 1e-3),
        OK
    );
    i.api.init(i.c);
    let st = unsafe { (i.api.do_step)(i.c, 0.0, 1e-2, 0) };
    assert_eq!(st, DISCARD, "{}", i.log.text());
    assert!(i.log.contains("diverged at t = "), "{}", i.log.text());
    assert!(
        i.log.contains("max_tip_deflection_ratio = 0.001"),
        "{}",
        i.log.text()
    );
    let w = i.api.get(i.c, &[f.vr("tip.deflection")]);
    assert!(w[0].is_finite());
    let mut t = -1.0;
    unsafe {
        assert_eq!((i.api.get_real_status)(i.c, 2, &mut t), OK);
        assert!((0.0..1e-2).contains(&t));
        assert_eq!((i.api.do_step)(i.c, t, 1e-3, 0), ERROR);
        assert!(i.log.contains("illegal call sequence (state stepFailed)"));
        assert_eq!((i.api.terminate)(i.c), OK);
        assert_eq!((i.api.reset)(i.c), OK);
    }
    i.api.init(i.c);
}

fn reference_run(n: usize) -> Vec<Vec<f64>> {
    let i = Inst::new(false);
    i.api.init(i.c);
    i.api.run(i.c, 0.0, &vec![1e-3; n], &outputs(fmu())).1
}

#[test]
fn two_instances_in_two_threads_are_bit_identical_to_one() {
    let one = reference_run(300);
    let hs: Vec<_> = (0..2)
        .map(|_| std::thread::spawn(|| bits(&reference_run(300))))
        .collect();
    for h in hs {
        assert_eq!(h.join().unwrap(), bits(&one));
    }
}

#[test]
fn reset_gives_the_fresh_instance() {
    let f = fmu();
    let i = Inst::new(false);
    i.api.init(i.c);
    let a = i.api.run(i.c, 0.0, &[1e-3; 100], &outputs(f)).1;
    unsafe { assert_eq!((i.api.reset)(i.c), OK) };
    i.api.init(i.c);
    let b = i.api.run(i.c, 0.0, &[1e-3; 100], &outputs(f)).1;
    assert_eq!(bits(&a), bits(&b));
}

#[test]
fn state_round_trips_continue_bit_identically() {
    let f = fmu();
    let vrs = outputs(f);
    let i = Inst::new(false);
    i.api.init(i.c);
    let (t1, _) = i.api.run(i.c, 0.0, &[1e-3; 50], &vrs);
    let mut s: *mut c_void = std::ptr::null_mut();
    unsafe { assert_eq!((i.api.get_state)(i.c, &mut s), OK) };
    let a = i.api.run(i.c, t1, &[1e-3; 50], &vrs).1;
    unsafe { assert_eq!((i.api.set_state)(i.c, s), OK) };
    let b = i.api.run(i.c, t1, &[1e-3; 50], &vrs).1;
    assert_eq!(bits(&a), bits(&b), "get/set state");
    // Serialize, restore into another instance.
    let mut n = 0usize;
    unsafe { assert_eq!((i.api.state_size)(i.c, s, &mut n), OK) };
    let mut bytes = vec![0u8; n];
    unsafe { assert_eq!((i.api.serialize)(i.c, s, bytes.as_mut_ptr(), n), OK) };
    let j = Inst::new(false);
    let mut s2: *mut c_void = std::ptr::null_mut();
    unsafe {
        assert_eq!(
            (j.api.deserialize)(j.c, bytes.as_ptr(), n, &mut s2),
            OK,
            "{}",
            j.log.text()
        );
        assert_eq!((j.api.set_state)(j.c, s2), OK);
    }
    let c = j.api.run(j.c, t1, &[1e-3; 50], &vrs).1;
    assert_eq!(bits(&a), bits(&c), "serialized state");
    // Corrupted / foreign bytes are rejected with a message.
    let mut bad = bytes.clone();
    bad[20] ^= 0xff;
    let mut s3: *mut c_void = std::ptr::null_mut();
    unsafe {
        assert_eq!(
            (j.api.deserialize)(j.c, bad.as_ptr(), bad.len(), &mut s3),
            ERROR
        );
        assert!(s3.is_null());
        assert!(
            j.log.contains("fmi2DeSerializeFMUstate"),
            "{}",
            j.log.text()
        );
        (i.api.free_state)(i.c, &mut s);
        (j.api.free_state)(j.c, &mut s2);
        assert!(s.is_null());
    }
}

#[test]
fn state_of_another_model_is_rejected() {
    let other = export_unpacked(
        &piezoflag::spec::ModelDefinition::from_toml_with_overrides(
            piezoflag::spec::DEFAULT_MODEL_TOML,
            &["mesh.elements=30".to_string()],
        )
        .unwrap(),
        PortMode::Voltage,
        &scratch("abi_other"),
    );
    assert_ne!(
        other.guid,
        fmu().guid,
        "a different model has a different GUID"
    );
    let a = Api::load(&other.lib);
    let log = Log::default();
    let cb = callbacks(&log);
    let c = a.instantiate_with("o", &other.guid, &other.resource_uri(), &cb, false);
    assert!(!c.is_null(), "{}", log.text());
    a.init(c);
    let mut s: *mut c_void = std::ptr::null_mut();
    let mut n = 0;
    unsafe {
        (a.get_state)(c, &mut s);
        (a.state_size)(c, s, &mut n);
        let mut bytes = vec![0u8; n];
        (a.serialize)(c, s, bytes.as_mut_ptr(), n);
        let i = Inst::new(false);
        let mut s2: *mut c_void = std::ptr::null_mut();
        assert_eq!((i.api.deserialize)(i.c, bytes.as_ptr(), n, &mut s2), ERROR);
        assert!(i.log.contains("not of GUID"), "{}", i.log.text());
        (a.free_state)(c, &mut s);
        (a.free)(c);
    }
}

const CHILD_ENV: &str = "PIEZOFLAG_FMI_CHILD_STATE";

#[test]
fn serialized_state_restores_in_a_fresh_process() {
    if let Ok(path) = std::env::var(CHILD_ENV) {
        // Child: restore and continue, print the outputs' bits.
        let bytes = std::fs::read(&path).unwrap();
        let i = Inst::new(false);
        let mut s: *mut c_void = std::ptr::null_mut();
        unsafe {
            assert_eq!(
                (i.api.deserialize)(i.c, bytes.as_ptr(), bytes.len(), &mut s),
                OK,
                "{}",
                i.log.text()
            );
            assert_eq!((i.api.set_state)(i.c, s), OK);
        }
        let t1 = f64::from_bits(
            std::fs::read_to_string(format!("{path}.t"))
                .unwrap()
                .parse()
                .unwrap(),
        );
        let out = i.api.run(i.c, t1, &[1e-3; 20], &outputs(fmu())).1;
        std::fs::write(format!("{path}.out"), format!("{:?}", bits(&out))).unwrap();
        return;
    }
    let i = Inst::new(false);
    i.api.init(i.c);
    let (t1, _) = i.api.run(i.c, 0.0, &[1e-3; 50], &outputs(fmu()));
    assert!((t1 - 0.05).abs() < 1e-15);
    let mut s: *mut c_void = std::ptr::null_mut();
    let mut n = 0;
    let bytes = unsafe {
        (i.api.get_state)(i.c, &mut s);
        (i.api.state_size)(i.c, s, &mut n);
        let mut b = vec![0u8; n];
        (i.api.serialize)(i.c, s, b.as_mut_ptr(), n);
        (i.api.free_state)(i.c, &mut s);
        b
    };
    let expected = i.api.run(i.c, t1, &[1e-3; 20], &outputs(fmu())).1;
    let dir = scratch("abi_child");
    let path = dir.join("state.bin");
    std::fs::write(&path, &bytes).unwrap();
    std::fs::write(format!("{}.t", path.display()), t1.to_bits().to_string()).unwrap();
    let st = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "serialized_state_restores_in_a_fresh_process",
            "--nocapture",
        ])
        .env(CHILD_ENV, &path)
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "child: {}",
        String::from_utf8_lossy(&st.stderr)
    );
    let got = std::fs::read_to_string(format!("{}.out", path.display())).unwrap();
    assert_eq!(got, format!("{:?}", bits(&expected)));
}

#[test]
fn resource_path_with_spaces_and_percent_encoding() {
    let f = fmu();
    let base = scratch("abi_res");
    let odd = base.join("dir with spaces/ünï%cøde");
    std::fs::create_dir_all(&odd).unwrap();
    for file in ["model.toml", "export.toml"] {
        std::fs::copy(f.dir.join("resources").join(file), odd.join(file)).unwrap();
    }
    let a = api();
    let log = Log::default();
    let cb = callbacks(&log);
    let enc = piezoflag::fmi2::uri::path_to_uri(&odd);
    assert!(
        enc.contains("%20") && enc.contains("%C3%BC") && enc.contains("%25"),
        "{enc}"
    );
    let short = enc.replacen("file://", "file:", 1);
    for uri in [enc.clone(), format!("{enc}/"), short] {
        let c = a.instantiate_with("r", &f.guid, &uri, &cb, false);
        assert!(!c.is_null(), "{uri}: {}", log.text());
        a.init(c);
        unsafe { (a.free)(c) };
    }
    let c = a.instantiate_with("r", &f.guid, "file:///x/%zz", &cb, false);
    assert!(c.is_null());
    assert!(log.contains("bad percent-encoding"), "{}", log.text());
}

#[test]
fn unsupported_capabilities_return_error_with_a_reason() {
    let i = Inst::new(false);
    i.api.init(i.c);
    type Dd = unsafe extern "C" fn(
        Comp,
        *const u32,
        usize,
        *const u32,
        usize,
        *const f64,
        *mut f64,
    ) -> i32;
    let dd: libloading::Symbol<Dd> =
        unsafe { i.api.lib.get(b"fmi2GetDirectionalDerivative\0") }.unwrap();
    assert_eq!(
        unsafe {
            dd(
                i.c,
                std::ptr::null(),
                0,
                std::ptr::null(),
                0,
                std::ptr::null(),
                std::ptr::null_mut(),
            )
        },
        ERROR
    );
    assert!(
        i.log
            .contains("fmi2GetDirectionalDerivative: not supported"),
        "{}",
        i.log.text()
    );
    type Cs = unsafe extern "C" fn(Comp) -> i32;
    let cs: libloading::Symbol<Cs> = unsafe { i.api.lib.get(b"fmi2CancelStep\0") }.unwrap();
    assert_eq!(unsafe { cs(i.c) }, ERROR);
    assert!(i.log.contains("fmi2CancelStep: illegal call sequence"));
}

#[test]
fn variable_step_sizes_converge_to_the_same_trajectory() {
    let f = fmu();
    let vrs = [f.vr("tip.deflection"), f.vr("port[1].v")];
    let end = 0.5;
    let run = |hs: Vec<f64>| {
        let i = Inst::new(false);
        i.api.init(i.c);
        let (t, out) = i.api.run(i.c, 0.0, &hs, &vrs);
        assert_eq!(t, end, "lands on the end time");
        out.last().unwrap().clone()
    };
    let cut = |h: f64| {
        let mut v = vec![h; (end / h).floor() as usize];
        let rest = end - v.iter().sum::<f64>();
        if rest > 1e-12 {
            v.push(rest);
        }
        // Make the sum exact.
        let s: f64 = v[..v.len() - 1].iter().sum();
        *v.last_mut().unwrap() = end - s;
        v
    };
    let a = run(cut(1e-3));
    let b = run(cut(7.3e-4));
    let mut seed = 12345u64;
    let mut rnd = Vec::new();
    let mut t = 0.0;
    while t < end - 1e-9 {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let h = (1e-4 + 2e-3 * ((seed >> 11) as f64 / (1u64 << 53) as f64)).min(end - t);
        rnd.push(h);
        t += h;
    }
    let s: f64 = rnd[..rnd.len() - 1].iter().sum();
    *rnd.last_mut().unwrap() = end - s;
    let c = run(rnd);
    for (x, y) in [(&a, &b), (&a, &c)] {
        for k in 0..2 {
            let rel = (x[k] - y[k]).abs() / x[k].abs().max(1e-30);
            assert!(rel < 1e-6, "{k}: {} vs {} (rel {rel:e})", x[k], y[k]);
        }
    }
}

#[test]
fn dlclose_while_host_threads_live_on() {
    // A private copy, so that dlclose really drops the last reference.
    let dir = scratch("abi_dlclose");
    let lib = dir.join("copy.so");
    std::fs::copy(&fmu().lib, &lib).unwrap();
    let (go_tx, go_rx) = std::sync::mpsc::channel::<()>();
    let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
    let guid = fmu().guid.clone();
    let uri = fmu().resource_uri();
    let a = Arc::new(Api::load(&lib));
    let a2 = a.clone();
    let worker = std::thread::spawn(move || {
        {
            let log = Log::default();
            let cb = callbacks(&log);
            let c = a2.instantiate_with("t", &guid, &uri, &cb, true);
            assert!(!c.is_null());
            a2.init(c);
            a2.run(c, 0.0, &[1e-3; 5], &[]);
            unsafe { (a2.free)(c) };
        }
        drop(a2);
        done_tx.send(()).unwrap();
        // Live on past the dlclose, then exit (running thread-local destructors).
        go_rx.recv().unwrap();
    });
    done_rx.recv().unwrap();
    drop(Arc::try_unwrap(a).ok().expect("last reference")); // dlclose
    go_tx.send(()).unwrap();
    worker.join().unwrap();
}

fn aero_fmu() -> &'static Unpacked {
    static F: OnceLock<Unpacked> = OnceLock::new();
    F.get_or_init(|| {
        let def = piezoflag::spec::ModelDefinition::from_toml_with_overrides(
            piezoflag::spec::DEFAULT_MODEL_TOML,
            &[
                "mesh.elements=40".to_string(),
                "aero.chordwise=8".to_string(),
                "aero.spanwise=3".to_string(),
                "aero.wake_rows=8".to_string(),
            ],
        )
        .unwrap();
        export_unpacked(
            &def,
            PortMode::Voltage,
            &scratch(&format!("abi_aero_{}", std::process::id())),
        )
    })
}

#[test]
fn flow_speed_may_change_at_any_communication_point() {
    let f = aero_fmu();
    let a = Api::load(&f.lib);
    let log = Log::default();
    let cb = callbacks(&log);
    let c = a.instantiate_with("aero", &f.guid, &f.resource_uri(), &cb, false);
    assert!(!c.is_null(), "{}", log.text());
    a.init(c);
    let vrs = [f.vr("tip.deflection"), f.vr("lift"), f.vr("port[1].v")];
    let u = f.vr("U");
    // The engine, driven the same way.
    let def = ModelDefinition::from_toml(
        &std::fs::read_to_string(f.dir.join("resources/model.toml")).unwrap(),
    )
    .unwrap();
    let mut sim = piezoflag::system::Simulator::new(
        Arc::new(piezoflag::system::CoupledModel::new(&def).unwrap()),
        PortMode::Voltage,
    )
    .unwrap();
    let mut t = 0.0;
    for (speed, steps) in [(23.0, 150), (10.0, 60), (0.0, 20), (23.0, 40)] {
        assert_eq!(a.set(c, u, speed), OK, "{}", log.text());
        sim.set_flow_speed(speed).unwrap();
        let (t1, out) = a.run(c, t, &vec![1e-3; steps], &vrs);
        for row in &out {
            t += 1e-3;
            sim.advance_to(t).unwrap();
            assert_eq!(row[0].to_bits(), sim.tip().deflection.to_bits());
            assert_eq!(row[1].to_bits(), sim.lift().to_bits());
        }
        t = t1;
        let last = out.last().unwrap();
        assert!(last.iter().all(|x| x.is_finite()));
        if speed > 0.0 {
            assert!(last[1] != 0.0, "lift at U = {speed}");
        } else {
            assert_eq!(last[1], 0.0, "still air: no lift");
        }
    }
    // State round trip with the wake.
    let mut s: *mut c_void = std::ptr::null_mut();
    let mut n = 0;
    unsafe {
        (a.get_state)(c, &mut s);
        (a.state_size)(c, s, &mut n);
    }
    let mut bytes = vec![0u8; n];
    unsafe { (a.serialize)(c, s, bytes.as_mut_ptr(), n) };
    let x = a.run(c, t, &[1e-3; 30], &vrs).1;
    let c2 = a.instantiate_with("aero2", &f.guid, &f.resource_uri(), &cb, false);
    let mut s2: *mut c_void = std::ptr::null_mut();
    unsafe {
        assert_eq!(
            (a.deserialize)(c2, bytes.as_ptr(), n, &mut s2),
            OK,
            "{}",
            log.text()
        );
        assert_eq!((a.set_state)(c2, s2), OK);
    }
    let y = a.run(c2, t, &[1e-3; 30], &vrs).1;
    assert_eq!(
        bits(&x),
        bits(&y),
        "serialized state with the wake continues bit-identically"
    );
    unsafe {
        (a.free_state)(c, &mut s);
        (a.free_state)(c2, &mut s2);
        (a.free)(c);
        (a.free)(c2);
    }
}

#[test]
fn fmu_gives_the_numbers_of_the_cli_engine() {
    // `piezoflag simulate` marches with analysis::run (samples at t0 + s·dt); a host stepping on
    // the same grid (as libcosim does with integer time) must get the same numbers.
    let f = aero_fmu();
    let def = ModelDefinition::from_toml(
        &std::fs::read_to_string(f.dir.join("resources/model.toml")).unwrap(),
    )
    .unwrap();
    let model = Arc::new(piezoflag::system::CoupledModel::new(&def).unwrap());
    let mut sim = piezoflag::system::Simulator::new(model, PortMode::Voltage).unwrap();
    sim.set_flow_speed(18.0).unwrap();
    let opts = piezoflag::analysis::run::RunOptions {
        duration: 0.3,
        sample_interval: Some(1e-3),
        window: None,
    };
    let (hist, div) = piezoflag::analysis::run::run(&mut sim, &opts, |_| {}).unwrap();
    assert!(div.is_none());
    let a = Api::load(&f.lib);
    let log = Log::default();
    let cb = callbacks(&log);
    let c = a.instantiate_with("cli", &f.guid, &f.resource_uri(), &cb, false);
    assert_eq!(a.set(c, f.vr("U"), 18.0), OK);
    a.init(c);
    let vrs = [
        f.vr("tip.deflection"),
        f.vr("tip.acceleration"),
        f.vr("port[1].v"),
    ];
    for s in 0..hist.time.len() - 1 {
        let (t0, t1) = (s as f64 * 1e-3, (s + 1) as f64 * 1e-3);
        assert_eq!(unsafe { (a.do_step)(c, t0, t1 - t0, 0) }, OK);
        let v = a.get(c, &vrs);
        let want = [
            hist.tip_deflection[s + 1],
            hist.tip_acceleration[s + 1],
            hist.port_voltage[0][s + 1],
        ];
        for k in 0..3 {
            let rel = (v[k] - want[k]).abs() / want[k].abs().max(1e-300);
            assert!(
                rel <= 1e-9,
                "sample {s}, output {k}: FMU {} vs CLI engine {} (rel {rel:e})",
                v[k],
                want[k]
            );
        }
    }
    unsafe { (a.free)(c) };
}

/// Run `f` on a thread and wait at most `secs`: a call that does not return fails the test
/// instead of hanging it.
fn within<T: Send + 'static>(secs: u64, what: &str, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(std::time::Duration::from_secs(secs))
        .unwrap_or_else(|_| panic!("{what} did not return within {secs} s"))
}

#[test]
fn a_tiny_max_time_step_is_refused_and_one_step_has_bounded_work() {
    let f = fmu();
    let vr = f.vr("simulation.max_time_step");
    // Declared in the description…
    let decl = &f.xml[f.xml.find("name=\"simulation.max_time_step\"").unwrap()..];
    let decl = &decl[..decl.find("</ScalarVariable>").unwrap()];
    assert!(decl.contains("min=\"1e-5\""), "{decl}");
    // …and enforced by fmi2SetReal, naming the variable and the value (1e-7 s, the model
    // file's own floor, costs seconds of CPU per 30 ms step: below the FMU's minimum).
    for (v, text) in [
        (1e-300, "simulation.max_time_step = 1e-300"),
        (1e-7, "simulation.max_time_step = 1e-7"),
        (9.9e-6, "simulation.max_time_step = 9.9e-6"),
        (0.0, "simulation.max_time_step = 0"),
    ] {
        let i = Inst::new(false);
        assert_eq!(i.api.set(i.c, vr, v), ERROR, "{v}: {}", i.log.text());
        assert!(
            i.log.contains(&format!("fmi2SetReal: {text}")) && i.log.contains("min = 1e-5"),
            "{v}: {}",
            i.log.text()
        );
    }
    // The smallest allowed step with a 1000-s communication step would be 1e8 RK4 steps:
    // refused before it starts, with the numbers.
    let i = Inst::new(false);
    assert_eq!(i.api.set(i.c, vr, 1e-5), OK);
    i.api.init(i.c);
    let (api, c) = (Api::load(&f.lib), i.c as usize);
    let st = within(
        20,
        "fmi2DoStep(0, 1000) at max_time_step = 1e-5",
        move || unsafe { (api.do_step)(c as Comp, 0.0, 1000.0, 0) },
    );
    assert_eq!(st, ERROR, "{}", i.log.text());
    assert!(
        i.log.contains("fmi2DoStep: communicationStepSize = 1000 s")
            && i.log.contains("internal steps")
            && i.log.contains("max_time_step = 1e-5 s"),
        "{}",
        i.log.text()
    );
    // A short step at that time step is fine.
    unsafe { assert_eq!((i.api.reset)(i.c), OK) };
    assert_eq!(i.api.set(i.c, vr, 1e-5), OK);
    i.api.init(i.c);
    unsafe { assert_eq!((i.api.do_step)(i.c, 0.0, 1e-3, 0), OK) };
    // A flow speed beyond the declared max is refused; at the fastest allowed one the lattice
    // updates every Δx/U: the bound counts those updates too.
    let j = Inst::new(false);
    assert_eq!(j.api.set(j.c, f.vr("U"), 1e12), ERROR);
    assert!(
        j.log
            .contains("fmi2SetReal: U = 1e12: expected a value <= max = 340"),
        "{}",
        j.log.text()
    );
    let j = Inst::new(false);
    assert_eq!(j.api.set(j.c, vr, 1e-5), OK);
    j.api.init(j.c);
    assert_eq!(j.api.set(j.c, f.vr("U"), 300.0), OK, "{}", j.log.text());
    let (api, c) = (Api::load(&f.lib), j.c as usize);
    let st = within(20, "fmi2DoStep(0, 1000) at U = 300", move || unsafe {
        (api.do_step)(c as Comp, 0.0, 1000.0, 0)
    });
    assert_eq!(st, ERROR, "{}", j.log.text());
    assert!(
        j.log.contains("internal steps") && j.log.contains("U = 300 m/s (lattice update every"),
        "{}",
        j.log.text()
    );
}

#[test]
fn stepping_past_a_defined_stop_time_is_an_error() {
    let i = Inst::new(false);
    unsafe {
        assert_eq!((i.api.setup)(i.c, 0, 0.0, 0.0, 1, 0.01), OK);
        assert_eq!((i.api.enter)(i.c), OK);
        assert_eq!((i.api.exit)(i.c), OK);
        // Ten steps of 1 ms summed by the host end a few ulps from 0.01: accepted.
        let mut t = 0.0;
        for _ in 0..10 {
            assert_eq!((i.api.do_step)(i.c, t, 1e-3, 0), OK, "t = {t}");
            t += 1e-3;
        }
        assert!((t - 0.01).abs() < 1e-15 && t != 0.01, "t = {t:e}");
        assert_eq!((i.api.do_step)(i.c, t, 0.005, 0), ERROR);
    }
    assert!(
        i.log
            .contains("fmi2DoStep: currentCommunicationPoint + communicationStepSize")
            && i.log.contains("is past stopTime = 1e-2 s"),
        "{}",
        i.log.text()
    );
    // One step straight past it, and one that ends on it.
    let j = Inst::new(false);
    unsafe {
        assert_eq!((j.api.setup)(j.c, 0, 0.0, 0.0, 1, 0.01), OK);
        assert_eq!((j.api.enter)(j.c), OK);
        assert_eq!((j.api.exit)(j.c), OK);
        assert_eq!((j.api.do_step)(j.c, 0.0, 0.02, 0), ERROR);
        // fmi2Reset forgets the experiment: without a stop time any step is allowed.
        assert_eq!((j.api.reset)(j.c), OK);
        j.api.init(j.c);
        assert_eq!((j.api.do_step)(j.c, 0.0, 0.02, 0), OK, "{}", j.log.text());
        assert_eq!((j.api.reset)(j.c), OK);
        assert_eq!((j.api.setup)(j.c, 0, 0.0, 0.0, 1, 0.01), OK);
        assert_eq!((j.api.enter)(j.c), OK);
        assert_eq!((j.api.exit)(j.c), OK);
        assert_eq!((j.api.do_step)(j.c, 0.0, 0.01, 0), OK, "{}", j.log.text());
    }
}

#[test]
fn set_boolean_accepts_only_fmi2_true_and_fmi2_false() {
    let f = fmu();
    let vr = f.vr("nonlinear.stiffness");
    let set_b = |i: &Inst, v: i32| unsafe {
        let sb: libloading::Symbol<
            unsafe extern "C" fn(Comp, *const u32, usize, *const i32) -> i32,
        > = i.api.lib.get(b"fmi2SetBoolean\0").unwrap();
        sb(i.c, &vr, 1, &v)
    };
    for v in [2, -1, i32::MAX, i32::MIN] {
        let i = Inst::new(false);
        assert_eq!(set_b(&i, v), ERROR, "{v}");
        assert!(
            i.log.contains(&format!(
                "fmi2SetBoolean: nonlinear.stiffness (vr {vr}) = {v}: expected fmi2True (1) or fmi2False (0)"
            )),
            "{v}: {}",
            i.log.text()
        );
    }
    // the switch belongs to the cubic beam (the exact beam refuses a changed one)
    let kin = f.vr("structure.kinematics");
    for v in [0, 1] {
        let i = Inst::new(false);
        unsafe { assert_eq!((i.api.set_integer)(i.c, &kin, 1, &0), OK) };
        assert_eq!(set_b(&i, v), OK, "{v}: {}", i.log.text());
        i.api.init(i.c);
        let mut got = -7;
        unsafe { assert_eq!((i.api.get_boolean)(i.c, &vr, 1, &mut got), OK) };
        assert_eq!(got, v);
    }
}

/// Serialize the current state of `i`.
fn state_bytes(i: &Inst) -> Vec<u8> {
    let mut s: *mut c_void = std::ptr::null_mut();
    let mut n = 0;
    unsafe {
        assert_eq!((i.api.get_state)(i.c, &mut s), OK);
        assert_eq!((i.api.state_size)(i.c, s, &mut n), OK);
        let mut b = vec![0u8; n];
        assert_eq!((i.api.serialize)(i.c, s, b.as_mut_ptr(), n), OK);
        (i.api.free_state)(i.c, &mut s);
        b
    }
}

/// Deserialize `bytes` into `i`: the status, and the state freed again.
fn deserialize_status(i: &Inst, bytes: &[u8]) -> i32 {
    let mut s: *mut c_void = std::ptr::null_mut();
    unsafe {
        let st = (i.api.deserialize)(i.c, bytes.as_ptr(), bytes.len(), &mut s);
        assert_eq!(st == OK, !s.is_null(), "a state only with fmi2OK");
        (i.api.free_state)(i.c, &mut s);
        st
    }
}

/// Recompute the envelope's length and checksum after an edit of the payload, so that only the
/// field checks stand between the bytes and the instance.
fn reseal(mut b: Vec<u8>) -> Vec<u8> {
    b.truncate(b.len() - 4);
    let len = (b.len() - 29) as u64;
    b[21..29].copy_from_slice(&len.to_le_bytes());
    let crc = crc32fast::hash(&b);
    b.extend_from_slice(&crc.to_le_bytes());
    b
}

#[test]
fn serialized_states_are_checked_byte_for_byte_and_field_by_field() {
    let i = Inst::new(false);
    i.api.init(i.c);
    i.api.run(i.c, 0.0, &[1e-3; 20], &[]);
    let good = state_bytes(&i);
    let j = Inst::new(false);
    assert_eq!(deserialize_status(&j, &good), OK, "{}", j.log.text());
    assert_eq!(reseal(good.clone()), good, "reseal leaves good bytes alone");
    let mut cases: Vec<(String, Vec<u8>)> = Vec::new();
    // One flipped bit anywhere (every byte, a different bit each time).
    for k in 0..good.len() {
        let mut b = good.clone();
        b[k] ^= 1 << (k % 8);
        cases.push((format!("bit {} of byte {k} flipped", k % 8), b));
    }
    // The flip that moved an instance from stepComplete (2) back to instantiated (0).
    let mut b = good.clone();
    assert_eq!(b[12], 2, "state code of stepComplete");
    b[12] = 0;
    cases.push(("state code 2 -> 0".into(), b));
    // Poked bytes, NaN injected, truncated, extended, random bytes of the right size.
    for k in (29..good.len() - 12).step_by(good.len() / 37 + 1) {
        let mut b = good.clone();
        b[k] = b[k].wrapping_add(0x5a);
        cases.push((format!("byte {k} poked"), b));
        let mut b = good.clone();
        b[k..k + 8].copy_from_slice(&f64::NAN.to_le_bytes());
        cases.push((format!("NaN at byte {k}"), b));
    }
    for n in [
        0,
        1,
        8,
        20,
        21,
        25,
        28,
        29,
        good.len() / 2,
        good.len() - 4,
        good.len() - 1,
    ] {
        cases.push((format!("truncated to {n} bytes"), good[..n].to_vec()));
    }
    for extra in [1usize, 4, 8, 1000] {
        let mut b = good.clone();
        b.extend(std::iter::repeat_n(0u8, extra));
        cases.push((format!("{extra} bytes appended"), b));
    }
    let mut seed = 0x9e3779b97f4a7c15u64;
    let random: Vec<u8> = (0..good.len())
        .map(|_| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed as u8
        })
        .collect();
    cases.push(("random bytes of the declared size".into(), random));
    let mut b = good[..8].to_vec();
    b.extend(std::iter::repeat_n(0u8, good.len() - 8));
    cases.push(("the magic and zeros".into(), b));
    // Valid checksum, invalid fields: what a checksum cannot catch.
    for code in [3u8, 5, 8, 9, 255] {
        let mut b = good.clone();
        b[12] = code;
        cases.push((format!("sealed state code {code}"), reseal(b)));
    }
    // the stop time: NaN (none) in these bytes; an infinite one is refused
    assert!(f64::from_le_bytes(good[13..21].try_into().unwrap()).is_nan());
    for v in [f64::INFINITY, f64::NEG_INFINITY] {
        let mut b = good.clone();
        b[13..21].copy_from_slice(&v.to_le_bytes());
        cases.push((format!("sealed stop time {v}"), reseal(b)));
    }
    let guid_len = u64::from_le_bytes(good[39..47].try_into().unwrap()) as usize;
    let time_at = 29 + 10 + 8 + guid_len;
    for (what, v) in [("NaN", f64::NAN), ("inf", f64::INFINITY), ("-1", -1.0)] {
        let mut b = good.clone();
        b[time_at..time_at + 8].copy_from_slice(&v.to_le_bytes());
        cases.push((format!("sealed time {what}"), reseal(b)));
    }
    let mut b = good.clone();
    b[time_at + 16] = 7;
    cases.push(("sealed rebuild flag 7".into(), reseal(b)));
    let mut b = good.clone();
    b.truncate(b.len() - 4);
    b.extend([1, 2, 3]);
    b.extend([0; 4]);
    cases.push((
        "sealed, bytes after the simulator's state".into(),
        reseal(b),
    ));
    for (what, bytes) in &cases {
        j.log.clear();
        assert_eq!(deserialize_status(&j, bytes), ERROR, "{what} was accepted");
        assert!(
            j.log.contains("fmi2DeSerializeFMUstate: serialized"),
            "{what}: {}",
            j.log.text()
        );
        // The instance stays usable: fmi2Reset and the good bytes work.
        unsafe { assert_eq!((j.api.reset)(j.c), OK) };
    }
    assert_eq!(deserialize_status(&j, &good), OK, "{}", j.log.text());
    assert!(cases.len() > good.len(), "{} cases", cases.len());
}

#[test]
fn a_state_of_another_model_served_by_the_same_library_is_refused() {
    let other = export_unpacked(
        &ModelDefinition::from_toml_with_overrides(
            piezoflag::spec::DEFAULT_MODEL_TOML,
            &["mesh.elements=30".to_string()],
        )
        .unwrap(),
        PortMode::Voltage,
        &scratch(&format!("abi_other_lib_{}", std::process::id())),
    );
    // The other model's resources, instantiated through this FMU's library.
    let i = Inst::new(false);
    let log = Log::default();
    let cb = callbacks(&log);
    let c = i
        .api
        .instantiate_with("o", &other.guid, &other.resource_uri(), &cb, false);
    assert!(!c.is_null(), "{}", log.text());
    i.api.init(c);
    let mut s: *mut c_void = std::ptr::null_mut();
    unsafe {
        assert_eq!((i.api.get_state)(c, &mut s), OK);
        assert_eq!((i.api.set_state)(i.c, s), ERROR);
        assert!(
            i.log
                .contains("fmi2SetFMUstate: FMUstate = a state of the FMU with GUID"),
            "{}",
            i.log.text()
        );
        (i.api.free_state)(c, &mut s);
        (i.api.free)(c);
    }
}

#[test]
fn get_real_never_rebuilds_the_model() {
    let f = fmu();
    let i = Inst::new(true);
    let vrs = [
        f.vr("port[1].C"),
        f.vr("f[1]"),
        f.vr("tip.acceleration"),
        f.vr("port[1].v"),
    ];
    assert_eq!(i.api.set(i.c, f.vr("modal_damping"), 0.03), OK);
    assert_eq!(i.api.set(i.c, f.vr("initial.tip_deflection"), 0.01), OK);
    unsafe {
        assert_eq!((i.api.setup)(i.c, 0, 0.0, 0.0, 0, 0.0), OK);
        i.log.clear();
        assert_eq!((i.api.enter)(i.c), OK);
    }
    assert!(
        i.log.contains("model rebuilt"),
        "the parameters take effect in fmi2EnterInitializationMode: {}",
        i.log.text()
    );
    let timed_get = |what: &str| {
        i.log.clear();
        let t0 = std::time::Instant::now();
        let v = i.api.get(i.c, &vrs);
        let dt = t0.elapsed();
        println!("fmi2GetReal {what}: {:.1} us", dt.as_secs_f64() * 1e6);
        assert!(
            !i.log.contains("model rebuilt"),
            "{what}: fmi2GetReal rebuilt the model: {}",
            i.log.text()
        );
        v
    };
    let a = timed_get("in initialization mode");
    assert_eq!(a[3], 0.0);
    // A fixed parameter set in initialization mode: the rebuild is in fmi2SetReal, and what is
    // read next reflects it.
    i.log.clear();
    assert_eq!(i.api.set(i.c, f.vr("initial.tip_deflection"), 0.02), OK);
    assert!(i.log.contains("model rebuilt"), "{}", i.log.text());
    let w = i.api.get(i.c, &[f.vr("tip.deflection")]);
    assert_eq!(w[0], 0.02);
    timed_get("after a fixed parameter set in initialization mode");
    unsafe { assert_eq!((i.api.exit)(i.c), OK) };
    timed_get("after fmi2ExitInitializationMode");
    unsafe { assert_eq!((i.api.do_step)(i.c, 0.0, 1e-3, 0), OK) };
    timed_get("after a step");
}

#[test]
fn an_illegal_call_is_reported_as_such_whatever_its_arguments() {
    let f = fmu();
    let i = Inst::new(false);
    let vr = f.vr("tip.deflection");
    unsafe {
        // fmi2GetReal is not allowed before initialization; the NULL array does not matter.
        assert_eq!((i.api.get_real)(i.c, &vr, 1, std::ptr::null_mut()), ERROR);
        assert!(
            i.log
                .contains("fmi2GetReal: illegal call sequence (state instantiated)"),
            "{}",
            i.log.text()
        );
        assert!(!i.log.contains("is NULL"), "{}", i.log.text());
        // Nothing changed: the instance is still instantiated.
        assert_eq!(
            (i.api.setup)(i.c, 0, 0.0, 0.0, 0, 0.0),
            OK,
            "{}",
            i.log.text()
        );
        assert_eq!((i.api.enter)(i.c), OK);
        assert_eq!((i.api.exit)(i.c), OK);
        assert_eq!((i.api.do_step)(i.c, 0.0, 1e-3, 0), OK);
    }
}

#[test]
fn values_that_make_the_outputs_overflow_are_refused() {
    let f = fmu();
    for (name, v, text) in [
        (
            "port[1].R",
            5e-324,
            "port[1].R = 5e-324: expected 0 (open) or a resistance >= 1e-3 Ohm",
        ),
        ("port[1].R", 1e-300, "port[1].R = 1e-300: expected 0 (open)"),
        (
            "port[1].i",
            1e300,
            "port[1].i = 1e300: expected a value <= max = 1e6",
        ),
        (
            "port[1].i",
            -1e300,
            "port[1].i = -1e300: expected a value >= min = -1e6",
        ),
        ("force", 1e300, "force = 1e300: expected a value <= max"),
        ("shaker.amplitude", 1e300, "shaker.amplitude = 1e300"),
        (
            "initial.tip_deflection",
            1e300,
            "initial.tip_deflection = 1e300",
        ),
        ("U", 1e4, "U = 10000: expected a value <= max = 340"),
    ] {
        let i = Inst::new(false);
        assert_eq!(i.api.set(i.c, f.vr(name), v), ERROR, "{name} = {v:e}");
        assert!(
            i.log.contains(&format!("fmi2SetReal: {text}")),
            "{name} = {v:e}: {}",
            i.log.text()
        );
    }
    // At the bounds the outputs stay finite.
    let i = Inst::new(false);
    assert_eq!(i.api.set(i.c, f.vr("port[1].R"), 1e-3), OK);
    assert_eq!(i.api.set(i.c, f.vr("port[1].i"), 1e6), OK);
    i.api.init(i.c);
    let v = i.api.get(i.c, &outputs(f));
    assert!(v.iter().all(|x| x.is_finite()), "{v:?}");
}

/// FMI 2.0.4 §2.1.5: "`logger` should only be called for log categories that were enabled by a
/// call to `fmi2SetDebugLogging` or via `loggingOn = fmi2True`"; §2.1.3: a Discard message is
/// shown in debug mode only. Errors are always logged.
#[test]
fn discard_messages_follow_logging_on_and_errors_always_reach_the_host() {
    let f = fmu();
    for (logging_on, category_off) in [(false, false), (true, false), (true, true)] {
        let i = Inst::new(logging_on);
        if category_off {
            let c = std::ffi::CString::new("logStatusDiscard").unwrap();
            let p = [c.as_ptr()];
            assert_eq!(
                unsafe { (i.api.set_debug_logging)(i.c, 0, 1, p.as_ptr()) },
                OK
            );
        }
        let r = f.vr("simulation.max_tip_deflection_ratio");
        assert_eq!(i.api.set(i.c, r, 1e-3), OK);
        i.api.init(i.c);
        i.log.clear();
        let st = unsafe { (i.api.do_step)(i.c, 0.0, 1e-2, 0) };
        assert_eq!(st, DISCARD);
        let shown = i.log.contains("diverged at t = ");
        assert_eq!(
            shown,
            logging_on && !category_off,
            "loggingOn = {logging_on}, logStatusDiscard off = {category_off}: {}",
            i.log.text()
        );
        // an error is logged whatever the settings
        assert_eq!(unsafe { (i.api.do_step)(i.c, 0.0, 1e-3, 0) }, ERROR);
        assert!(
            i.log
                .contains("fmi2DoStep: illegal call sequence (state stepFailed)")
        );
    }
}

/// Outputs that would not be finite at the end of a step make it `fmi2Discard`, undone: the
/// FMU stays at the step's start (`fmi2LastSuccessfulTime`), its state as before the call. The
/// case: the largest declared force (1e6 N) on the small flag, 0.5 ms steps; the second step
/// ends in a finite state (the divergence check passes) whose tip acceleration is NaN.
#[test]
fn a_step_with_non_finite_outputs_is_discarded_and_undone() {
    let f = fmu();
    let i = Inst::new(true);
    i.api.init(i.c);
    let (t, _) = i.api.run(i.c, 0.0, &[1e-3; 5], &[]);
    assert_eq!(i.api.set(i.c, f.vr("force"), 1e6), OK);
    unsafe { assert_eq!((i.api.do_step)(i.c, t, 5e-4, 0), OK) };
    let t = t + 5e-4;
    // the state's outputs (the acceleration and the powers follow the force as well)
    let outs: Vec<u32> = ["tip.deflection", "tip.velocity", "q[1]", "q[2]"]
        .iter()
        .map(|n| f.vr(n))
        .collect();
    let before = i.api.get(i.c, &outs);
    let acc = i.api.get(i.c, &[f.vr("tip.acceleration")])[0];
    assert!(acc.is_finite() && before.iter().all(|x| x.is_finite()));
    assert_eq!(unsafe { (i.api.do_step)(i.c, t, 5e-4, 0) }, DISCARD);
    assert!(
        i.log.contains("tip.acceleration = NaN at t = 0.006 s")
            && i.log.contains("the step is undone"),
        "{}",
        i.log.text()
    );
    let mut tl = -1.0;
    unsafe { assert_eq!((i.api.get_real_status)(i.c, 2, &mut tl), OK) };
    assert_eq!(tl, t, "lastSuccessfulTime");
    assert_eq!(
        bits(&[i.api.get(i.c, &outs)]),
        bits(&[before]),
        "the state of t"
    );
    assert_eq!(
        i.api.get(i.c, &[f.vr("tip.acceleration")])[0].to_bits(),
        acc.to_bits()
    );
}

/// The stop time is part of the FMU state: a state taken with stop time 0.01 s refuses a step
/// past it in an instance set up without one (and in a fresh instance it is deserialized into),
/// and a state taken without one lets the instance step past the stop time it had.
#[test]
fn the_stop_time_is_part_of_the_fmu_state() {
    let i = Inst::new(false);
    let mut with_stop: *mut c_void = std::ptr::null_mut();
    unsafe {
        assert_eq!((i.api.setup)(i.c, 0, 0.0, 0.0, 1, 0.01), OK);
        assert_eq!((i.api.enter)(i.c), OK);
        assert_eq!((i.api.exit)(i.c), OK);
        assert_eq!((i.api.get_state)(i.c, &mut with_stop), OK);
    }
    let bytes = state_bytes(&i);
    assert_eq!(f64::from_le_bytes(bytes[13..21].try_into().unwrap()), 0.01);
    unsafe {
        assert_eq!((i.api.reset)(i.c), OK);
        i.api.init(i.c);
        let mut no_stop: *mut c_void = std::ptr::null_mut();
        assert_eq!((i.api.get_state)(i.c, &mut no_stop), OK);
        assert_eq!((i.api.set_state)(i.c, with_stop), OK);
        assert_eq!((i.api.do_step)(i.c, 0.0, 0.02, 0), ERROR);
        assert!(
            i.log.contains("is past stopTime = 1e-2 s"),
            "{}",
            i.log.text()
        );
        assert_eq!((i.api.set_state)(i.c, no_stop), OK);
        assert_eq!((i.api.do_step)(i.c, 0.0, 0.02, 0), OK, "{}", i.log.text());
        (i.api.free_state)(i.c, &mut no_stop);
        (i.api.free_state)(i.c, &mut with_stop);
    }
    // deserialized into a fresh instance set up without a stop time
    let j = Inst::new(false);
    j.api.init(j.c);
    let mut s: *mut c_void = std::ptr::null_mut();
    unsafe {
        assert_eq!(
            (j.api.deserialize)(j.c, bytes.as_ptr(), bytes.len(), &mut s),
            OK
        );
        assert_eq!((j.api.set_state)(j.c, s), OK);
        assert_eq!((j.api.do_step)(j.c, 0.0, 0.005, 0), OK);
        assert_eq!((j.api.do_step)(j.c, 0.005, 0.01, 0), ERROR);
        (j.api.free_state)(j.c, &mut s);
    }
}
