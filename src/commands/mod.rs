//! The subcommands' logic, independent of argument parsing: each takes a validated request and
//! returns what it did, so the binary only parses, prints and maps errors to exit codes.

pub mod accuracy;
pub mod check;
pub mod dataset;
pub mod merge;
pub mod pile;
pub mod render;
pub mod reproduce;
pub mod run;
pub mod sweep;
