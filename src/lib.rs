//! # granpack
//!
//! A toolkit for the mechanics of granular packings. This facade re-exports the crates:
//! [`core`] (cell, grains, material), [`neighbors`], [`contact`] (Hertz–Mindlin law),
//! [`md`] (stress-controlled molecular dynamics), [`ed`] (event-driven hard spheres),
//! [`moduli`] (stiffness-matrix elastic moduli), [`protocol`] (the paper's procedures) and
//! [`io`] (checkpoints, records, exchange formats).

pub use granpack_contact as contact;
pub use granpack_core as core;
pub use granpack_ed as ed;
pub use granpack_io as io;
pub use granpack_md as md;
pub use granpack_moduli as moduli;
pub use granpack_neighbors as neighbors;
pub use granpack_protocol as protocol;
