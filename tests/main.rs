//! The one integration-test binary: each module drives the real library or binary.

mod common;
mod paper;
mod pipeline;
mod quality;
mod score;
mod synth;
mod watch;
