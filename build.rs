//! Build script: a build id (hash of the crate's sources) embedded in both the library and the
//! binary, so that `piezoflag export` can refuse to package a stale `libpiezoflag.so`; and
//! `-z nodelete` for the cdylib, so that a host may `dlclose` the FMU library while its own
//! threads (with Rust thread-local destructors registered) live on.

use sha2::Digest;
use std::path::Path;

fn hash_dir(h: &mut sha2::Sha256, dir: &Path) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<_> = rd.filter_map(Result::ok).map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            hash_dir(h, &p);
        } else if let Ok(bytes) = std::fs::read(&p) {
            h.update(p.to_string_lossy().as_bytes());
            h.update((bytes.len() as u64).to_le_bytes());
            h.update(&bytes);
        }
    }
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut h = sha2::Sha256::new();
    for d in ["src", "fmu-template", "examples"] {
        println!("cargo:rerun-if-changed={d}");
        hash_dir(&mut h, &root.join(d));
    }
    for f in ["Cargo.toml", "Cargo.lock", "build.rs"] {
        println!("cargo:rerun-if-changed={f}");
        if let Ok(b) = std::fs::read(root.join(f)) {
            h.update(f.as_bytes());
            h.update(&b);
        }
    }
    h.update(std::env::var("PROFILE").unwrap_or_default().as_bytes());
    let id: String = h.finalize()[..16]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    let out = std::env::var("OUT_DIR").expect("OUT_DIR");
    std::fs::write(Path::new(&out).join("build_id.txt"), format!("\"{id}\""))
        .expect("write build_id.txt");
    println!("cargo:rustc-cdylib-link-arg=-Wl,-z,nodelete");
}
