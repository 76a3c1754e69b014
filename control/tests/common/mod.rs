//! Helpers shared by the control core's integration tests.

// Each test binary compiles this module and uses a part of it.
#![allow(dead_code)]

pub mod limb;
pub mod run;
