//! sumie turns a sumi-e painting (a video of it being painted and a scan) into a 2.5D plant.
//!
//! - [`scene`]: the session folder's types, shared by every layer; [`timing`]: its arrival map.
//! - [`synth`]: synthetic captures with exact ground truth ([`synth::truth`]).
//! - [`pipeline`]: the automated pipeline from video + scan to elements.
//! - [`review`]: the review TUI's pure state machine, keymap and views.
//! - [`export`]: a session's elements as a Blender scene and a glTF scene, and composed scenes.
//! - [`score`]: compares a session folder against a synthetic capture's truth.
//! - [`watch`]: capture-machine mode's pure core (which files make a capture, the ledger).
//! - [`layout`]: every name sumie gives a file on disk; [`publish`]: writes never seen half
//!   done (atomic files and folders), which a full disk cannot corrupt.
//! - [`budget`]: pixel budgets checked from headers before any decode.
//! - [`confine`]: the paths a session folder names stay inside it.
//! - [`cli`] parses the command line; [`runtime`] is the imperative shell that carries it out.

pub mod budget;
pub mod cli;
pub mod confine;
pub mod export;
pub mod layout;
pub mod pipeline;
pub mod publish;
pub mod review;
pub mod runtime;
pub mod scene;
pub mod score;
pub mod stages;
pub mod synth;
pub mod timing;
pub mod watch;
