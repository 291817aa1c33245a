// Temporary study: prints calibration error figures vs noise.
use birdseye::camera::{Distortion, Lens};
use birdseye::scene::rng::Rng;
use birdseye::scene::synth::{self, Scene};
use birdseye::scene::vp_calibration::{calibrate_lines, calibrate_pooled, Estimator, LineSet};
use birdseye::scene::{Pose, RoadCamera};

fn study(name: &str, cam: &RoadCamera, w: u32, h: u32) {
    let scene = Scene::highway();
    let t = synth::truth(cam, &scene, w, h).unwrap();
    let ls = t.line_set();
    println!(
        "{name}: {} road, {} vertical lines; vvp {:?}",
        ls.road.len(),
        ls.vertical.len(),
        t.vertical_vanishing_point
    );
    let [r0, t0, p0] = cam.pose.degrees();
    let f0 = cam.lens.fx();
    let pp = Some((cam.lens.cx(), cam.lens.cy()));
    for &sigma in &[0.0, 0.25, 0.5, 1.0, 2.0] {
        let mut rng = Rng::new(42);
        let mut errs = vec![];
        let mut frames = vec![];
        let mut fails = 0;
        for _ in 0..200 {
            let l = LineSet {
                image_size: [w, h],
                road: synth::jitter(&ls.road, sigma, &mut rng),
                vertical: synth::jitter(&ls.vertical, sigma, &mut rng),
            };
            frames.push(l.clone());
            match calibrate_lines(&l, pp, 1.28, None, &Estimator::LeastSquares) {
                Ok(c) => {
                    let [r, tt, p] = c.pose.degrees();
                    errs.push([(c.focal - f0) / f0 * 100.0, r - r0, tt - t0, p - p0]);
                }
                Err(_) => fails += 1,
            }
        }
        let rms =
            |k: usize| (errs.iter().map(|e| e[k] * e[k]).sum::<f64>() / errs.len() as f64).sqrt();
        let pooled =
            calibrate_pooled(&frames[..20], pp, 1.28, None, &Estimator::LeastSquares).unwrap();
        let [r, tt, p] = pooled.pose.degrees();
        println!("  sigma {sigma}: rms f {:.3}% roll {:.4} tilt {:.4} pan {:.4} deg, fails {fails}; pooled20 f {:.3}% {:.4} {:.4} {:.4}", rms(0), rms(1), rms(2), rms(3),
            (pooled.focal - f0) / f0 * 100.0, r - r0, tt - t0, p - p0);
        // known focal
        let l = &frames[0];
        let c = calibrate_lines(l, pp, 1.28, Some(f0), &Estimator::LeastSquares).unwrap();
        let [r, tt, p] = c.pose.degrees();
        println!("    known f: {:.4} {:.4} {:.4}", r - r0, tt - t0, p - p0);
    }
}

#[test]
fn study_figures() {
    let paper = RoadCamera::pinhole(
        2244.18,
        319.5,
        239.5,
        Pose::from_degrees(-1.899, -0.672, 2.424, 1.28),
    )
    .unwrap();
    study("paper", &paper, 640, 480);
    let lens = Lens::new(
        [[650.0, 0.0, 639.5], [0.0, 650.0, 359.5], [0.0, 0.0, 1.0]],
        Distortion {
            k1: -0.25,
            k2: 0.06,
            p1: 0.0,
            p2: 0.0,
            k3: 0.0,
        },
    )
    .unwrap();
    let wide = RoadCamera::new(lens, Pose::from_degrees(1.2, 6.0, -1.5, 1.28)).unwrap();
    study("wide", &wide, 1280, 720);
}
