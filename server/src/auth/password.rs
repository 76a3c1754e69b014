//! argon2id with the crate's default (OWASP-recommended) parameters: m = 19 MiB, t = 2, p = 1.

use argon2::Argon2;
use argon2::password_hash::{PasswordHash, PasswordHasher, SaltString};

use crate::domain::Password;

/// The argon2id hash of `password` to store (tens of milliseconds of CPU: in a request, use
/// [`hash_off_runtime`]).
pub fn hash(password: &Password) -> anyhow::Result<crate::domain::PasswordHash> {
    let mut salt_bytes = [0u8; 16];
    rand::RngCore::fill_bytes(&mut rand::rng(), &mut salt_bytes);
    let salt = SaltString::encode_b64(&salt_bytes)
        .map_err(|e| anyhow::anyhow!("encoding a password salt: {e}"))?;
    Argon2::default()
        .hash_password(password.expose().as_bytes(), &salt)
        .map(|h| crate::domain::PasswordHash::from_phc(h.to_string()))
        .map_err(|e| anyhow::anyhow!("hashing a password: {e}"))
}

/// [`hash`] on a blocking thread, off the async workers (an admin creating a user or setting
/// a password; logins check on the bounded password pool instead).
pub async fn hash_off_runtime(password: Password) -> anyhow::Result<crate::domain::PasswordHash> {
    tokio::task::spawn_blocking(move || hash(&password)).await?
}

/// Whether `candidate` is the password of `stored_hash` (a PHC string; argon2 only).
///
/// The argon2 working memory (19 MiB with the default parameters) is this thread's, allocated
/// once and reused: letting argon2 allocate it afresh per check left every thread's
/// allocator holding on to ~100 MiB after a few logins. Checks run on the two threads of
/// the password pool ([`crate::pool::BoundedPool::passwords`]), so the memory is bounded by
/// two such blocks.
pub fn verify(candidate: &str, stored_hash: &str) -> bool {
    use argon2::password_hash::Output;
    use argon2::{Algorithm, Block, Params, Version};
    thread_local! {
        static MEMORY: std::cell::RefCell<Vec<Block>> = const { std::cell::RefCell::new(Vec::new()) };
    }
    let Ok(h) = PasswordHash::new(stored_hash) else {
        return false;
    };
    let (Ok(algorithm), Ok(params), Some(salt), Some(expected)) = (
        Algorithm::try_from(h.algorithm),
        Params::try_from(&h),
        h.salt,
        h.hash,
    ) else {
        return false;
    };
    let Ok(version) = Version::try_from(h.version.unwrap_or(Version::V0x13 as u32)) else {
        return false;
    };
    let mut salt_buf = [0u8; 64];
    let Ok(salt) = salt.decode_b64(&mut salt_buf) else {
        return false;
    };
    let mut out = [0u8; Output::MAX_LENGTH];
    let out = &mut out[..expected.len()];
    let blocks = params.block_count();
    let hashed = MEMORY.with(|memory| {
        let mut memory = memory.borrow_mut();
        if memory.len() != blocks {
            memory.clear();
            memory.resize(blocks, Block::default());
        }
        Argon2::new(algorithm, version, params).hash_password_into_with_memory(
            candidate.as_bytes(),
            salt,
            out,
            &mut memory[..],
        )
    });
    // `Output`'s equality is constant-time.
    hashed.is_ok() && Output::new(out).is_ok_and(|o| o == expected)
}

/// A hash of a random password, verified against when the username is unknown,
/// so a login takes the same time whether or not the account exists.
pub fn dummy_hash() -> &'static str {
    static DUMMY: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    DUMMY.get_or_init(|| {
        let p = Password::parse(&super::session::random_token()).expect("a token is long enough");
        hash(&p).map(|h| h.as_str().to_owned()).unwrap_or_default()
    })
}

/// A random password for the bootstrap admin: 24 characters of base-62.
pub fn generate() -> String {
    use rand::Rng;
    const ALPHABET: &[u8] = b"ABCDEFGHJKLMNPQRSTUVWXYZabcdefghijkmnopqrstuvwxyz23456789";
    let mut rng = rand::rng();
    (0..24)
        .map(|_| ALPHABET[rng.random_range(0..ALPHABET.len())] as char)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hash_verifies_only_its_password() {
        let p = Password::parse("a long enough secret").unwrap();
        let h = hash(&p).unwrap();
        assert!(h.as_str().starts_with("$argon2id$"));
        assert!(verify("a long enough secret", h.as_str()));
        assert!(!verify("a long enough secreT", h.as_str()));
        assert!(!verify("anything", "not a hash"));
    }

    #[test]
    fn verify_reads_the_parameters_of_the_stored_hash_as_the_crate_does() {
        use argon2::password_hash::PasswordVerifier;
        // Hashes made with other parameters (an older or a stronger policy) still verify.
        for (m, t, p) in [(8, 1, 1), (64, 3, 2), (19 * 1024, 2, 1)] {
            let params = argon2::Params::new(m, t, p, None).unwrap();
            let a = Argon2::new(argon2::Algorithm::Argon2id, argon2::Version::V0x13, params);
            let salt = SaltString::encode_b64(b"sixteen byte slt").unwrap();
            let h = a
                .hash_password(b"correct horse battery", &salt)
                .unwrap()
                .to_string();
            let parsed = PasswordHash::new(&h).unwrap();
            assert!(a.verify_password(b"correct horse battery", &parsed).is_ok());
            assert!(verify("correct horse battery", &h), "{h}");
            assert!(!verify("correct horse battery!", &h), "{h}");
        }
    }

    #[test]
    fn generated_passwords_are_long_and_distinct() {
        let (a, b) = (generate(), generate());
        assert_eq!(a.len(), 24);
        assert_ne!(a, b);
        assert!(Password::parse(&a).is_ok());
    }
}
