//! backstep
pub mod link;
