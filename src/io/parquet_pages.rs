//! The guard against Parquet page headers that lie about their size, run before the
//! parquet crate decodes a column chunk.
//!
//! The parquet crate (60.2, apache/arrow-rs#10734, fix #10821 unreleased) allocates a page's
//! declared `uncompressed_page_size` before decompressing it, and for Snappy, LZ4 and
//! LZ4_RAW zero-fills it: a 1.28 MB page declaring 128 MiB made 148 MB resident, and with
//! Snappy it was even accepted (the decompressor writes its real length into the zeroed
//! buffer and the size check passes). So every page header of the chunks a read will decode
//! is walked here first, from the byte range the footer gives each chunk, and a page is
//! refused when its declared uncompressed size
//! - exceeds its chunk's `total_uncompressed_size` (which counts every page and its header:
//!   the invariant #10821 adds),
//! - or exceeds [`PAGE_CAP`],
//! - or, for Snappy, differs from the length its payload's own preamble states (which
//!   #10821 cannot see when the footer lies consistently with the header).
//!
//! Only the size fields of the Thrift compact `PageHeader` are read (type, both sizes, and
//! for data pages v2 the level lengths and `is_compressed`); every other field is skipped
//! by its Thrift type. This is validation of the container, not decoding of values. The
//! walk is the crate's own sequential one (the readers do not load the offset index, so
//! the crate finds each page after the previous one, as here).

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};

use parquet::basic::Compression;
use parquet::file::metadata::{ColumnChunkMetaData, ParquetMetaData};
use thiserror::Error;

/// The largest uncompressed page accepted, whatever the footer says: 256 MiB. Writers cut
/// pages at about 1 MiB (pyarrow, polars, parquet-mr and the parquet crate alike), so a
/// valid page near this is already unusual; it bounds what one page can make resident.
pub const PAGE_CAP: i64 = 256 << 20;

/// Why a page is refused.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum PageFault {
    /// The header is cut short or not a Thrift compact `PageHeader`.
    #[error("the page header does not decode: {0}")]
    Header(&'static str),
    /// A size field is negative.
    #[error("the page declares a negative size ({uncompressed} uncompressed, {compressed} compressed)")]
    Negative {
        /// `uncompressed_page_size`.
        uncompressed: i32,
        /// `compressed_page_size`.
        compressed: i32,
    },
    /// The page's bytes run past its column chunk.
    #[error("the page declares {compressed} bytes, only {left} are left in the column chunk")]
    Overrun {
        /// `compressed_page_size`.
        compressed: i32,
        /// Bytes of the chunk after the header.
        left: u64,
    },
    /// The page is larger than the chunk holding it.
    #[error(
        "the page declares {declared} bytes uncompressed, more than its column chunk's \
         total_uncompressed_size ({chunk} bytes)"
    )]
    LargerThanChunk {
        /// `uncompressed_page_size`.
        declared: i32,
        /// The chunk's `total_uncompressed_size` (footer).
        chunk: i64,
    },
    /// The page is larger than [`PAGE_CAP`].
    #[error("the page declares {declared} bytes uncompressed, more than the {cap} bytes accepted for one page")]
    OverCap {
        /// `uncompressed_page_size`.
        declared: i32,
        /// [`PAGE_CAP`].
        cap: i64,
    },
    /// A data page v2's level lengths do not fit in the page.
    #[error("the page's levels ({levels} bytes) do not fit in it ({uncompressed} uncompressed, {compressed} stored)")]
    Levels {
        /// `definition_levels_byte_length + repetition_levels_byte_length`.
        levels: i64,
        /// `uncompressed_page_size`.
        uncompressed: i32,
        /// `compressed_page_size`.
        compressed: i32,
    },
    /// The Snappy data states another length than the header.
    #[error("the page declares {declared} bytes uncompressed, its Snappy data {preamble}")]
    SnappyLength {
        /// What the header says the compressed part decompresses to.
        declared: i64,
        /// What the preamble says ("states 1280000 bytes", "has no readable preamble").
        preamble: String,
    },
}

/// A refused page: where it is and why.
#[derive(Debug, Error, PartialEq, Eq)]
#[error("column '{column}', row group {row_group}, page header at byte {offset}: {fault}")]
pub struct PageError {
    /// The column's dotted path.
    pub column: String,
    /// The row group (0-based).
    pub row_group: usize,
    /// The header's position in the file.
    pub offset: u64,
    /// Why.
    pub fault: PageFault,
}

