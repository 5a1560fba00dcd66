//! Embeds every `scenarios/*.toml` in the binary, so built-in names always match the folder, and
//! stamps the binary with a build id: a hash of every source it is built from (the workspace's
//! crates, the scenarios, the manifests and the lock file). Two binaries built from the same
//! tree share an id; one built after any edit gets another. `hello` reports it, and a client
//! that would start a server from a local binary refuses a running server of another build.

use std::collections::hash_map::DefaultHasher;
use std::fmt::Write;
use std::hash::Hasher;
use std::path::{Path, PathBuf};

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("set by cargo"));
    let root = manifest.join("../..");
    embed_scenarios(&root.join("scenarios"));
    stamp_build_id(&root);
}

fn embed_scenarios(dir: &Path) {
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("scenarios/ is readable")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    entries.sort();
    let mut code =
        String::from("/// Every file of `scenarios/`, by name, sorted.\npub const BUILTIN: &[(&str, &str)] = &[\n");
    for path in entries {
        println!("cargo:rerun-if-changed={}", path.display());
        let name = path.file_stem().expect("file name").to_string_lossy().into_owned();
        let abs = path.canonicalize().expect("scenario path resolves");
        writeln!(code, "    ({name:?}, include_str!({:?})),", abs.display().to_string()).expect("write to string");
    }
    code.push_str("];\n");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("set by cargo")).join("builtin_scenarios.rs");
    std::fs::write(out, code).expect("OUT_DIR is writable");
}

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        let name = entry.file_name();
        if name.to_string_lossy().starts_with('.') || name == "target" {
            continue;
        }
        if path.is_dir() {
            files(&path, out);
        } else {
            out.push(path);
        }
    }
}

fn stamp_build_id(root: &Path) {
    let sources = [root.join("server"), root.join("scenarios"), root.join("Cargo.lock"), root.join("Cargo.toml")];
    let mut all = Vec::new();
    for s in &sources {
        println!("cargo:rerun-if-changed={}", s.display());
        if s.is_dir() { files(s, &mut all) } else { all.push(s.clone()) }
    }
    all.sort();
    // DefaultHasher's keys are fixed, so it is deterministic for one toolchain, which is all a
    // build id needs: the same sources and compiler give the same id.
    let mut h = DefaultHasher::new();
    for path in &all {
        h.write(path.strip_prefix(root).unwrap_or(path).to_string_lossy().as_bytes());
        h.write(&std::fs::read(path).unwrap_or_default());
    }
    for var in ["PROFILE", "RUSTC"] {
        h.write(std::env::var(var).unwrap_or_default().as_bytes());
    }
    println!("cargo:rustc-env=QUADZEN_BUILD_ID={:016x}", h.finish());
}
