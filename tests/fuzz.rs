//! Mutation fuzzing of every reader of outside input: scene XML (with the meshes and images it
//! names), OBJ, PLY (ASCII and binary), Mitsuba's serialized meshes, EXR, PNG, JPEG, Radiance
//! HDR and roulette's partial films. Seed files are mutated (bit flips, interesting bytes,
//! numbers made huge or negative, cut, repeated or deleted spans) with a fixed seed; each
//! input must give `Ok` or an error — no panic, no more than 5 s, and no allocation above
//! 4.5 GiB (the readers' own limits are 4 GiB for an image, 8 GiB for a film that is
//! refused before it is allocated).
//!
//! `ROULETTE_FUZZ_CASES=N` sets the cases per reader (default 600 here; `bench/fuzz.sh` runs
//! more). A failing input is written to `target/fuzz-failures/` to be made a regression test.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

/// The system allocator, recording the largest single request.
struct Counting;
static LARGEST: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        LARGEST.fetch_max(l.size(), Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        LARGEST.fetch_max(l.size(), Ordering::Relaxed);
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new: usize) -> *mut u8 {
        LARGEST.fetch_max(new, Ordering::Relaxed);
        unsafe { System.realloc(p, l, new) }
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

const MAX_ALLOC: usize = 4 << 30 | 1 << 29;

/// splitmix64.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const NUMBERS: &[&[u8]] = &[
    b"0",
    b"-1",
    b"1e300",
    b"-1e300",
    b"nan",
    b"inf",
    b"4294967295",
    b"4294967296",
    b"1000000000000",
    b"99999999999999999999",
    b"1e-45",
    b"65536",
    b"2147483648",
];
const BYTES: &[u8] = &[0, 0xff, 0x7f, 0x80, b'<', b'>', b'"', b'/', b'=', b' ', b'\n', b'9', b'-', b'.', b'e'];

/// One to four random edits of `seed`.
fn mutate(seed: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut v = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        let n = v.len();
        match rng.below(8) {
            0 if n > 0 => {
                let i = rng.below(n);
                v[i] ^= 1 << rng.below(8);
            }
            1 if n > 0 => {
                let i = rng.below(n);
                v[i] = BYTES[rng.below(BYTES.len())];
            }
            2 => {
                // A number where a number was (or anywhere): huge, negative, not finite.
                let digits: Vec<usize> = (0..n).filter(|&i| v[i].is_ascii_digit()).collect();
                let at = if digits.is_empty() { rng.below(n + 1) } else { digits[rng.below(digits.len())] };
                let end = (at..n).find(|&i| !v[i].is_ascii_digit() && v[i] != b'.').unwrap_or(n);
                let num = NUMBERS[rng.below(NUMBERS.len())];
                v.splice(at..end.max(at), num.iter().copied());
            }
            3 if n > 0 => v.truncate(rng.below(n)),
            4 if n > 1 => {
                let a = rng.below(n);
                let b = (a + 1 + rng.below(64)).min(n);
                v.drain(a..b);
            }
            5 if n > 1 => {
                let a = rng.below(n);
                let b = (a + 1 + rng.below(256)).min(n);
                let span: Vec<u8> = v[a..b].to_vec();
                let at = rng.below(n);
                v.splice(at..at, span);
            }
            6 if n >= 4 => {
                // A little-endian integer field made huge.
                let i = rng.below(n - 3);
                v[i..i + 4].copy_from_slice(&[0xff, 0xff, 0xff, 0x7f]);
            }
            _ => {
                let at = rng.below(n + 1);
                let k = 1 + rng.below(8);
                let junk: Vec<u8> = (0..k).map(|_| rng.next() as u8).collect();
                v.splice(at..at, junk);
            }
        }
    }
    v
}

type Reader = fn(&Path) -> Result<(), String>;

fn seeds_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("reference/scenes")
}

fn ply_binary() -> Vec<u8> {
    let mut v = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n\
element face 1\nproperty list uchar int vertex_indices\nend_header\n"
        .to_vec();
    for p in [[0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]] {
        p.iter().for_each(|x| v.extend_from_slice(&x.to_le_bytes()));
    }
    v.push(3);
    [0i32, 1, 2].iter().for_each(|x| v.extend_from_slice(&x.to_le_bytes()));
    v
}

fn hdr_rle() -> Vec<u8> {
    let mut v = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2 +X 8\n".to_vec();
    for _ in 0..2 {
        v.extend_from_slice(&[2, 2, 0, 8]);
        for c in 0..4u8 {
            v.extend_from_slice(&[128 + 8, 100 + c]);
        }
    }
    v
}

fn load_scene(p: &Path) -> Result<(), String> {
    roulette::scene::build::load(p.to_str().unwrap(), &Default::default()).map(|_| ()).map_err(|e| e.to_string())
}

