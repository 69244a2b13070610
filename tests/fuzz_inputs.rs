//! A bounded mutation fuzzer over the inputs a user hands magswarm: scene TOML, point CSVs and
//! the synthetic vision rig. Seeds are the committed corpus in tests/fuzz_corpus/; each case
//! mutates one (numbers swapped for NaN, infinities, huge, negative or zero values; tokens and
//! lines deleted, duplicated or swapped; bytes flipped) and feeds it to the parsers, and what
//! parses on to the physics (the field at a few points, a few CPU swarm steps). The property:
//! no panic, ever; every rejection is a typed error. A failing case prints its seed and input;
//! save the input into tests/fuzz_corpus/ so that it stays a regression case.
//!
//! Bounded: `MAGSWARM_FUZZ_CASES` cases (default 20,000) and at most `MAGSWARM_FUZZ_SECONDS`
//! (default 40) seconds, so CI runs it on every submission.

use crate::common;

use std::panic::{catch_unwind, AssertUnwindSafe};

use glam::DVec3;
use magswarm::io::points_csv::parse_points;
use magswarm::scene::Scene;
use magswarm::swarm::run::{CpuSwarm, SwarmSetup};

const NUMBERS: [&str; 14] = [
    "nan",
    "inf",
    "-inf",
    "1e300",
    "-1e300",
    "1e-300",
    "0",
    "-0.0",
    "-1",
    "1e9",
    "4294967296",
    "\"x\"",
    "[]",
    "18446744073709551616",
];

fn corpus() -> Vec<(String, String)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz_corpus");
    let mut out: Vec<(String, String)> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read_to_string(&p).unwrap(),
            )
        })
        .collect();
    out.sort();
    assert!(out.len() >= 5, "the corpus is missing");
    out
}

fn mutate(rng: &mut common::Rng, text: &str) -> String {
    let mut s = text.to_string();
    let rounds = 1 + (rng.next_u64() % 4) as usize;
    for _ in 0..rounds {
        let bytes = s.as_bytes();
        if bytes.is_empty() {
            return s;
        }
        match rng.next_u64() % 6 {
            // Replace a number by a hostile one.
            0 | 1 => {
                let starts: Vec<usize> = (0..bytes.len())
                    .filter(|&i| {
                        bytes[i].is_ascii_digit()
                            && (i == 0 || !bytes[i - 1].is_ascii_alphanumeric())
                    })
                    .collect();
                if let Some(&i) = starts.get((rng.next_u64() as usize) % starts.len().max(1)) {
                    let j = (i..bytes.len())
                        .find(|&j| !matches!(bytes[j], b'0'..=b'9' | b'.' | b'e' | b'-' | b'+'))
                        .unwrap_or(bytes.len());
                    let n = NUMBERS[(rng.next_u64() as usize) % NUMBERS.len()];
                    s = format!("{}{}{}", &s[..i], n, &s[j..]);
                }
            }
            // Delete, duplicate or swap lines.
            2 | 3 => {
                let mut lines: Vec<&str> = s.lines().collect();
                let i = (rng.next_u64() as usize) % lines.len().max(1);
                let j = (rng.next_u64() as usize) % lines.len().max(1);
                match rng.next_u64() % 3 {
                    0 => {
                        lines.remove(i);
                    }
                    1 => lines.insert(i, lines[j]),
                    _ => lines.swap(i, j),
                }
                s = lines.join("\n");
            }
            // Truncate.
            4 => {
                let mut cut = (rng.next_u64() as usize) % bytes.len();
                while !s.is_char_boundary(cut) {
                    cut -= 1;
                }
                s.truncate(cut);
            }
            // Flip a byte to another printable one.
            _ => {
                let i = (rng.next_u64() as usize) % bytes.len();
                let c = b" =[]{},.\"-#\n0aZ"[(rng.next_u64() as usize) % 15];
                let mut v = s.into_bytes();
                v[i] = c;
                s = String::from_utf8_lossy(&v).into_owned();
            }
        }
    }
    s
}

/// Everything a scene leads to, quickly: the field at a few points, and a few CPU swarm steps.
fn exercise_scene(text: &str) {
    let Ok(scene) = Scene::from_toml_str(text, "fuzz.toml") else {
        return;
    };
    for p in [
        DVec3::new(0.0, 0.0, 0.059),
        DVec3::new(0.01, 0.002, 0.03),
        DVec3::new(0.0, 0.0, 1e4),
    ] {
        let _ = scene.actuator.field(p);
    }
    if let Some(spec) = &scene.swarm {
        if spec.robot_count() > 2000 || spec.simulation.steps() == 0 {
            return;
        }
        let setup = SwarmSetup::new(spec, None);
        let mut cpu = CpuSwarm::new(&setup);
        cpu.advance(&scene.actuator, &setup, 3);
    }
}

#[test]
fn no_input_makes_magswarm_panic() {
    let cases: u64 = std::env::var("MAGSWARM_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20_000);
    let seconds: f64 = std::env::var("MAGSWARM_FUZZ_SECONDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(40.0);
    let seeds = corpus();
    let mut rng = common::Rng::fresh("no_input_makes_magswarm_panic");
    let t0 = std::time::Instant::now();
    // Keep the default panic message quiet: a panic is reported below with its input.
    std::panic::set_hook(Box::new(|_| {}));
    let mut done = 0u64;
    let mut parsed = 0u64;
    for case in 0..cases {
        if t0.elapsed().as_secs_f64() > seconds {
            break;
        }
        let (name, seed) = &seeds[(rng.next_u64() as usize) % seeds.len()];
        let input = if case < seeds.len() as u64 {
            seeds[case as usize].1.clone()
        } else {
            mutate(&mut rng, seed)
        };
        let result = catch_unwind(AssertUnwindSafe(|| {
            if name.ends_with(".csv") {
                parse_points(&input, "fuzz.csv").is_ok()
            } else if name.starts_with("rig_") {
                magswarm::vision::files::parse_synthetic(&input, "fuzz.toml").is_ok()
            } else {
                let ok = Scene::from_toml_str(&input, "fuzz.toml").is_ok();
                exercise_scene(&input);
                ok
            }
        }));
        match result {
            Ok(ok) => parsed += u64::from(ok),
            Err(_) => {
                let _ = std::panic::take_hook();
                panic!(
                    "case {case} (mutated from {name}) panicked; input:\n{input}\n--- end of input"
                );
            }
        }
        done += 1;
    }
    let _ = std::panic::take_hook();
    println!(
        "fuzz: {done} cases in {:.1} s, {parsed} accepted, {} rejected with errors, no panic",
        t0.elapsed().as_secs_f64(),
        done - parsed
    );
    assert!(done >= seeds.len() as u64);
}
