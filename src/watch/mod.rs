//! Capture-machine mode's core: [`inbox`] decides which files make a capture and when it is
//! complete, [`scheduler`] which capture runs when, [`ledger`] remembers what was processed so
//! nothing runs twice. None of them reads the clock, and only the ledger touches a file (its
//! own); `runtime::watch` is the imperative loop around them.

pub mod inbox;
pub mod ledger;
pub mod scheduler;

pub use scheduler::{Scheduler, StopLevel};
