//! Opens a study's index.html in headless Chromium, as a user would, and checks that the page
//! loads without errors and that every image decodes (the page's own script counts them into
//! `data-images-loaded` and records any error in `data-errors`).
//!
//! Needs Debian's `chromium` (the README's set-up installs it; `.ci/run` does too and sets
//! ROULETTE_REQUIRE_CHROMIUM=1, so that in CI a missing browser fails the test rather than
//! skipping it). Elsewhere, without Chromium, the test says so and passes.

use std::path::PathBuf;
use std::process::Command;

fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    ["/usr/bin/chromium", "/usr/bin/chromium-browser"].iter().map(PathBuf::from).find(|p| p.is_file())
}

#[test]
fn study_page_loads_in_headless_chromium() {
    let Some(browser) = chromium() else {
        assert!(
            std::env::var_os("ROULETTE_REQUIRE_CHROMIUM").is_none(),
            "ROULETTE_REQUIRE_CHROMIUM is set but no chromium was found (apt-get install chromium)"
        );
        eprintln!("skipped: no chromium (install Debian's chromium to run this test)");
        return;
    };
    let d = std::env::temp_dir().join(format!("roulette-browser-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let st = Command::new(env!("CARGO_BIN_EXE_roulette"))
        .current_dir(&d)
        .args(["study", "builtin:furnace", "-D", "res=8", "--strategies", "cutoff:2;rr:albedo;rr:mitsuba"])
        .args(["--spp", "8", "--runs", "2", "--reference-spp", "32", "--no-cache", "--out", "out", "--quiet"])
        .status()
        .unwrap();
    assert!(st.success());
    let page = d.join("out").join("index.html");
    let out = Command::new(&browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--virtual-time-budget=5000",
        ])
        .arg(format!("--user-data-dir={}", d.join("profile").display()))
        .arg("--dump-dom")
        .arg(format!("file://{}", page.display()))
        .output()
        .expect("chromium runs");
    let dom = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "chromium failed: {}", String::from_utf8_lossy(&out.stderr));
    // Reference + 3 images (image, error map, variance map) per strategy.
    assert!(dom.contains("data-images-loaded=\"10/10\""), "not every image decoded:\n{}", &dom[..dom.len().min(600)]);
    assert!(!dom.contains("data-errors=\""), "the page reported errors:\n{dom}");
    assert!(dom.contains("relMSE against render time") && dom.contains("relMSE against samples per pixel"));
    assert!(dom.contains("★"));
}
