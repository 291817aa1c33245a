//! Phase timings of calibrate_camera on OpenCV's corners (development aid).
#[path = "../tests/calib_ref/mod.rs"]
mod calib_ref;
#[path = "../tests/common/mod.rs"]
mod common;
use birdseye::calib::intrinsics::{calibrate_camera, Options, View};
use birdseye::calib::Pattern;
fn main() {
    let r = calib_ref::udacity();
    let obj = Pattern::new(9, 6).unwrap().object_points(1.0);
    let views: Vec<View> = r
        .images
        .iter()
        .filter(|i| i.found)
        .map(|i| View {
            object: obj.clone(),
            image: i.subpix.clone(),
        })
        .collect();
    for _ in 0..3 {
        let t = std::time::Instant::now();
        let c = calibrate_camera(&views, [1280, 720], &Options::default()).unwrap();
        println!(
            "total {:.2} ms, iters {}",
            t.elapsed().as_secs_f64() * 1e3,
            c.iterations
        );
    }
}
