//! A fuzz harness on stable Rust: an in-process mutator over the seed files in
//! `tests/fuzz_seeds/<target>/` (byte flips, interesting bytes, truncation, deletion,
//! duplication, splices with other seeds, numbers replaced by extreme values, PNG chunks with
//! their CRC repaired so mutations reach the decoder) with a fixed seed, over every loader:
//! camera JSON and YAML, stereo JSON, H.json, lines JSON, the IMU CSV and the PNG / JPEG
//! frame decoder. A case fails when it panics, takes over a second (fastest of three runs),
//! or allocates more than
//! [`MAX_CASE_BYTES`] at once; failing inputs are written to `target/tmp/fuzz_found/` and
//! belong in the seed folder as regressions (every seed also runs unmutated).
//!
//! `cargo test --test fuzz` runs a short budget (a few hundred cases a target). The long run:
//! `BIRDSEYE_FUZZ_CASES=1000000 cargo test --test fuzz -- --nocapture` (one target:
//! append its test name, e.g. `fuzz_camera_json`); `BIRDSEYE_FUZZ_SEED` changes the sequence.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Counts the bytes each thread holds and its peak, so a case's allocations can be bounded.
struct Counting;

thread_local! {
    static HELD: Cell<usize> = const { Cell::new(0) };
    static PEAK: Cell<usize> = const { Cell::new(0) };
}

fn note_alloc(size: usize) {
    let _ = HELD.try_with(|h| {
        let now = h.get().wrapping_add(size);
        h.set(now);
        let _ = PEAK.try_with(|p| p.set(p.get().max(now)));
    });
}

fn note_free(size: usize) {
    let _ = HELD.try_with(|h| h.set(h.get().saturating_sub(size)));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_alloc(layout.size());
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note_alloc(layout.size());
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note_free(layout.size());
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note_free(layout.size());
        note_alloc(new_size);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Most bytes one case may hold at once: far above what any seed-sized input needs, far below
/// what a decompression bomb or an unchecked count would take.
const MAX_CASE_BYTES: usize = 256 << 20;
const MAX_CASE_TIME: Duration = Duration::from_secs(1);
const SHORT_BUDGET: usize = 300;

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        // xorshift64*
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next() % n as u64) as usize
        }
    }
}

const EXTREME_NUMBERS: &[&str] = &[
    "1e308",
    "-1e308",
    "1e-300",
    "-1e-300",
    "1e999",
    "NaN",
    "nan",
    ".inf",
    "-inf",
    "0",
    "-0",
    "18446744073709551615",
    "-9223372036854775809",
    "4294967296",
    "23000",
    "16385",
    "\"5\"",
    "null",
    "[]",
    "{}",
    "true",
];

const INTERESTING_U32: &[u32] = &[
    0,
    1,
    0x7FFF_FFFF,
    0xFFFF_FFFF,
    0x8000_0000,
    23000,
    16385,
    65535,
];

