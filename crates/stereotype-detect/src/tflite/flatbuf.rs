//! A minimal, bounds-checked reader for the FlatBuffers binary format (the subset TFLite uses:
//! tables with vtables, offsets, vectors of scalars/tables, strings, unions).
//!
//! Layout rules (FlatBuffers "internals" documentation): the buffer starts with a `u32` offset
//! to the root table; a table starts with an `i32` back-offset to its vtable; a vtable is
//! `u16 vtable_bytes, u16 table_bytes, u16 field_offset[…]`, a zero field offset meaning "absent,
//! use the default"; reference fields hold a `u32` forward offset relative to the field itself;
//! a vector is a `u32` length followed by its elements. Everything is little-endian.
//!
//! Every read returns `None` when it would leave the buffer, so a truncated or hostile file is
//! reported as malformed instead of panicking.

/// A table inside a flatbuffer.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Table<'a> {
    buf: &'a [u8],
    pos: usize,
    vtable: usize,
    vtable_len: usize,
}

/// A vector of 4-byte offsets to tables.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TableVec<'a> {
    buf: &'a [u8],
    start: usize,
    len: usize,
}

fn u16_at(buf: &[u8], pos: usize) -> Option<u16> {
    let b = buf.get(pos..pos.checked_add(2)?)?;
    Some(u16::from_le_bytes([b[0], b[1]]))
}

fn u32_at(buf: &[u8], pos: usize) -> Option<u32> {
    let b = buf.get(pos..pos.checked_add(4)?)?;
    Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}

/// Follows a `u32` forward offset stored at `pos`.
fn deref(buf: &[u8], pos: usize) -> Option<usize> {
    pos.checked_add(u32_at(buf, pos)? as usize)
}

impl<'a> Table<'a> {
    /// The root table of `buf`.
    pub(crate) fn root(buf: &'a [u8]) -> Option<Self> {
        Self::at(buf, deref(buf, 0)?)
    }

    fn at(buf: &'a [u8], pos: usize) -> Option<Self> {
        let soff = u32_at(buf, pos)? as i32;
        let vtable = usize::try_from(pos as i64 - i64::from(soff)).ok()?;
        let vtable_len = usize::from(u16_at(buf, vtable)?);
        if vtable_len < 4 || vtable.checked_add(vtable_len)? > buf.len() {
            return None;
        }
        Some(Self {
            buf,
            pos,
            vtable,
            vtable_len,
        })
    }

    /// Absolute position of field `index`, `None` when absent.
    fn field(&self, index: usize) -> Option<usize> {
        let slot = 4 + 2 * index;
        if slot + 2 > self.vtable_len {
            return None;
        }
        let off = u16_at(self.buf, self.vtable + slot)?;
        (off != 0).then(|| self.pos + usize::from(off))
    }

    /// Whether field `index` is present.
    pub(crate) fn has(&self, index: usize) -> bool {
        self.field(index).is_some()
    }

    /// A `u8`/`bool`/`byte` scalar, `default` when absent; `None` when out of the buffer.
    pub(crate) fn u8(&self, index: usize, default: u8) -> Option<u8> {
        match self.field(index) {
            None => Some(default),
            Some(p) => self.buf.get(p).copied(),
        }
    }

    /// An `i32`/`int` scalar.
    pub(crate) fn i32(&self, index: usize, default: i32) -> Option<i32> {
        match self.field(index) {
            None => Some(default),
            Some(p) => u32_at(self.buf, p).map(|v| v as i32),
        }
    }

    /// A `u32`/`uint` scalar.
    pub(crate) fn u32(&self, index: usize, default: u32) -> Option<u32> {
        match self.field(index) {
            None => Some(default),
            Some(p) => u32_at(self.buf, p),
        }
    }

