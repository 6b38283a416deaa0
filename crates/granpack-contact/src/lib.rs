//! granpack-contact (being built).
