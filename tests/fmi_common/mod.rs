//! Shared helpers of the FMI tests: export an FMU, unpack it, load its library with libloading
//! and call the C ABI; a logger that records every line.
#![allow(dead_code)]

pub mod fuzz;

use piezoflag::fmi2::types::{CallbackFunctions, CallbackLogger};
use piezoflag::fmu::{ExportOptions, export};
use piezoflag::spec::ModelDefinition;
use piezoflag::system::PortMode;
use std::ffi::{CStr, CString, c_char, c_int, c_void};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

pub const OK: c_int = 0;
pub const DISCARD: c_int = 2;
pub const ERROR: c_int = 3;

/// A small, fast model: the default flag with fewer elements.
pub fn small_model() -> ModelDefinition {
    ModelDefinition::from_toml_with_overrides(
        piezoflag::spec::DEFAULT_MODEL_TOML,
        &["mesh.elements=40".to_string()],
    )
    .expect("model")
}

pub fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Export `def` and unpack it into `dir`.
pub fn export_unpacked(def: &ModelDefinition, mode: PortMode, dir: &Path) -> Unpacked {
    std::fs::create_dir_all(dir).unwrap();
    let fmu = dir.join("model.fmu");
    let rep = export(def, &fmu, mode, &ExportOptions::default()).expect("export");
    let unpacked = dir.join("unpacked");
    let mut z = zip::ZipArchive::new(std::fs::File::open(&fmu).unwrap()).unwrap();
    z.extract(&unpacked).unwrap();
    let xml = std::fs::read_to_string(unpacked.join("modelDescription.xml")).unwrap();
    Unpacked {
        fmu,
        dir: unpacked.clone(),
        lib: unpacked.join(format!("binaries/linux64/{}.so", rep.model_identifier)),
        guid: rep.guid,
        xml,
    }
}

pub struct Unpacked {
    pub fmu: PathBuf,
    pub dir: PathBuf,
    pub lib: PathBuf,
    pub guid: String,
    pub xml: String,
}

impl Unpacked {
    pub fn resource_uri(&self) -> String {
        piezoflag::fmi2::uri::path_to_uri(&self.dir.join("resources"))
    }
    /// Value reference of a named variable (from modelDescription.xml).
    pub fn vr(&self, name: &str) -> u32 {
        let key = format!("name=\"{name}\"");
        let pos = self
            .xml
            .find(&key)
            .unwrap_or_else(|| panic!("no variable {name}"));
        let rest = &self.xml[pos..];
        let v = rest.find("valueReference=\"").unwrap() + 16;
        rest[v..v + rest[v..].find('"').unwrap()].parse().unwrap()
    }
}

/// Records log lines: (status, category, message).
#[derive(Default)]
pub struct Log {
    pub lines: Mutex<Vec<(c_int, String, String)>>,
    pub bad_format: Mutex<bool>,
}

impl Log {
    pub fn text(&self) -> String {
        self.lines
            .lock()
            .unwrap()
            .iter()
            .map(|(s, c, m)| format!("[{s} {c}] {m}\n"))
            .collect()
    }
    pub fn contains(&self, s: &str) -> bool {
        self.lines
            .lock()
            .unwrap()
            .iter()
            .any(|(_, _, m)| m.contains(s))
    }
    pub fn clear(&self) {
        self.lines.lock().unwrap().clear();
    }
}

