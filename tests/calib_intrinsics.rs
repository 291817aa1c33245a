//! Intrinsic calibration fed with OpenCV's own corners must reproduce OpenCV's result.
#![allow(clippy::needless_range_loop)]

mod common;

use birdseye::calib::intrinsics::{calibrate_camera, Options, View};
use birdseye::calib::Pattern;
mod calib_ref;
use calib_ref as opencv;

fn opencv_views() -> (opencv::RefCalibration, Vec<View>) {
    let r = opencv::udacity();
    let obj = Pattern::new(9, 6).unwrap().object_points(1.0);
    let views = r
        .images
        .iter()
        .filter(|i| i.found)
        .map(|i| View {
            object: obj.clone(),
            image: i.subpix.clone(),
        })
        .collect();
    (r, views)
}

#[test]
fn reproduces_opencv_from_its_corners() {
    let (r, views) = opencv_views();
    assert_eq!(views.len(), 17);
    let c = calibrate_camera(&views, [1280, 720], &Options::default()).unwrap();
    let k = c.lens.k;
    eprintln!(
        "K {:?}\ndist {:?}\nrms {} iters {}",
        k, c.lens.dist, c.rms, c.iterations
    );
    eprintln!("sd {:?}\nref sd {:?}", c.std_dev_intrinsics, r.std_dev);
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    assert!(rel(k[0][0], r.k[0][0]) < 1e-5, "fx {}", k[0][0]);
    assert!(rel(k[1][1], r.k[1][1]) < 1e-5, "fy {}", k[1][1]);
    assert!((k[0][2] - r.k[0][2]).abs() < 0.01, "cx {}", k[0][2]);
    assert!((k[1][2] - r.k[1][2]).abs() < 0.01, "cy {}", k[1][2]);
    let d = c.lens.dist.to_array();
    for i in 0..5 {
        assert!(
            (d[i] - r.dist[i]).abs() < 1e-4,
            "dist[{i}] {} vs {}",
            d[i],
            r.dist[i]
        );
    }
    assert!((c.rms - r.rms).abs() < 1e-4, "rms {}", c.rms);
    for (a, b) in c.per_view_rms.iter().zip(&r.per_view_rms) {
        assert!((a - b).abs() < 1e-3, "per-view rms {a} vs {b}");
    }
    for (i, (a, b)) in c.std_dev_intrinsics.iter().zip(&r.std_dev).enumerate() {
        assert!(rel(*a, *b) < 1e-3, "std dev {i}: {a} vs {b}");
    }
}

#[test]
fn fixing_parameters_holds_them() {
    let (r, views) = opencv_views();
    let free = calibrate_camera(&views, [1280, 720], &Options::default()).unwrap();
    let opts = Options {
        fix_aspect_ratio: Some(1.0),
        fix_principal_point: true,
        fix_k3: true,
        zero_tangent: true,
        ..Default::default()
    };
    let c = calibrate_camera(&views, [1280, 720], &opts).unwrap();
    let k = c.lens.k;
    assert_eq!(k[0][0], k[1][1], "aspect ratio 1");
    assert_eq!(
        (k[0][2], k[1][2]),
        (639.5, 359.5),
        "principal point at the centre"
    );
    let d = c.lens.dist;
    assert_eq!((d.p1, d.p2, d.k3), (0.0, 0.0, 0.0));
    assert_eq!(c.std_dev_intrinsics[2], 0.0);
    assert_eq!(c.std_dev_intrinsics[8], 0.0);
    // Fewer free parameters fit no better, and still close (OpenCV's fit is 1.003 px).
    assert!(c.rms >= free.rms && c.rms < r.rms + 0.5, "rms {}", c.rms);
    assert!((k[0][0] - r.k[0][0]).abs() / r.k[0][0] < 0.02);
}

#[test]
fn too_few_views_and_bad_points_are_errors() {
    let (_, views) = opencv_views();
    let e = calibrate_camera(&views[..2], [1280, 720], &Options::default()).unwrap_err();
    assert!(e.to_string().contains("only 2 usable view"), "{e}");
    let mut short = views.clone();
    short[3].image.pop();
    let e = calibrate_camera(&short, [1280, 720], &Options::default()).unwrap_err();
    assert!(e.to_string().contains("view 3"), "{e}");
    let mut nan = views.clone();
    nan[1].image[5][0] = f64::NAN;
    let e = calibrate_camera(&nan, [1280, 720], &Options::default()).unwrap_err();
    assert!(e.to_string().contains("view 1"), "{e}");
    let e = calibrate_camera(&views, [0, 720], &Options::default()).unwrap_err();
    assert!(e.to_string().contains("image size"), "{e}");
}
