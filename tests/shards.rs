//! Renders that outgrow one process: shards of the sample range merged (`--shard`, `roulette
//! merge`), checkpoints resumed (`--checkpoint`, `--resume`, `--time-limit`, SIGTERM). Each
//! must give the single uninterrupted render's image bit for bit: the film's sums are exact
//! integers, so neither the order nor the grouping of samples changes a pixel.

use roulette::image::read_exr_channels;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("roulette-shards-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_roulette")).current_dir(dir).args(args).output().unwrap()
}

fn ok(dir: &Path, args: &[&str]) {
    let out = run(dir, args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
}

fn fails(dir: &Path, args: &[&str], code: i32, needles: &[&str]) -> String {
    let out = run(dir, args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(code), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: stderr lacks '{n}':\n{err}");
    }
    err
}

/// Every channel of two EXRs, compared bit for bit.
fn same_image(a: &Path, b: &Path) {
    let (wa, ha, ca) = read_exr_channels(a).unwrap();
    let (wb, hb, cb) = read_exr_channels(b).unwrap();
    assert_eq!((wa, ha), (wb, hb));
    let names = |c: &[(String, Vec<f32>)]| c.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(names(&ca), names(&cb));
    for ((n, x), (_, y)) in ca.iter().zip(&cb) {
        let same = x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits());
        assert!(same, "channel {n} of {} and {} differ", a.display(), b.display());
    }
}

/// The shared scene's arguments followed by `extra`.
fn with<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    [&SCENE[..], extra].concat()
}

fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

const SCENE: [&str; 9] = ["render", "builtin:cornell-box", "-D", "res=32", "--spp", "16", "--seed", "5", "--quiet"];

#[test]
fn shards_merge_into_the_single_render_bit_for_bit() {
    let d = tmpdir("merge");
    ok(&d, &with(&["-o", "single.exr", "--variance", "--stats", "single.json", "--aov", "albedo,depth,sample_count"]));
    // 16 spp in 3 uneven shards (0..5, 5..10, 10..16), each with its own thread count.
    for (i, t) in ["1", "2", "3"].iter().enumerate() {
        ok(&d, &with(&["--shard", &format!("{i}/3"), "--threads", t]));
    }
    let parts: Vec<String> = (0..3).map(|i| format!("cornell-box.shard-{i}-of-3.rpart")).collect();
    // Any order.
    let args = ["merge", &parts[2], &parts[0], &parts[1], "-o", "merged.exr", "--variance", "--stats", "merged.json"];
    ok(&d, &[&args[..], &["--aov", "albedo,depth,sample_count"]].concat());
    same_image(&d.join("single.exr"), &d.join("merged.exr"));
    // The counters merge too (the time and the float sum of roulette weights aside).
    let (a, b) = (json(&d.join("single.json")), json(&d.join("merged.json")));
    for k in ["samples", "rays", "shadow_rays", "paths", "path_length_histogram", "roulette_survivals", "splits", "spp"]
    {
        assert_eq!(a[k], b[k], "{k}");
    }
    // Merging into one partial film, then that alone, is the same again.
    ok(&d, &["merge", &parts[0], &parts[1], &parts[2], "-o", "all.rpart"]);
    ok(&d, &["merge", "all.rpart", "-o", "again.exr", "--variance", "--aov", "albedo,depth,sample_count"]);
    same_image(&d.join("single.exr"), &d.join("again.exr"));
}

