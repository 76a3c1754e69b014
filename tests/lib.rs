//! Shared test support lives in `api/helpers.rs`; this crate only hosts the test binaries.
