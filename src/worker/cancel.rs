//! Stop flags of the jobs running in this process, so that a DELETE reaches the run within a
//! step instead of at the next heartbeat. (A job cancelled by another process is stopped at
//! the heartbeat, whose write is refused once the job is no longer running.)

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// One running job's flag and its latest progress, shared by the run and its worker.
#[derive(Debug, Default)]
pub struct Control {
    stop: AtomicBool,
    progress_bits: AtomicU64,
}

impl Control {
    pub fn stop(&self) {
        self.stop.store(true, Ordering::Relaxed);
    }
    pub fn is_stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
    pub fn set_progress(&self, p: f64) {
        self.progress_bits.store(p.to_bits(), Ordering::Relaxed);
    }
    pub fn progress(&self) -> f64 {
        f64::from_bits(self.progress_bits.load(Ordering::Relaxed))
    }
}

/// The controls of the running jobs, by job id.
#[derive(Debug, Default)]
pub struct Controls {
    running: Mutex<HashMap<String, Arc<Control>>>,
}

impl Controls {
    pub fn register(&self, job: &str) -> Arc<Control> {
        let c = Arc::new(Control::default());
        self.running.lock().expect("no code panics holding this lock").insert(job.to_owned(), c.clone());
        c
    }
    pub fn remove(&self, job: &str) {
        self.running.lock().expect("no code panics holding this lock").remove(job);
    }
    /// Stops the job if it runs here; true if it did.
    pub fn stop(&self, job: &str) -> bool {
        match self.running.lock().expect("no code panics holding this lock").get(job) {
            Some(c) => {
                c.stop();
                true
            }
            None => false,
        }
    }
}
