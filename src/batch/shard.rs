//! Which drives a task takes.
//!
//! The assignment is fixed and documented: the entry at manifest position `i` (0-based, blank
//! lines not counted) belongs to shard `i mod N`. It depends only on the manifest and `N`, so
//! every task of an array computes the same split without talking to the others, and a
//! resubmitted task takes exactly the drives it had.
//!
//! `--shard auto` reads the task's index from the scheduler:
//! - Slurm arrays: `SLURM_ARRAY_TASK_ID`, with the count from `--shard-count` or else
//!   `SLURM_ARRAY_TASK_COUNT` (then the index is counted from `SLURM_ARRAY_TASK_MIN` in steps of
//!   `SLURM_ARRAY_TASK_STEP`, so `--array=1-4` is shards 0..3 of 4). With `--shard-count N` the
//!   array index is the shard number itself, which is what lets a user resubmit only some
//!   shards (`sbatch --array=3,7 ...`): the deploy script always passes it.
//! - Kubernetes Indexed Jobs: `JOB_COMPLETION_INDEX`, count from `--shard-count` (the Job's
//!   `completions`; Kubernetes has no variable for it).
//! - AWS Batch array jobs: `AWS_BATCH_JOB_ARRAY_INDEX`, count from `--shard-count` or
//!   `AWS_BATCH_JOB_ARRAY_SIZE`.

use crate::error::{Error, Result};

/// Shard `index` of `count` (0-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Shard {
    pub index: u32,
    pub count: u32,
}

/// Where a shard came from, for the task's log line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ShardOrigin {
    /// No `--shard`: one task does every drive.
    Whole,
    /// `--shard K/N`.
    Flag,
    /// A scheduler's variables, e.g. `Slurm (SLURM_ARRAY_TASK_ID=3, SLURM_ARRAY_TASK_COUNT=4)`.
    Scheduler(String),
}

/// Scheduler variables `--shard auto` looks at, named in its error.
pub const INDEX_VARIABLES: [&str; 3] = [
    "SLURM_ARRAY_TASK_ID",
    "JOB_COMPLETION_INDEX",
    "AWS_BATCH_JOB_ARRAY_INDEX",
];

impl Shard {
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    pub fn new(index: u32, count: u32) -> Result<Self> {
        if count == 0 {
            return Err(Error::param(
                "--shard",
                "the shard count must be at least 1",
            ));
        }
        if index >= count {
            return Err(Error::param(
                "--shard",
                format!(
                    "shard {index} of {count} does not exist: shards are numbered 0 to {}",
                    count - 1
                ),
            ));
        }
        Ok(Self { index, count })
    }

    /// Parses `K/N`.
    pub fn parse(text: &str) -> Result<Self> {
        let (k, n) = text.split_once('/').ok_or_else(|| {
            Error::param("--shard", format!("expected K/N or auto, got {text:?}"))
        })?;
        let number = |s: &str, what: &str| {
            s.trim().parse::<u32>().map_err(|_| {
                Error::param(
                    "--shard",
                    format!("{what} {s:?} in {text:?} is not a whole number"),
                )
            })
        };
        Self::new(number(k, "index")?, number(n, "count")?)
    }

    /// Whether the entry at manifest position `position` is this shard's.
    pub fn owns(&self, position: usize) -> bool {
        position as u64 % self.count as u64 == self.index as u64
    }