/// Receives the host logger call. The FMU calls it as `logger(env, name, status, category,
/// "%s", message)`; on x86-64 SysV a variadic call with pointer arguments passes them exactly
/// like this non-variadic signature, so the sixth argument is the message.
unsafe extern "C" fn record(
    env: *mut c_void,
    _name: *const c_char,
    status: c_int,
    category: *const c_char,
    fmt: *const c_char,
    msg: *const c_char,
) {
    let log = unsafe { &*(env as *const Log) };
    let s = |p: *const c_char| {
        if p.is_null() {
            "<NULL>".to_string()
        } else {
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    if s(fmt) != "%s" || category.is_null() {
        *log.bad_format.lock().unwrap() = true;
    }
    log.lines
        .lock()
        .unwrap()
        .push((status, s(category), s(msg)));
}

pub fn callbacks(log: &Log) -> CallbackFunctions {
    type Plain = unsafe extern "C" fn(
        *mut c_void,
        *const c_char,
        c_int,
        *const c_char,
        *const c_char,
        *const c_char,
    );
    let f: Plain = record;
    CallbackFunctions {
        // SAFETY: see `record`.
        logger: Some(unsafe { std::mem::transmute::<Plain, CallbackLogger>(f) }),
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: log as *const Log as *mut c_void,
    }
}

pub type Comp = *mut c_void;

/// The FMI functions of a loaded library.
pub struct Api {
    pub lib: libloading::Library,
    pub instantiate: unsafe extern "C" fn(
        *const c_char,
        c_int,
        *const c_char,
        *const c_char,
        *const CallbackFunctions,
        c_int,
        c_int,
    ) -> Comp,
    pub free: unsafe extern "C" fn(Comp),
    pub setup: unsafe extern "C" fn(Comp, c_int, f64, f64, c_int, f64) -> c_int,
    pub enter: unsafe extern "C" fn(Comp) -> c_int,
    pub exit: unsafe extern "C" fn(Comp) -> c_int,
    pub terminate: unsafe extern "C" fn(Comp) -> c_int,
    pub reset: unsafe extern "C" fn(Comp) -> c_int,
    pub get_real: unsafe extern "C" fn(Comp, *const u32, usize, *mut f64) -> c_int,
    pub set_real: unsafe extern "C" fn(Comp, *const u32, usize, *const f64) -> c_int,
    pub get_integer: unsafe extern "C" fn(Comp, *const u32, usize, *mut c_int) -> c_int,
    pub set_integer: unsafe extern "C" fn(Comp, *const u32, usize, *const c_int) -> c_int,
    pub get_boolean: unsafe extern "C" fn(Comp, *const u32, usize, *mut c_int) -> c_int,
    pub do_step: unsafe extern "C" fn(Comp, f64, f64, c_int) -> c_int,
    pub get_state: unsafe extern "C" fn(Comp, *mut *mut c_void) -> c_int,
    pub set_state: unsafe extern "C" fn(Comp, *mut c_void) -> c_int,
    pub free_state: unsafe extern "C" fn(Comp, *mut *mut c_void) -> c_int,
    pub state_size: unsafe extern "C" fn(Comp, *mut c_void, *mut usize) -> c_int,
    pub serialize: unsafe extern "C" fn(Comp, *mut c_void, *mut u8, usize) -> c_int,
    pub deserialize: unsafe extern "C" fn(Comp, *const u8, usize, *mut *mut c_void) -> c_int,
    pub get_real_status: unsafe extern "C" fn(Comp, c_int, *mut f64) -> c_int,
    pub set_debug_logging: unsafe extern "C" fn(Comp, c_int, usize, *const *const c_char) -> c_int,
    pub get_types_platform: unsafe extern "C" fn() -> *const c_char,
    pub get_version: unsafe extern "C" fn() -> *const c_char,
    pub get_string: unsafe extern "C" fn(Comp, *const u32, usize, *mut *const c_char) -> c_int,
    pub set_boolean: unsafe extern "C" fn(Comp, *const u32, usize, *const c_int) -> c_int,
    pub set_string: unsafe extern "C" fn(Comp, *const u32, usize, *const *const c_char) -> c_int,
    pub get_directional_derivative: unsafe extern "C" fn(
        Comp,
        *const u32,
        usize,
        *const u32,
        usize,
        *const f64,
        *mut f64,
    ) -> c_int,
    pub set_real_input_derivatives:
        unsafe extern "C" fn(Comp, *const u32, usize, *const c_int, *const f64) -> c_int,
    pub get_real_output_derivatives:
        unsafe extern "C" fn(Comp, *const u32, usize, *const c_int, *mut f64) -> c_int,
    pub cancel_step: unsafe extern "C" fn(Comp) -> c_int,
    pub get_status: unsafe extern "C" fn(Comp, c_int, *mut c_int) -> c_int,
    pub get_integer_status: unsafe extern "C" fn(Comp, c_int, *mut c_int) -> c_int,
    pub get_boolean_status: unsafe extern "C" fn(Comp, c_int, *mut c_int) -> c_int,
    pub get_string_status: unsafe extern "C" fn(Comp, c_int, *mut *const c_char) -> c_int,
}

pub const ALL_FUNCTIONS: [&str; 34] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

macro_rules! sym {
    ($lib:expr, $name:literal) => {
        *unsafe { $lib.get(concat!($name, "\0").as_bytes()) }.expect($name)
    };
}

impl Api {
    pub fn load(path: &Path) -> Api {
        let lib = unsafe { libloading::Library::new(path) }.expect("dlopen");
        Api {
            instantiate: sym!(lib, "fmi2Instantiate"),
            free: sym!(lib, "fmi2FreeInstance"),
            setup: sym!(lib, "fmi2SetupExperiment"),
            enter: sym!(lib, "fmi2EnterInitializationMode"),
            exit: sym!(lib, "fmi2ExitInitializationMode"),
            terminate: sym!(lib, "fmi2Terminate"),
            reset: sym!(lib, "fmi2Reset"),
            get_real: sym!(lib, "fmi2GetReal"),
            set_real: sym!(lib, "fmi2SetReal"),
            get_integer: sym!(lib, "fmi2GetInteger"),
            set_integer: sym!(lib, "fmi2SetInteger"),
            get_boolean: sym!(lib, "fmi2GetBoolean"),
            do_step: sym!(lib, "fmi2DoStep"),
            get_state: sym!(lib, "fmi2GetFMUstate"),
            set_state: sym!(lib, "fmi2SetFMUstate"),
            free_state: sym!(lib, "fmi2FreeFMUstate"),
            state_size: sym!(lib, "fmi2SerializedFMUstateSize"),
            serialize: sym!(lib, "fmi2SerializeFMUstate"),
            deserialize: sym!(lib, "fmi2DeSerializeFMUstate"),
            get_real_status: sym!(lib, "fmi2GetRealStatus"),
            set_debug_logging: sym!(lib, "fmi2SetDebugLogging"),
            get_types_platform: sym!(lib, "fmi2GetTypesPlatform"),
            get_version: sym!(lib, "fmi2GetVersion"),
            get_string: sym!(lib, "fmi2GetString"),
            set_boolean: sym!(lib, "fmi2SetBoolean"),
            set_string: sym!(lib, "fmi2SetString"),
            get_directional_derivative: sym!(lib, "fmi2GetDirectionalDerivative"),
            set_real_input_derivatives: sym!(lib, "fmi2SetRealInputDerivatives"),
            get_real_output_derivatives: sym!(lib, "fmi2GetRealOutputDerivatives"),
            cancel_step: sym!(lib, "fmi2CancelStep"),
            get_status: sym!(lib, "fmi2GetStatus"),
            get_integer_status: sym!(lib, "fmi2GetIntegerStatus"),
            get_boolean_status: sym!(lib, "fmi2GetBooleanStatus"),
            get_string_status: sym!(lib, "fmi2GetStringStatus"),
            lib,
        }
    }

    /// Instantiate (CS) with a recording logger.
    pub fn instantiate_with(
        &self,
        name: &str,
        guid: &str,
        uri: &str,
        cb: &CallbackFunctions,
        logging: bool,
    ) -> Comp {
        let n = CString::new(name).unwrap();
        let g = CString::new(guid).unwrap();
        let u = CString::new(uri).unwrap();
        unsafe {
            (self.instantiate)(
                n.as_ptr(),
                1,
                g.as_ptr(),
                u.as_ptr(),
                cb,
                0,
                logging as c_int,
            )
        }
    }

    pub fn get(&self, c: Comp, vrs: &[u32]) -> Vec<f64> {
        let mut out = vec![0.0; vrs.len()];
        let st = unsafe { (self.get_real)(c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        assert_eq!(st, OK, "fmi2GetReal {vrs:?}");
        out
    }

    pub fn set(&self, c: Comp, vr: u32, v: f64) -> c_int {
        unsafe { (self.set_real)(c, &vr, 1, &v) }
    }

    /// setup + enter + exit.
    pub fn init(&self, c: Comp) {
        unsafe {
            assert_eq!((self.setup)(c, 0, 0.0, 0.0, 0, 0.0), OK);
            assert_eq!((self.enter)(c), OK);
            assert_eq!((self.exit)(c), OK);
        }
    }

    /// March with steps `hs` from t0, returning the values of `vrs` after each step.
    pub fn run(&self, c: Comp, t0: f64, hs: &[f64], vrs: &[u32]) -> (f64, Vec<Vec<f64>>) {
        let mut t = t0;
        let mut out = Vec::new();
        for &h in hs {
            let st = unsafe { (self.do_step)(c, t, h, 1) };
            assert_eq!(st, OK, "fmi2DoStep t={t} h={h}");
            t += h;
            out.push(self.get(c, vrs));
        }
        (t, out)
    }
}

/// Bit patterns, for exact comparisons.
pub fn bits(v: &[Vec<f64>]) -> Vec<Vec<u64>> {
    v.iter()
        .map(|r| r.iter().map(|x| x.to_bits()).collect())
        .collect()
}
