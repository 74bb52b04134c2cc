//! One page per file; each page keeps its server functions beside it.

pub mod home;
pub mod item;
