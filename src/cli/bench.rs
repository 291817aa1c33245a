//! `birdseye bench`: every stage on the CPU twin and on the GPU, side by side, in one run, with
//! medians; GPU times split into upload, kernel and download. OpenCV's single-thread medians
//! measured on this kind of machine are shown beside them when their timings.json is found.

use std::path::PathBuf;
use std::time::Instant;

use birdseye::camera::CameraFile;
use birdseye::frame::Rgba8;
use birdseye::gpu::{GpuContext, GpuImage, PixelFormat};
use birdseye::pipeline::{CpuFramePipeline, EdgeSetup, FrameSetup, GpuFramePipeline};
use birdseye::stages::canny::CannyParams;
use birdseye::stages::hough::HoughParams;
use birdseye::stages::warp::{self, Border, WarpSpec};
use birdseye::stages::{blur, canny, edge_list, gray, hough};
use birdseye::{Error, Result};

use super::common::{BackendArg, HomographyArg};

#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Frame to time on (default: the built-in frame).
    #[arg(long)]
    pub input: Option<PathBuf>,
    /// camera.json for the fused undistortion (default: the built-in lens).
    #[arg(long)]
    pub camera: Option<PathBuf>,
    /// Bird's-eye homography to time (default: the built-in camera's road rectangle).
    #[command(flatten)]
    pub homography: HomographyArg,
    /// Repetitions per measurement (the median is reported).
    #[arg(long, default_value_t = 30)]
    pub runs: usize,
    /// OpenCV's timings.json to show beside ours.
    #[arg(long)]
    pub opencv_timings: Option<PathBuf>,
    /// Write the table as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    #[command(flatten)]
    pub backend: BackendArg,
}

#[derive(serde::Serialize, Default)]
struct Row {
    stage: String,
    cpu_ms: f64,
    gpu_upload_ms: Option<f64>,
    gpu_kernel_ms: Option<f64>,
    gpu_download_ms: Option<f64>,
    opencv_ms: Option<f64>,
}

fn median_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    f(); // warm-up
    let mut t: Vec<f64> = (0..runs.max(1))
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

fn opencv_median(timings: &serde_json::Value, key: &str) -> Option<f64> {
    timings["results"]["threads_1"][key]["median_ms"].as_f64()
}

