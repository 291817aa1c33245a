//! Fleet batches: a manifest of drives split across the tasks of an array job (Slurm arrays,
//! Kubernetes Indexed Jobs, AWS Batch arrays), each drive written so that a task killed at any
//! moment loses nothing and a rerun does nothing twice, and one fleet summary merged from the
//! per-drive outputs.
//!
//! - [`manifest`]: the JSON Lines manifest, one drive a line; bad lines are reported with their
//!   line number and do not stop the others.
//! - [`shard`]: which drives a task takes (manifest position `i` goes to shard `i mod N`), from
//!   `--shard K/N` or the scheduler's variables.
//! - [`output`]: a drive is written into `OUT/.<id>.partial-<pid>/`, gets its marker
//!   (`complete.json` or `failed.json`) and is renamed to `OUT/<id>/` in one step.
//! - [`merge`]: the fleet summary (done / failed / missing against the manifest).
//!
//! The per-drive job is a [`output::DriveRunner`]: [`drive::PipelineRunner`] runs each drive with
//! `pipeline::drive::run_drive` (the job of `birdseye run`); tests can pass any closure.

pub mod drive;
pub mod manifest;
pub mod merge;
pub mod output;
pub mod shard;

pub use drive::PipelineRunner;
pub use manifest::{BadLine, DriveEntry, Entry, Manifest};
pub use merge::{merge, FleetSummary};
pub use output::{run_shard, DriveRunner, ShardConfig, ShardReport};
pub use shard::{Shard, ShardOrigin};

/// FNV-1a, 64 bits: a stable hash (the same on every machine and every release) for drive ids
/// and the markers' option and input fingerprints. Not a cryptographic hash: it tells a changed
/// configuration from an unchanged one, nothing more.
pub fn stable_hash(bytes: &[u8]) -> u64 {
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        hash ^= b as u64;
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    hash
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stable_hash_is_fnv1a() {
        // The published FNV-1a 64 test vectors.
        assert_eq!(stable_hash(b""), 0xcbf29ce484222325);
        assert_eq!(stable_hash(b"a"), 0xaf63dc4c8601ec8c);
        assert_eq!(stable_hash(b"foobar"), 0x85944171f73967e8);
    }
}