    /// A sub-table (`Ok(None)` when absent, `Err(())` when malformed).
    pub(crate) fn table(&self, index: usize) -> Result<Option<Table<'a>>, ()> {
        match self.field(index) {
            None => Ok(None),
            Some(p) => {
                let t = deref(self.buf, p).and_then(|q| Table::at(self.buf, q));
                t.map(Some).ok_or(())
            }
        }
    }

    /// `(start, len)` of a vector field: the position of its first element and its length.
    fn vector(&self, index: usize, elem: usize) -> Result<Option<(usize, usize)>, ()> {
        let Some(p) = self.field(index) else {
            return Ok(None);
        };
        let v = deref(self.buf, p).ok_or(())?;
        let len = u32_at(self.buf, v).ok_or(())? as usize;
        let start = v + 4;
        let end = len
            .checked_mul(elem)
            .and_then(|b| start.checked_add(b))
            .ok_or(())?;
        if end > self.buf.len() {
            return Err(());
        }
        Ok(Some((start, len)))
    }

    /// A `[ubyte]` vector as a byte slice (empty when absent).
    pub(crate) fn bytes(&self, index: usize) -> Result<&'a [u8], ()> {
        Ok(match self.vector(index, 1)? {
            None => &[],
            Some((s, n)) => &self.buf[s..s + n],
        })
    }

    /// A `[int]` vector (empty when absent).
    pub(crate) fn i32s(&self, index: usize) -> Result<Vec<i32>, ()> {
        Ok(match self.vector(index, 4)? {
            None => Vec::new(),
            Some((s, n)) => self.buf[s..s + 4 * n]
                .chunks_exact(4)
                .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect(),
        })
    }

    /// A `string` field (lossy UTF-8; empty when absent).
    pub(crate) fn string(&self, index: usize) -> Result<String, ()> {
        Ok(String::from_utf8_lossy(self.bytes(index)?).into_owned())
    }

    /// A `[Table]` vector (empty when absent).
    pub(crate) fn tables(&self, index: usize) -> Result<TableVec<'a>, ()> {
        Ok(match self.vector(index, 4)? {
            None => TableVec {
                buf: self.buf,
                start: 0,
                len: 0,
            },
            Some((start, len)) => TableVec {
                buf: self.buf,
                start,
                len,
            },
        })
    }
}

impl<'a> TableVec<'a> {
    /// Number of elements.
    pub(crate) fn len(&self) -> usize {
        self.len
    }

    /// Element `i` (`None` when out of range or malformed).
    pub(crate) fn get(&self, i: usize) -> Option<Table<'a>> {
        if i >= self.len {
            return None;
        }
        let p = self.start + 4 * i;
        Table::at(self.buf, deref(self.buf, p)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-assembled buffer: root table with an i32 field 0 = 7, field 1 absent, and a
    /// `[int]` vector in field 2 = [3, -4].
    fn sample() -> Vec<u8> {
        let mut b = Vec::new();
        b.extend_from_slice(&16u32.to_le_bytes()); // 0: root offset → table at 16
        for v in [10u16, 12, 4, 0, 8, 0] {
            b.extend_from_slice(&v.to_le_bytes()); // 4..16: vtable (len, size, f0, f1, f2), pad
        }
        b.extend_from_slice(&12i32.to_le_bytes()); // 16: soffset → vtable at 4
        b.extend_from_slice(&7i32.to_le_bytes()); // 20: field 0
        b.extend_from_slice(&4u32.to_le_bytes()); // 24: field 2 → vector at 28
        b.extend_from_slice(&2u32.to_le_bytes()); // 28: length
        b.extend_from_slice(&3i32.to_le_bytes());
        b.extend_from_slice(&(-4i32).to_le_bytes());
        b
    }

    #[test]
    fn reads_scalars_defaults_and_vectors() {
        let b = sample();
        let t = Table::root(&b).unwrap();
        assert_eq!(t.i32(0, -1), Some(7));
        assert_eq!(t.i32(1, -1), Some(-1));
        assert!(!t.has(1));
        assert_eq!(t.i32s(2).unwrap(), vec![3, -4]);
        assert!(t.i32s(3).unwrap().is_empty());
    }

    #[test]
    fn truncated_buffers_are_rejected() {
        let b = sample();
        for n in 0..20 {
            assert!(Table::root(&b[..n]).is_none(), "length {n}");
        }
        // The vector runs past the end of a buffer cut inside it.
        let t = Table::root(&b[..32]).unwrap();
        assert!(t.i32s(2).is_err());
    }
}
