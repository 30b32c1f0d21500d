//! The MCAP record layer under our reader: the records of a file, each one's embedded
//! lengths checked before it is parsed.
//!
//! The `mcap` crate bounds a record's length (we pass [`super::mcap::RECORD_LIMIT`]) but
//! not the lengths inside it: a string or byte array whose length prefix claims more than
//! the record holds makes its parser allocate that much first (found by the fuzz target
//! `mcap`: a Metadata record asking for 1.5 GB). [`check_lengths`] walks each record's
//! layout (MCAP specification, "Records") and refuses any prefix beyond the record's end,
//! so no allocation exceeds the record itself.

use mcap::records::op;

/// A cursor over one record body.
struct Body<'a> {
    data: &'a [u8],
    at: usize,
}

impl Body<'_> {
    fn left(&self) -> usize {
        self.data.len() - self.at
    }

    fn skip(&mut self, n: usize) -> Result<(), String> {
        if n > self.left() {
            return Err(format!(
                "a field of {n} bytes at offset {} runs past the record's end ({} bytes)",
                self.at,
                self.data.len()
            ));
        }
        self.at += n;
        Ok(())
    }

    fn uint(&mut self, bytes: usize) -> Result<u64, String> {
        let start = self.at;
        self.skip(bytes)?;
        let mut v = [0u8; 8];
        v[..bytes].copy_from_slice(&self.data[start..start + bytes]);
        Ok(u64::from_le_bytes(v))
    }

    /// A `uint32` length and that many bytes (strings, byte arrays).
    fn prefixed32(&mut self) -> Result<(), String> {
        let n = self.uint(4)?;
        self.skip(usize::try_from(n).unwrap_or(usize::MAX))
    }

    /// A `uint64` length and that many bytes (attachment data).
    fn prefixed64(&mut self) -> Result<(), String> {
        let n = self.uint(8)?;
        self.skip(usize::try_from(n).unwrap_or(usize::MAX))
    }

    /// A map of strings to strings: a `uint32` byte length, then key / value strings.
    fn string_map(&mut self) -> Result<(), String> {
        let n = usize::try_from(self.uint(4)?).unwrap_or(usize::MAX);
        if n > self.left() {
            return Err(format!("a map of {n} bytes runs past the record's end"));
        }
        let mut inner = Body { data: &self.data[self.at..self.at + n], at: 0 };
        while inner.left() > 0 {
            inner.prefixed32()?;
            inner.prefixed32()?;
        }
        self.at += n;
        Ok(())
    }
}

/// Checks that every length inside record `opcode`'s body stays within the body.
pub fn check_lengths(opcode: u8, data: &[u8]) -> Result<(), String> {
    let mut b = Body { data, at: 0 };
    match opcode {
        op::HEADER => {
            b.prefixed32()?;
            b.prefixed32()?;
        }
        op::SCHEMA => {
            b.skip(2)?;
            b.prefixed32()?;
            b.prefixed32()?;
            b.prefixed32()?;
        }
        op::CHANNEL => {
            b.skip(4)?;
            b.prefixed32()?;
            b.prefixed32()?;
            b.string_map()?;
        }
        op::MESSAGE_INDEX | op::STATISTICS | op::CHUNK_INDEX => {
            // arrays and maps of fixed-size entries: a byte length each, checked here
            let fixed = match opcode {
                op::MESSAGE_INDEX => 2,
                op::STATISTICS => 8 + 2 + 4 * 4 + 8 + 8,
                _ => 8 * 4,
            };
            b.skip(fixed)?;
            b.prefixed32()?;
            if opcode == op::CHUNK_INDEX {
                b.skip(8)?;
                b.prefixed32()?;
            }
        }
        op::ATTACHMENT => {
            b.skip(16)?;
            b.prefixed32()?;
            b.prefixed32()?;
            b.prefixed64()?;
        }
        op::ATTACHMENT_INDEX => {
            b.skip(8 * 5)?;
            b.prefixed32()?;
            b.prefixed32()?;
        }
        op::METADATA => {
            b.prefixed32()?;
            b.string_map()?;
        }
        op::METADATA_INDEX => {
            b.skip(16)?;
            b.prefixed32()?;
        }
        _ => {}
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string(s: &str) -> Vec<u8> {
        let mut v = (s.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(s.as_bytes());
        v
    }

    #[test]
    fn lengths_beyond_the_record_are_refused() {
        // Metadata: name, then a map {"k": "v"}
        let mut good = string("meta");
        let map = [string("k"), string("v")].concat();
        good.extend_from_slice(&(map.len() as u32).to_le_bytes());
        good.extend_from_slice(&map);
        assert_eq!(check_lengths(op::METADATA, &good), Ok(()));
        // the map's value claims 1.5 GB
        let mut bad = good.clone();
        let at = bad.len() - 1 - 4;
        bad[at..at + 4].copy_from_slice(&1_568_487_477u32.to_le_bytes());
        assert!(check_lengths(op::METADATA, &bad).unwrap_err().contains("past the record's end"));
        // a truncated channel record
        let mut ch = vec![1, 0, 0, 0];
        ch.extend(string("/topic"));
        assert!(check_lengths(op::CHANNEL, &ch).is_err());
        ch.extend(string("cdr"));
        ch.extend_from_slice(&0u32.to_le_bytes());
        assert_eq!(check_lengths(op::CHANNEL, &ch), Ok(()));
    }
}
