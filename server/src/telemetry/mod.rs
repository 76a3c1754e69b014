//! Samples from a device loop to their two consumers: WebSocket clients (decimated,
//! batched, lossy for slow clients) and SQLite (every sample, in packed chunks).

pub mod codec;
pub mod csv;
pub mod pump;
pub mod recorder;
pub mod safety_text;
pub mod ws;
