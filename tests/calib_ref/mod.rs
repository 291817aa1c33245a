//! Reading OpenCV's reference calibration (udacity_calibration.json) for the calib tests.
#![allow(dead_code)]

use std::path::PathBuf;

use serde_json::Value;

pub struct RefImage {
    pub path: PathBuf,
    pub name: String,
    pub found: bool,
    pub size: [u32; 2],
    pub raw: Vec<[f64; 2]>,
    pub subpix: Vec<[f64; 2]>,
}

pub struct RefCalibration {
    pub k: [[f64; 3]; 3],
    pub dist: [f64; 5],
    pub rms: f64,
    pub per_view_rms: Vec<f64>,
    pub std_dev: Vec<f64>,
    pub images: Vec<RefImage>,
}

fn f(v: &Value) -> f64 {
    v.as_f64().expect("number")
}

fn pts(v: &Value) -> Vec<[f64; 2]> {
    v.as_array()
        .map(|a| a.iter().map(|p| [f(&p[0]), f(&p[1])]).collect())
        .unwrap_or_default()
}

pub fn udacity() -> RefCalibration {
    let path = crate::common::opencv_ref("udacity_calibration.json");
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&path).expect("read reference"))
        .expect("parse reference");
    let mut k = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            k[r][c] = f(&v["camera_matrix"][r][c]);
        }
    }
    let mut dist = [0.0; 5];
    for i in 0..5 {
        dist[i] = f(&v["dist_coeffs_k1k2p1p2k3"][i]);
    }
    let images = v["per_image"]
        .as_array()
        .expect("per_image")
        .iter()
        .map(|p| {
            let file = p["file"].as_str().expect("file");
            RefImage {
                path: crate::common::data_dir().join(file),
                name: file.rsplit('/').next().unwrap_or(file).to_string(),
                found: p["found"].as_bool().expect("found"),
                size: [
                    p["width"].as_u64().expect("width") as u32,
                    p["height"].as_u64().expect("height") as u32,
                ],
                raw: pts(&p["corners_raw"]),
                subpix: pts(&p["corners_subpix"]),
            }
        })
        .collect();
    RefCalibration {
        k,
        dist,
        rms: f(&v["rms"]),
        per_view_rms: v["per_view_rms"]
            .as_array()
            .expect("pvr")
            .iter()
            .map(f)
            .collect(),
        std_dev: v["std_dev_intrinsics_fx_fy_cx_cy_k1_k2_p1_p2_k3"]
            .as_array()
            .expect("sd")
            .iter()
            .map(f)
            .collect(),
        images,
    }
}
pub mod synth;
