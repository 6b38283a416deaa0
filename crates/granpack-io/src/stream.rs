//! Checkpoints written without a copy of the state or of its encoding: the payload is encoded
//! twice by postcard, once into a digest (length and FNV-1a hash, for the header) and once
//! straight into the file, so that writing a state of N grains needs O(1) memory beside it
//! (the encoded bytes are ≈ 360 per grain, as large as the state itself). The file is byte for
//! byte the one [`crate::encode_checkpoint`] gives.

use crate::{Checkpoint, IoError, faults, write_atomic_with};
use granpack_core::Rng;
use granpack_md::SimulationState;
use postcard::ser_flavors::Flavor;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

/// A checkpoint's parts by reference, encoded exactly as [`Checkpoint`] (same fields in the
/// same order; postcard writes a reference as the value).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CheckpointRef<'a> {
    /// The MD state.
    pub state: &'a SimulationState,
    /// The random stream.
    pub rng: &'a Rng,
    /// Metadata as key/value strings.
    pub meta: &'a BTreeMap<String, String>,
}

impl Checkpoint {
    /// The checkpoint by reference.
    pub fn as_ref(&self) -> CheckpointRef<'_> {
        CheckpointRef {
            state: &self.state,
            rng: &self.rng,
            meta: &self.meta,
        }
    }
}

/// Write a checkpoint of `state`, `rng` and `meta` atomically without copying the state (see
/// the module docs); the same file as [`crate::write_checkpoint`] of the owned parts.
pub fn write_state(
    path: &Path,
    state: &SimulationState,
    rng: &Rng,
    meta: &BTreeMap<String, String>,
) -> Result<(), IoError> {
    write_checkpoint_ref(path, CheckpointRef { state, rng, meta })
}

/// Write `ckpt` atomically, streamed (see the module docs).
pub fn write_checkpoint_ref(path: &Path, ckpt: CheckpointRef) -> Result<(), IoError> {
    let (len, hash) = postcard::serialize_with_flavor(&ckpt, Digest::default())
        .expect("postcard encoding of plain data into a digest cannot fail");
    write_atomic_with(path, |f| {
        faults::write_all(f, &crate::header(len, hash))?;
        let mut out = Chunks {
            w: f,
            buf: Vec::with_capacity(CHUNK),
            error: None,
        };
        let encoded = ckpt.serialize(&mut postcard::Serializer { output: &mut out });
        match (encoded, out.error.take()) {
            (_, Some(e)) => Err(e),
            (Err(e), None) => Err(std::io::Error::other(e)),
            (Ok(()), None) => out.flush(),
        }
    })
}

/// Bytes per write of the streamed payload.
const CHUNK: usize = 1 << 16;

/// A postcard flavor that keeps only the length and the FNV-1a hash of what it is given.
struct Digest {
    len: u64,
    hash: u64,
}

impl Default for Digest {
    fn default() -> Self {
        Self {
            len: 0,
            hash: crate::FNV_OFFSET,
        }
    }
}

impl Flavor for Digest {
    type Output = (u64, u64);

    fn try_push(&mut self, b: u8) -> postcard::Result<()> {
        self.try_extend(&[b])
    }

    fn try_extend(&mut self, data: &[u8]) -> postcard::Result<()> {
        self.len += data.len() as u64;
        self.hash = crate::fnv1a_extend(self.hash, data);
        Ok(())
    }

    fn finalize(self) -> postcard::Result<(u64, u64)> {
        Ok((self.len, self.hash))
    }
}

/// A postcard flavor that writes to `w` in chunks (through the fault budget of
/// [`faults::write_all`]); the first write error is kept and stops the encoding.
struct Chunks<'a, W: Write> {
    w: &'a mut W,
    buf: Vec<u8>,
    error: Option<std::io::Error>,
}

impl<W: Write> Chunks<'_, W> {
    fn flush(&mut self) -> std::io::Result<()> {
        let r = faults::write_all(self.w, &self.buf);
        self.buf.clear();
        r
    }

    fn spill(&mut self) -> postcard::Result<()> {
        if self.buf.len() >= CHUNK
            && let Err(e) = self.flush()
        {
            self.error = Some(e);
            return Err(postcard::Error::SerializeBufferFull);
        }
        Ok(())
    }
}

impl<W: Write> Flavor for &mut Chunks<'_, W> {
    type Output = ();

    fn try_push(&mut self, b: u8) -> postcard::Result<()> {
        self.buf.push(b);
        self.spill()
    }

    fn try_extend(&mut self, data: &[u8]) -> postcard::Result<()> {
        self.buf.extend_from_slice(data);
        self.spill()
    }

    fn finalize(self) -> postcard::Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{encode_checkpoint, faults, read_checkpoint};
    use glam::DVec3;
    use granpack_core::{Cell, Grains, Material};
    use granpack_md::{MdParams, Simulation, StressTarget};

    fn checkpoint() -> Checkpoint {
        let m = Material::default();
        let pos: Vec<DVec3> = (0..1000)
            .map(|i| {
                let (x, y, z) = (i % 10, (i / 10) % 10, i / 100);
                DVec3::new(x as f64, y as f64, z as f64) * 0.999e-3 + DVec3::splat(0.3e-3)
            })
            .collect();
        let grains = Grains::at_rest(pos, vec![0.5e-3; 1000], &m);
        let sim = Simulation::new(
            Cell::new(DVec3::splat(9.99e-3)),
            grains,
            MdParams::default(),
            StressTarget::isotropic(1e4),
        )
        .unwrap();
        let mut meta = BTreeMap::new();
        meta.insert("protocol".into(), "A".into());
        Checkpoint {
            state: sim.state().clone(),
            rng: Rng::new(7),
            meta,
        }
    }

    /// The streamed file is the encoder's bytes, for a payload of several chunks, and reads
    /// back equal.
    #[test]
    fn streamed_checkpoint_is_the_encoded_one_byte_for_byte() {
        let ckpt = checkpoint();
        let want = encode_checkpoint(&ckpt);
        assert!(want.len() > 2 * CHUNK, "{}", want.len());
        let dir = std::env::temp_dir().join(format!("granpack-stream-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("s.ckpt");
        write_state(&path, &ckpt.state, &ckpt.rng, &ckpt.meta).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), want);
        assert_eq!(read_checkpoint(&path).unwrap(), ckpt);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A full disk in the middle of the payload: an error naming the file, the previous
    /// checkpoint intact, no temporary left.
    #[test]
    fn a_full_disk_mid_stream_keeps_the_previous_checkpoint() {
        let ckpt = checkpoint();
        let dir = std::env::temp_dir().join(format!("granpack-stream-full-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("s.ckpt");
        std::fs::write(&path, b"previous").unwrap();
        faults::fail_writes_after(Some(CHUNK as u64 + 100));
        let e = write_checkpoint_ref(&path, ckpt.as_ref()).unwrap_err();
        faults::fail_writes_after(None);
        assert!(matches!(e, IoError::Write { .. }), "{e}");
        assert!(e.to_string().contains("s.ckpt"), "{e}");
        assert_eq!(std::fs::read(&path).unwrap(), b"previous");
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
