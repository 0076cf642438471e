//! Finds Embree 3 (Debian's `libembree-dev`: `libembree3.so` and `embree3/rtcore.h`) and, if
//! it is there, builds the Embree backend (`cfg(embree)`, linked with `-lembree3`). Without
//! it the pure-Rust BVH is the only backend. `ROULETTE_NO_EMBREE=1` builds without it even
//! where it is installed; `EMBREE_DIR` names a prefix to look in first (`lib/`, `include/`;
//! the binary then finds the library there through an rpath).
//!
//! The backend's FFI mirrors the structs of Embree 3.13 built with one instance level and no
//! minimum width (`rtcore_config.h`); an installation configured otherwise is not used (a
//! cargo warning says why), since Embree would write past those structs.

use std::path::{Path, PathBuf};

/// The value of `#define NAME VALUE` in a header, if any.
fn define(text: &str, name: &str) -> Option<String> {
    text.lines().find_map(|l| {
        let mut w = l.split_whitespace();
        (w.next() == Some("#define") && w.next() == Some(name)).then(|| w.next().unwrap_or("").to_string())
    })
}

/// Why the headers under `include` do not match the FFI (None: they do).
fn mismatch(include: &Path) -> Option<String> {
    let config = include.join("embree3/rtcore_config.h");
    let Ok(text) = std::fs::read_to_string(&config) else {
        return Some(format!("{} is missing", config.display()));
    };
    let major = define(&text, "RTC_VERSION_MAJOR");
    let minor = define(&text, "RTC_VERSION_MINOR").and_then(|v| v.parse::<u32>().ok());
    let levels = define(&text, "RTC_MAX_INSTANCE_LEVEL_COUNT");
    let width = define(&text, "EMBREE_MIN_WIDTH").or_else(|| define(&text, "RTC_MIN_WIDTH"));
    if major.as_deref() != Some("3") || minor.is_none_or(|m| m < 13) {
        return Some(format!("{}: version {major:?}.{minor:?}, not 3.13 or newer 3.x", config.display()));
    }
    if levels.as_deref() != Some("1") || width.as_deref() != Some("0") {
        return Some(format!(
            "{}: RTC_MAX_INSTANCE_LEVEL_COUNT {levels:?} and MIN_WIDTH {width:?} (the FFI expects 1 and 0)",
            config.display()
        ));
    }
    None
}

fn main() {
    println!("cargo::rustc-check-cfg=cfg(embree)");
    println!("cargo::rerun-if-env-changed=ROULETTE_NO_EMBREE");
    println!("cargo::rerun-if-env-changed=EMBREE_DIR");
    if std::env::var_os("ROULETTE_NO_EMBREE").is_some_and(|v| !v.is_empty() && v != "0") {
        return;
    }
    let mut prefixes: Vec<(PathBuf, bool)> = Vec::new();
    if let Some(d) = std::env::var_os("EMBREE_DIR") {
        prefixes.push((d.into(), true));
    }
    prefixes.extend(["/usr", "/usr/local"].map(|p| (PathBuf::from(p), false)));
    let multiarch = format!("{}-linux-gnu", std::env::var("CARGO_CFG_TARGET_ARCH").unwrap_or_default());
    for (prefix, custom) in prefixes {
        let header = prefix.join("include/embree3/rtcore.h");
        // Rerun when Embree appears or goes: watch the header, or the nearest folder above it
        // that exists (a missing path would rerun the script, and rebuild the crate, every
        // time; a folder is scanned, so installing libembree-dev later is noticed).
        if let Some(watch) = header.ancestors().take(3).find(|p| p.exists()) {
            println!("cargo::rerun-if-changed={}", watch.display());
        }
        let libs = [prefix.join("lib").join(&multiarch), prefix.join("lib"), prefix.join("lib64")];
        let lib = libs.iter().find(|d| d.join("libembree3.so").exists() || d.join("libembree3.dylib").exists());
        if let (true, Some(dir)) = (header.exists(), lib) {
            if let Some(why) = mismatch(&prefix.join("include")) {
                println!("cargo::warning=Embree not used: {why}");
                continue;
            }
            println!("cargo::rustc-link-search=native={}", dir.display());
            if custom {
                println!("cargo::rustc-link-arg=-Wl,-rpath,{}", dir.display());
            }
            println!("cargo::rustc-cfg=embree");
            return;
        }
    }
}
