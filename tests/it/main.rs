//! The integration tests, as one binary (one link of the library instead of one per file): one module per
//! feature, each with its own docs. `common` holds the helpers they share.

mod common;

mod anywhere;
mod architecture;
mod cli;
mod clinician;
mod design;
mod device_table;
mod devices;
mod drive_reduction;
mod fuzz;
mod gains;
mod hardening;
mod html_report;
mod imu;
mod imu_units;
mod inference;
mod inference_fit;
mod inference_study;
mod kinematics;
mod model_validation;
mod moment_arm_surface;
mod moment_arms;
mod open_anywhere;
mod optimize;
mod paper_claims;
mod patient;
mod population;
mod postures;
mod recordings;
mod robust_design;
mod schemas;
mod sensitivity;
mod sensor_cli;
mod sensor_study;
mod simd_parity;
mod spec_errors;
mod streaming;
mod sweep;
mod transfer;
mod tremor;
mod units;
mod validation;
