//! Read-back bytes as `u32` words (little-endian, as every shader writes them).

/// The bytes as words; a trailing partial word is dropped.
pub fn u32s(bytes: &[u8]) -> Vec<u32> {
    bytes
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

/// The first word, 0 when there is none.
pub fn first_u32(bytes: &[u8]) -> u32 {
    u32s(bytes).first().copied().unwrap_or(0)
}
