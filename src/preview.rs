//! `--tev`: the image after every pass, sent to a running tev viewer. A viewer that cannot be
//! reached, or that goes away, is reported once on stderr; the render goes on without it.

use roulette::math::Color;
use roulette::scene::Scene;
use roulette::tev::Client;
use std::time::Duration;

pub struct TevPreview {
    client: Option<Client>,
    address: String,
    name: String,
    width: u32,
    height: u32,
}

const CHANNELS: [&str; 3] = ["R", "G", "B"];

impl TevPreview {
    /// Connects to tev at `address` and creates the image `name` there.
    pub fn new(address: &str, name: &str, scene: &Scene) -> TevPreview {
        let (width, height) = (scene.camera.width, scene.camera.height);
        let client = match Client::connect(address, Duration::from_secs(2)) {
            Ok(mut c) => match c.create_image(name, width, height, &CHANNELS) {
                Ok(()) => {
                    eprintln!("tev: showing the render as '{name}' at {address}");
                    Some(c)
                }
                Err(e) => {
                    eprintln!("tev: cannot send to {address} ({e}); rendering without a preview");
                    None
                }
            },
            Err(e) => {
                eprintln!(
                    "tev: cannot reach tev at {address} ({e}); rendering without a preview (start tev first, \
                     or give --tev HOST:PORT)"
                );
                None
            }
        };
        TevPreview { client, address: address.to_string(), name: name.to_string(), width, height }
    }

    /// Sends the image so far.
    pub fn update(&mut self, img: &[Color]) {
        let Some(c) = self.client.as_mut() else { return };
        let planes: Vec<Vec<f32>> = (0..3).map(|k| img.iter().map(|p| p[k]).collect()).collect();
        let refs: Vec<&[f32]> = planes.iter().map(Vec::as_slice).collect();
        if let Err(e) = c.update_image(&self.name, self.width, self.height, &CHANNELS, &refs) {
            eprintln!("tev: lost the connection to {} ({e}); the render goes on without a preview", self.address);
            self.client = None;
        }
    }
}
