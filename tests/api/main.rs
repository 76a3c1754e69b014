//! HTTP API tests: each test spawns the real server on a random port with a fresh database.

mod auth;
mod characterization;
mod devices;
mod exercise_types;
mod exercises;
mod health;
mod helpers;
mod kinematics;
mod patients;
mod persistence;
mod reports;
mod simulations;
mod telemetry;
