//! Device-side kernel time from timestamp queries (where the adapter offers them), to report
//! next to the wall-clock figures that include submission and wait.
#![allow(dead_code)]

use birdseye::gpu::{GpuContext, Readback};

/// Milliseconds between the start and the end of one compute pass recorded by `f`, or `None`
/// without timestamp support.
pub fn pass_ms(ctx: &GpuContext, f: impl FnOnce(&mut wgpu::ComputePass<'_>)) -> Option<f64> {
    if !ctx.timestamps {
        ctx.run_pass("untimed", f);
        return None;
    }
    let set = ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
        label: Some("bench timestamps"),
        ty: wgpu::QueryType::Timestamp,
        count: 2,
    });
    let resolve = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("bench timestamps resolve"),
        size: 16,
        usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: false,
    });
    let mut staging = Readback::new(ctx, "bench timestamps staging", 16);
    let mut encoder = ctx
        .device
        .create_command_encoder(&wgpu::CommandEncoderDescriptor {
            label: Some("timed"),
        });
    {
        let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("timed"),
            timestamp_writes: Some(wgpu::ComputePassTimestampWrites {
                query_set: &set,
                beginning_of_pass_write_index: Some(0),
                end_of_pass_write_index: Some(1),
            }),
        });
        f(&mut pass);
    }
    encoder.resolve_query_set(&set, 0..2, &resolve, 0);
    staging.copy(&mut encoder, &resolve, 0, 0, 16);
    staging.request(ctx.queue.submit([encoder.finish()]));
    let bytes = staging.read(ctx, |b| b.to_vec()).ok()?;
    let t: Vec<u64> = bytes
        .chunks_exact(8)
        .map(|c| u64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
        .collect();
    let ticks = t.get(1)?.checked_sub(*t.first()?)?;
    Some(ticks as f64 * ctx.queue.get_timestamp_period() as f64 / 1e6)
}

/// Median of `runs` timed passes, printed with `what`.
pub fn report(
    ctx: &GpuContext,
    what: &str,
    runs: usize,
    mut f: impl FnMut(&mut wgpu::ComputePass<'_>),
) {
    let mut times: Vec<f64> = (0..runs).filter_map(|_| pass_ms(ctx, &mut f)).collect();
    if times.is_empty() {
        eprintln!("{what}: no timestamp queries on {}", ctx.adapter.name);
        return;
    }
    times.sort_by(f64::total_cmp);
    eprintln!(
        "{what}: device time median {:.3} ms over {} passes ({})",
        times[times.len() / 2],
        times.len(),
        ctx.adapter.name
    );
}
