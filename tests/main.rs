//! The one integration-test binary: each module drives the real library or binary.

mod common;
mod curation;
mod docs;
mod export;
mod fuzz;
mod paper;
mod pipeline;
mod quality;
mod reliability;
mod review;
mod score;
mod stages;
mod synth;
mod tui;
mod watch;
