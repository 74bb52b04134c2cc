//! Studies in the workbench database: the import transaction lives in `app::import` (the live
//! shop's "turn this conversation into a study" calls it from a server function); the command
//! line and the upload form reach it through these names.

pub use app::import::*;