/// Walks the page headers of every column chunk whose leaf column `wanted` accepts, in
/// every row group of `metadata`, and refuses the first page whose sizes are not plausible
/// (see the module doc).
pub fn check(file: &File, metadata: &ParquetMetaData, wanted: impl Fn(usize) -> bool) -> Result<(), PageError> {
    // small: the walk skips the pages and reads only their headers
    let mut r = BufReader::with_capacity(512, file);
    // a cloned handle shares the crate's file position: start from a known one
    r.seek(SeekFrom::Start(0)).map_err(|_| PageError {
        column: String::new(),
        row_group: 0,
        offset: 0,
        fault: PageFault::Header("the file cannot be read"),
    })?;
    let mut src = Source { r, pos: 0, end: 0 };
    for (row_group, rg) in metadata.row_groups().iter().enumerate() {
        let chunks = rg.columns().iter().enumerate().filter(|(leaf, _)| wanted(*leaf));
        for (_, chunk) in chunks {
            check_chunk(&mut src, chunk).map_err(|(offset, fault)| PageError {
                column: chunk.column_path().string(),
                row_group,
                offset,
                fault,
            })?;
        }
    }
    Ok(())
}

/// The sizes of one page header (the fields the guard needs).
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct PageSizes {
    /// `uncompressed_page_size`.
    pub uncompressed: i32,
    /// `compressed_page_size`.
    pub compressed: i32,
    /// Data page v2: the level bytes at the start of the page, stored uncompressed and
    /// counted in both sizes; 0 for other pages.
    pub levels: i64,
    /// Whether the page's data (after the levels) goes through the codec: a data page v2
    /// may say it does not (`is_compressed = false`).
    pub compressed_data: bool,
}

/// Checks one chunk; on a fault, the header's offset and the fault.
fn check_chunk(src: &mut Source<'_>, chunk: &ColumnChunkMetaData) -> Result<(), (u64, PageFault)> {
    let start = chunk.dictionary_page_offset().unwrap_or(chunk.data_page_offset());
    let len = chunk.compressed_size();
    if start < 0 || len < 0 {
        return Err((0, PageFault::Header("the footer gives the column chunk a negative offset or length")));
    }
    let (start, end) = (start as u64, (start as u64).saturating_add(len as u64));
    let snappy = chunk.compression() == Compression::SNAPPY;
    src.seek(start, end).map_err(|f| (start, f))?;
    while src.pos < src.end {
        let at = src.pos;
        let sizes = page_header(src).map_err(|f| (at, f))?;
        let payload = src.pos;
        plausible(&sizes, src.end - payload, chunk.uncompressed_size()).map_err(|f| (at, f))?;
        let expected = i64::from(sizes.uncompressed) - sizes.levels;
        // (the crate decompresses nothing when nothing is expected)
        if snappy && sizes.compressed_data && expected > 0 {
            src.seek(payload + sizes.levels as u64, payload + sizes.compressed as u64).map_err(|f| (at, f))?;
            let preamble = match src.varint() {
                Ok(n) => n,
                Err(_) => {
                    return Err((
                        at,
                        PageFault::SnappyLength { declared: expected, preamble: "has no readable preamble".into() },
                    ))
                }
            };
            if preamble != expected as u64 {
                return Err((
                    at,
                    PageFault::SnappyLength { declared: expected, preamble: format!("states {preamble} bytes") },
                ));
            }
        }
        src.seek(payload + sizes.compressed as u64, end).map_err(|f| (at, f))?;
    }
    Ok(())
}

/// The size rules of one page, given the chunk's bytes left after its header and the
/// chunk's `total_uncompressed_size`.
pub fn plausible(p: &PageSizes, left: u64, chunk_uncompressed: i64) -> Result<(), PageFault> {
    if p.uncompressed < 0 || p.compressed < 0 {
        return Err(PageFault::Negative { uncompressed: p.uncompressed, compressed: p.compressed });
    }
    if p.compressed as u64 > left {
        return Err(PageFault::Overrun { compressed: p.compressed, left });
    }
    if i64::from(p.uncompressed) > chunk_uncompressed {
        return Err(PageFault::LargerThanChunk { declared: p.uncompressed, chunk: chunk_uncompressed });
    }
    if i64::from(p.uncompressed) > PAGE_CAP {
        return Err(PageFault::OverCap { declared: p.uncompressed, cap: PAGE_CAP });
    }
    if p.levels < 0 || p.levels > i64::from(p.uncompressed) || p.levels > i64::from(p.compressed) {
        return Err(PageFault::Levels { levels: p.levels, uncompressed: p.uncompressed, compressed: p.compressed });
    }
    Ok(())
}

