//! HTTP API tests: each test spawns the real server on a random port with a fresh database.

mod auth;
mod devices;
mod exercise_types;
mod exercises;
mod health;
mod helpers;
mod kinematics;
mod patients;
mod persistence;
mod simulations;
mod telemetry;
