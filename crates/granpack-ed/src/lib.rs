//! granpack-ed (being built).
