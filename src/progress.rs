//! Progress on stderr: an indicatif bar on a terminal, plain periodic lines otherwise.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::{Duration, Instant};

pub struct Progress {
    bar: Option<ProgressBar>,
    plain: Option<Mutex<(Instant, Instant)>>,
    total: u64,
}

impl Progress {
    pub fn new(total: u64, enabled: bool) -> Progress {
        if !enabled {
            return Progress { bar: None, plain: None, total };
        }
        if std::io::stderr().is_terminal() {
            let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr_with_hz(4));
            bar.set_style(
                ProgressStyle::with_template(
                    "{spinner} [{elapsed_precise}] {wide_bar} {human_pos}/{human_len} samples  {per_sec}  ETA {eta}",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            Progress { bar: Some(bar), plain: None, total }
        } else {
            let now = Instant::now();
            Progress { bar: None, plain: Some(Mutex::new((now, now))), total }
        }
    }

    /// Called by tiles as they finish, with the running count of samples.
    pub fn update(&self, done: u64) {
        if let Some(b) = &self.bar {
            b.set_position(done);
        } else if let Some(m) = &self.plain {
            // Non-blocking: a busy lock means another thread is printing now.
            if let Ok(mut g) = m.try_lock() {
                let now = Instant::now();
                if now.duration_since(g.1) >= Duration::from_secs(5) {
                    g.1 = now;
                    let secs = now.duration_since(g.0).as_secs_f64();
                    let rate = done as f64 / secs.max(1e-9);
                    let eta = (self.total.saturating_sub(done)) as f64 / rate.max(1e-9);
                    eprintln!(
                        "progress: {done}/{} samples ({:.1}%), {:.3} M samples/s, ETA {:.0} s",
                        self.total,
                        100.0 * done as f64 / self.total.max(1) as f64,
                        rate / 1e6,
                        eta
                    );
                }
            }
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
