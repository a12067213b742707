//! Provenance carried in every stage file: content hashes and the producing tool.

use sha2::{Digest, Sha256};

/// `sha256:<hex>` of some bytes: the content hash used for every input in provenance.
pub fn content_hash(bytes: &[u8]) -> String {
    let d = Sha256::digest(bytes);
    let mut s = String::with_capacity(7 + 64);
    s.push_str("sha256:");
    for b in d.iter() {
        s.push_str(&format!("{b:02x}"));
    }
    s
}

/// `name version` of the running tool, e.g. `foam-sim 0.1.0`.
pub fn producer(tool: &str) -> String {
    format!("{tool} {}", env!("CARGO_PKG_VERSION"))
}

#[cfg(test)]
mod tests {
    #[test]
    fn hash_is_sha256() {
        assert_eq!(
            super::content_hash(b"abc"),
            "sha256:ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
