//! A client of the tev image viewer's network protocol (Tom94/tev, `Ipc.h`), for watching a
//! render converge: `Client::connect`, then `create_image` once and `update_image` as often
//! as wanted. tev never answers; packets are written whole.
//!
//! A packet is `u32 length` (little-endian, counting itself), `u8 type`, then fields: a bool is
//! one byte, a string its UTF-8 bytes and a 0, integers little-endian, floats f32
//! little-endian. `CreateImage` (4): grab focus, name, i32 width, i32 height, i32 channel count,
//! the channel names. `UpdateImageV3` (6): grab focus, name, i32 channel count, the channel
//! names, i32 x, y, width, height of the region, i64 offset and i64 stride per channel (in
//! floats into the data), then the data: value of pixel k (row-major in the region) of
//! channel c at `offset[c] + k·stride[c]`. We send planes (offset c·w·h, stride 1).

use std::io::{self, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

/// Where tev listens unless told otherwise.
pub const DEFAULT_ADDRESS: &str = "127.0.0.1:14158";

pub const CREATE_IMAGE: u8 = 4;
pub const UPDATE_IMAGE_V3: u8 = 6;
pub const CLOSE_IMAGE: u8 = 2;

/// Packets bigger than this are split into bands of rows (tev accepts any size; bands keep
/// each write and tev's buffer moderate).
const MAX_PACKET_FLOATS: usize = 4 << 20;

struct Packet(Vec<u8>);

impl Packet {
    fn new(kind: u8) -> Packet {
        let mut v = vec![0u8; 4];
        v.push(kind);
        Packet(v)
    }
    fn bool(&mut self, b: bool) {
        self.0.push(b as u8);
    }
    fn str(&mut self, s: &str) {
        // A 0 byte would end the string early in tev: names must not hold one.
        self.0.extend(s.bytes().filter(|&b| b != 0));
        self.0.push(0);
    }
    fn i32(&mut self, x: i32) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn i64(&mut self, x: i64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn finish(mut self) -> Vec<u8> {
        let n = self.0.len() as u32;
        self.0[..4].copy_from_slice(&n.to_le_bytes());
        self.0
    }
}

fn dim(x: u32) -> io::Result<i32> {
    i32::try_from(x).map_err(|_| io::Error::new(io::ErrorKind::InvalidInput, "image too large for tev"))
}

/// The `CreateImage` packet.
pub fn create_image_packet(
    name: &str,
    width: u32,
    height: u32,
    channels: &[&str],
    grab_focus: bool,
) -> io::Result<Vec<u8>> {
    let mut p = Packet::new(CREATE_IMAGE);
    p.bool(grab_focus);
    p.str(name);
    p.i32(dim(width)?);
    p.i32(dim(height)?);
    p.i32(channels.len() as i32);
    for c in channels {
        p.str(c);
    }
    Ok(p.finish())
}

/// The `UpdateImageV3` packet of the region (x, y, width, height), with one plane per channel
/// (each width·height values, row-major).
pub fn update_image_packet(
    name: &str,
    channels: &[&str],
    (x, y, width, height): (u32, u32, u32, u32),
    planes: &[&[f32]],
    grab_focus: bool,
) -> io::Result<Vec<u8>> {
    let n = width as usize * height as usize;
    if planes.len() != channels.len() || planes.iter().any(|p| p.len() != n) {
        return Err(io::Error::new(io::ErrorKind::InvalidInput, "one plane of width·height values per channel"));
    }
    let mut p = Packet::new(UPDATE_IMAGE_V3);
    p.bool(grab_focus);
    p.str(name);
    p.i32(channels.len() as i32);
    for c in channels {
        p.str(c);
    }
    for v in [x, y, width, height] {
        p.i32(dim(v)?);
    }
    for c in 0..channels.len() {
        p.i64((c * n) as i64);
    }
    for _ in channels {
        p.i64(1);
    }
    p.0.reserve(4 * n * planes.len());
    for plane in planes {
        for v in plane.iter() {
            p.0.extend_from_slice(&v.to_le_bytes());
        }
    }
    let bytes = p.finish();
    if bytes.len() > u32::MAX as usize {
        return Err(io::Error::new(io::ErrorKind::InvalidInput, "packet too large for tev"));
    }
    Ok(bytes)
}

/// A connection to a tev viewer.
pub struct Client {
    stream: TcpStream,
}

impl Client {
    /// Connects to `address` (`HOST:PORT`), waiting at most `timeout`; writes time out after
    /// 10 s, so that a stalled viewer cannot stall the render for long.
    pub fn connect(address: &str, timeout: Duration) -> io::Result<Client> {
        let mut last = io::Error::new(io::ErrorKind::InvalidInput, format!("'{address}' is not HOST:PORT"));
        for a in address.to_socket_addrs()? {
            match TcpStream::connect_timeout(&a, timeout) {
                Ok(stream) => {
                    stream.set_nodelay(true)?;
                    stream.set_write_timeout(Some(Duration::from_secs(10)))?;
                    return Ok(Client { stream });
                }
                Err(e) => last = e,
            }
        }
        Err(last)
    }

    pub fn create_image(&mut self, name: &str, width: u32, height: u32, channels: &[&str]) -> io::Result<()> {
        self.stream.write_all(&create_image_packet(name, width, height, channels, true)?)
    }

    /// Sends a whole image of `width`×`height` (one plane per channel), in bands of rows
    /// when it is large.
    pub fn update_image(
        &mut self,
        name: &str,
        width: u32,
        height: u32,
        channels: &[&str],
        planes: &[&[f32]],
    ) -> io::Result<()> {
        let w = width as usize;
        let rows = (MAX_PACKET_FLOATS / (w * channels.len().max(1)).max(1)).max(1);
        let mut y0 = 0usize;
        while y0 < height as usize {
            let y1 = (y0 + rows).min(height as usize);
            let band: Vec<&[f32]> = planes.iter().map(|p| &p[y0 * w..y1 * w]).collect();
            let packet = update_image_packet(name, channels, (0, y0 as u32, width, (y1 - y0) as u32), &band, false)?;
            self.stream.write_all(&packet)?;
            y0 = y1;
        }
        self.stream.flush()
    }

    pub fn close_image(&mut self, name: &str) -> io::Result<()> {
        let mut p = Packet::new(CLOSE_IMAGE);
        p.str(name);
        self.stream.write_all(&p.finish())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn create_image_packet_matches_the_protocol_bytes() {
        // "a", 2×1, channels R and G: 4 + 1 + 1 + 2 + 3·4 + 4 = 24 bytes in all.
        let p = create_image_packet("a", 2, 1, &["R", "G"], true).unwrap();
        let want: Vec<u8> = vec![24, 0, 0, 0, 4, 1, b'a', 0, 2, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, b'R', 0, b'G', 0];
        assert_eq!(p, want);
    }

    #[test]
    fn update_packet_lays_out_planes() {
        let r = [1.0f32, 2.0];
        let g = [3.0f32, 4.0];
        let p = update_image_packet("i", &["R", "G"], (0, 5, 2, 1), &[&r, &g], false).unwrap();
        let len = u32::from_le_bytes(p[..4].try_into().unwrap()) as usize;
        assert_eq!(len, p.len());
        assert_eq!(p[4], UPDATE_IMAGE_V3);
        // header: 4 + 1 + 1 + "i\0" + 4 + "R\0G\0" + 16 + 16 + 16, then 4 floats.
        let data = &p[p.len() - 16..];
        let f: Vec<f32> = data.chunks(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
        assert_eq!(f, vec![1.0, 2.0, 3.0, 4.0]);
        assert_eq!(p.len(), 4 + 1 + 1 + 2 + 4 + 4 + 16 + 16 + 16 + 16);
        assert!(update_image_packet("i", &["R"], (0, 0, 2, 1), &[&r[..1]], false).is_err());
    }
}
