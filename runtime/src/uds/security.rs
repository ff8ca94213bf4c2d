//! SecurityAccess (UDS 0x27): seed and key, with the attempt counter and its delay, and the
//! key files the ECUs (and SecOC) take their keys from.
//!
//! Level 1 (sub-functions 0x01 requestSeed, 0x02 sendKey), in the extended session only.
//! The seed is 16 random bytes; the key is AES-128-CMAC (RFC 4493) of the seed under the
//! ECU's 16-byte key. [`ATTEMPTS`] wrong keys in a row lock the level for [`DELAY`]
//! (0x36, then 0x37 until it passes); a key without a seed before it is 0x24; a seed asked
//! for while unlocked is all zeros (ISO 14229-1 §10.4). Leaving the session locks again.

use std::collections::BTreeMap;

use aes::cipher::{BlockEncrypt, KeyInit};
use aes::Aes128;
use dbc::NodeId;

use crate::time::{Duration, Instant};

/// Wrong keys in a row before the level locks (proposed).
pub const ATTEMPTS: u8 = 3;
/// How long a locked level stays locked (proposed).
pub const DELAY: Duration = Duration::from_millis(10_000);

/// The development keys (keys/dev.toml: not secret).
pub const DEV_KEYS: &str = include_str!("../../../keys/dev.toml");

/// AES-128-CMAC of `msg` under `key` (RFC 4493).
pub fn cmac(key: &[u8; 16], msg: &[u8]) -> [u8; 16] {
    MacKey::new(key).mac(msg)
}

/// An AES-128-CMAC key made ready once: the cipher's round keys and the subkeys K1, K2
/// (RFC 4493 §2.3). SecOC MACs every authenticated frame, sender and receivers, so each
/// keeps its keys this way; a MAC of 12-24 bytes is then two block encryptions.
#[derive(Clone)]
pub struct MacKey {
    cipher: Aes128,
    k1: [u8; 16],
    k2: [u8; 16],
}

impl core::fmt::Debug for MacKey {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("MacKey(..)")
    }
}

impl MacKey {
    /// The key's cipher and subkeys.
    pub fn new(key: &[u8; 16]) -> MacKey {
        // The subkeys' doubling in GF(2^128).
        fn dbl(b: [u8; 16]) -> [u8; 16] {
            let v = u128::from_be_bytes(b);
            ((v << 1) ^ if v >> 127 == 1 { 0x87 } else { 0 }).to_be_bytes()
        }
        let cipher = Aes128::new(key.into());
        let mut l = [0u8; 16];
        cipher.encrypt_block((&mut l).into());
        let k1 = dbl(l);
        MacKey {
            cipher,
            k1,
            k2: dbl(k1),
        }
    }

    /// The CMAC of `msg` (RFC 4493 §2.4: CBC over the blocks, the last completed with K1,
    /// or padded and completed with K2).
    pub fn mac(&self, msg: &[u8]) -> [u8; 16] {
        fn xor(x: &mut [u8; 16], m: &[u8]) {
            for (a, b) in x.iter_mut().zip(m) {
                *a ^= b;
            }
        }
        let blocks = msg.len().div_ceil(16).max(1);
        let mut x = [0u8; 16];
        for b in msg.chunks_exact(16).take(blocks - 1) {
            xor(&mut x, b);
            self.cipher.encrypt_block((&mut x).into());
        }
        let last = &msg[16 * (blocks - 1)..];
        let mut m = [0u8; 16];
        m[..last.len()].copy_from_slice(last);
        if last.len() == 16 {
            xor(&mut m, &self.k1);
        } else {
            m[last.len()] = 0x80;
            xor(&mut m, &self.k2);
        }
        xor(&mut x, &m);
        self.cipher.encrypt_block((&mut x).into());
        x
    }
}

/// The key a tester sends for `seed`.
pub fn key_for(ecu_key: &[u8; 16], seed: &[u8; 16]) -> [u8; 16] {
    cmac(ecu_key, seed)
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct EcuKeys {
    security_access: String,
}

/// Every ECU's keys and every authenticated message's, from a key file (keys/dev.toml's
/// shape: a table per ECU, and `[secoc]` with a key per message).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Keys {
    security_access: BTreeMap<String, [u8; 16]>,
    secoc: BTreeMap<&'static str, [u8; 16]>,
}

fn hex16(s: &str) -> Option<[u8; 16]> {
    if s.len() != 32 || !s.is_ascii() {
        return None;
    }
    let mut k = [0u8; 16];
    for (i, b) in k.iter_mut().enumerate() {
        *b = u8::from_str_radix(&s[2 * i..2 * i + 2], 16).ok()?;
    }
    Some(k)
}

/// The messages a SecOC key can be for: every authenticator and the sync message.
fn secoc_messages() -> impl Iterator<Item = &'static dbc::MessageInfo> {
    dbc::ALL_MESSAGES
        .iter()
        .copied()
        .filter(|m| m.secoc.is_some())
}