// Thrift compact protocol types.
const STOP: u8 = 0;
const TRUE: u8 = 1;
const FALSE: u8 = 2;
const BYTE: u8 = 3;
const I16: u8 = 4;
const I32: u8 = 5;
const I64: u8 = 6;
const DOUBLE: u8 = 7;
const BINARY: u8 = 8;
const LIST: u8 = 9;
const SET: u8 = 10;
const MAP: u8 = 11;
const STRUCT: u8 = 12;
const UUID: u8 = 13;

/// Nesting accepted in the fields skipped (a `PageHeader`'s own is 3: statistics in a data
/// page header in the page header).
const MAX_DEPTH: u32 = 16;

/// Reads one `PageHeader` (parquet.thrift): 1 type, 2 uncompressed_page_size,
/// 3 compressed_page_size, 8 data_page_header_v2 (its 5 definition_levels_byte_length,
/// 6 repetition_levels_byte_length, 7 is_compressed); the rest skipped.
fn page_header(src: &mut Source<'_>) -> Result<PageSizes, PageFault> {
    let mut sizes = PageSizes { compressed_data: true, ..PageSizes::default() };
    let (mut kind, mut uncompressed, mut compressed) = (false, None, None);
    let mut last = 0;
    while let Some((id, ty)) = src.field(&mut last)? {
        match (id, ty) {
            (1, I32) => kind = src.i32().map(|_| true)?,
            (2, I32) => uncompressed = Some(src.i32()?),
            (3, I32) => compressed = Some(src.i32()?),
            (8, STRUCT) => {
                let (levels, data) = v2_header(src)?;
                sizes.levels = levels;
                sizes.compressed_data = data;
            }
            _ => src.skip(ty, 1)?,
        }
    }
    match (kind, uncompressed, compressed) {
        (true, Some(u), Some(c)) => Ok(PageSizes { uncompressed: u, compressed: c, ..sizes }),
        _ => Err(PageFault::Header("a required field (type or a size) is missing")),
    }
}

/// The level bytes and `is_compressed` of a `DataPageHeaderV2`.
fn v2_header(src: &mut Source<'_>) -> Result<(i64, bool), PageFault> {
    let (mut def, mut rep, mut data) = (0i64, 0i64, true);
    let mut last = 0;
    while let Some((id, ty)) = src.field(&mut last)? {
        match (id, ty) {
            (5, I32) => def = src.i32()?.into(),
            (6, I32) => rep = src.i32()?.into(),
            (7, TRUE) => data = true,
            (7, FALSE) => data = false,
            _ => src.skip(ty, 2)?,
        }
    }
    if def < 0 || rep < 0 {
        return Err(PageFault::Header("a data page v2 declares negative level lengths"));
    }
    Ok((def + rep, data))
}

/// The bytes of one column chunk, read through a small buffer.
struct Source<'a> {
    r: BufReader<&'a File>,
    /// Position in the file.
    pos: u64,
    /// End of what may be read (the chunk's end).
    end: u64,
}

