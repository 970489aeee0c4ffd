//! The subcommands, one module each.

pub mod emission;
pub mod eval;
pub mod fit;
pub mod inspect;
pub mod mismatch;
pub mod query;
pub mod remote;
pub mod rgb_line;
pub mod texture;