impl Keys {
    /// The development keys.
    pub fn dev() -> Keys {
        Keys::parse(DEV_KEYS, "keys/dev.toml").unwrap_or(Keys {
            security_access: BTreeMap::new(),
            secoc: BTreeMap::new(),
        })
    }

    /// Keys from a key file's text; errors name the file and what is wrong.
    pub fn parse(text: &str, file: &str) -> Result<Keys, String> {
        let mut table: BTreeMap<String, toml::Value> =
            toml::from_str(text).map_err(|e| format!("{file}: {e}"))?;
        let mut secoc = BTreeMap::new();
        if let Some(v) = table.remove("secoc") {
            let entries: BTreeMap<String, String> =
                v.try_into().map_err(|e| format!("{file}: [secoc]: {e}"))?;
            for (name, hex) in entries {
                let m = secoc_messages().find(|m| m.name == name).ok_or_else(|| {
                    let known: Vec<&str> = secoc_messages().map(|m| m.name).collect();
                    format!(
                        "{file}: [secoc] {name}: no authenticator or sync message of that name (the DBCs have {})",
                        known.join(", ")
                    )
                })?;
                let key = hex16(&hex).ok_or_else(|| {
                    format!("{file}: [secoc] {name}: 32 hex digits (16 bytes) expected")
                })?;
                secoc.insert(m.name, key);
            }
        }
        let mut security_access = BTreeMap::new();
        for (ecu, v) in table {
            let k: EcuKeys = v.try_into().map_err(|e| format!("{file}: [{ecu}]: {e}"))?;
            let key = hex16(&k.security_access).ok_or_else(|| {
                format!("{file}: [{ecu}] security_access: 32 hex digits (16 bytes) expected")
            })?;
            security_access.insert(ecu, key);
        }
        Ok(Keys {
            security_access,
            secoc,
        })
    }

    /// The SecurityAccess key of `node`, if the file has one.
    pub fn security_access(&self, node: NodeId) -> Option<[u8; 16]> {
        self.security_access.get(node.name()).copied()
    }

    /// The SecOC key of the authenticator (or the sync message) `message`, if the file has
    /// one.
    pub fn secoc(&self, message: &dbc::MessageInfo) -> Option<[u8; 16]> {
        self.secoc.get(message.name).copied()
    }
}

/// The outcome of a 0x27 request.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) enum Outcome {
    Seed([u8; 16]),
    Unlocked,
    Refused(u8),
}

/// One ECU's SecurityAccess state.
#[derive(Clone, Debug)]
pub(crate) struct Security {
    key: Option<[u8; 16]>,
    rng: u64,
    seed: Option<[u8; 16]>,
    unlocked: bool,
    failed: u8,
    locked_until: Option<Instant>,
}

impl Security {
    pub(crate) fn new(key: Option<[u8; 16]>, entropy: u64) -> Security {
        Security {
            key,
            rng: entropy | 1,
            seed: None,
            unlocked: false,
            failed: 0,
            locked_until: None,
        }
    }

    pub(crate) fn set_key(&mut self, key: [u8; 16]) {
        self.key = Some(key);
    }

    pub(crate) fn set_entropy(&mut self, entropy: u64) {
        self.rng = entropy | 1;
    }

    pub(crate) fn unlocked(&self) -> bool {
        self.unlocked
    }

    /// Locked again (the session ended).
    pub(crate) fn lock(&mut self) {
        self.unlocked = false;
        self.seed = None;
    }

