//! HTTP API tests: each test spawns the real server on a random port with a fresh database.

mod access_matrix;
mod auth;
mod backup;
mod bench_smoke;
mod binary;
mod characterization;
mod crash;
mod deadman;
mod devices;
mod exercise_types;
mod exercises;
mod faults;
mod health;
mod helpers;
mod kinematics;
mod patient_edit;
mod patients;
mod persistence;
mod reports;
mod retention;
mod security;
mod simulations;
mod storage;
mod telemetry;
mod tls;
