//! granpack-moduli (being built).
