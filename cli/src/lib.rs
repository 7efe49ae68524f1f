//! heliwind-cli's library: the parts of the `heliwind` commands that are computations with unit
//! tests of their own rather than plumbing tested as processes.

pub mod calibrate;