impl Source<'_> {
    /// Moves to `pos`, allowing reads up to `end`.
    fn seek(&mut self, pos: u64, end: u64) -> Result<(), PageFault> {
        if pos > end {
            return Err(PageFault::Header("the page runs past its column chunk"));
        }
        let delta = pos as i128 - self.pos as i128;
        let moved = match i64::try_from(delta) {
            Ok(d) => self.r.seek_relative(d),
            Err(_) => self.r.seek(SeekFrom::Start(pos)).map(|_| ()),
        };
        moved.map_err(|_| PageFault::Header("the column chunk is beyond the end of the file"))?;
        self.pos = pos;
        self.end = end;
        Ok(())
    }

    fn byte(&mut self) -> Result<u8, PageFault> {
        if self.pos >= self.end {
            return Err(PageFault::Header("the header runs past its column chunk"));
        }
        let mut b = [0u8];
        self.r.read_exact(&mut b).map_err(|_| PageFault::Header("the file ends inside the header"))?;
        self.pos += 1;
        Ok(b[0])
    }

    fn skip_bytes(&mut self, n: u64) -> Result<(), PageFault> {
        let to = self.pos.checked_add(n).filter(|to| *to <= self.end);
        match to {
            Some(to) => {
                let end = self.end;
                self.seek(to, end)
            }
            None => Err(PageFault::Header("a field runs past its column chunk")),
        }
    }

    /// An unsigned LEB128 varint of at most 64 bits.
    fn varint(&mut self) -> Result<u64, PageFault> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let b = self.byte()?;
            v |= u64::from(b & 0x7f) << shift;
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err(PageFault::Header("a varint is longer than 10 bytes"))
    }

    /// A zigzag i32.
    fn i32(&mut self) -> Result<i32, PageFault> {
        let v = self.varint()?;
        let v = u32::try_from(v).map_err(|_| PageFault::Header("an i32 field is out of range"))?;
        Ok(((v >> 1) as i32) ^ -((v & 1) as i32))
    }

    /// The next field of a struct: its id and type, `None` at its end. `last` is the
    /// previous field's id (the compact protocol stores deltas).
    fn field(&mut self, last: &mut i16) -> Result<Option<(i16, u8)>, PageFault> {
        let b = self.byte()?;
        let ty = b & 0x0f;
        if ty == STOP {
            return Ok(None);
        }
        let delta = b >> 4;
        let id = if delta == 0 {
            let v = self.varint()?;
            let v = u16::try_from(v).map_err(|_| PageFault::Header("a field id is out of range"))?;
            ((v >> 1) as i16) ^ -((v & 1) as i16)
        } else {
            last.wrapping_add(i16::from(delta))
        };
        *last = id;
        Ok(Some((id, ty)))
    }

    /// Skips a value of type `ty` (in a struct: booleans carry no byte).
    fn skip(&mut self, ty: u8, depth: u32) -> Result<(), PageFault> {
        match ty {
            TRUE | FALSE => Ok(()),
            _ => self.skip_value(ty, depth),
        }
    }

    /// Skips a value of type `ty` as an element of a list, set or map (booleans are a
    /// byte).
    fn skip_value(&mut self, ty: u8, depth: u32) -> Result<(), PageFault> {
        if depth > MAX_DEPTH {
            return Err(PageFault::Header("fields are nested too deeply"));
        }
        match ty {
            TRUE | FALSE | BYTE => self.skip_bytes(1),
            I16 | I32 | I64 => self.varint().map(|_| ()),
            DOUBLE => self.skip_bytes(8),
            UUID => self.skip_bytes(16),
            BINARY => {
                let n = self.varint()?;
                self.skip_bytes(n)
            }
            LIST | SET => {
                let b = self.byte()?;
                let n = match b >> 4 {
                    15 => self.varint()?,
                    n => u64::from(n),
                };
                // every element takes at least a byte: the chunk's end stops a lying count
                for _ in 0..n {
                    self.skip_element(b & 0x0f, depth)?;
                }
                Ok(())
            }
            MAP => {
                let n = self.varint()?;
                if n > 0 {
                    let kv = self.byte()?;
                    for _ in 0..n {
                        self.skip_element(kv >> 4, depth)?;
                        self.skip_element(kv & 0x0f, depth)?;
                    }
                }
                Ok(())
            }
            STRUCT => {
                let mut last = 0;
                while let Some((_, t)) = self.field(&mut last)? {
                    self.skip(t, depth + 1)?;
                }
                Ok(())
            }
            _ => Err(PageFault::Header("a field has an unknown Thrift type")),
        }
    }

    fn skip_element(&mut self, ty: u8, depth: u32) -> Result<(), PageFault> {
        if ty == STOP {
            return Err(PageFault::Header("a list has no element type"));
        }
        self.skip_value(ty, depth + 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sizes(uncompressed: i32, compressed: i32) -> PageSizes {
        PageSizes { uncompressed, compressed, levels: 0, compressed_data: true }
    }

    #[test]
    fn sizes_within_the_chunk_and_the_cap_pass() {
        assert_eq!(plausible(&sizes(1_280_000, 1_100_000), 1_100_000, 1_280_040), Ok(()));
        assert_eq!(plausible(&sizes(0, 0), 0, 0), Ok(()));
    }

    #[test]
    fn each_size_rule_refuses() {
        let big = (128 << 20) - 1;
        assert_eq!(
            plausible(&sizes(big, 1_100_000), 1_100_000, 1_280_040),
            Err(PageFault::LargerThanChunk { declared: big, chunk: 1_280_040 })
        );
        // a footer lying along with the header: the cap still holds
        let huge = i32::MAX;
        assert_eq!(
            plausible(&sizes(huge, 10), 10, i64::from(huge)),
            Err(PageFault::OverCap { declared: huge, cap: PAGE_CAP })
        );
        assert_eq!(plausible(&sizes(10, 11), 10, 100), Err(PageFault::Overrun { compressed: 11, left: 10 }));
        assert_eq!(plausible(&sizes(-1, 1), 10, 100), Err(PageFault::Negative { uncompressed: -1, compressed: 1 }));
        let v2 = PageSizes { uncompressed: 10, compressed: 5, levels: 6, compressed_data: true };
        assert_eq!(plausible(&v2, 10, 100), Err(PageFault::Levels { levels: 6, uncompressed: 10, compressed: 5 }));
    }
}
