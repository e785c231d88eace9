//! Export: the package's contents, GUID stability, the stale-library check. With
//! `PIEZOFLAG_FMU_OUT=<dir>` the FMUs used by the Python checks (tests/python) are written there.

mod fmi_common;
use fmi_common as common;
use piezoflag::fmu::{ExportError, ExportOptions, export};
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
    if let Ok(out) = std::env::var("PIEZOFLAG_FMU_OUT") {
        let out = std::path::PathBuf::from(out);
        std::fs::create_dir_all(&out).unwrap();
        std::fs::copy(dir.join("a.fmu"), out.join("fully_covered_voltage.fmu")).unwrap();
        std::fs::copy(dir.join("c.fmu"), out.join("fully_covered_current.fmu")).unwrap();
    }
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
fn partly_covered_model_exports_and_current_ports_on_series_groups_are_refused() {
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
    let series = def
        .effective_ports()
        .iter()
        .any(|p| p.wiring == piezoflag::spec::Wiring::Series && p.sheets.len() > 1);
    let cur = export(
        &def,
        &dir.join("c.fmu"),
        PortMode::Current,
        &ExportOptions::default(),
    );
    if series {
        let err = cur.unwrap_err();
        assert!(
            err.to_string().contains("cannot run with Current ports"),
            "{err}"
        );
    } else {
        cur.unwrap();
    }
    if let Ok(out) = std::env::var("PIEZOFLAG_FMU_OUT") {
        std::fs::create_dir_all(&out).unwrap();
        std::fs::copy(
            dir.join("p.fmu"),
            std::path::Path::new(&out).join("partly_covered_voltage.fmu"),
        )
        .unwrap();
    }
}
