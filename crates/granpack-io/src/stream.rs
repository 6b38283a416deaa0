//! Checkpoints written and read without a copy of the state or of its encoding (the encoded
//! bytes are ≈ 360 per grain, as large as the state itself), so that a restart of N grains
//! needs O(1) memory beside the state:
//! - writing encodes the payload twice with postcard, once into a digest (length and FNV-1a
//!   hash, for the header) and once straight into the file; the file is byte for byte the one
//!   [`crate::encode_checkpoint`] gives;
//! - reading checks the header, hashes the payload as it streams past, and only then decodes
//!   it from the file a chunk at a time; the errors are those of [`crate::decode_checkpoint`]
//!   on the file's bytes.

use crate::{
    Checkpoint, FNV_OFFSET, HEADER, IoError, check_header, checked, faults, fnv1a_extend,
    hash_mismatch, os, write_atomic_with,
};
use granpack_core::Rng;
use granpack_md::SimulationState;
use postcard::ser_flavors::Flavor;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::{BufReader, Read, Seek, SeekFrom, Write};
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

/// Read the checkpoint at `path` streamed (see the module docs).
pub fn read_checkpoint_streamed(path: &Path) -> Result<Checkpoint, IoError> {
    let mut f = std::fs::File::open(path).map_err(os(path))?;
    let size = f.metadata().map_err(os(path))?.len();
    let mut head = Vec::with_capacity(HEADER);
    (&mut f)
        .take(HEADER as u64)
        .read_to_end(&mut head)
        .map_err(os(path))?;
    let (len, hash) = check_header(&head, size.saturating_sub(HEADER as u64), path)?;
    let (mut h, mut seen) = (FNV_OFFSET, 0u64);
    let mut buf = vec![0u8; CHUNK];
    loop {
        let n = f.read(&mut buf).map_err(os(path))?;
        if n == 0 {
            break;
        }
        h = fnv1a_extend(h, &buf[..n]);
        seen += n as u64;
    }
    if seen != len || h != hash {
        // A file that changed under us is as corrupt as one that was written wrong.
        return Err(hash_mismatch(path));
    }
    f.seek(SeekFrom::Start(HEADER as u64)).map_err(os(path))?;
    // postcard keeps in this buffer only what it lends out (the metadata strings); its pages
    // are zero-filled on first touch, so the rest is never resident. Its length, the payload's,
    // is bounded by the file checked above.
    let mut lent = vec![0u8; len as usize];
    let reader = BufReader::with_capacity(CHUNK, f.take(len));
    let (ckpt, _): (Checkpoint, _) =
        postcard::from_io((reader, &mut lent[..])).map_err(|e| IoError::Corrupted {
            path: path.to_path_buf(),
            what: e.to_string(),
        })?;
    checked(ckpt, path)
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

    /// The streamed reader answers as the decoder of the file's bytes: the same checkpoint for
    /// a good file, the same error for a bad one (empty, short header, other magic, other
    /// version, truncated or extended payload, a flipped bit in the payload).
    #[test]
    fn streamed_reading_answers_as_decoding_the_bytes() {
        let good = encode_checkpoint(&checkpoint());
        let dir = std::env::temp_dir().join(format!("granpack-stream-read-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("r.ckpt");
        let mut cases: Vec<(&str, Vec<u8>)> = vec![
            ("good", good.clone()),
            ("empty", Vec::new()),
            ("short header", good[..20].to_vec()),
            ("other magic", [b"GRANPACX", &good[8..]].concat()),
            ("no payload", good[..HEADER].to_vec()),
            ("truncated", good[..good.len() - 1].to_vec()),
            ("extended", [&good[..], &[0u8]].concat()),
        ];
        let mut version = good.clone();
        version[8] ^= 1;
        cases.push(("other version", version));
        let mut flipped = good.clone();
        flipped[HEADER + 1000] ^= 4;
        cases.push(("flipped bit", flipped));
        for (what, bytes) in cases {
            std::fs::write(&path, &bytes).unwrap();
            let streamed = read_checkpoint(&path).map_err(|e| e.to_string());
            let decoded = crate::decode_checkpoint(&bytes, &path).map_err(|e| e.to_string());
            assert_eq!(streamed, decoded, "{what}");
            assert_eq!(streamed.is_ok(), what == "good", "{what}: {streamed:?}");
        }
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
