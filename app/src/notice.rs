//! Messages carried through a redirect's query string (`/studies/new?error=…&sig=…`), signed
//! so that a page shows only text this server wrote: anyone can put words in a link, nobody
//! without the server's key can make them appear as the workbench's own error. `serve` reads
//! the key from the database (`shared_key`), so every process behind one database verifies
//! what any of them signed; a bare `AppState::new` (tests) has a random key of its own.

use hmac::{Hmac, Mac};

/// The keyed MAC of `message`, ready to finish or verify.
fn mac(key: &[u8], message: &str) -> Hmac<sha2::Sha256> {
    let mut mac = Hmac::<sha2::Sha256>::new_from_slice(key).expect("HMAC takes keys of any length");
    mac.update(b"shopkeeper notice v1\0");
    mac.update(message.as_bytes());
    mac
}

/// The signature of `message` under `key`, hex encoded.
pub fn sign(key: &[u8], message: &str) -> String {
    mac(key, message).finalize().into_bytes().iter().map(|b| format!("{b:02x}")).collect()
}

/// Whether `signature` is `message`'s under `key` (compared in constant time).
pub fn verify(key: &[u8], message: &str, signature: &str) -> bool {
    decode_hex(signature).is_some_and(|bytes| mac(key, message).verify_slice(&bytes).is_ok())
}

fn decode_hex(text: &str) -> Option<Vec<u8>> {
    if text.len() != 64 || !text.is_ascii() {
        return None;
    }
    (0..text.len()).step_by(2).map(|i| u8::from_str_radix(&text[i..i + 2], 16).ok()).collect()
}

/// A query string `error=…&sig=…` for `message`.
pub fn error_query(key: &[u8], message: &str) -> String {
    let encoded: String = form_urlencoded::byte_serialize(message.as_bytes()).collect();
    format!("error={encoded}&sig={}", sign(key, message))
}

/// The 256-bit secret called `name` that every process on this database shares, created by
/// whichever asks first (a concurrent first start keeps one: the insert does nothing when the
/// name exists, and both then read the stored value).
pub async fn shared_key(db: &crate::store::Db, name: &str) -> Result<[u8; 32], sqlx::Error> {
    use rand::RngCore;
    let mut fresh = [0_u8; 32];
    rand::rng().fill_bytes(&mut fresh);
    let fresh = fresh.to_vec();
    crate::sql!(
        db,
        execute,
        "INSERT INTO server_keys (name, value) VALUES ($1, $2) ON CONFLICT (name) DO NOTHING",
        name,
        fresh
    )?;
    let stored: Vec<u8> =
        crate::sql!(db, one, "SELECT value FROM server_keys WHERE name = $1", name)?;
    stored.get(..32).and_then(|k| <[u8; 32]>::try_from(k).ok()).ok_or_else(|| {
        sqlx::Error::Protocol(format!("the stored key {name:?} is shorter than 32 bytes"))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_signed_messages_verify() {
        let key = [7_u8; 32];
        let signature = sign(&key, "broken.json: not an evaluation set");
        assert!(verify(&key, "broken.json: not an evaluation set", &signature));
        assert!(!verify(&key, "Your account is locked; call +1 555", &signature));
        assert!(!verify(&[8_u8; 32], "broken.json: not an evaluation set", &signature));
        assert!(!verify(&key, "x", "not hex"));
        assert!(error_query(&key, "a b/é").starts_with("error=a+b%2F%C3%A9&sig="));
    }
}
