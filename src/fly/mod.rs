//! `backstep fly`: scripted maneuvers flown in-process in lockstep, judged by
//! their own pass criteria, leaving a CSV, a summary, a telemetry log and
//! plots (DESIGN.md §6).
//!
//! ```text
//! script.toml ─► script::parse ─► Script ─► runner::fly ─► Flight (trace, records)
//!                                   │          │ plant.sensors → driver → plant.step × N
//!                                   │          ▼
//!                                   └─► metrics::evaluate ─► report (table, summary.json)
//!                                                  output: run.csv, plots, .tlog
//! ```
//!
//! Memory follows what is asked for: the criteria's trace keeps, every
//! control step, only the signals the script's criteria read; the full
//! 55-column record of every step is kept only when run.csv is written
//! (10 s at 10 kHz is 44 MB of records), otherwise an evenly thinned set of
//! a few thousand feeds the plots. Those buffers are sized for the whole
//! flight and touched before the loop starts ([`resident_vec`]), as a
//! real-time loop's memory is: the loop itself takes no page faults, which
//! at 10 kHz had cost more than the trace's own pushes.
//!
//! Pure parts: [`script`], [`timeline`], [`trace`], [`metrics`]. The runner owns the
//! lockstep loop; [`cli`] owns files, progress and the exit code.

pub mod autopilot_driver;
pub mod cli;
pub mod compare;
pub mod metrics;
pub mod plot;
pub mod record;
pub mod report;
pub mod runner;
pub mod script;
pub mod timeline;
pub mod trace;

pub use script::{Expect, Script};

/// An empty vector with room for `n` elements whose pages are already
/// mapped, so that pushing up to `n` elements takes no page faults (a fresh
/// allocation is mapped lazily: the first write to each page traps into the
/// kernel). One element per page is written, into the spare capacity.
pub fn resident_vec<T: Copy + Default>(n: usize) -> Vec<T> {
    /// The smallest page size of the platforms the project runs on.
    const PAGE_BYTES: usize = 4096;
    let mut v = Vec::with_capacity(n);
    let size = std::mem::size_of::<T>();
    if size == 0 {
        return v; // nothing is stored, nothing to map
    }
    let per_page = (PAGE_BYTES / size).max(1);
    for slot in v.spare_capacity_mut()[..n].iter_mut().step_by(per_page) {
        slot.write(T::default());
    }
    // the writes are what is wanted: keep them from being optimised away
    std::hint::black_box(v.spare_capacity_mut());
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resident_vec_is_empty_with_the_room_asked_for() {
        for n in [0usize, 1, 511, 512, 513, 100_001] {
            let mut v: Vec<f64> = resident_vec(n);
            assert!(v.is_empty(), "n = {n}");
            assert!(v.capacity() >= n, "n = {n}: capacity {}", v.capacity());
            v.extend((0..n).map(|k| k as f64));
            assert!(v.iter().enumerate().all(|(k, x)| *x == k as f64), "n = {n}");
        }
        let empty: Vec<()> = resident_vec(10);
        assert!(empty.is_empty());
    }
}