    fn next(&mut self) -> u64 {
        // xorshift64*: the seed's bytes (a bench emulator's; a real ECU has a TRNG).
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    pub(crate) fn request_seed(&mut self, now: Instant) -> Outcome {
        if self.locked_until.is_some_and(|t| now < t) {
            return Outcome::Refused(super::nrc::REQUIRED_TIME_DELAY_NOT_EXPIRED);
        }
        if self.unlocked {
            return Outcome::Seed([0; 16]);
        }
        if self.key.is_none() {
            return Outcome::Refused(super::nrc::CONDITIONS_NOT_CORRECT);
        }
        let mut seed = [0u8; 16];
        let (a, b) = (self.next().to_be_bytes(), self.next().to_be_bytes());
        seed[..8].copy_from_slice(&a);
        seed[8..].copy_from_slice(&b);
        self.seed = Some(seed);
        Outcome::Seed(seed)
    }

    pub(crate) fn send_key(&mut self, now: Instant, key: &[u8]) -> Outcome {
        if self.locked_until.is_some_and(|t| now < t) {
            return Outcome::Refused(super::nrc::REQUIRED_TIME_DELAY_NOT_EXPIRED);
        }
        let (Some(seed), Some(ecu_key)) = (self.seed.take(), self.key) else {
            return Outcome::Refused(super::nrc::REQUEST_SEQUENCE_ERROR);
        };
        if key == key_for(&ecu_key, &seed) {
            self.unlocked = true;
            self.failed = 0;
            return Outcome::Unlocked;
        }
        self.failed += 1;
        if self.failed >= ATTEMPTS {
            self.failed = 0;
            self.locked_until = Some(now + DELAY);
            return Outcome::Refused(super::nrc::EXCEEDED_NUMBER_OF_ATTEMPTS);
        }
        Outcome::Refused(super::nrc::INVALID_KEY)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cmac_is_rfc_4493() {
        // RFC 4493 §4, example 2 (16-byte message).
        let key = hex16("2b7e151628aed2a6abf7158809cf4f3c").unwrap();
        let msg = hex16("6bc1bee22e409f96e93d7e117393172a").unwrap();
        assert_eq!(
            cmac(&key, &msg),
            hex16("070a16b46b4d4144f79bdd9dd04a287c").unwrap()
        );
        // Example 1 (empty message).
        assert_eq!(
            cmac(&key, &[]),
            hex16("bb1d6929e95937287fa37d129b756746").unwrap()
        );
        // Examples 3 (40 bytes: a padded last block) and 4 (64 bytes: four full blocks).
        let long: Vec<u8> = [
            "6bc1bee22e409f96e93d7e117393172a",
            "ae2d8a571e03ac9c9eb76fac45af8e51",
            "30c81c46a35ce411e5fbc1191a0a52ef",
            "f69f2445df4f9b17ad2b417be66c3710",
        ]
        .iter()
        .flat_map(|h| hex16(h).unwrap())
        .collect();
        assert_eq!(
            cmac(&key, &long[..40]),
            hex16("dfa66747de9ae63030ca32611497c827").unwrap()
        );
        assert_eq!(
            cmac(&key, &long),
            hex16("51f0bebf7e3b9d92fc49741779363cfe").unwrap()
        );
        // Every length from 0 to 64 bytes against RustCrypto's `cmac` (the reference this
        // replaces; a dev-dependency only).
        for n in 0..=64 {
            use cmac::Mac as _;
            let mut r = <cmac::Cmac<Aes128> as cmac::Mac>::new((&key).into());
            r.update(&long.iter().cycle().take(n).copied().collect::<Vec<_>>());
            let want: [u8; 16] = r.finalize().into_bytes().into();
            let msg: Vec<u8> = long.iter().cycle().take(n).copied().collect();
            assert_eq!(cmac(&key, &msg), want, "{n} bytes");
        }
    }

    #[test]
    fn the_development_keys_parse_and_a_bad_file_is_told() {
        let k = Keys::dev();
        assert!(k.security_access(NodeId::Vcu).is_some());
        assert!(
            k.security_access(NodeId::Sns).is_none(),
            "no key for a node that answers no tester"
        );
        let e = Keys::parse("[VCU]\nsecurity_access = \"00\"\n", "x.toml").unwrap_err();
        assert!(e.contains("x.toml: [VCU] security_access"), "{e}");
        let e = Keys::parse("[VCU]\nkey = \"00\"\n", "x.toml").unwrap_err();
        assert!(e.contains("x.toml"), "{e}");
        let e = Keys::parse("[secoc]\nVCU_BrakeCmd = \"00\"\n", "x.toml").unwrap_err();
        assert!(
            e.contains("[secoc] VCU_BrakeCmd: no authenticator") && e.contains("VCU_BrakeCmdAuth"),
            "{e}"
        );
        let e = Keys::parse("[secoc]\nVCU_BrakeCmdAuth = \"0g\"\n", "x.toml").unwrap_err();
        assert!(e.contains("[secoc] VCU_BrakeCmdAuth: 32 hex digits"), "{e}");
    }

    #[test]
    fn three_wrong_keys_lock_for_the_delay_and_a_right_one_unlocks() {
        let key = [7u8; 16];
        let mut s = Security::new(Some(key), 42);
        let t = Instant::ZERO;
        assert_eq!(
            s.send_key(t, &[0; 16]),
            Outcome::Refused(super::super::nrc::REQUEST_SEQUENCE_ERROR)
        );
        for k in 1..=ATTEMPTS {
            assert!(matches!(s.request_seed(t), Outcome::Seed(_)));
            let want = if k < ATTEMPTS {
                super::super::nrc::INVALID_KEY
            } else {
                super::super::nrc::EXCEEDED_NUMBER_OF_ATTEMPTS
            };
            assert_eq!(s.send_key(t, &[0; 16]), Outcome::Refused(want));
        }
        let locked = super::super::nrc::REQUIRED_TIME_DELAY_NOT_EXPIRED;
        let just_before = t + Duration::from_micros(DELAY.as_micros() - 1_000);
        assert_eq!(s.request_seed(just_before), Outcome::Refused(locked));
        let Outcome::Seed(seed) = s.request_seed(t + DELAY) else {
            panic!("a seed after the delay");
        };
        assert_eq!(
            s.send_key(t + DELAY, &key_for(&key, &seed)),
            Outcome::Unlocked
        );
        assert!(s.unlocked());
        assert_eq!(
            s.request_seed(t + DELAY),
            Outcome::Seed([0; 16]),
            "unlocked: zero seed"
        );
        // Two seeds in a row differ.
        let mut s = Security::new(Some(key), 42);
        let (Outcome::Seed(a), Outcome::Seed(b)) = (s.request_seed(t), s.request_seed(t)) else {
            panic!("seeds");
        };
        assert_ne!(a, b);
    }
}
