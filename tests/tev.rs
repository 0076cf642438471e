//! `--tev`: the render, sent to tev over its network protocol, as decoded by a small server
//! here that implements the protocol's reading side from tev's `Ipc.h` (independently of
//! `roulette::tev`, which writes it).

use roulette::image::read_exr_channels;
use std::io::Read;
use std::net::TcpListener;
use std::path::PathBuf;
use std::process::Command;

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("roulette-tev-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[derive(Debug)]
enum Packet {
    Create { name: String, width: i32, height: i32, channels: Vec<String> },
    Update { name: String, channels: Vec<String>, region: [i32; 4], values: Vec<Vec<f32>> },
}

struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn take(&mut self, n: usize) -> &[u8] {
        assert!(self.0.len() >= n, "packet ends early");
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        a
    }
    fn u8(&mut self) -> u8 {
        self.take(1)[0]
    }
    fn i32(&mut self) -> i32 {
        i32::from_le_bytes(self.take(4).try_into().unwrap())
    }
    fn i64(&mut self) -> i64 {
        i64::from_le_bytes(self.take(8).try_into().unwrap())
    }
    fn str(&mut self) -> String {
        let n = self.0.iter().position(|&b| b == 0).expect("string without its 0");
        let s = String::from_utf8(self.take(n).to_vec()).unwrap();
        self.take(1);
        s
    }
}

/// Splits a byte stream into packets: u32 length (counting itself), u8 type, payload.
fn decode(mut bytes: &[u8]) -> Vec<Packet> {
    let mut out = Vec::new();
    while !bytes.is_empty() {
        let len = u32::from_le_bytes(bytes[..4].try_into().unwrap()) as usize;
        let mut r = Reader(&bytes[4..len]);
        bytes = &bytes[len..];
        match r.u8() {
            4 => {
                assert_eq!(r.u8(), 1, "grab focus is a 0/1 byte");
                let name = r.str();
                let (width, height, n) = (r.i32(), r.i32(), r.i32());
                let channels = (0..n).map(|_| r.str()).collect();
                out.push(Packet::Create { name, width, height, channels });
            }
            6 => {
                assert!(r.u8() <= 1);
                let name = r.str();
                let n = r.i32() as usize;
                let channels: Vec<String> = (0..n).map(|_| r.str()).collect();
                let region = [r.i32(), r.i32(), r.i32(), r.i32()];
                let offsets: Vec<i64> = (0..n).map(|_| r.i64()).collect();
                let strides: Vec<i64> = (0..n).map(|_| r.i64()).collect();
                let data: Vec<f32> = r.0.chunks(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
                let px = (region[2] * region[3]) as usize;
                let values = (0..n)
                    .map(|c| (0..px).map(|k| data[(offsets[c] + k as i64 * strides[c]) as usize]).collect())
                    .collect();
                out.push(Packet::Update { name, channels, region, values });
            }
            t => panic!("unexpected packet type {t}"),
        }
    }
    out
}

#[test]
fn every_pass_reaches_tev_and_the_last_is_the_image() {
    let d = tmpdir("live");
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    let server = std::thread::spawn(move || {
        let (mut s, _) = listener.accept().unwrap();
        let mut bytes = Vec::new();
        s.read_to_end(&mut bytes).unwrap();
        bytes
    });
    let out = Command::new(env!("CARGO_BIN_EXE_roulette"))
        .current_dir(&d)
        .args(["render", "-D", "res=24", "--spp", "4", "--quiet", "-o", "a.exr", "--tev", &addr])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("tev: showing the render as 'cornell-box'"), "{err}");
    let packets = decode(&server.join().unwrap());
    let Packet::Create { name, width, height, channels } = &packets[0] else { panic!("{:?}", packets[0]) };
    assert_eq!((name.as_str(), *width, *height), ("cornell-box", 24, 24));
    assert_eq!(channels, &["R", "G", "B"]);
    // 4 spp render in passes of 1, 1, 1, 1 samples (render::passes): one update per pass.
    let updates: Vec<_> = packets[1..].iter().collect();
    assert_eq!(updates.len(), 4);
    let Packet::Update { name, channels, region, values } = updates[3] else { panic!() };
    assert_eq!((name.as_str(), channels.len(), *region), ("cornell-box", 3, [0, 0, 24, 24]));
    let (_, _, exr) = read_exr_channels(&d.join("a.exr")).unwrap();
    for (c, ch) in ["R", "G", "B"].iter().enumerate() {
        let plane = &exr.iter().find(|(n, _)| n == ch).unwrap().1;
        let same = plane.iter().zip(&values[c]).all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same, "channel {ch}: the last update is not the written image");
    }
    // Earlier passes hold fewer samples: the first update is not the final image.
    let Packet::Update { values: first, .. } = updates[0] else { panic!() };
    assert_ne!(first, values);
}

#[test]
fn a_missing_tev_is_reported_and_the_render_goes_on() {
    let d = tmpdir("absent");
    // A port nobody listens on: bind one, then close it.
    let port = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let out = Command::new(env!("CARGO_BIN_EXE_roulette"))
        .current_dir(&d)
        .args(["render", "-D", "res=8", "--spp", "2", "--quiet", "-o", "a.exr", "--tev", &format!("127.0.0.1:{port}")])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("cannot reach tev at 127.0.0.1:") && err.contains("without a preview"), "{err}");
    assert!(d.join("a.exr").is_file());
    // A host that does not resolve: the same, never a failure of the render.
    let out = Command::new(env!("CARGO_BIN_EXE_roulette"))
        .current_dir(&d)
        .args(["render", "-D", "res=8", "--spp", "2", "--quiet", "-o", "b.exr", "--tev", "nowhere.invalid:14158"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && err.contains("cannot reach tev at nowhere.invalid:14158"), "{err}");
}

#[test]
fn a_malformed_address_is_refused() {
    let d = tmpdir("bad");
    for bad in ["nowhere", "scene.xml", "host:99999", ":14158"] {
        let out = Command::new(env!("CARGO_BIN_EXE_roulette"))
            .current_dir(&d)
            .args(["render", "--quiet", "--tev", bad])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bad}: {err}");
        assert!(err.contains(&format!("--tev {bad}: expected HOST:PORT")), "{err}");
    }
}

#[test]
fn a_viewer_that_goes_away_is_reported_once_and_the_render_finishes() {
    let d = tmpdir("gone");
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap().to_string();
    // Reads the CreateImage packet (24 + 12 bytes for the name and channels), then closes.
    let server = std::thread::spawn(move || {
        let (mut s, _) = listener.accept().unwrap();
        let mut head = [0u8; 4];
        s.read_exact(&mut head).unwrap();
        let mut rest = vec![0u8; u32::from_le_bytes(head) as usize - 4];
        s.read_exact(&mut rest).unwrap();
    });
    let out = Command::new(env!("CARGO_BIN_EXE_roulette"))
        .current_dir(&d)
        .args(["render", "-D", "res=64", "--spp", "64", "--quiet", "-o", "a.exr", "--tev", &addr])
        .output()
        .unwrap();
    server.join().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    // 64 spp are 11 passes: the writes after the close fail, and that is said once.
    assert_eq!(err.matches("tev: lost the connection").count(), 1, "{err}");
    assert!(d.join("a.exr").is_file());
}
