//! Scenarios: the model ([`model`]), parsing of TOML scenarios and TCGRE instance JSON with
//! errors that name file, line and field, validation, the SPEC section 7 generator, and the
//! built-in default scenario.
//!
//! **Invariant:** this crate does no I/O except reading the file it is asked to load.

pub mod model;
pub use model::*;
