//! The checksum of a geometry file: [`crate::meta::content_hash`] of the file's first
//! `data_bytes` bytes (the `PAR1` magic and the row groups) followed by the `foam` entry's
//! text. It covers all the data and all the entry, so a damaged or altered file is refused
//! before anything is decoded.
//!
//! - From 1.1 it is the value of its own key-value entry,
//!   [`CHECKSUM_KEY`](super::CHECKSUM_KEY), over the
//!   entry's whole text.
//! - In 1.0 files it is the entry's last member, written exactly as
//!   `,"checksum":"sha256:<hex>"}` at the end of the text, over the text with that member
//!   removed (the text up to `,"checksum"`, then `}`). Such files still read.

/// The checksum of `data` and an entry's text.
pub fn checksum(data: &[u8], entry: &str) -> String {
    let mut all = Vec::with_capacity(data.len() + entry.len());
    all.extend_from_slice(data);
    all.extend_from_slice(entry.as_bytes());
    crate::meta::content_hash(&all)
}

/// The 1.0 checksum member at the end of the `foam` text.
const SPLICED: &str = ",\"checksum\":\"";

/// Whether the file's checksum matches, for a file of minor version `minor`: `data` is its
/// first `data_bytes` bytes (`None` when the file has fewer), `entry` the `foam` text,
/// `key` the value of [`CHECKSUM_KEY`].
pub fn matches(minor: u32, data: Option<&[u8]>, entry: &str, key: Option<&str>) -> bool {
    let Some(data) = data else {
        return false;
    };
    if minor >= 1 {
        return key == Some(checksum(data, entry).as_str());
    }
    match entry.rfind(SPLICED) {
        Some(at) => {
            let (head, tail) = (&entry[..at], &entry[at + SPLICED.len()..]);
            tail.strip_suffix("\"}") == Some(checksum(data, &format!("{head}}}")).as_str())
        }
        None => false,
    }
}

#[cfg(test)]
mod tests {
    use super::super::CHECKSUM_KEY;
    use super::*;

    #[test]
    fn both_places_and_nothing_else() {
        let data = b"PAR1 some row groups";
        let text = r#"{"schema":"foam.geometry/1.1","rows":2}"#;
        let sum = checksum(data, text);
        assert!(matches(1, Some(data), text, Some(&sum)));
        assert!(matches(7, Some(data), text, Some(&sum)));
        assert!(!matches(1, Some(data), text, None), "1.1 needs its key");
        assert!(!matches(1, Some(&data[1..]), text, Some(&sum)));
        assert!(!matches(1, None, text, Some(&sum)));
        assert!(!matches(1, Some(data), &text.replace('2', "3"), Some(&sum)));
        // 1.0: the member at the end of the text, over the text without it.
        let head = r#"{"schema":"foam.geometry/1","rows":2"#;
        let old = format!(
            "{head},\"checksum\":\"{}\"}}",
            checksum(data, &format!("{head}}}"))
        );
        assert!(matches(0, Some(data), &old, None));
        assert!(!matches(0, Some(data), &old.replace('2', "3"), None));
        assert!(!matches(0, Some(data), &format!("{head}}}"), None));
        // A 1.0 file is not read by its key, nor a 1.1 file by a spliced member.
        let key = checksum(data, &format!("{head}}}"));
        assert!(!matches(0, Some(data), &format!("{head}}}"), Some(&key)));
        assert!(!matches(1, Some(data), &old, None));
        assert_eq!(CHECKSUM_KEY, "foam.checksum");
    }
}
