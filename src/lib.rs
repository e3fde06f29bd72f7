//! backstep
