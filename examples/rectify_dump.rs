//! Dumps stereoRectify inputs and outputs for a one-off comparison with cv2.
use birdseye::calib::model::rodrigues;
use birdseye::calib::stereo::{stereo_rectify, StereoCalibration};
use birdseye::camera::{Distortion, Lens};
fn main() {
    let l = Lens::new(
        [[720.0, 0.0, 405.0], [0.0, 718.0, 296.0], [0.0, 0.0, 1.0]],
        Distortion {
            k1: -0.21,
            k2: 0.06,
            p1: 0.0008,
            p2: -0.0004,
            k3: 0.0,
        },
    )
    .unwrap();
    let r = Lens::new(
        [[705.0, 0.0, 392.0], [0.0, 704.0, 303.0], [0.0, 0.0, 1.0]],
        Distortion {
            k1: -0.18,
            k2: 0.03,
            p1: -0.0005,
            p2: 0.0006,
            k3: 0.0,
        },
    )
    .unwrap();
    let rm = rodrigues(&[0.012, -0.035, 0.008]);
    let mut ra = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            ra[i][j] = rm[(i, j)];
        }
    }
    let s = StereoCalibration {
        left: l,
        right: r,
        image_size: [800, 600],
        r: ra,
        t: [-0.12, 0.004, 0.002],
        e: ra,
        f: ra,
        rms: 0.0,
        per_view_rms: vec![],
        left_poses: vec![],
    };
    for alpha in [-1.0, 0.0, 1.0, 0.5] {
        let x = stereo_rectify(&s, alpha).unwrap();
        println!(
            "{}",
            serde_json::json!({"alpha": alpha, "R": ra, "R1": x.r1, "R2": x.r2, "P1": x.p1, "P2": x.p2, "Q": x.q, "roi1": x.roi1, "roi2": x.roi2})
        );
    }
}