    /// The shard of an array task, from the scheduler variables `var` returns (the process
    /// environment in the CLI; a map in tests).
    pub fn from_scheduler(
        var: impl Fn(&str) -> Option<String>,
        shard_count: Option<u32>,
    ) -> Result<(Self, String)> {
        let read = |name: &'static str| -> Result<Option<u32>> {
            match var(name) {
                None => Ok(None),
                Some(v) if v.trim().is_empty() => Ok(None),
                Some(v) => v.trim().parse::<u32>().map(Some).map_err(|_| {
                    Error::param(
                        "--shard",
                        format!("auto: {name}={v:?} is not a whole number"),
                    )
                }),
            }
        };
        if let Some(id) = read("SLURM_ARRAY_TASK_ID")? {
            if let Some(count) = shard_count {
                let shard = Self::new(id, count).map_err(|_| {
                    Error::param(
                        "--shard",
                        format!("auto: SLURM_ARRAY_TASK_ID={id} is not a shard of --shard-count {count} (0 to {})", count.saturating_sub(1)),
                    )
                })?;
                return Ok((
                    shard,
                    format!("Slurm (SLURM_ARRAY_TASK_ID={id}, --shard-count {count})"),
                ));
            }
            let count = read("SLURM_ARRAY_TASK_COUNT")?.ok_or_else(|| {
                Error::param(
                    "--shard",
                    "auto: SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not: give --shard-count",
                )
            })?;
            let min = read("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let step = read("SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
            if id < min || (id - min) % step != 0 {
                return Err(Error::param(
                    "--shard",
                    format!("auto: SLURM_ARRAY_TASK_ID={id} is not in the array from SLURM_ARRAY_TASK_MIN={min} in steps of {step}"),
                ));
            }
            let index = (id - min) / step;
            let shard = Self::new(index, count).map_err(|_| {
                Error::param(
                    "--shard",
                    format!("auto: SLURM_ARRAY_TASK_ID={id} (task {index} from SLURM_ARRAY_TASK_MIN={min}) is beyond SLURM_ARRAY_TASK_COUNT={count}: an array with gaps needs --shard-count"),
                )
            })?;
            return Ok((
                shard,
                format!("Slurm (SLURM_ARRAY_TASK_ID={id}, SLURM_ARRAY_TASK_MIN={min}, SLURM_ARRAY_TASK_COUNT={count})"),
            ));
        }
        if let Some(index) = read("JOB_COMPLETION_INDEX")? {
            let count = shard_count.ok_or_else(|| {
                Error::param(
                    "--shard-count",
                    "auto: JOB_COMPLETION_INDEX (Kubernetes Indexed Job) is set; give --shard-count with the Job's completions",
                )
            })?;
            let shard = Self::new(index, count)?;
            return Ok((
                shard,
                format!(
                    "Kubernetes Indexed Job (JOB_COMPLETION_INDEX={index}, --shard-count {count})"
                ),
            ));
        }
        if let Some(index) = read("AWS_BATCH_JOB_ARRAY_INDEX")? {
            let (count, from) = match (shard_count, read("AWS_BATCH_JOB_ARRAY_SIZE")?) {
                (Some(n), _) => (n, format!("--shard-count {n}")),
                (None, Some(n)) => (n, format!("AWS_BATCH_JOB_ARRAY_SIZE={n}")),
                (None, None) => {
                    return Err(Error::param(
                        "--shard-count",
                        "auto: AWS_BATCH_JOB_ARRAY_INDEX is set; give --shard-count with the array size",
                    ))
                }
            };
            let shard = Self::new(index, count)?;
            return Ok((
                shard,
                format!("AWS Batch (AWS_BATCH_JOB_ARRAY_INDEX={index}, {from})"),
            ));
        }
        Err(Error::param(
            "--shard",
            format!(
                "auto: not inside an array job: none of {} is set (give --shard K/N outside a scheduler)",
                INDEX_VARIABLES.join(", ")
            ),
        ))
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let map: std::collections::HashMap<String, String> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k| map.get(k).cloned()
    }

    #[test]
    fn slurm_index_counts_from_the_array_minimum() {
        let (s, _) = Shard::from_scheduler(
            env(&[
                ("SLURM_ARRAY_TASK_ID", "3"),
                ("SLURM_ARRAY_TASK_MIN", "1"),
                ("SLURM_ARRAY_TASK_COUNT", "4"),
            ]),
            None,
        )
        .unwrap();
        assert_eq!(s, Shard { index: 2, count: 4 });
        // With --shard-count the array index is the shard number (resubmitting a subset).
        let (s, _) = Shard::from_scheduler(
            env(&[
                ("SLURM_ARRAY_TASK_ID", "3"),
                ("SLURM_ARRAY_TASK_MIN", "3"),
                ("SLURM_ARRAY_TASK_COUNT", "1"),
            ]),
            Some(4),
        )
        .unwrap();
        assert_eq!(s, Shard { index: 3, count: 4 });
    }

    #[test]
    fn kubernetes_and_aws_need_a_count() {
        let e = Shard::from_scheduler(env(&[("JOB_COMPLETION_INDEX", "1")]), None).unwrap_err();
        assert!(e.to_string().contains("--shard-count"), "{e}");
        let (s, origin) =
            Shard::from_scheduler(env(&[("JOB_COMPLETION_INDEX", "1")]), Some(3)).unwrap();
        assert_eq!(s, Shard { index: 1, count: 3 });
        assert!(origin.contains("Kubernetes"));
        let (s, _) = Shard::from_scheduler(
            env(&[
                ("AWS_BATCH_JOB_ARRAY_INDEX", "4"),
                ("AWS_BATCH_JOB_ARRAY_SIZE", "5"),
            ]),
            None,
        )
        .unwrap();
        assert_eq!(s, Shard { index: 4, count: 5 });
        let e = Shard::from_scheduler(env(&[("JOB_COMPLETION_INDEX", "x")]), Some(3)).unwrap_err();
        assert!(e.to_string().contains("JOB_COMPLETION_INDEX"), "{e}");
    }
}
