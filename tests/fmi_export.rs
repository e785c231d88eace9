//! Export: the package's contents, GUID stability, the stale-library check. With
//! `PIEZOFLAG_FMU_OUT=<dir>` the FMUs used by the Python checks (tests/python) are written there.

mod fmi_common;
use fmi_common as common;
use piezoflag::fmu::{ExportError, ExportOptions, FmiVersion, export};
use piezoflag::spec::ModelDefinition;
use piezoflag::system::PortMode;
use std::io::Read;

fn entries(path: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let mut z = zip::ZipArchive::new(std::fs::File::open(path).unwrap()).unwrap();
    (0..z.len())
        .map(|i| {
            let mut f = z.by_index(i).unwrap();
            let mut b = Vec::new();
            f.read_to_end(&mut b).unwrap();
            (f.name().unwrap().to_string(), b)
        })
        .collect()
}

#[test]
fn package_contents_and_guid() {
    let dir = common::scratch("export_pkg");
    let def = ModelDefinition::default_model();
    let a = export(
        &def,
        &dir.join("a.fmu"),
        PortMode::Voltage,
        &ExportOptions::default(),
    )
    .unwrap();
    let b = export(
        &def,
        &dir.join("b.fmu"),
        PortMode::Voltage,
        &ExportOptions::default(),
    )
    .unwrap();
    let c = export(
        &def,
        &dir.join("c.fmu"),
        PortMode::Current,
        &ExportOptions::default(),
    )
    .unwrap();
    assert_eq!(a.guid, b.guid, "same model in, same GUID out");
    assert_ne!(a.guid, c.guid);
    assert_eq!(a.model_identifier, "fully_covered");
    assert_eq!(a.ports, 24);
    let e = entries(&dir.join("a.fmu"));
    let names: Vec<&str> = e.iter().map(|(n, _)| n.as_str()).collect();
    for want in [
        "modelDescription.xml",
        "binaries/linux64/fully_covered.so",
        "resources/model.toml",
        "resources/export.toml",
        "documentation/index.html",
        "model.png",
    ] {
        assert!(names.contains(&want), "{want} missing from {names:?}");
    }
    let get = |n: &str| &e.iter().find(|(x, _)| x == n).unwrap().1;
    let xml = String::from_utf8(get("modelDescription.xml").clone()).unwrap();
    assert!(xml.contains(&format!("guid=\"{}\"", a.guid)));
    assert!(xml.contains("name=\"port[24].v\""));
    assert!(xml.contains("<DefaultExperiment startTime=\"0\" stopTime=\"10\" stepSize=\"1e-3\"/>"));
    assert!(get("model.png").starts_with(b"\x89PNG\r\n\x1a\n"));
    let html = String::from_utf8(get("documentation/index.html").clone()).unwrap();
    assert!(html.contains("port[1].P_load") && html.contains("top1a") && !html.contains("{{"));
    let back =
        ModelDefinition::from_toml(std::str::from_utf8(get("resources/model.toml")).unwrap())
            .unwrap();
    assert_eq!(back, def);
    for_host_checks(
        "",
        &[
            (dir.join("a.fmu"), "fully_covered_voltage.fmu"),
            (dir.join("c.fmu"), "fully_covered_current.fmu"),
        ],
    );
}

/// With `PIEZOFLAG_FMU_OUT=DIR`, copy each exported FMU to `DIR/sub/name` for the host checks
/// (tests/python); nothing without it.
fn for_host_checks(sub: &str, fmus: &[(std::path::PathBuf, &str)]) {
    if let Ok(out) = std::env::var("PIEZOFLAG_FMU_OUT") {
        let out = std::path::PathBuf::from(out).join(sub);
        std::fs::create_dir_all(&out).unwrap();
        for (path, name) in fmus {
            std::fs::copy(path, out.join(name)).unwrap();
        }
    }
}