/// Byte ranges of numeric tokens in text.
fn number_spans(data: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut i = 0;
    while i < data.len() {
        let c = data[i];
        if c.is_ascii_digit() || (c == b'-' && data.get(i + 1).is_some_and(u8::is_ascii_digit)) {
            let start = i;
            i += 1;
            while i < data.len() && (data[i].is_ascii_alphanumeric() || b".+-".contains(&data[i])) {
                i += 1;
            }
            spans.push((start, i));
        } else {
            i += 1;
        }
    }
    spans
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// Recomputes every PNG chunk's CRC, so a mutation inside a chunk reaches the decoder
/// instead of stopping at the CRC check.
fn repair_png_crcs(data: &mut [u8]) {
    let mut at = 8;
    while at + 12 <= data.len() {
        let len = u32::from_be_bytes([data[at], data[at + 1], data[at + 2], data[at + 3]]) as usize;
        let Some(end) = (at + 8).checked_add(len).filter(|&e| e + 4 <= data.len()) else {
            return;
        };
        let crc = crc32(&data[at + 4..end]);
        data[end..end + 4].copy_from_slice(&crc.to_be_bytes());
        at = end + 4;
    }
}

fn mutate(rng: &mut Rng, seeds: &[Vec<u8>], binary: bool, png: bool) -> Vec<u8> {
    let mut data = seeds[rng.below(seeds.len())].clone();
    let rounds = 1 + rng.below(4);
    for _ in 0..rounds {
        let n = data.len();
        match rng.below(9) {
            0 if n > 0 => {
                let i = rng.below(n);
                data[i] ^= 1 << rng.below(8);
            }
            1 if n > 0 => {
                let i = rng.below(n);
                data[i] = [
                    0u8, 0xFF, 0x7F, 0x80, b'"', b',', b'[', b']', b':', b'\n', b'-',
                ][rng.below(11)];
            }
            2 => data.truncate(rng.below(n + 1)),
            3 if n > 0 => {
                let a = rng.below(n);
                let b = (a + 1 + rng.below(64)).min(n);
                data.drain(a..b);
            }
            4 if n > 0 => {
                // Duplicate a range in place (repeated fields, rows, chunks).
                let a = rng.below(n);
                let b = (a + 1 + rng.below(256)).min(n);
                let piece = data[a..b].to_vec();
                let at = rng.below(n + 1);
                data.splice(at..at, piece);
            }
            5 => {
                // Splice: our head, another seed's tail.
                let other = &seeds[rng.below(seeds.len())];
                let cut = rng.below(n + 1);
                let from = rng.below(other.len() + 1);
                data.truncate(cut);
                data.extend_from_slice(&other[from..]);
            }
            6 if !binary => {
                let spans = number_spans(&data);
                if !spans.is_empty() {
                    let (a, b) = spans[rng.below(spans.len())];
                    let with = EXTREME_NUMBERS[rng.below(EXTREME_NUMBERS.len())];
                    data.splice(a..b, with.bytes());
                }
            }
            7 if binary && n >= 4 => {
                let i = rng.below(n - 3);
                let v = INTERESTING_U32[rng.below(INTERESTING_U32.len())];
                data[i..i + 4].copy_from_slice(&v.to_be_bytes());
            }
            _ => {
                let at = rng.below(n + 1);
                let count = 1 + rng.below(16);
                let junk: Vec<u8> = (0..count).map(|_| rng.next() as u8).collect();
                data.splice(at..at, junk);
            }
        }
    }
    if png && rng.below(4) != 0 {
        repair_png_crcs(&mut data);
    }
    data
}

fn seeds(target: &str) -> Vec<Vec<u8>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fuzz_seeds")
        .join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("seed folder {}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    let out: Vec<Vec<u8>> = files.iter().map(|p| std::fs::read(p).unwrap()).collect();
    assert!(!out.is_empty(), "no seeds in {}", dir.display());
    out
}

fn budget() -> usize {
    std::env::var("BIRDSEYE_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(SHORT_BUDGET)
}

fn fnv(s: &[u8]) -> u64 {
    s.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x100_0000_01b3)
    })
}

