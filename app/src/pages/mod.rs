//! One page per file; each page keeps its server functions beside it.

pub mod adjudicate;
pub mod home;
pub mod item;
pub mod login;
pub mod people;
pub mod results;
pub mod settings;
pub mod shop;
pub mod study;
pub mod upload;