/// The deforming lattice is a fixed parameter of the FMU: `aero.lattice` and `aero.wake` start
/// at the exported model's values, the GUID tells the models apart, and the packed model file
/// gives the definition back. With `PIEZOFLAG_FMU_OUT` the FMU is written there as
/// `deforming_voltage.fmu` for the host checks.
#[test]
fn deforming_lattice_exports_as_fixed_parameters() {
    let dir = common::scratch("export_deforming");
    let flat = ModelDefinition::default_model();
    let mut def = flat.clone();
    def.aero.lattice = piezoflag::spec::LatticeMotion::Deforming;
    let opts = ExportOptions::default();
    let a = export(&flat, &dir.join("flat.fmu"), PortMode::Voltage, &opts).unwrap();
    let d = export(&def, &dir.join("d.fmu"), PortMode::Voltage, &opts).unwrap();
    assert_ne!(a.guid, d.guid, "the lattice is part of the model");
    let e = entries(&dir.join("d.fmu"));
    let get = |n: &str| &e.iter().find(|(x, _)| x == n).unwrap().1;
    let xml = String::from_utf8(get("modelDescription.xml").clone()).unwrap();
    let start_of = |name: &str| {
        let at = xml
            .find(&format!("name=\"{name}\""))
            .unwrap_or_else(|| panic!("{name} missing"));
        let end = at + xml[at..].find("</ScalarVariable>").unwrap();
        let var = &xml[at..end];
        let s = var.find("start=\"").unwrap() + 7;
        var[s..s + var[s..].find('"').unwrap()].to_string()
    };
    assert_eq!(start_of("aero.lattice"), "1");
    assert_eq!(start_of("aero.wake"), "0");
    assert_eq!(start_of("aero.core_radius"), "3");
    let back =
        ModelDefinition::from_toml(std::str::from_utf8(get("resources/model.toml")).unwrap())
            .unwrap();
    assert_eq!(back, def);
    for_host_checks("", &[(dir.join("d.fmu"), "deforming_voltage.fmu")]);
}

