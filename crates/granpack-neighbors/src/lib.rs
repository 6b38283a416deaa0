//! granpack-neighbors (being built).