pub fn bench(args: BenchArgs) -> Result<()> {
    let frame = match &args.input {
        Some(p) => Rgba8::load(p)?,
        None => super::builtin::frame()?,
    };
    let lens = match &args.camera {
        Some(p) => CameraFile::load(p)?.lens()?,
        None => super::builtin::lens()?,
    };
    let timings: serde_json::Value = {
        let path = args.opencv_timings.clone().unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/opencv_ref/timings.json")
        });
        if path.exists() {
            birdseye::json::read_json(&path)?
        } else {
            serde_json::Value::Null
        }
    };
    let ctx = args.backend.context()?;
    let runs = args.runs;
    let (w, h) = (frame.width, frame.height);
    let gray_frame = gray::cpu::gray(&frame);
    let kernel = blur::Kernel::gaussian(5, 0.0)?;
    let bev = WarpSpec {
        homography: if args.homography.is_given() {
            args.homography.resolve()?
        } else {
            super::builtin::bev_homography(w, h)?
        },
        out_width: w,
        out_height: h,
        border: Border::Constant([0, 0, 0, 255]),
        lens: None,
    };
    let fused = WarpSpec {
        lens: Some(lens),
        ..bev.clone()
    };

    let mut rows = vec![
        Row {
            stage: "gray".into(),
            cpu_ms: median_ms(runs, || drop(gray::cpu::gray(&frame))),
            opencv_ms: opencv_median(&timings, "cvtColor_BGR2GRAY"),
            ..Default::default()
        },
        Row {
            stage: "blur 5x5".into(),
            cpu_ms: median_ms(runs, || {
                drop(blur::cpu::blur_with_kernel(&gray_frame, &kernel))
            }),
            opencv_ms: opencv_median(&timings, "GaussianBlur_5x5_sigma0_gray"),
            ..Default::default()
        },
        Row {
            stage: "warp (bird's-eye, gray)".into(),
            cpu_ms: median_ms(runs, || drop(warp::cpu::warp_gray(&gray_frame, &bev))),
            opencv_ms: opencv_median(&timings, "warpPerspective_gray_bilinear_1280x720"),
            ..Default::default()
        },
        Row {
            stage: "undistort + warp fused (gray)".into(),
            cpu_ms: median_ms(runs, || drop(warp::cpu::warp_gray(&gray_frame, &fused))),
            opencv_ms: opencv_median(&timings, "undistort_remap_bgr_16SC2_bilinear")
                .zip(opencv_median(
                    &timings,
                    "warpPerspective_gray_bilinear_1280x720",
                ))
                .map(|(a, b)| a + b),
            ..Default::default()
        },
    ];
    let blurred = blur::cpu::blur_with_kernel(&gray_frame, &kernel);
    let canny_params = CannyParams::default();
    let edges = canny::cpu::canny(&blurred, &canny_params)?;
    let hough_params = HoughParams {
        max_lines: 4096,
        ..HoughParams::default()
    };
    rows.push(Row {
        stage: "canny 50/150 (blurred frame)".into(),
        cpu_ms: median_ms(runs, || drop(canny::cpu::canny(&blurred, &canny_params))),
        opencv_ms: opencv_median(&timings, "Canny_50_150_gray"),
        ..Default::default()
    });
    rows.push(Row {
        stage: "hough lines (its edges)".into(),
        cpu_ms: median_ms(runs, || {
            drop(hough::cpu::hough_lines(&edges, &hough_params))
        }),
        opencv_ms: opencv_median(&timings, "HoughLines_rho1_theta1deg_thr100"),
        ..Default::default()
    });
    let setup = FrameSetup {
        src_width: w,
        src_height: h,
        warp: fused.clone(),
        blur_ksize: 5,
        blur_sigma: 0.0,
        read_back_bev: false,
        edges: Some(EdgeSetup::lanes(h)),
    };
    let mut cpu_pipeline = CpuFramePipeline::new(setup.clone())?;
    rows.push(Row {
        stage: "frame: warp+blur+canny+hough+hist".into(),
        cpu_ms: median_ms(runs, || drop(cpu_pipeline.process(0, &frame, None))),
        ..Default::default()
    });

    if let Some(ctx) = &ctx {
        gpu_rows(
            ctx,
            &mut rows,
            &frame,
            &gray_frame,
            &kernel,
            &bev,
            &fused,
            runs,
        )?;
        edge_rows(
            ctx,
            &mut rows[4..6],
            &blurred,
            &edges,
            &canny_params,
            &hough_params,
            runs,
        )?;
        let mut gpu_pipeline = GpuFramePipeline::new(ctx, setup, 3)?;
        let frames = runs.max(3) as u64;
        let start = Instant::now();
        for i in 0..frames {
            gpu_pipeline.submit(i, &frame, None)?;
        }
        gpu_pipeline.finish()?;
        let per_frame = start.elapsed().as_secs_f64() * 1e3 / frames as f64;
        if let Some(r) = rows.last_mut() {
            r.gpu_kernel_ms = Some(per_frame);
        }
    }

    let backend = ctx
        .as_ref()
        .map(|c| c.adapter.to_string())
        .unwrap_or_else(|| "none (CPU only)".into());
    println!("birdseye bench: {w}x{h}, median of {runs} runs; GPU: {backend}");
    if ctx.as_ref().is_some_and(|c| c.adapter.device_type == "Cpu") {
        println!("note: this GPU adapter is a CPU emulation (e.g. lavapipe): its times are no speed figure");
    }
    println!(
        "{:<34} {:>9} {:>9} {:>10} {:>9} {:>11} {:>10}",
        "stage", "cpu ms", "opencv ms", "gpu up ms", "gpu k ms", "gpu down ms", "cpu/gpu k"
    );
    let fmt = |v: Option<f64>| v.map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into());
    for r in &rows {
        println!(
            "{:<34} {:>9.3} {:>9} {:>10} {:>9} {:>11} {:>10}",
            r.stage,
            r.cpu_ms,
            fmt(r.opencv_ms),
            fmt(r.gpu_upload_ms),
            fmt(r.gpu_kernel_ms),
            fmt(r.gpu_download_ms),
            fmt(r.gpu_kernel_ms.map(|k| r.cpu_ms / k)),
        );
    }
    println!(
        "(the frame row's GPU figure is the whole frame, upload to finish, 3 frames in flight)"
    );
    if let Some(path) = &args.json {
        birdseye::json::write_json(path, &rows)?;
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn gpu_rows(
    ctx: &GpuContext,
    rows: &mut [Row],
    frame: &Rgba8,
    gray_frame: &birdseye::Gray8,
    kernel: &blur::Kernel,
    bev: &WarpSpec,
    fused: &WarpSpec,
    runs: usize,
) -> Result<()> {
    let (w, h) = (frame.width, frame.height);
    let rgba = GpuImage::upload_rgba(ctx, "rgba", frame)?;
    let g = GpuImage::new(ctx, "gray", PixelFormat::Gray8, w, h)?;
    let out = GpuImage::new(ctx, "out", PixelFormat::Gray8, w, h)?;
    let wait = || ctx.wait().map_err(Error::from);
    let upload_rgba = median_ms(runs, || {
        let _ = rgba.write_rgba(ctx, frame);
        ctx.queue.submit([]);
        let _ = wait();
    });
    let upload_gray = median_ms(runs, || {
        let _ = g.write_gray(ctx, gray_frame);
        ctx.queue.submit([]);
        let _ = wait();
    });
    let download = median_ms(runs, || drop(out.download_gray(ctx)));
    let kernel_ms = |record: &dyn Fn(&mut wgpu::ComputePass<'_>)| {
        median_ms(runs, || {
            ctx.run_pass("bench", |pass| record(pass));
            let _ = wait();
        })
    };

    let gray_stage = gray::gpu::GrayStage::new(ctx);
    let gb = gray_stage.bind(ctx, &rgba, &g)?;
    let gray_k = kernel_ms(&|p| gray_stage.record(p, &gb));
    let blur_stage = blur::gpu::BlurStage::new(ctx);
    let bb = blur_stage.bind(ctx, &g, &out, kernel)?;
    let blur_k = kernel_ms(&|p| blur_stage.record(p, &bb));
    let warp_stage = warp::gpu::WarpStage::new(ctx);
    let wb = warp_stage.bind(ctx, &g, &out, bev)?;
    let warp_k = kernel_ms(&|p| warp_stage.record(p, &wb));
    let fb = warp_stage.bind(ctx, &g, &out, fused)?;
    let fused_k = kernel_ms(&|p| warp_stage.record(p, &fb));
    for (row, up, k) in [
        (0, upload_rgba, gray_k),
        (1, upload_gray, blur_k),
        (2, upload_gray, warp_k),
        (3, upload_gray, fused_k),
    ] {
        rows[row].gpu_upload_ms = Some(up);
        rows[row].gpu_kernel_ms = Some(k);
        rows[row].gpu_download_ms = Some(download);
    }
    Ok(())
}

/// GPU rows for Canny (upload, the whole hysteresis loop, download) and Hough (voting and
/// peaks on a resident edge list; only the peaks come back).
fn edge_rows(
    ctx: &GpuContext,
    rows: &mut [Row],
    blurred: &birdseye::Gray8,
    edges: &birdseye::Gray8,
    canny_params: &CannyParams,
    hough_params: &HoughParams,
    runs: usize,
) -> Result<()> {
    let (w, h) = (blurred.width, blurred.height);
    let src = GpuImage::upload_gray(ctx, "blurred", blurred)?;
    let edge_img = GpuImage::new(ctx, "edges", PixelFormat::Gray8, w, h)?;
    let canny_stage = canny::gpu::CannyStage::new(ctx);
    let cb = canny_stage.bind(ctx, &src, &edge_img, canny_params)?;
    let upload = median_ms(runs, || {
        let _ = src.write_gray(ctx, blurred);
        ctx.queue.submit([]);
        let _ = ctx.wait();
    });
    let canny_k = median_ms(runs, || drop(canny_stage.run(ctx, &cb)));
    let download = median_ms(runs, || drop(edge_img.download_gray(ctx)));
    rows[0].gpu_upload_ms = Some(upload);
    rows[0].gpu_kernel_ms = Some(canny_k);
    rows[0].gpu_download_ms = Some(download);

    let edge_src = GpuImage::upload_gray(ctx, "edges in", edges)?;
    let list_stage = edge_list::gpu::EdgeListStage::new(ctx);
    let list = list_stage.bind(ctx, &edge_src, None)?;
    list_stage.run(ctx, &list);
    let hough_stage = hough::gpu::HoughStage::new(ctx);
    let hb = hough_stage.bind(ctx, &list, w, h, hough_params)?;
    let hough_k = median_ms(runs, || {
        ctx.run_pass("bench hough", |pass| hough_stage.record(pass, &hb));
        let _ = ctx.wait();
    });
    let peaks = median_ms(runs, || drop(hb.read_lines(ctx)));
    rows[1].gpu_kernel_ms = Some(hough_k);
    rows[1].gpu_download_ms = Some(peaks);
    Ok(())
}
