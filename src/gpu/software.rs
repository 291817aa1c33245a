//! Mesa's software rasterizer (lavapipe, llvmpipe): how many worker threads its kernels run on.
//!
//! Mesa starts `LP_NUM_THREADS` workers (by default one a core) and cuts each dispatch into as
//! many equal runs of workgroups, one a worker (`lp_cs_tpool`). On the 2-core virtual machine
//! of the speed tables the default two workers often ran a dispatch on one core: `perf sched
//! timehist` showed both woken onto the same core, the second waiting in its run queue for as
//! long as the first ran (a scheduling delay of 1.48 ms against the first's 1.47 ms run) while
//! the other core idled, so the dispatch took what one worker takes alone (gray's kernel: 1.40
//! ms median with two, 1.50 with one, 0.75 with four). With two workers a core the runs are half
//! as long and a core that idles finds a queued worker to take. In three alternating rounds of
//! `birdseye bench` (2026-12-23) two workers against four: gray's kernel 0.80-0.91 against
//! 0.47-0.75 ms, Canny's 3.77-4.02 against 2.89-3.92; the whole frame, many dispatches a
//! submission, neither way (12.8-19.9 against 14.1-18.9 ms).
//!
//! The variable is read when the device is created, so a program chooses before it creates
//! one: `birdseye`'s `main` calls [`choose_workers`] first of all, which leaves a count the
//! environment names alone. The library itself never writes the environment.

use std::sync::OnceLock;

/// Mesa's variable for the software rasterizer's worker threads.
pub const WORKERS_VAR: &str = "LP_NUM_THREADS";

/// Mesa's limit (`LP_MAX_THREADS`): a larger count is cut to it.
const MESA_MAX_WORKERS: usize = 32;

/// The count [`choose_workers`] sets where the environment names none: two a core.
pub fn default_workers(cores: usize) -> usize {
    (2 * cores.max(1)).min(MESA_MAX_WORKERS)
}

/// Who chose the software rasterizer's worker threads.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Workers {
    /// `LP_NUM_THREADS` from the environment the program started in.
    Environment(String),
    /// `LP_NUM_THREADS` set by this program ([`choose_workers`]).
    Program(usize),
    /// Neither: Mesa's default, one a core.
    MesaDefault,
}

impl Workers {
    /// The count as `LP_NUM_THREADS` holds it (none for Mesa's default).
    pub fn count(&self) -> Option<String> {
        match self {
            Workers::Environment(v) => Some(v.clone()),
            Workers::Program(n) => Some(n.to_string()),
            Workers::MesaDefault => None,
        }
    }

    /// Who set it: `environment`, `birdseye`, or none (Mesa's default).
    pub fn set_by(&self) -> Option<&'static str> {
        match self {
            Workers::Environment(_) => Some("environment"),
            Workers::Program(_) => Some("birdseye"),
            Workers::MesaDefault => None,
        }
    }
}

static CHOSEN: OnceLock<usize> = OnceLock::new();

/// Sets `LP_NUM_THREADS` to [`default_workers`] of the machine's cores unless the environment
/// names a count (any value, even one Mesa rejects, is the user's), and returns the count it
/// set. Only a software rasterizer reads the variable; a real GPU's driver ignores it.
///
/// # Safety
///
/// Writes the process environment: no other thread may run meanwhile (one that reads or
/// writes the environment concurrently is undefined behaviour on most platforms). Call it
/// first in `main`, before any thread or GPU device exists.
pub unsafe fn choose_workers() -> Option<usize> {
    if std::env::var_os(WORKERS_VAR).is_some() || CHOSEN.get().is_some() {
        return None;
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let n = default_workers(cores);
    std::env::set_var(WORKERS_VAR, n.to_string());
    let _ = CHOSEN.set(n);
    Some(n)
}

/// The software rasterizer's worker threads as this process runs them.
pub fn workers() -> Workers {
    match (CHOSEN.get(), std::env::var(WORKERS_VAR)) {
        (Some(&n), _) => Workers::Program(n),
        (None, Ok(v)) => Workers::Environment(v),
        (None, Err(_)) => Workers::MesaDefault,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_workers_a_core_up_to_mesas_limit() {
        assert_eq!(default_workers(0), 2);
        assert_eq!(default_workers(1), 2);
        assert_eq!(default_workers(2), 4);
        assert_eq!(default_workers(12), 24);
        assert_eq!(default_workers(16), 32);
        assert_eq!(default_workers(64), 32);
    }
}
