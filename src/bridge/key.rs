//! The pre-shared key and the datagrams' tags: HMAC-SHA256 (RFC 2104, FIPS 180-4), the
//! first 16 bytes, over every byte of a datagram before its tag (docs/protocol.md).
//!
//! A key is 32 random bytes, kept as 64 hexadecimal digits in a file that only its owner
//! may read (`limen key new FILE` writes one), or in the environment variable
//! [`KEY_ENV`]. Without a key the tags are zero and unchecked: for a loopback address or
//! an isolated network only.

use std::io::Read;
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::path::Path;

use hmac::{Hmac, KeyInit, Mac};
use sha2::Sha256;

use crate::{Error, Result};

/// Bytes of a key.
pub const KEY_LEN: usize = 32;
/// Bytes of a datagram's tag: HMAC-SHA256 truncated to its first 128 bits.
pub const TAG_LEN: usize = 16;
/// The environment variable a key may come from (64 hexadecimal digits).
pub const KEY_ENV: &str = "LIMEN_KEY";

/// A pre-shared key. Its `Debug` does not show it.
#[derive(Clone, PartialEq, Eq)]
pub struct Key([u8; KEY_LEN]);

impl std::fmt::Debug for Key {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Key(..)")
    }
}

/// `n` random bytes from the operating system.
pub fn random_bytes<const N: usize>() -> std::io::Result<[u8; N]> {
    let mut out = [0u8; N];
    std::fs::File::open("/dev/urandom")?.read_exact(&mut out)?;
    Ok(out)
}

impl Key {
    /// A new random key.
    pub fn generate() -> Result<Key> {
        random_bytes()
            .map(Key)
            .map_err(|cause| Error::io(Path::new("/dev/urandom"), cause))
    }

    /// A key from its 64 hexadecimal digits (surrounding white space ignored).
    pub fn from_hex(text: &str) -> Result<Key> {
        let text = text.trim();
        let bad = |problem: String| Error::InvalidParameter {
            name: "key",
            problem,
        };
        if text.len() != 2 * KEY_LEN || !text.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(bad(format!(
                "must be {} hexadecimal digits ({KEY_LEN} bytes), got {} characters; make one with `limen key new FILE`",
                2 * KEY_LEN,
                text.len()
            )));
        }
        let mut key = [0u8; KEY_LEN];
        for (k, byte) in key.iter_mut().enumerate() {
            *byte =
                u8::from_str_radix(&text[2 * k..2 * k + 2], 16).map_err(|e| bad(e.to_string()))?;
        }
        Ok(Key(key))
    }

    /// The key as 64 lowercase hexadecimal digits.
    pub fn to_hex(&self) -> String {
        self.0.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// The key in `path`, which must not be readable or writable by anyone but its owner
    /// (mode 0600 or 0400).
    pub fn load(path: &Path) -> Result<Key> {
        let meta = std::fs::metadata(path).map_err(|cause| Error::io(path, cause))?;
        let mode = meta.permissions().mode() & 0o777;
        if mode & 0o077 != 0 {
            return Err(Error::Format {
                path: path.to_path_buf(),
                problem: format!(
                    "a key file must be for its owner only, and this one has mode {mode:04o}; run `chmod 600 {}`",
                    path.display()
                ),
            });
        }
        let text = std::fs::read_to_string(path).map_err(|cause| Error::io(path, cause))?;
        Key::from_hex(&text).map_err(|e| Error::Format {
            path: path.to_path_buf(),
            problem: e.to_string(),
        })
    }

    /// The key in the environment variable [`KEY_ENV`], if it is set and not empty.
    pub fn from_env() -> Option<Result<Key>> {
        std::env::var(KEY_ENV)
            .ok()
            .filter(|v| !v.trim().is_empty())
            .map(|v| {
                Key::from_hex(&v).map_err(|e| match e {
                    Error::InvalidParameter { problem, .. } => Error::InvalidParameter {
                        name: KEY_ENV,
                        problem,
                    },
                    other => other,
                })
            })
    }

    /// Write a new random key to `path`, readable by its owner only; refuses to replace
    /// an existing file (a key in use would be lost).
    pub fn write_new(path: &Path) -> Result<Key> {
        let key = Key::generate()?;
        let mut file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .open(path)
            .map_err(|cause| Error::io(path, cause))?;
        // The mode above is filtered by the umask: make it exactly 0600.
        file.set_permissions(std::fs::Permissions::from_mode(0o600))
            .map_err(|cause| Error::io(path, cause))?;
        use std::io::Write;
        writeln!(file, "{}", key.to_hex())
            .and_then(|()| file.sync_all())
            .map_err(|cause| {
                let _ = std::fs::remove_file(path);
                Error::io(path, cause)
            })?;
        Ok(key)
    }
}

