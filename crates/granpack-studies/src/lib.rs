//! The studies behind granpack's documentation, as a library that `cargo xtask` (a thin layer
//! of commands) calls: each study is a plan (plain data with the defaults the docs report), the
//! runs that produce its raw records, and an error type of its own. The analysis of the records
//! (aggregation, tables, charts, the markdown reports) lives in `granpack-report`, so that a
//! report can be regenerated from committed raw records without running anything.

pub mod cost;
pub mod peers;
pub mod protocol_d;
pub mod scale;
pub mod speed_accuracy;
pub mod stability;
