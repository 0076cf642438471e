//! Finds Embree 3 (Debian's `libembree-dev`: `libembree3.so` and `embree3/rtcore.h`) and, if
//! it is there, builds the Embree backend (`cfg(embree)`, linked with `-lembree3`). Without
//! it the pure-Rust BVH is the only backend. `ROULETTE_NO_EMBREE=1` builds without it even
//! where it is installed; `EMBREE_DIR` names a prefix to look in first (`lib/`, `include/`).

use std::path::PathBuf;

fn main() {
    println!("cargo::rustc-check-cfg=cfg(embree)");
    println!("cargo::rerun-if-env-changed=ROULETTE_NO_EMBREE");
    println!("cargo::rerun-if-env-changed=EMBREE_DIR");
    if std::env::var_os("ROULETTE_NO_EMBREE").is_some_and(|v| !v.is_empty() && v != "0") {
        return;
    }
    let mut prefixes: Vec<PathBuf> = Vec::new();
    if let Some(d) = std::env::var_os("EMBREE_DIR") {
        prefixes.push(d.into());
    }
    prefixes.extend(["/usr", "/usr/local"].map(PathBuf::from));
    let multiarch = format!("{}-linux-gnu", std::env::var("CARGO_CFG_TARGET_ARCH").unwrap_or_default());
    for prefix in prefixes {
        let header = prefix.join("include/embree3/rtcore.h");
        let libs = [prefix.join("lib").join(&multiarch), prefix.join("lib"), prefix.join("lib64")];
        let lib = libs.iter().find(|d| d.join("libembree3.so").exists() || d.join("libembree3.dylib").exists());
        if let (true, Some(dir)) = (header.exists(), lib) {
            println!("cargo::rerun-if-changed={}", header.display());
            println!("cargo::rustc-link-search=native={}", dir.display());
            println!("cargo::rustc-cfg=embree");
            return;
        }
    }
}