#[test]
fn merge_refuses_parts_that_do_not_make_one_render() {
    let d = tmpdir("refuse");
    for i in 0..2 {
        ok(&d, &with(&["--shard", &format!("{i}/2")]));
    }
    let p = |i: u32| format!("cornell-box.shard-{i}-of-2.rpart");
    fails(&d, &["merge", &p(0), "-o", "m.exr"], 2, &["samples 8..16 of 16 are in no part"]);
    fails(&d, &["merge", &p(0), &p(0), &p(1), "-o", "m.exr"], 2, &["overlap", "samples 0..8"]);
    // Another seed is another render.
    ok(
        &d,
        &[
            "render",
            "builtin:cornell-box",
            "-D",
            "res=32",
            "--spp",
            "16",
            "--seed",
            "6",
            "--quiet",
            "--shard",
            "1/2",
            "-o",
            "other.rpart",
        ],
    );
    fails(&d, &["merge", &p(0), "other.rpart", "-o", "m.exr"], 2, &["not parts of one render", "the seed differs"]);
    // Damaged or foreign files.
    let mut bytes = std::fs::read(d.join(p(1))).unwrap();
    bytes.truncate(bytes.len() - 100);
    std::fs::write(d.join("cut.rpart"), bytes).unwrap();
    fails(&d, &["merge", &p(0), "cut.rpart", "-o", "m.exr"], 2, &["cut.rpart", "truncated or damaged"]);
    std::fs::write(d.join("text.rpart"), "hello").unwrap();
    fails(&d, &["merge", "text.rpart", "-o", "m.exr"], 2, &["text.rpart", "not a roulette partial film"]);
    fails(&d, &["merge", "none.rpart", "-o", "m.exr"], 2, &["none.rpart", "cannot read"]);
    fails(&d, &["merge", &p(0), &p(1), "-o", "m.jpg"], 2, &[".exr, .png or .rpart"]);
    // Options that cannot be sharded, or badly written.
    fails(&d, &with(&["--shard", "2/2"]), 2, &["--shard 2/2", "numbered from 0"]);
    fails(&d, &with(&["--shard", "one/2"]), 2, &["--shard one/2: expected I/N"]);
    fails(&d, &with(&["--shard", "0/17"]), 2, &["more shards than the 16 samples"]);
    fails(&d, &with(&["--shard", "0/2", "--termination", "ears"]), 2, &["cannot be sharded"]);
    fails(&d, &with(&["--shard", "0/2", "-o", "a.exr"]), 2, &["must be .rpart"]);
    fails(&d, &with(&["--shard", "0/2", "--aov", "albedo"]), 2, &["merge --aov"]);
}

#[test]
fn a_render_stopped_twice_and_resumed_is_the_uninterrupted_render() {
    let d = tmpdir("resume");
    // About 2 s on 2 cores: the limits below stop it twice on the way.
    let scene = ["render", "builtin:cornell-box", "-D", "res=48", "--spp", "1024", "--seed", "2", "--quiet"];
    // Output variables too: a resume writes those the render was asked for.
    ok(&d, &[&scene[..], &["-o", "full.exr", "--variance", "--aov", "albedo,sample_count"]].concat());
    let args = [
        &scene[..],
        &["-o", "p1.exr", "--aov", "albedo,sample_count", "--checkpoint", "c.rpart", "--checkpoint-every", "0.05"],
        &["--time-limit", "0.3"],
    ]
    .concat();
    fails(&d, &args, 3, &["stopped at --time-limit 0.3 s", "--resume c.rpart"]);
    let (h, film) = roulette::partial::read_part(&d.join("c.rpart")).unwrap();
    assert!(!h.complete && film.count(0) < 1024, "the limit came after the whole render");
    fails(
        &d,
        &["render", "--resume", "c.rpart", "--time-limit", "0.3", "-o", "p2.exr", "--quiet"],
        3,
        &["--time-limit"],
    );
    ok(&d, &["render", "--resume", "c.rpart", "-o", "resumed.exr", "--variance", "--quiet", "--threads", "1"]);
    same_image(&d.join("full.exr"), &d.join("resumed.exr"));
    let (h, _) = roulette::partial::read_part(&d.join("c.rpart")).unwrap();
    assert!(h.complete);
    // What a resume takes from its file cannot also be given.
    fails(&d, &["render", "--resume", "c.rpart", "--spp", "8"], 2, &["--spp cannot be given with it"]);
    fails(&d, &["render", "builtin:glass", "--resume", "c.rpart"], 2, &["SCENE cannot be given with it"]);
    fails(&d, &["render", "--resume", "missing.rpart"], 2, &["missing.rpart"]);
    fails(&d, &[&scene[..], &["--checkpoint", "c.exr"]].concat(), 2, &["c.exr", ".rpart"]);
    fails(&d, &[&scene[..], &["--time-limit", "0"]].concat(), 2, &["--time-limit 0"]);
}

