#[path = "../tests/calib_ref/mod.rs"]
mod calib_ref;
#[path = "../tests/common/mod.rs"]
mod common;
use birdseye::calib::chessboard::*;
use birdseye::calib::Pattern;
fn main() {
    let r = calib_ref::udacity();
    let pat = Pattern::new(9, 6).unwrap();
    let mut total = 0.0;
    for im in r.images.iter() {
        let g = birdseye::Gray8::load(&im.path).unwrap();
        let t = std::time::Instant::now();
        let res = find_chessboard(&g, pat, &DetectParams::default());
        let ms = t.elapsed().as_secs_f64() * 1e3;
        total += ms;
        match res {
            Ok(c) => {
                if im.found {
                    let d: Vec<f64> = c
                        .iter()
                        .zip(&im.subpix)
                        .map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt())
                        .collect();
                    let mean = d.iter().sum::<f64>() / d.len() as f64;
                    let max = d.iter().cloned().fold(0.0, f64::max);
                    if max > 1.0 {
                        for (k, (a, b)) in c.iter().zip(&im.subpix).enumerate() {
                            if ((a[0] - b[0]).abs() + (a[1] - b[1]).abs()) > 1.0 {
                                println!(
                                    "  corner {k}: ours {:?} opencv {:?} raw {:?}",
                                    a, b, im.raw[k]
                                );
                            }
                        }
                    }
                    println!("{} ok {:.1}ms mean {:.4} max {:.4}", im.name, ms, mean, max);
                } else {
                    println!(
                        "{} FOUND but opencv rejects; c0 {:?} c8 {:?} c45 {:?} c53 {:?}",
                        im.name, c[0], c[8], c[45], c[53]
                    );
                }
            }
            Err(e) => println!(
                "{} rejected ({}) {:.1}ms opencv found={}",
                im.name, e, ms, im.found
            ),
        }
    }
    println!("total {total:.1} ms");
}
#[allow(dead_code)]
fn unused() {}
