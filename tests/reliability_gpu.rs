//! A GPU device lost mid-batch (issue 11): the drive finishes on the CPU twins, records the
//! switch, and gives every frame the result a CPU-only run gives.

mod common;

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use birdseye::pipeline::drive::{run_drive, DriveEvent, DriveInput, DriveOptions};
use birdseye::pipeline::Backend;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "birdseye-reliability-gpu-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn lines(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

const FRAMES: u64 = 12;
/// The device is destroyed when this many frames are done.
const DESTROY_AFTER: u64 = 3;

#[test]
fn a_device_destroyed_mid_batch_finishes_on_the_cpu_with_the_cpu_results() {
    let dir = scratch("lost");
    let options = |name: &str| DriveOptions {
        input: DriveInput::Builtin,
        frames: Some(FRAMES),
        in_flight: 3,
        results: Some(dir.join(format!("{name}.jsonl"))),
        summary: Some(dir.join(format!("{name}_summary.json"))),
        ..Default::default()
    };
    let stop = AtomicBool::new(false);

    let cpu = run_drive(&options("cpu"), &Backend::Cpu, &stop, &mut |_| {}).unwrap();
    assert!(cpu.device_switch.is_none());
    assert_eq!(cpu.frames_ok, FRAMES);

    let ctx = common::gpu();
    let device = ctx.device.clone();
    let mut notes = Vec::new();
    let gpu = run_drive(
        &options("gpu"),
        &Backend::Gpu(ctx),
        &stop,
        &mut |event| match event {
            DriveEvent::FrameDone { frames_ok, .. } if frames_ok == DESTROY_AFTER => {
                device.destroy()
            }
            DriveEvent::Note(text) => notes.push(text.to_string()),
            _ => {}
        },
    )
    .unwrap();

    // The batch finished, every frame ok, and the switch is in the summary (also on disk).
    assert_eq!(gpu.frames_ok, FRAMES, "{:?}", gpu.failures);
    assert_eq!(gpu.frames_failed, 0, "{:?}", gpu.failures);
    let switch = gpu.device_switch.clone().expect("the switch is recorded");
    assert!(
        switch.first_cpu_frame >= DESTROY_AFTER && switch.first_cpu_frame < FRAMES,
        "{switch:?}"
    );
    assert!(!switch.resubmitted.is_empty(), "{switch:?}");
    assert_eq!(switch.resubmitted[0], switch.first_cpu_frame);
    let on_disk: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("gpu_summary.json")).unwrap())
            .unwrap();
    assert_eq!(
        on_disk["device_switch"]["first_cpu_frame"].as_u64(),
        Some(switch.first_cpu_frame)
    );
    assert!(notes.iter().any(|n| n.contains("lost")), "{notes:?}");

    // Frame by frame, the same records as the CPU-only run; the first frame the CPU finished
    // carries the switch in its warnings, and only that one.
    let (cpu_lines, mut gpu_lines) = (lines(&dir.join("cpu.jsonl")), lines(&dir.join("gpu.jsonl")));
    assert_eq!(cpu_lines.len(), FRAMES as usize);
    assert_eq!(gpu_lines.len(), FRAMES as usize);
    let mut noted = Vec::new();
    for line in &mut gpu_lines {
        let index = line["index"].as_u64().unwrap();
        let warnings = line["warnings"].as_array_mut().unwrap();
        let before = warnings.len();
        warnings.retain(|w| !w.as_str().unwrap_or("").contains("was lost"));
        if warnings.len() != before {
            noted.push(index);
        }
    }
    assert_eq!(noted, vec![switch.first_cpu_frame]);
    for (c, g) in cpu_lines.iter().zip(&gpu_lines) {
        assert_eq!(c, g, "frame {} differs", c["index"]);
    }
    assert_eq!(cpu.builtin_score, gpu.builtin_score);
}
