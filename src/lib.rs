//! roulette: a physically based Monte Carlo path tracer whose subject is how light paths end.
//!
//! The library knows no command line; `main.rs` is a thin front end over it.

pub mod accel;
pub mod api;
pub mod bsdf;
pub mod bytes;
pub mod camera;
pub mod chi2;
pub mod film;
pub mod geometry;
pub mod hash;
pub mod image;
pub mod integrator;
pub mod lights;
pub mod math;
pub mod partial;
pub mod render;
pub mod sampler;
pub mod scene;
pub mod study;
pub mod tev;
pub mod texture;

/// An error and its causes joined by ": ", as `{:#}` writes them, leaving out a cause that
/// only repeats the end of the text before it (an I/O error wrapped by a crate that prints it
/// and also gives it as its source, as the EXR reader and writer do).
pub fn error_text(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let c = cause.to_string();
        if out.ends_with(&c) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&c);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_text_leaves_out_a_cause_its_message_already_ends_with() {
        #[derive(Debug)]
        struct Wrapper(std::io::Error);
        impl std::fmt::Display for Wrapper {
            fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(f, "{}", self.0)
            }
        }
        impl std::error::Error for Wrapper {
            fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
                Some(&self.0)
            }
        }
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "gone");
        let e = anyhow::Error::new(Wrapper(io)).context("cannot write x.exr");
        assert_eq!(format!("{e:#}"), "cannot write x.exr: gone: gone");
        assert_eq!(error_text(&e), "cannot write x.exr: gone");
        // Distinct causes all stay.
        let e = anyhow::anyhow!("inner").context("middle").context("outer");
        assert_eq!(error_text(&e), "outer: middle: inner");
    }
}