#[test]
fn a_learned_render_stopped_twice_and_resumed_is_the_uninterrupted_render() {
    // The cache, the combined image, the estimate and the counters are the checkpoint's state;
    // the iteration in flight continues from its last pass (the interrupted pass is traced
    // again, its finished pixels not added twice). About 1.5 s on 2 cores: the limits stop it
    // twice, mid-iteration.
    let d = tmpdir("learned");
    let scene = ["render", "builtin:cornell-box", "-D", "res=48", "--spp", "256", "--seed", "3", "--quiet"];
    let learned = [&scene[..], &["--termination", "ears"]].concat();
    let outputs = ["--variance", "--aov", "splitting,albedo"];
    ok(&d, &[&learned[..], &["-o", "full.exr"], &outputs[..]].concat());
    let args = [&learned[..], &["-o", "p1.exr", "--checkpoint", "c.rpart", "--checkpoint-every", "0.05"]].concat();
    fails(&d, &[&args[..], &["--aov", "splitting,albedo", "--time-limit", "0.4"]].concat(), 3, &["--resume c.rpart"]);
    let (h, film, state) = roulette::partial::read_part_state(&d.join("c.rpart")).unwrap();
    assert!(!h.complete && h.state_bytes > 0 && state.len() as u64 == h.state_bytes);
    assert!(h.stats.samples < 256 * 48 * 48, "the limit came after the whole render");
    // Its pixels are the iteration's: a merge refuses it.
    assert!(film.count(0) < 256);
    fails(&d, &["merge", "c.rpart", "-o", "m.exr"], 2, &["learned render's checkpoint", "--resume c.rpart"]);
    fails(
        &d,
        &["render", "--resume", "c.rpart", "--time-limit", "0.4", "-o", "p2.exr", "--quiet"],
        3,
        &["--time-limit"],
    );
    let (h2, _) = roulette::partial::read_part(&d.join("c.rpart")).unwrap();
    assert!(h2.stats.samples > h.stats.samples && !h2.complete, "the second run made no progress");
    ok(&d, &["render", "--resume", "c.rpart", "-o", "resumed.exr", "--variance", "--quiet", "--threads", "1"]);
    same_image(&d.join("full.exr"), &d.join("resumed.exr"));
    let (h, _) = roulette::partial::read_part(&d.join("c.rpart")).unwrap();
    assert!(h.complete && h.stats.samples == 256 * 48 * 48);
    // A finished checkpoint resumes into the same image again (damaged states are refused in tests/learned.rs).
    ok(&d, &["render", "--resume", "c.rpart", "-o", "again.exr", "--variance", "--quiet"]);
    same_image(&d.join("full.exr"), &d.join("again.exr"));
    // A time budget is not resumed.
    fails(
        &d,
        &[&learned[..4], &["--termination", "ears", "--time", "1", "--checkpoint", "t.rpart"]].concat(),
        2,
        &["--time"],
    );
}

#[test]
fn sigterm_keeps_a_checkpoint_and_a_changed_scene_is_not_resumed() {
    let d = tmpdir("term");
    let xml = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-box.xml")).unwrap();
    std::fs::write(d.join("box.xml"), &xml).unwrap();
    let scene = ["box.xml", "-D", "res=48", "--spp", "1024", "--seed", "9", "--quiet"];
    let child = Command::new(env!("CARGO_BIN_EXE_roulette"))
        .current_dir(&d)
        .args([&["render"], &scene[..], &["-o", "t.exr", "--checkpoint", "t.rpart"]].concat())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(400));
    assert!(Command::new("kill").args(["-TERM", &child.id().to_string()]).status().unwrap().success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("interrupted") && err.contains("--resume t.rpart"), "{err}");
    assert!(d.join("t.exr").is_file());
    let (h, _) = roulette::partial::read_part(&d.join("t.rpart")).unwrap();
    assert!(!h.complete);
    // Nothing is left under a temporary name.
    let names: Vec<String> =
        std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into()).collect();
    assert!(names.iter().all(|n| !n.contains(".tmp-")), "{names:?}");
    // A scene edited since then is refused; restored, the resume gives the full render.
    std::fs::copy(d.join("t.rpart"), d.join("u.rpart")).unwrap();
    std::fs::write(d.join("box.xml"), xml.replace("0.885809", "0.8")).unwrap();
    fails(&d, &["render", "--resume", "u.rpart"], 2, &["box.xml changed since the checkpoint"]);
    std::fs::write(d.join("box.xml"), &xml).unwrap();
    ok(&d, &["render", "--resume", "u.rpart", "-o", "resumed.exr", "--quiet"]);
    ok(&d, &[&["render"], &scene[..], &["-o", "full.exr"]].concat());
    same_image(&d.join("full.exr"), &d.join("resumed.exr"));
}

