//! granpack-md (being built).
