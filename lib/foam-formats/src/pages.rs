//! A check of Parquet page headers before parquet-rs decodes them.
//!
//! parquet-rs reserves a page's `uncompressed_page_size` (read from the page header, up to
//! 2 GiB) before it decompresses the page, and page headers carry no checksum: one damaged
//! header can make a small file reserve gigabytes. [`check_pages`] walks the page headers
//! of the row groups about to be read (a minimal reader of the Thrift compact encoding) and
//! refuses a page whose sizes cannot be those of a column of fixed-width values of that
//! row group: every column of `foam.bubbles/1` and every column a seed table is read for
//! holds at most 8 bytes a value.

use parquet::file::metadata::ParquetMetaData;
use parquet::file::reader::ChunkReader;

/// Bytes a page may hold besides its values (levels, a dictionary's own overhead).
const SLACK: u64 = 1 << 20;

struct Compact<'a> {
    b: &'a [u8],
    at: usize,
}

impl Compact<'_> {
    fn byte(&mut self) -> Option<u8> {
        let v = *self.b.get(self.at)?;
        self.at += 1;
        Some(v)
    }
    fn varint(&mut self) -> Option<u64> {
        let mut v = 0u64;
        for shift in (0..70).step_by(7) {
            let b = self.byte()?;
            if shift == 63 && b > 1 {
                return None;
            }
            v |= u64::from(b & 0x7f) << shift;
            if b & 0x80 == 0 {
                return Some(v);
            }
        }
        None
    }
    fn i32(&mut self) -> Option<i64> {
        let z = self.varint()?;
        Some(((z >> 1) as i64) ^ -((z & 1) as i64))
    }
    fn skip(&mut self, ty: u8, depth: u32) -> Option<()> {
        if depth > 16 {
            return None;
        }
        match ty {
            1 | 2 => {}
            3 => {
                self.byte()?;
            }
            4..=6 => {
                self.varint()?;
            }
            7 => self.at = self.at.checked_add(8).filter(|&e| e <= self.b.len())?,
            8 => {
                let n = usize::try_from(self.varint()?).ok()?;
                self.at = self.at.checked_add(n).filter(|&e| e <= self.b.len())?;
            }
            9 | 10 => {
                let h = self.byte()?;
                let n = if h >> 4 == 15 {
                    self.varint()?
                } else {
                    u64::from(h >> 4)
                };
                for _ in 0..n {
                    self.skip(h & 0x0f, depth + 1)?;
                }
            }
            11 => {
                let n = self.varint()?;
                if n > 0 {
                    let kv = self.byte()?;
                    for _ in 0..n {
                        self.skip(kv >> 4, depth + 1)?;
                        self.skip(kv & 0x0f, depth + 1)?;
                    }
                }
            }
            12 => self.skip_struct(depth + 1, |_, _, _| Some(()))?,
            _ => return None,
        }
        Some(())
    }
    /// Reads a struct's fields; `field(self, id, type)` reads the ones it wants and
    /// returns `None` to let the field be skipped.
    fn skip_struct(
        &mut self,
        depth: u32,
        mut field: impl FnMut(&mut Self, i16, u8) -> Option<()>,
    ) -> Option<()> {
        let mut last: i16 = 0;
        loop {
            let h = self.byte()?;
            if h == 0 {
                return Some(());
            }
            let ty = h & 0x0f;
            let id = if h >> 4 == 0 {
                i16::try_from(self.i32()?).ok()?
            } else {
                last.checked_add(i16::from(h >> 4))?
            };
            last = id;
            let start = self.at;
            if (id == 2 || id == 3) && ty == 5 && depth == 0 {
                field(self, id, ty)?;
            } else {
                self.at = start;
                self.skip(ty, depth)?;
            }
        }
    }
}

/// `(header length, uncompressed size, compressed size)` of the page header at the start
/// of `b`.
fn page_header(b: &[u8]) -> Option<(usize, i64, i64)> {
    let mut c = Compact { b, at: 0 };
    let (mut unc, mut comp) = (None, None);
    c.skip_struct(0, |c, id, _| {
        let v = c.i32()?;
        if id == 2 {
            unc = Some(v);
        } else {
            comp = Some(v);
        }
        Some(())
    })?;
    Some((c.at, unc?, comp?))
}

/// Checks the page headers of `row_groups`: each must parse, lie inside its column chunk,
/// and claim no more than `rows × 8` bytes (plus [`SLACK`]) uncompressed.
/// `columns`: the leaf columns to check (`None`: all).
pub(crate) fn check_pages<R: ChunkReader>(
    input: &R,
    md: &ParquetMetaData,
    row_groups: impl IntoIterator<Item = usize>,
    columns: Option<&[usize]>,
) -> Result<(), String> {
    for g in row_groups {
        let rg = md
            .row_groups()
            .get(g)
            .ok_or_else(|| format!("no row group {g}"))?;
        let rows = u64::try_from(rg.num_rows())
            .map_err(|_| format!("row group {g}: negative row count"))?;
        let limit = rows.saturating_mul(8).saturating_add(SLACK);
        for (k, col) in rg.columns().iter().enumerate() {
            if columns.is_some_and(|c| !c.contains(&k)) {
                continue;
            }
            let bad = |what: &str| format!("row group {g}, column {k}: {what}");
            let (start, len) = col.byte_range();
            let len = usize::try_from(len)
                .ok()
                .filter(|&l| l as u64 <= limit.saturating_mul(2).saturating_add(SLACK))
                .ok_or_else(|| bad("a column chunk larger than its rows can fill"))?;
            let bytes = input
                .get_bytes(start, len)
                .map_err(|e| bad(&format!("cannot read the column chunk ({e})")))?;
            if bytes.len() != len {
                return Err(bad("the column chunk lies outside the file"));
            }
            let mut at = 0usize;
            while at < len {
                let (h, unc, comp) =
                    page_header(&bytes[at..]).ok_or_else(|| bad("a damaged page header"))?;
                let fits = |v: i64| u64::try_from(v).is_ok_and(|v| v <= limit);
                if !fits(unc) || !fits(comp) {
                    return Err(bad(&format!(
                        "a page header claims {unc} bytes ({comp} compressed) for {rows} rows"
                    )));
                }
                at = at
                    .checked_add(h)
                    .and_then(|a| a.checked_add(comp as usize))
                    .filter(|&a| a <= len)
                    .ok_or_else(|| bad("a page runs past its column chunk"))?;
            }
        }
    }
    Ok(())
}
