//! Helpers shared by the integration tests: the magpylib fixture reader.

#![allow(dead_code)]

use glam::{DMat3, DQuat, DVec3};
use magswarm::physics::{Actuator, CuboidMagnet};
use serde_json::Value;

/// One fixture point.
pub struct FixturePoint {
    pub kind: String,
    pub p: DVec3,
    pub b: DVec3,
    pub distance_sizes: f64,
    pub inside: bool,
    /// Rows i = B_i, columns k = d/dx_k, as a DMat3 with column k = dB/dx_k.
    pub jacobian_fd: Option<DMat3>,
}

/// One fixture case: a magnet set and its points.
pub struct FixtureCase {
    pub name: String,
    pub size: f64,
    pub actuator: Actuator,
    pub points: Vec<FixturePoint>,
}

fn v3(v: &Value) -> DVec3 {
    let a: Vec<f64> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    DVec3::new(a[0], a[1], a[2])
}

/// Loads `tests/fixtures/magpylib_cuboids.json` (made by `tools/make_fixtures.py`).
pub fn load_fixtures() -> Vec<FixtureCase> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/magpylib_cuboids.json");
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    doc["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let magnets = c["magnets"]
                .as_array()
                .unwrap()
                .iter()
                .map(|m| {
                    let q: Vec<f64> = m["quaternion"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|x| x.as_f64().unwrap())
                        .collect();
                    CuboidMagnet {
                        dimension: v3(&m["dimension"]),
                        polarization: v3(&m["polarization"]),
                        position: v3(&m["position"]),
                        orientation: DQuat::from_xyzw(q[0], q[1], q[2], q[3]).normalize(),
                    }
                })
                .collect();
            let points = c["points"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| FixturePoint {
                    kind: p["kind"].as_str().unwrap().to_string(),
                    p: v3(&p["p"]),
                    b: v3(&p["b"]),
                    distance_sizes: p["distance_sizes"].as_f64().unwrap(),
                    inside: p["inside"].as_bool().unwrap(),
                    jacobian_fd: p.get("jacobian_fd").map(|j| {
                        let rows: Vec<DVec3> = j.as_array().unwrap().iter().map(v3).collect();
                        DMat3::from_cols(rows[0], rows[1], rows[2]).transpose()
                    }),
                })
                .collect();
            FixtureCase {
                name: c["name"].as_str().unwrap().to_string(),
                size: c["size"].as_f64().unwrap(),
                actuator: Actuator { magnets },
                points,
            }
        })
        .collect()
}

/// Frobenius norm.
pub fn fro(m: DMat3) -> f64 {
    (m.x_axis.length_squared() + m.y_axis.length_squared() + m.z_axis.length_squared()).sqrt()
}
