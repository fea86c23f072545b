//! Capture-machine mode's pure core: [`inbox`] decides which files make a capture and when it
//! is complete, [`ledger`] remembers what was processed so nothing runs twice. Neither touches
//! the file system or the clock; `runtime::watch` is the imperative loop around them.

pub mod inbox;
pub mod ledger;
