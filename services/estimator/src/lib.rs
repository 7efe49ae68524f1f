//! placeholder
pub mod model;
pub mod ukf;