#[test]
fn a_stopped_shard_is_resumed_from_its_own_part() {
    let d = tmpdir("shard-resume");
    let scene = ["render", "builtin:cornell-box", "-D", "res=48", "--spp", "1024", "--seed", "4", "--quiet"];
    ok(&d, &[&scene[..], &["-o", "full.exr"]].concat());
    ok(&d, &[&scene[..], &["--shard", "0/2", "-o", "a.rpart"]].concat());
    // Shard 1 is stopped on the way: its part is written, incomplete, and is not merged.
    let args = [&scene[..], &["--shard", "1/2", "-o", "b.rpart", "--time-limit", "0.2"]].concat();
    fails(&d, &args, 3, &["--resume b.rpart"]);
    fails(&d, &["merge", "a.rpart", "b.rpart", "-o", "m.exr"], 2, &["b.rpart is incomplete", "--resume b.rpart"]);
    ok(&d, &["render", "--resume", "b.rpart", "--quiet"]);
    ok(&d, &["merge", "a.rpart", "b.rpart", "-o", "m.exr"]);
    same_image(&d.join("full.exr"), &d.join("m.exr"));
}

#[test]
fn a_part_is_resumed_and_merged_with_the_backend_it_was_made_with() {
    // Made with the BVH (whatever the default), stopped, resumed without --accel: the resume
    // traces with the BVH again and ends with the BVH's uninterrupted image, bit for bit.
    let d = tmpdir("accel");
    let scene = ["render", "builtin:cornell-box", "-D", "res=48", "--spp", "1024", "--seed", "6", "--quiet"];
    ok(&d, &[&["--accel", "bvh"], &scene[..], &["-o", "full.exr"]].concat());
    let args = [&["--accel", "bvh"], &scene[..], &["--checkpoint", "c.rpart", "--time-limit", "0.3"]].concat();
    fails(&d, &args, 3, &["--resume c.rpart"]);
    let (h, _) = roulette::partial::read_part(&d.join("c.rpart")).unwrap();
    assert_eq!(h.options.accel.as_deref(), Some("bvh"));
    if roulette::accel::AccelKind::EMBREE {
        // Another backend asked for explicitly is refused, naming both.
        fails(&d, &["--accel", "embree", "render", "--resume", "c.rpart"], 2, &["--accel bvh", "embree"]);
    }
    ok(&d, &["render", "--resume", "c.rpart", "-o", "resumed.exr", "--quiet"]);
    same_image(&d.join("full.exr"), &d.join("resumed.exr"));
    fails(&d, &["--accel", "kd-tree", "render"], 2, &["--accel kd-tree", "bvh, embree or embree-fast"]);
}

#[test]
fn sobol_shards_merge_into_the_single_sobol_render_and_not_with_independent_ones() {
    // The sampler is part of what a part records: shards of a sobol render (each pixel's
    // sample indices split between processes) merge into the single render bit for bit, output
    // variables included, and a sobol part is not a part of the independent render.
    let d = tmpdir("sobol");
    let sobol = ["--sampler", "sobol"];
    ok(&d, &with(&[&sobol[..], &["-o", "single.exr", "--aov", "albedo"]].concat()));
    ok(&d, &with(&["-o", "independent.exr"]));
    for i in 0..2 {
        ok(&d, &with(&[&sobol[..], &["--shard", &format!("{i}/2")]].concat()));
    }
    let p = |i: u32| format!("cornell-box.shard-{i}-of-2.rpart");
    let (h, _) = roulette::partial::read_part(&d.join(p(0))).unwrap();
    assert_eq!(h.options.sampler.as_deref(), Some("sobol"));
    assert!(h.image_key.contains("sampler=sobol"), "{}", h.image_key);
    ok(&d, &["merge", &p(1), &p(0), "-o", "merged.exr", "--aov", "albedo"]);
    same_image(&d.join("single.exr"), &d.join("merged.exr"));
    let (_, _, a) = read_exr_channels(&d.join("single.exr")).unwrap();
    let (_, _, b) = read_exr_channels(&d.join("independent.exr")).unwrap();
    assert_ne!(a[0].1, b[0].1, "sobol and independent renders differ");
    ok(&d, &with(&["--shard", "1/2", "-o", "independent-1.rpart"]));
    fails(&d, &["merge", &p(0), "independent-1.rpart", "-o", "m.exr"], 2, &["not parts of one render", "the options"]);
    fails(&d, &with(&["--sampler", "halton"]), 2, &["halton", "independent, sobol"]);
}