/// Tags datagrams with a key, and checks their tags; or, without a key, writes zero tags
/// and accepts any.
#[derive(Clone)]
pub struct Authenticator {
    /// HMAC-SHA256 with the key already absorbed: each tag clones it (no allocation).
    mac: Option<Hmac<Sha256>>,
}

impl std::fmt::Debug for Authenticator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.mac.is_some() {
            "Authenticator(keyed)"
        } else {
            "Authenticator(none)"
        })
    }
}

impl Authenticator {
    /// No key: zero tags, none checked.
    pub fn none() -> Authenticator {
        Authenticator { mac: None }
    }

    /// Tags with `key`.
    pub fn new(key: &Key) -> Authenticator {
        Authenticator {
            mac: Some(
                <Hmac<Sha256> as KeyInit>::new_from_slice(&key.0)
                    .expect("HMAC takes a key of any length"),
            ),
        }
    }

    /// Whether a key is set.
    pub fn is_keyed(&self) -> bool {
        self.mac.is_some()
    }

    /// The tag of `bytes` (zero without a key).
    pub fn tag(&self, bytes: &[u8]) -> [u8; TAG_LEN] {
        let mut out = [0u8; TAG_LEN];
        if let Some(mac) = &self.mac {
            let mut mac = mac.clone();
            mac.update(bytes);
            out.copy_from_slice(&mac.finalize().into_bytes()[..TAG_LEN]);
        }
        out
    }

    /// Write the tag of `datagram`'s bytes before its last [`TAG_LEN`] into those.
    pub fn seal(&self, datagram: &mut [u8]) {
        if datagram.len() < TAG_LEN {
            return;
        }
        let at = datagram.len() - TAG_LEN;
        let tag = self.tag(&datagram[..at]);
        datagram[at..].copy_from_slice(&tag);
    }

    /// Whether `datagram`'s last [`TAG_LEN`] bytes are the tag of the rest (always,
    /// without a key). The comparison takes the same time whatever the bytes.
    pub fn verify(&self, datagram: &[u8]) -> bool {
        let Some(mac) = &self.mac else {
            return true;
        };
        if datagram.len() < TAG_LEN {
            return false;
        }
        let at = datagram.len() - TAG_LEN;
        let mut mac = mac.clone();
        mac.update(&datagram[..at]);
        mac.verify_truncated_left(&datagram[at..]).is_ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// RFC 4231 test case 2 ("Jefe"), truncated to 128 bits as its test case 5 shows.
    #[test]
    fn tags_are_rfc_4231_hmac_sha256() {
        let mac = Authenticator {
            mac: Some(<Hmac<Sha256> as KeyInit>::new_from_slice(b"Jefe").unwrap()),
        };
        let tag = mac.tag(b"what do ya want for nothing?");
        let want = "5bdcc146bf60754e6a042426089575c7";
        let got: String = tag.iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(got, want);
    }

    #[test]
    fn a_sealed_datagram_verifies_and_any_change_does_not() {
        let key = Key::from_hex(&"ab".repeat(32)).unwrap();
        let auth = Authenticator::new(&key);
        let mut d = [7u8; 60];
        auth.seal(&mut d);
        assert!(auth.verify(&d));
        for at in 0..d.len() {
            let mut bad = d;
            bad[at] ^= 0x10;
            assert!(!auth.verify(&bad), "a flip at byte {at} verified");
        }
        let other = Authenticator::new(&Key::from_hex(&"cd".repeat(32)).unwrap());
        assert!(!other.verify(&d));
        assert!(!auth.verify(&d[..d.len() - 1]));
        assert!(Authenticator::none().verify(&d));
    }

    #[test]
    fn keys_are_hex_and_their_files_private() {
        assert!(Key::from_hex("00").is_err());
        assert!(Key::from_hex(&"zz".repeat(32)).is_err());
        let k = Key::from_hex(&format!("  {}\n", "0f".repeat(32))).unwrap();
        assert_eq!(k.to_hex(), "0f".repeat(32));
        assert_eq!(format!("{k:?}"), "Key(..)");
        let dir = std::env::temp_dir().join(format!("limen-key-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("k");
        let _ = std::fs::remove_file(&path);
        let written = Key::write_new(&path).unwrap();
        assert_eq!(
            std::fs::metadata(&path).unwrap().permissions().mode() & 0o777,
            0o600
        );
        assert_eq!(Key::load(&path).unwrap(), written);
        assert!(
            Key::write_new(&path).is_err(),
            "an existing key was replaced"
        );
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o644)).unwrap();
        let e = Key::load(&path).unwrap_err().to_string();
        assert!(e.contains("chmod 600"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
