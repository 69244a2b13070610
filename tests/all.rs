//! The integration tests, one binary: every file beside this one is a module of it, so that
//! CI builds and links one test executable instead of 28, and the test harness runs all the
//! tests side by side on every core instead of one file after another (docs/testing.md).
//! One file's tests: `cargo test --test all cli_field::` (the module's name, then `::`).

mod common;

mod cli;
mod cli_bounds;
mod cli_calibrate;
mod cli_calibrate_models;
mod cli_field;
mod cli_field_batch;
mod cli_folder_lock;
mod cli_pipeline_cache;
mod cli_reliability;
mod cli_resume;
mod cli_steer;
mod cli_steer_track;
mod cli_swarm;
mod cli_sweep;
mod default_scene;
mod engine_layer;
mod far_field_accuracy;
mod field_tiles;
mod figures;
mod force_laws;
mod fuzz_inputs;
mod gpu_derive;
mod gpu_field;
mod gpu_layout;
mod gpu_skips;
mod library_rules;
mod magpylib_reference;
mod physics_invariants;
mod scene_files;
mod steering;
mod steering_segments;
mod steering_tiles;
mod steering_track;
mod swarm_dynamics;
mod swarm_fused;
mod swarm_fused_tiles;
mod swarm_scene;
mod swarm_tiles;
mod sweep_batch;
mod vision_calibration;
mod vision_corners;
mod vision_distortion;
mod vision_images;
mod vision_precision;