#[test]
fn no_input_crashes_hangs_or_allocates_without_bound() {
    let cases: usize = std::env::var("ROULETTE_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(600);
    let dir = std::env::temp_dir().join(format!("roulette-fuzz-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // The scenes' meshes and images, next to the mutated scene files.
    for e in std::fs::read_dir(seeds_dir()).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), dir.join(e.file_name())).unwrap();
    }
    let read = |name: &str| std::fs::read(seeds_dir().join(name)).unwrap();
    let part = {
        let p = dir.join("seed.rpart");
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_roulette"))
            .current_dir(&dir)
            .args(["render", "-D", "res=4", "--spp", "2", "--shard", "0/2", "-o", "seed.rpart", "--quiet"])
            .output()
            .unwrap();
        assert!(out.status.success());
        std::fs::read(p).unwrap()
    };
    let targets: Vec<(&str, &str, Vec<u8>, Reader)> = vec![
        ("xml-textures", "xml", read("textures.xml"), load_scene),
        ("xml-shapes", "xml", read("shapes.xml"), load_scene),
        ("xml-envmap", "xml", read("envmap.xml"), load_scene),
        ("xml-principled", "xml", read("principled.xml"), load_scene),
        ("xml-sdfgrid", "xml", read("sdfgrid.xml"), load_scene),
        ("vol", "vol", read("torus-sdf.vol"), |p| {
            let bytes = std::fs::read(p).map_err(|e| e.to_string())?;
            let (res, data) = roulette::geometry::sdfgrid::read_vol(&bytes)?;
            roulette::geometry::sdfgrid::SdfGrid::new(res, data, Default::default(), true).map(|_| ())
        }),
        ("obj", "obj", b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1\n".to_vec(), |p| {
            roulette::scene::meshio::load_obj(p, false).map(|_| ())
        }),
        (
            "ply-ascii",
            "ply",
            b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nproperty float u\nproperty float v\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0 0 0\n1 0 0 1 0\n0 1 0 0 1\n3 0 1 2\n".to_vec(),
            |p| roulette::scene::meshio::load_ply(p).map(|_| ()),
        ),
        ("ply-binary", "ply", ply_binary(), |p| roulette::scene::meshio::load_ply(p).map(|_| ())),
        ("serialized", "serialized", read("two-shapes.serialized"), |p| {
            roulette::scene::meshio::load_serialized(p, 1).map(|_| ())
        }),
        ("exr", "exr", read("envmap-test.exr"), |p| {
            roulette::image::read_exr_channels(p).map(|_| ()).map_err(|e| format!("{e:#}"))
        }),
        ("png", "png", read("tex-blocks.png"), |p| roulette::texture::load::load(p, false).map(|_| ())),
        ("jpeg", "jpg", read("tex-gradient.jpg"), |p| roulette::texture::load::load(p, false).map(|_| ())),
        ("hdr", "hdr", hdr_rle(), |p| roulette::texture::load::load(p, false).map(|_| ())),
        ("rpart", "rpart", part, |p| roulette::partial::read_part(p).map(|_| ()).map_err(|e| format!("{e:#}"))),
    ];
    let failures = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/fuzz-failures");
    let mut found = Vec::new();
    let mut accepted = 0usize;
    // The panic hook would print every caught panic: quiet while fuzzing.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    for (t, (name, ext, seed, reader)) in targets.iter().enumerate() {
        // Scenes must keep their names: they name each other's files by relative path.
        let path = dir.join(format!("fuzz-{name}.{ext}"));
        let mut rng = Rng(0x5eed ^ t as u64);
        let before = accepted;
        for i in 0..cases {
            let input = if i == 0 { seed.clone() } else { mutate(seed, &mut rng) };
            std::fs::write(&path, &input).unwrap();
            LARGEST.store(0, Ordering::Relaxed);
            let start = Instant::now();
            let r = std::panic::catch_unwind(|| reader(&path));
            let (secs, largest) = (start.elapsed(), LARGEST.load(Ordering::Relaxed));
            let problem = match &r {
                Err(_) => Some("panicked".to_string()),
                Ok(_) if secs > Duration::from_secs(5) => Some(format!("took {secs:?}")),
                Ok(_) if largest > MAX_ALLOC => Some(format!("allocated {largest} bytes at once")),
                Ok(Ok(())) => {
                    accepted += 1;
                    None
                }
                Ok(Err(_)) => None,
            };
            if i == 0 {
                assert!(matches!(r, Ok(Ok(()))), "{name}: the seed itself does not load: {r:?}");
            }
            if let Some(p) = problem {
                std::fs::create_dir_all(&failures).unwrap();
                let keep = failures.join(format!("{name}-{i}.{ext}"));
                std::fs::write(&keep, &input).unwrap();
                found.push(format!("{name} case {i}: {p} (input kept as {})", keep.display()));
            }
        }
        eprintln!("fuzz {name}: {cases} inputs, {} loaded, the others refused with an error", accepted - before);
    }
    std::panic::set_hook(hook);
    assert!(found.is_empty(), "{} of {} inputs failed:\n{}", found.len(), cases * targets.len(), found.join("\n"));
    // Mutations keep some inputs valid, which exercises the readers' paths past the header.
    assert!(accepted > targets.len(), "only {accepted} inputs were accepted: the mutations are too destructive");
}

