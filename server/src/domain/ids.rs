use rand::RngCore;

/// A new opaque id: a readable prefix and 80 random bits (`pat_3f9c2a61d0e4b7a85c11`).
pub fn new_id(prefix: &str) -> String {
    let mut bytes = [0u8; 10];
    rand::rng().fill_bytes(&mut bytes);
    format!("{prefix}_{}", hex::encode(bytes))
}

#[cfg(test)]
mod tests {
    #[test]
    fn ids_are_prefixed_and_distinct() {
        let a = super::new_id("pat");
        let b = super::new_id("pat");
        assert!(a.starts_with("pat_"));
        assert_eq!(a.len(), 4 + 20);
        assert_ne!(a, b);
    }
}
