//! Real-time pacing of the plant role with `--realtime`: step k starts at t0 + k dt on the wall
//! clock, and each step's latency (publish of the state to arrival of the force) is measured.

use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use emsus_bus::link::RoleReport;

/// Real-time pacing and latency statistics (inactive as fast as possible).
pub(crate) struct Pacer {
    t0: Option<Instant>,
    dt: Duration,
    /// Latency histogram in microseconds; the last bucket collects everything longer.
    histogram_us: Vec<u32>,
    misses: u64,
    max_ns: u64,
}

impl Pacer {
    pub(crate) fn new(start_unix_ns: u64, dt_s: f64) -> Self {
        let t0 = (start_unix_ns > 0).then(|| {
            let now_unix = SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .unwrap_or_default();
            let ahead = Duration::from_nanos(start_unix_ns).saturating_sub(now_unix);
            Instant::now() + ahead
        });
        Self {
            t0,
            dt: Duration::from_secs_f64(dt_s),
            histogram_us: if t0.is_some() {
                vec![0; 100_001]
            } else {
                Vec::new()
            },
            misses: 0,
            max_ns: 0,
        }
    }

    fn deadline(&self, t0: Instant, k: u64) -> Instant {
        t0 + self.dt.mul_f64(k as f64)
    }

    /// Waits for the wall-clock start of step `k` (a deadline, not a synchronisation); returns
    /// when the step's state is sent.
    pub(crate) fn wait_for_step(&self, k: u64) -> Instant {
        if let Some(t0) = self.t0 {
            let due = self.deadline(t0, k);
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
        Instant::now()
    }

    pub(crate) fn record(&mut self, k: u64, sent: Instant) {
        let Some(t0) = self.t0 else { return };
        let now = Instant::now();
        let latency = now - sent;
        self.max_ns = self.max_ns.max(latency.as_nanos() as u64);
        let bucket = (latency.as_micros() as usize).min(self.histogram_us.len() - 1);
        self.histogram_us[bucket] += 1;
        if now > self.deadline(t0, k + 1) {
            self.misses += 1;
        }
    }

    pub(crate) fn report(&self) -> RoleReport {
        let total: u64 = self.histogram_us.iter().map(|&n| u64::from(n)).sum();
        let mut seen = 0;
        let mut p99_us = 0;
        for (us, &n) in self.histogram_us.iter().enumerate() {
            seen += u64::from(n);
            if seen * 100 >= total * 99 {
                p99_us = us as u64;
                break;
            }
        }
        RoleReport {
            deadline_misses: self.misses,
            latency_p99_ns: if total > 0 { (p99_us + 1) * 1000 } else { 0 },
            latency_max_ns: self.max_ns,
            ..RoleReport::default()
        }
    }
}