/// Runs `reader` on `path`, which must be refused with an error, within the allocation bound.
fn refused(path: &Path, reader: Reader) -> String {
    LARGEST.store(0, Ordering::Relaxed);
    let r = reader(path);
    let largest = LARGEST.load(Ordering::Relaxed);
    assert!(largest <= MAX_ALLOC, "{}: allocated {largest} bytes at once", path.display());
    r.expect_err(&format!("{}: should be refused", path.display()))
}

#[test]
fn inputs_the_fuzzer_found_stay_refused() {
    // Serialized meshes whose counts claimed 8.9 and 16 GiB of vertices: the reader sized its
    // buffers by them before reading (found by the test above, fixed by reading as data comes).
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz-regressions");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "serialized") {
            let e = refused(&p, |p| roulette::scene::meshio::load_serialized(p, 1).map(|_| ()));
            assert!(e.contains("ends early") || e.contains("corrupt"), "{e}");
            n += 1;
        }
    }
    assert_eq!(n, 2);
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 { 0xedb8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

#[test]
fn headers_that_claim_too_much_are_refused_before_allocating() {
    let dir = std::env::temp_dir().join(format!("roulette-claims-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // A PLY header claiming 10^12 faces over a few bytes of data.
    let mut ply = ply_binary();
    let at = ply.windows(12).position(|w| w == b"element face").unwrap();
    ply.splice(at..at + 14, b"element face 1000000000000".iter().copied());
    std::fs::write(dir.join("claims.ply"), &ply).unwrap();
    let e = refused(&dir.join("claims.ply"), |p| roulette::scene::meshio::load_ply(p).map(|_| ()));
    assert!(e.contains("claims 1000000000000 face elements"), "{e}");
    // A PNG whose (well-formed) header says 100000 × 100000 RGBA pixels: 37 GiB decoded.
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend_from_slice(&100_000u32.to_be_bytes());
    ihdr.extend_from_slice(&100_000u32.to_be_bytes());
    ihdr.extend_from_slice(&[8, 6, 0, 0, 0]);
    let mut png = vec![0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];
    png.extend_from_slice(&13u32.to_be_bytes());
    png.extend_from_slice(&ihdr);
    png.extend_from_slice(&crc32(&ihdr).to_be_bytes());
    let mut idat = b"IDAT".to_vec();
    idat.extend_from_slice(&[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01]);
    png.extend_from_slice(&((idat.len() - 4) as u32).to_be_bytes());
    png.extend_from_slice(&idat);
    png.extend_from_slice(&crc32(&idat).to_be_bytes());
    std::fs::write(dir.join("claims.png"), &png).unwrap();
    let e = refused(&dir.join("claims.png"), |p| roulette::texture::load::load(p, false).map(|_| ()));
    assert!(e.contains("claims 100000×100000 pixels") && e.contains("claims.png"), "{e}");
    // An EXR whose data window says 100000 × 100000 (its pixels are those of 4 × 4).
    let exr = dir.join("claims.exr");
    let px = vec![roulette::math::Color::splat(0.5); 16];
    let meta = roulette::image::ExrMeta { spp: 1, seconds: 0.0, seed: 0 };
    roulette::image::write_exr(&exr, 4, 4, &px, None, &meta).unwrap();
    let mut bytes = std::fs::read(&exr).unwrap();
    for attr in [&b"dataWindow\0box2i\0"[..], &b"displayWindow\0box2i\0"[..]] {
        let at = bytes.windows(attr.len()).position(|w| w == attr).unwrap() + attr.len() + 4;
        bytes[at + 8..at + 12].copy_from_slice(&99_999i32.to_le_bytes());
        bytes[at + 12..at + 16].copy_from_slice(&99_999i32.to_le_bytes());
    }
    std::fs::write(&exr, &bytes).unwrap();
    for reader in
        [(|p| roulette::image::read_exr_channels(p).map(|_| ()).map_err(|e| format!("{e:#}"))) as Reader, |p| {
            roulette::texture::load::load(p, false).map(|_| ())
        }]
    {
        let e = refused(&exr, reader);
        assert!(e.contains("claims 100000×100000 pixels") && e.contains("claims.exr"), "{e}");
    }
    // A Radiance HDR header claiming 10000 × 10000 (1.2 GB of floats) over two scanlines of data.
    let mut hdr = hdr_rle();
    let at = hdr.windows(9).position(|w| w == b"-Y 2 +X 8").unwrap();
    hdr.splice(at..at + 9, b"-Y 10000 +X 10000".iter().copied());
    std::fs::write(dir.join("claims.hdr"), &hdr).unwrap();
    let e = refused(&dir.join("claims.hdr"), |p| roulette::texture::load::load(p, false).map(|_| ()));
    assert!(e.contains("claims 10000×10000 pixels"), "{e}");
}