/// The FMI 3 package: its entries, the platform tuple, the token (deterministic, not the FMI 2
/// GUID, checked by the library), the description's arrays and terminals. With
/// `PIEZOFLAG_FMU_OUT` it writes `flag3.fmu` (voltage ports) and `flag3_current.fmu`.
#[test]
fn fmi3_package_contents_and_token() {
    let dir = common::scratch("export_pkg3");
    let def = ModelDefinition::default_model();
    let opts = ExportOptions {
        fmi: FmiVersion::Fmi3,
        ..Default::default()
    };
    let a = export(&def, &dir.join("a.fmu"), PortMode::Voltage, &opts).unwrap();
    let b = export(&def, &dir.join("b.fmu"), PortMode::Voltage, &opts).unwrap();
    let c = export(&def, &dir.join("c.fmu"), PortMode::Current, &opts).unwrap();
    let two = export(
        &def,
        &dir.join("two.fmu"),
        PortMode::Voltage,
        &ExportOptions::default(),
    )
    .unwrap();
    assert_eq!(a.guid, b.guid, "the token is deterministic");
    assert_ne!(a.guid, c.guid, "the port mode changes the token");
    assert_ne!(a.guid, two.guid, "the FMI 3 token is not the FMI 2 GUID");
    let e = entries(&a.path);
    let names: Vec<&str> = e.iter().map(|(n, _)| n.as_str()).collect();
    let id = &a.model_identifier;
    assert_eq!(
        names,
        [
            "modelDescription.xml".to_string(),
            format!("binaries/x86_64-linux/{id}.so"),
            "resources/model.toml".into(),
            "resources/export.toml".into(),
            "documentation/index.html".into(),
            "terminalsAndIcons/icon.png".into(),
            "terminalsAndIcons/terminalsAndIcons.xml".into(),
        ]
    );
    let get = |n: &str| &e.iter().find(|(x, _)| x == n).unwrap().1;
    let xml = std::str::from_utf8(get("modelDescription.xml")).unwrap();
    assert!(xml.contains(r#"fmiVersion="3.0""#));
    assert!(xml.contains(&format!(r#"instantiationToken="{}""#, a.guid)));
    assert!(!xml.contains("<ModelExchange") && !xml.contains("<ScheduledExecution"));
    // an FMI 3 description names no FMI 2 function or status (category and variable texts)
    let fmi2: Vec<&str> = xml.lines().filter(|l| l.contains("fmi2")).collect();
    assert!(fmi2.is_empty(), "{fmi2:#?}");
    let html = std::str::from_utf8(get("documentation/index.html")).unwrap();
    assert!(
        html.contains("<code>fmi3Discard</code> leaves the FMU as it was before the call"),
        "the FMI 3 documentation states the FMI 3 meaning of a discarded step"
    );
    let ports = a.ports;
    for name in [
        "port.v",
        "port.i",
        "port.P",
        "port.P_load",
        "port.R",
        "port.C",
        "port.Theta",
    ] {
        let at = xml
            .find(&format!(r#"name="{name}""#))
            .unwrap_or_else(|| panic!("{name}"));
        let rest = &xml[at..];
        let dim = &rest[..rest.find("</Float64>").unwrap()];
        assert!(
            dim.contains(&format!(r#"<Dimension start="{ports}"/>"#)),
            "{name}: {dim}"
        );
    }
    assert!(
        !xml.contains("port[1].v") && xml.contains(r#"<Enumeration name="structure.kinematics""#)
    );
    // value references are unique across types
    let mut vrs: Vec<u32> = xml
        .match_indices(r#"valueReference=""#)
        .filter(|(i, _)| {
            xml[..*i].contains("<ModelVariables>") && !xml[..*i].contains("<ModelStructure>")
        })
        .map(|(i, m)| {
            let s = &xml[i + m.len()..];
            s[..s.find('"').unwrap()].parse().unwrap()
        })
        .collect();
    let n = vrs.len();
    assert_eq!(n, a.variables);
    vrs.sort_unstable();
    vrs.dedup();
    assert_eq!(vrs.len(), n, "unique value references");
    let terminals = std::str::from_utf8(get("terminalsAndIcons/terminalsAndIcons.xml")).unwrap();
    assert_eq!(terminals.matches("<Terminal ").count(), ports + 1);
    for k in [1, ports] {
        assert!(terminals.contains(&format!(r#"<Terminal name="port[{k}]""#)));
        assert!(terminals.contains(&format!(
            r#"<Member memberName="v" variableName="port.v" element="{k}" variableKind="signal"/>"#
        )));
    }
    assert_eq!(
        get("terminalsAndIcons/icon.png")[..8],
        *b"\x89PNG\r\n\x1a\n"
    );
    for_host_checks(
        "",
        &[
            (dir.join("a.fmu"), "flag3.fmu"),
            (dir.join("c.fmu"), "flag3_current.fmu"),
        ],
    );
}

#[test]
fn a_library_of_another_build_is_refused() {
    let dir = common::scratch("export_stale");
    let fake = dir.join("libpiezoflag.so");
    std::fs::write(
        &fake,
        b"\x7fELF PIEZOFLAG-BUILD-ID:00000000000000000000000000000000 ...",
    )
    .unwrap();
    let opts = ExportOptions {
        library: Some(fake.clone()),
        ..Default::default()
    };
    let err = export(
        &ModelDefinition::default_model(),
        &dir.join("x.fmu"),
        PortMode::Voltage,
        &opts,
    )
    .unwrap_err();
    assert!(matches!(err, ExportError::StaleLibrary { .. }), "{err}");
    assert!(
        err.to_string()
            .contains("stale FMU library (build id 00000000000000000000000000000000"),
        "{err}"
    );
    assert!(!dir.join("x.fmu").exists());
    let opts = ExportOptions {
        library: Some(dir.join("missing.so")),
        ..Default::default()
    };
    let err = export(
        &ModelDefinition::default_model(),
        &dir.join("x.fmu"),
        PortMode::Voltage,
        &opts,
    )
    .unwrap_err();
    assert!(matches!(err, ExportError::LibraryNotFound { .. }), "{err}");
}

#[test]
fn bad_experiment_settings_are_refused() {
    let dir = common::scratch("export_bad");
    let opts = ExportOptions {
        step_size: Some(-1.0),
        ..Default::default()
    };
    let err = export(
        &ModelDefinition::default_model(),
        &dir.join("x.fmu"),
        PortMode::Voltage,
        &opts,
    )
    .unwrap_err();
    assert!(err.to_string().contains("step_size = -1"), "{err}");
}

#[test]
fn partly_covered_model_exports_with_series_current_ports() {
    let dir = common::scratch("export_partly");
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/partly_covered.toml"
    ))
    .unwrap();
    let def = ModelDefinition::from_toml(&text).unwrap();
    let rep = export(
        &def,
        &dir.join("p.fmu"),
        PortMode::Voltage,
        &ExportOptions::default(),
    )
    .unwrap();
    assert_eq!(rep.ports, def.effective_ports().len());
    assert!(
        def.effective_ports()
            .iter()
            .any(|p| p.wiring == piezoflag::spec::Wiring::Series && p.sheets.len() > 1),
        "the partly covered model wires its patch pairs in series"
    );
    // current ports on the series patch pairs: the FMU co-simulated with the host's C_eq ∥ R
    // through the C ABI gives the engine's numbers bit for bit
    let f = common::export_unpacked(&def, PortMode::Current, &dir.join("current"));
    let model = piezoflag::system::CoupledModel::new(&def).unwrap();
    let np = model.ports().len();
    let patch1 = &model.ports()[0];
    assert_eq!(patch1.name, "patch1");
    let c_sheet = model.sheets()[patch1.members[0].sheet].capacitance;
    assert!((patch1.capacitance - 0.5 * c_sheet).abs() < 1e-15 * c_sheet);
    let api = common::Api::load(&f.lib);
    let log = Box::<common::Log>::default();
    let cb = Box::new(common::callbacks(&log));
    let c = api.instantiate_with("series", &f.guid, &f.resource_uri(), &cb, false);
    assert!(!c.is_null(), "instantiate failed: {}", log.text());
    let port = |name: &str| -> Vec<u32> {
        (1..=np)
            .map(|k| f.vr(&format!("port[{k}].{name}")))
            .collect()
    };
    let (v_in, i_out, r_par, c_par) = (port("v"), port("i"), port("R"), port("C"));
    unsafe {
        assert_eq!((api.setup)(c, 0, 0.0, 0.0, 0, 0.0), common::OK);
        assert_eq!((api.enter)(c), common::OK);
    }
    assert_eq!(api.set(c, f.vr("shaker.amplitude"), 4.0), common::OK);
    for &vr in &r_par {
        assert_eq!(api.set(c, vr, 0.0), common::OK); // the host holds R
    }
    unsafe { assert_eq!((api.exit)(c), common::OK) };
    let cap = api.get(c, &c_par);
    assert_eq!(
        cap[0].to_bits(),
        patch1.capacitance.to_bits(),
        "port[1].C = C_eq"
    );
    let r: Vec<f64> = model
        .ports()
        .iter()
        .map(|p| p.load.resistance().unwrap())
        .collect();
    // the engine as the FMU holds it: the exported model, the shaker set as a parameter
    let mut sim =
        piezoflag::system::Simulator::new(std::sync::Arc::new(model.clone()), PortMode::Current)
            .unwrap();
    sim.set_shaker(4.0, def.shaker.frequency).unwrap();
    for k in 0..np {
        sim.set_port_resistance(k, None).unwrap();
    }
    let h = 1e-4;
    let mut v = vec![0.0; np];
    let mut t = 0.0;
    let mut peak = 0.0_f64;
    for _ in 0..1000 {
        let i_src = api.get(c, &i_out);
        for k in 0..np {
            assert_eq!(
                i_src[k].to_bits(),
                sim.port(k).source_current.to_bits(),
                "t = {t}"
            );
            // explicit Euler of C dV/dt = i − V/R, the input held over the step
            v[k] += h * (i_src[k] - v[k] / r[k]) / cap[k];
            assert_eq!(api.set(c, v_in[k], v[k]), common::OK);
            sim.set_port_input(k, v[k]).unwrap();
        }
        unsafe { assert_eq!((api.do_step)(c, t, h, 1), common::OK) };
        t += h;
        sim.advance_to(t).unwrap();
        peak = peak.max(v[0].abs());
    }
    let tip = api.get(c, &[f.vr("tip.acceleration")])[0];
    assert_eq!(tip.to_bits(), sim.tip().acceleration.to_bits());
    assert!(peak > 0.0, "patch #1 produces a voltage");
    unsafe {
        assert_eq!((api.terminate)(c), common::OK);
        (api.free)(c);
    }
    for_host_checks("", &[(dir.join("p.fmu"), "partly_covered_voltage.fmu")]);
}

#[test]
fn a_shockley_bridge_port_exports_its_dc_voltage() {
    // partly covered model, film #4 on the built-in Shockley-diode bridge (voltage ports):
    // the FMU publishes port[k].Vdc for that port only, and through the C ABI it and the port
    // voltage equal the engine's after 0.5 s of forced vibration
    let dir = common::scratch("export_shockley");
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/partly_covered.toml"
    ))
    .unwrap();
    let def = ModelDefinition::from_toml_with_overrides(
        &text,
        &[
            "ports.film4.load={kind=\"shockley_bridge\",capacitance=1e-6,resistance=430e3}"
                .to_string(),
            "shaker.amplitude=14.4".to_string(),
        ],
    )
    .unwrap();
    let f = common::export_unpacked(&def, PortMode::Voltage, &dir);
    let model = piezoflag::system::CoupledModel::new(&def).unwrap();
    let k = model
        .ports()
        .iter()
        .position(|p| p.name == "film4")
        .unwrap();
    assert_eq!(f.xml.matches(".Vdc\"").count(), 1, "one bridge port");
    assert!(f.xml.contains(&format!("name=\"port[{}].Vdc\"", k + 1)));
    let api = common::Api::load(&f.lib);
    let log = Box::<common::Log>::default();
    let cb = Box::new(common::callbacks(&log));
    let c = api.instantiate_with("bridge", &f.guid, &f.resource_uri(), &cb, false);
    assert!(!c.is_null(), "instantiate failed: {}", log.text());
    api.init(c);
    let vrs = [
        f.vr(&format!("port[{}].Vdc", k + 1)),
        f.vr(&format!("port[{}].v", k + 1)),
    ];
    let (_, out) = api.run(c, 0.0, &[1e-3; 500], &vrs);
    let mut sim =
        piezoflag::system::Simulator::new(std::sync::Arc::new(model), PortMode::Voltage).unwrap();
    for s in 1..=500 {
        sim.advance_to(s as f64 * 1e-3).unwrap();
    }
    let last = out.last().unwrap();
    let p = sim.port(k);
    assert!(p.dc_voltage > 1e-3, "C₀ charges: {}", p.dc_voltage);
    assert!((last[0] - p.dc_voltage).abs() <= 1e-12 * p.dc_voltage.abs());
    assert!((last[1] - p.voltage).abs() <= 1e-12 * p.voltage.abs().max(1e-3));
    unsafe {
        assert_eq!((api.terminate)(c), common::OK);
        (api.free)(c);
    }
}

/// One element of an XML document: its name, attributes and parent (index in the list).
#[derive(Debug)]
struct Element {
    name: String,
    attrs: Vec<(String, String)>,
    parent: Option<usize>,
}

impl Element {
    fn attr(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }
}

/// The elements of `text` in document order (a well-formedness check on the way: every end
/// tag closes the open element).
fn elements(text: &str) -> Vec<Element> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(text);
    let (mut out, mut open): (Vec<Element>, Vec<usize>) = (Vec::new(), Vec::new());
    loop {
        let (e, empty) = match reader.read_event().expect("well-formed XML") {
            Event::Start(e) => (e, false),
            Event::Empty(e) => (e, true),
            Event::End(e) => {
                let i = open.pop().expect("an open element");
                assert_eq!(out[i].name.as_str(), e.name().as_ref(), "end tag");
                continue;
            }
            Event::Eof => break,
            _ => continue,
        };
        let attrs = e
            .attributes()
            .map(|a| {
                let a = a.unwrap();
                (
                    a.key.as_ref().to_string(),
                    a.normalized_value(quick_xml::XmlVersion::Implicit1_0)
                        .unwrap()
                        .into_owned(),
                )
            })
            .collect();
        out.push(Element {
            name: e.name().as_ref().to_string(),
            attrs,
            parent: open.last().copied(),
        });
        if !empty {
            open.push(out.len() - 1);
        }
    }
    assert!(open.is_empty(), "unclosed elements");
    out
}

/// The `<ModelVariables>` of a description: (tag, name, valueReference, causality,
/// variability, `<Dimension start>`s).
type ModelVar = (String, String, u32, String, String, Vec<usize>);

fn model_variables(xml: &str) -> Vec<ModelVar> {
    let e = elements(xml);
    let list = e.iter().position(|x| x.name == "ModelVariables").unwrap();
    let mut out: Vec<(usize, ModelVar)> = Vec::new();
    for (i, x) in e.iter().enumerate() {
        if x.parent == Some(list) {
            out.push((
                i,
                (
                    x.name.clone(),
                    x.attr("name").unwrap().into(),
                    x.attr("valueReference").unwrap().parse().unwrap(),
                    x.attr("causality").unwrap_or("local").into(),
                    x.attr("variability").unwrap_or("continuous").into(),
                    vec![],
                ),
            ));
        } else if x.name == "Dimension"
            && let Some(v) = out.iter_mut().find(|(j, _)| Some(*j) == x.parent)
        {
            v.1.5.push(x.attr("start").unwrap().parse().unwrap());
        }
    }
    out.into_iter().map(|(_, v)| v).collect()
}

/// The FMI 3 scalar port layout (`fmi3_ports = scalars`), checked on the packages of the
/// default model (24 ports) without fmpy or an XSD:
/// - the variables are the FMI 2 package's, every one a scalar (no array variable, `q[i]`,
///   `f[i]`, `structure.initial_shape.modal[i]` included), plus `time`; names and value
///   references unique;
/// - causality per port mode: voltage ports take `port[k].i` and give `port[k].v`, current
///   ports the reverse; `port[k].P` (= v·i) depends on `port[k].i` (voltage ports) or
///   `port[k].v` (current ports) only;
/// - `terminalsAndIcons.xml`: exactly P top-level terminals `port[1]`…`port[P]`, none nested,
///   each with the members v → `port[k].v` (signal) and i → `port[k].i` (outflow) only, both
///   scalar variables of the description, with the matchingRule and terminalKind of the
///   per-port terminals of the array layout;
/// - `resources/export.toml` holds the layout, and the token differs from the array layout's.
///
/// With `PIEZOFLAG_FMU_OUT=DIR` it writes `DIR/scalar_ports/flag3_scalars.fmu` (voltage ports) and
/// `DIR/scalar_ports/flag3_scalars_current.fmu`.
#[test]
fn fmi3_scalar_port_layout_package() {
    use piezoflag::fmu::PortLayout;
    let dir = common::scratch("export_pkg3_scalars");
    let def = ModelDefinition::default_model();
    let opts = |fmi, fmi3_ports| ExportOptions {
        fmi,
        fmi3_ports,
        ..Default::default()
    };
    let arrays = export(
        &def,
        &dir.join("arrays.fmu"),
        PortMode::Voltage,
        &opts(FmiVersion::Fmi3, PortLayout::Arrays),
    )
    .unwrap();
    let two = export(
        &def,
        &dir.join("two.fmu"),
        PortMode::Voltage,
        &ExportOptions::default(),
    )
    .unwrap();
    let ports = arrays.ports;
    let arrays_terminals = entries(&arrays.path)
        .into_iter()
        .find(|(n, _)| n == "terminalsAndIcons/terminalsAndIcons.xml")
        .unwrap()
        .1;
    let nested = elements(std::str::from_utf8(&arrays_terminals).unwrap());
    let nested_port = nested
        .iter()
        .find(|x| x.name == "Terminal" && x.attr("name") == Some("port[1]"))
        .unwrap();
    let two_vars = model_variables(
        std::str::from_utf8(
            &entries(&two.path)
                .into_iter()
                .find(|(n, _)| n == "modelDescription.xml")
                .unwrap()
                .1,
        )
        .unwrap(),
    );
    for mode in [PortMode::Voltage, PortMode::Current] {
        let path = dir.join(format!("scalars_{mode:?}.fmu"));
        let rep = export(
            &def,
            &path,
            mode,
            &opts(FmiVersion::Fmi3, PortLayout::Scalars),
        )
        .unwrap();
        let again = export(
            &def,
            &dir.join("again.fmu"),
            mode,
            &opts(FmiVersion::Fmi3, PortLayout::Scalars),
        )
        .unwrap();
        assert_eq!(rep.guid, again.guid, "the token is deterministic");
        if mode == PortMode::Voltage {
            assert_ne!(rep.guid, arrays.guid, "the layout changes the token");
        }
        let e = entries(&path);
        let get = |n: &str| std::str::from_utf8(&e.iter().find(|(x, _)| x == n).unwrap().1);
        let settings = get("resources/export.toml").unwrap();
        assert!(
            settings.lines().any(|l| l == r#"fmi3_ports = "scalars""#),
            "{settings}"
        );
        let xml = get("modelDescription.xml").unwrap();
        let vars = model_variables(xml);
        assert_eq!(vars.len(), rep.variables);
        let mut names: Vec<&str> = vars.iter().map(|v| v.1.as_str()).collect();
        let mut vrs: Vec<u32> = vars.iter().map(|v| v.2).collect();
        names.sort_unstable();
        names.dedup();
        vrs.sort_unstable();
        vrs.dedup();
        assert_eq!(
            (names.len(), vrs.len()),
            (vars.len(), vars.len()),
            "unique names and value references"
        );
        let var = |name: &str| {
            vars.iter()
                .find(|v| v.1 == name)
                .unwrap_or_else(|| panic!("{name} missing"))
        };
        // the FMI 2 variables (of the voltage package; the current one has the same names),
        // every one a scalar: no array variable at all
        let mut want: Vec<String> = vec!["time".into()];
        want.extend(two_vars.iter().map(|v| v.1.clone()));
        let mut got: Vec<String> = vars.iter().map(|v| v.1.clone()).collect();
        want.sort();
        got.sort();
        assert_eq!(got, want, "the FMI 2 names, all scalars");
        for v in &vars {
            assert!(v.5.is_empty(), "{} is an array: {:?}", v.1, v.5);
        }
        for a in ["q[2]", "f[2]", "structure.initial_shape.modal[2]"] {
            assert_eq!(var(a).0, "Float64", "{a}");
        }
        let (input, output) = match mode {
            PortMode::Voltage => ("i", "v"),
            PortMode::Current => ("v", "i"),
        };
        for k in 1..=ports {
            for (q, causality, variability) in [
                (input, "input", "continuous"),
                (output, "output", "continuous"),
                ("P", "output", "continuous"),
                ("P_load", "output", "continuous"),
                ("R", "parameter", "tunable"),
                ("C", "calculatedParameter", "fixed"),
                ("Theta", "calculatedParameter", "fixed"),
            ] {
                let v = var(&format!("port[{k}].{q}"));
                assert_eq!(
                    (v.0.as_str(), v.3.as_str(), v.4.as_str(), v.5.len()),
                    ("Float64", causality, variability, 0),
                    "port[{k}].{q}"
                );
            }
        }
        // the host power P_k = v_k i_k depends on the port's input alone
        let md = elements(xml);
        let structure = md.iter().position(|x| x.name == "ModelStructure").unwrap();
        for k in [1, ports] {
            let vr = var(&format!("port[{k}].P")).2.to_string();
            let out = md
                .iter()
                .find(|x| {
                    x.parent == Some(structure)
                        && x.name == "Output"
                        && x.attr("valueReference") == Some(vr.as_str())
                })
                .unwrap();
            assert_eq!(
                out.attr("dependencies"),
                Some(var(&format!("port[{k}].{input}")).2.to_string().as_str()),
                "port[{k}].P"
            );
        }
        // terminals: one pin pair per port
        let t = elements(get("terminalsAndIcons/terminalsAndIcons.xml").unwrap());
        assert_eq!(t[0].name, "fmiTerminalsAndIcons");
        assert_eq!(t[0].attr("fmiVersion"), Some("3.0"));
        let list = t.iter().position(|x| x.name == "Terminals").unwrap();
        let terminals: Vec<usize> = (0..t.len()).filter(|&i| t[i].name == "Terminal").collect();
        assert_eq!(terminals.len(), ports, "P terminals");
        for (k, &ti) in terminals.iter().enumerate() {
            let term = &t[ti];
            assert_eq!(term.parent, Some(list), "a top-level terminal");
            assert_eq!(term.attr("name"), Some(format!("port[{}]", k + 1).as_str()));
            for key in ["matchingRule", "terminalKind"] {
                assert_eq!(term.attr(key), nested_port.attr(key), "{key}");
            }
            let children: Vec<&Element> = t.iter().filter(|x| x.parent == Some(ti)).collect();
            assert!(
                children.iter().all(|x| x.name == "TerminalMemberVariable"),
                "only member variables: {children:?}"
            );
            let members: Vec<(&str, &str, &str)> = children
                .iter()
                .map(|m| {
                    (
                        m.attr("memberName").unwrap(),
                        m.attr("variableName").unwrap(),
                        m.attr("variableKind").unwrap(),
                    )
                })
                .collect();
            let (v, i) = (format!("port[{}].v", k + 1), format!("port[{}].i", k + 1));
            assert_eq!(
                members,
                [("v", v.as_str(), "signal"), ("i", i.as_str(), "outflow")]
            );
            for (_, name, _) in members {
                let var = var(name);
                assert!(var.5.is_empty(), "{name} is a scalar");
                assert_eq!(var.0, "Float64");
            }
        }
    }
    // FMI 2 has no FMI 3 layout to choose
    let err = export(
        &def,
        &dir.join("bad.fmu"),
        PortMode::Voltage,
        &opts(FmiVersion::Fmi2, PortLayout::Scalars),
    )
    .unwrap_err();
    assert!(
        matches!(err, ExportError::Invalid { .. })
            && err.to_string().contains("fmi3_ports = scalars"),
        "{err}"
    );
    assert!(!dir.join("bad.fmu").exists());
    // the array layout's resources are those of before: no layout key
    let e = entries(&arrays.path);
    let settings = &e
        .iter()
        .find(|(n, _)| n == "resources/export.toml")
        .unwrap()
        .1;
    assert!(
        !std::str::from_utf8(settings)
            .unwrap()
            .contains("fmi3_ports")
    );
    // in a subdirectory: the host checks take every FMU of DIR itself as an array-layout one
    for_host_checks(
        "scalar_ports",
        &[
            (dir.join("scalars_Voltage.fmu"), "flag3_scalars.fmu"),
            (dir.join("scalars_Current.fmu"), "flag3_scalars_current.fmu"),
        ],
    );
}