/// Runs the seeds unmutated, then `budget()` mutated cases, through `parse`; fails on a panic,
/// a slow case or an over-allocation, after writing every failing input to target/tmp.
fn fuzz(target: &str, binary: bool, parse: impl Fn(&[u8]) -> bool) {
    let seeds = seeds(target);
    let base = std::env::var("BIRDSEYE_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0x5EED_u64);
    let mut rng = Rng(base ^ fnv(target.as_bytes()) | 1);
    let cases = budget();
    let png = target == "png";
    let found_dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("fuzz_found")
        .join(target);
    let mut failures = Vec::new();
    let (mut accepted, mut slowest, mut most) = (0usize, Duration::ZERO, 0usize);
    let started = Instant::now();
    for case in 0..seeds.len() + cases {
        let input = if case < seeds.len() {
            seeds[case].clone()
        } else {
            mutate(&mut rng, &seeds, binary, png)
        };
        let held_before = HELD.with(Cell::get);
        PEAK.with(|p| p.set(held_before));
        let run = || {
            let t0 = Instant::now();
            let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| parse(&input)));
            (outcome, t0.elapsed())
        };
        let (outcome, mut took) = run();
        // On a shared machine a case can wait for a core for over a second: a slow case is
        // timed twice more and counts by its fastest run, so only a truly slow input fails.
        for _ in 0..2 {
            if took <= MAX_CASE_TIME {
                break;
            }
            took = took.min(run().1);
        }
        let peak = PEAK.with(Cell::get).saturating_sub(held_before);
        slowest = slowest.max(took);
        most = most.max(peak);
        let problem = match outcome {
            Err(_) => Some("panic".to_string()),
            Ok(_) if took > MAX_CASE_TIME => Some(format!("took {took:?}")),
            Ok(_) if peak > MAX_CASE_BYTES => Some(format!("allocated {peak} bytes")),
            Ok(ok) => {
                accepted += ok as usize;
                None
            }
        };
        if let Some(p) = problem {
            std::fs::create_dir_all(&found_dir).unwrap();
            let file = found_dir.join(format!("case_{:016x}", fnv(&input)));
            std::fs::write(&file, &input).unwrap();
            failures.push(format!("case {case}: {p} ({})", file.display()));
        }
    }
    println!(
        "fuzz {target}: {} cases ({} seeds) in {:.2?}, {accepted} accepted, {} failures, slowest {slowest:?}, most held {} kB",
        seeds.len() + cases,
        seeds.len(),
        started.elapsed(),
        failures.len(),
        most / 1024
    );
    assert!(failures.is_empty(), "{target}: {failures:#?}");
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

#[test]
fn fuzz_camera_json() {
    fuzz("camera_json", false, |b| {
        birdseye::camera::CameraFile::from_json_str(&text(b), Path::new("camera.json")).is_ok()
    });
}

#[test]
fn fuzz_camera_yaml() {
    fuzz("camera_yaml", false, |b| {
        birdseye::calib::files::camera_from_yaml_str(&text(b), Path::new("camera.yml")).is_ok()
    });
}

#[test]
fn fuzz_stereo_json() {
    fuzz("stereo_json", false, |b| {
        birdseye::calib::files::StereoFile::from_json_str(&text(b), Path::new("stereo.json"))
            .is_ok()
    });
}

#[test]
fn fuzz_homography_json() {
    fuzz("homography", false, |b| {
        birdseye::calib::files::HomographyFile::from_json_str(&text(b), Path::new("H.json")).is_ok()
    });
}

#[test]
fn fuzz_lines_json() {
    fuzz("lines", false, |b| {
        birdseye::calib::files::line_set_from_json_str(&text(b), Path::new("lines.json")).is_ok()
    });
}

#[test]
fn fuzz_imu_csv() {
    // The CSV reader takes a path: each case goes through one scratch file (in memory where
    // the system has /dev/shm, so disk latency does not count as a slow case).
    let shm = Path::new("/dev/shm");
    let dir = if shm.is_dir() {
        shm.to_path_buf()
    } else {
        std::env::temp_dir()
    };
    let path = dir.join(format!("birdseye-fuzz-imu-{}.csv", std::process::id()));
    fuzz("imu_csv", false, |b| {
        std::fs::write(&path, b).unwrap();
        birdseye::scene::imu_csv::read(&path).is_ok()
    });
    let _ = std::fs::remove_file(&path);
}

#[test]
fn fuzz_png_frames() {
    fuzz("png", true, |b| {
        birdseye::frame::decode_bytes(b, Path::new("frame.png")).is_ok()
    });
}

#[test]
fn fuzz_jpeg_frames() {
    fuzz("jpeg", true, |b| {
        birdseye::frame::decode_bytes(b, Path::new("frame.jpg")).is_ok()
    });
}
