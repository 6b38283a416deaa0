//! granpack-io (being built).
