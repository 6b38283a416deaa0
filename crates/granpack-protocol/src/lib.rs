//! granpack-protocol (being built).
