//! An emulated PKI: a root CA, an authorization CA it certifies, and
//! explicit end-entity certificates for the roles of the emulation. Keys
//! are P-256 scalars drawn from SHA-256 of a secret and a label. The secret
//! is either a seed ([`Pki::from_seed`]: the same seed gives the same
//! certificates, byte for byte, and anyone who knows the seed holds every
//! private key: for closed, reproducible runs and tests) or 32 octets from
//! the OS's random source ([`Pki::random`]: nothing outside the process
//! can derive the keys). PKCS#8 PEM in and out, on strings: no files here.

use p256::ecdsa::SigningKey;
use p256::pkcs8::{DecodePrivateKey, EncodePrivateKey, LineEnding};
use rasn_its::ieee1609dot2::Certificate;
use sha2::{Digest, Sha256};

use crate::cert::{
    encode_certificate, hashed_id8, issue_certificate, CertificateSpec, Id8, IssuerKey,
};

/// The roles that hold end-entity certificates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// A roadside unit.
    Rsu,
    /// The UAV-borne OBU.
    Uav,
    /// A vehicle's OBU.
    Vehicle,
}

/// PSID of the BSM, and of the project's QueueWarning / SpeedHarmonization
/// by default (`v2x_codec::PSID_BSM`, `PSID_QUEUE_DEFAULT`).
pub const PSID_BSM: u64 = 0x20;
/// PSID of SPaT / MAP (IEEE 1609.12; `0x8002` in 1609.3's P-encoding,
/// as V2X Hub writes it). Certificates carry the PSID's value, not its
/// P-encoding.
pub const PSID_SPAT: u64 = 0x82;
/// PSID of the TIM (IEEE 1609.12; P-encoded `0x8003`), `v2x_codec::PSID_TIM`.
pub const PSID_TIM: u64 = 0x83;

impl Role {
    /// All roles.
    pub const ALL: [Role; 3] = [Role::Rsu, Role::Uav, Role::Vehicle];

    /// The stable name: `rsu`, `uav`, `vehicle`.
    pub const fn name(self) -> &'static str {
        match self {
            Role::Rsu => "rsu",
            Role::Uav => "uav",
            Role::Vehicle => "vehicle",
        }
    }

    /// The role named `name` (`rsu`, `uav`, `vehicle`).
    pub fn from_name(name: &str) -> Option<Role> {
        Role::ALL.into_iter().find(|r| r.name() == name)
    }

    /// The PSIDs a role may send: infrastructure sends the BSM-PSID
    /// messages (the project's warnings ride on it), SPaT and TIM; the UAV
    /// warnings and TIMs; a vehicle only BSMs.
    pub const fn psids(self) -> &'static [u64] {
        match self {
            Role::Rsu => &[PSID_BSM, PSID_SPAT, PSID_TIM],
            Role::Uav => &[PSID_BSM, PSID_TIM],
            Role::Vehicle => &[PSID_BSM],
        }
    }
}

/// A certificate with its COER octets and private key.
#[derive(Debug, Clone)]
pub struct Credential {
    /// The certificate.
    pub certificate: Certificate,
    /// Its COER encoding (what goes in an `.oer` file and on air).
    pub certificate_coer: Vec<u8>,
    /// Its private key.
    pub key: SigningKey,
}

impl Credential {
    /// From a certificate and its key.
    pub fn new(certificate: Certificate, key: SigningKey) -> Self {
        let certificate_coer = encode_certificate(&certificate);
        Credential {
            certificate,
            certificate_coer,
            key,
        }
    }

    /// The certificate's HashedId8.
    pub fn id(&self) -> Id8 {
        hashed_id8(&self.certificate_coer)
    }

    /// The private key as PKCS#8 PEM.
    pub fn key_pem(&self) -> String {
        signing_key_to_pem(&self.key)
    }
}

/// Validity of the emulated PKI's certificates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PkiParams {
    /// Start of validity of every certificate, Time32 (TAI s since 2004).
    pub valid_from_s: u32,
    /// Validity of the CA certificates, hours.
    pub ca_validity_hours: u16,
    /// Validity of the end-entity certificates, hours.
    pub end_entity_validity_hours: u16,
}

impl Default for PkiParams {
    /// From 2024-01-01 00:00:00 UTC; CAs 7 years, end entities 5 years:
    /// a run at any plausible clock stays inside them. (Deployed
    /// authorization certificates live a week; the emulation does not roll
    /// them over.)
    fn default() -> Self {
        PkiParams {
            valid_from_s: 631_152_005,
            ca_validity_hours: 7 * 8_760,
            end_entity_validity_hours: 5 * 8_760,
        }
    }
}

/// The emulated PKI: root CA, authorization CA, and the seed that derives
/// end-entity keys.
#[derive(Debug, Clone)]
pub struct Pki {
    /// The root CA (self-signed): the trust anchor.
    pub root: Credential,
    /// The authorization CA (issued by the root): issues end entities.
    pub authority: Credential,
    source: KeySource,
    params: PkiParams,
}

/// Where a [`Pki`]'s keys come from.
#[derive(Clone, PartialEq, Eq)]
enum KeySource {
    /// Derived from a seed: reproducible, and public to whoever knows it.
    Seed(u64),
    /// Derived from 32 octets of the OS's random source, never written out.
    Os([u8; 32]),
}

impl std::fmt::Debug for KeySource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            KeySource::Seed(seed) => f.debug_tuple("Seed").field(seed).finish(),
            KeySource::Os(_) => f.write_str("Os(..)"),
        }
    }
}

/// The OS's random source could not be read.
#[derive(Debug, Clone, thiserror::Error)]
#[error("cannot read the OS's random source: {0}")]
pub struct RandomError(String);

/// A P-256 key derived from `seed` and `label`.
pub fn derive_key(seed: u64, label: &str) -> SigningKey {
    derive(&KeySource::Seed(seed), label)
}

fn derive(source: &KeySource, label: &str) -> SigningKey {
    for counter in 0u32.. {
        let mut h = Sha256::new();
        match source {
            // The seeded derivation is unchanged: the same seed, the same
            // bytes as before the OS source existed.
            KeySource::Seed(seed) => {
                h.update(b"v2x-security key\0");
                h.update(seed.to_be_bytes());
            }
            KeySource::Os(secret) => {
                h.update(b"v2x-security os key\0");
                h.update(secret);
            }
        }
        h.update(label.as_bytes());
        h.update(counter.to_be_bytes());
        let bytes: [u8; 32] = h.finalize().into();
        // Zero or >= n (probability ~2^-32): draw again.
        if let Ok(key) = SigningKey::from_bytes(&bytes.into()) {
            return key;
        }
    }
    unreachable!("a valid scalar is found long before the counter wraps")
}

impl Pki {
    /// The PKI of `seed` with default validity.
    pub fn from_seed(seed: u64) -> Self {
        Self::with_params(seed, PkiParams::default())
    }

    /// The PKI of `seed`.
    pub fn with_params(seed: u64, params: PkiParams) -> Self {
        Self::build(KeySource::Seed(seed), params)
    }

    /// A PKI with default validity whose keys come from the OS's random
    /// source: no seed reproduces them.
    pub fn random() -> Result<Self, RandomError> {
        Self::random_with_params(PkiParams::default())
    }

    /// As [`Pki::random`], with `params`.
    pub fn random_with_params(params: PkiParams) -> Result<Self, RandomError> {
        let mut secret = [0u8; 32];
        getrandom::getrandom(&mut secret).map_err(|e| RandomError(e.to_string()))?;
        Ok(Self::build(KeySource::Os(secret), params))
    }

    /// Whether the keys are derived from a seed (reproducible by anyone
    /// who knows it), not from the OS's random source.
    pub fn is_seeded(&self) -> bool {
        matches!(self.source, KeySource::Seed(_))
    }

    fn build(source: KeySource, params: PkiParams) -> Self {
        let root_key = derive(&source, "root");
        let root_spec = CertificateSpec {
            name: "root.v2x.emulated".into(),
            psids: Vec::new(),
            valid_from_s: params.valid_from_s,
            validity_hours: params.ca_validity_hours,
            ca: true,
        };
        let root = Credential::new(
            issue_certificate(
                &root_spec,
                root_key.verifying_key(),
                IssuerKey::SelfSigned(&root_key),
            ),
            root_key,
        );
        let aa_key = derive(&source, "authorization");
        let aa_spec = CertificateSpec {
            name: "aa.v2x.emulated".into(),
            ..root_spec
        };
        let authority = Credential::new(
            issue_certificate(
                &aa_spec,
                aa_key.verifying_key(),
                IssuerKey::Ca {
                    certificate: &root.certificate_coer,
                    key: &root.key,
                },
            ),
            aa_key,
        );
        Pki {
            root,
            authority,
            source,
            params,
        }
    }

    /// A PKI from a root and an authorization CA loaded elsewhere (e.g.
    /// from files), issuing end entities from `authority`'s key, the keys
    /// derived from `seed` as in [`Pki::with_params`]. The caller checks
    /// that `authority` chains to `root`.
    pub fn from_parts(
        root: Credential,
        authority: Credential,
        seed: u64,
        params: PkiParams,
    ) -> Self {
        Pki {
            root,
            authority,
            source: KeySource::Seed(seed),
            params,
        }
    }

    /// The end-entity credential `index` of `role`, with the role's PSIDs,
    /// named `<role>-<index>.v2x.emulated`.
    pub fn issue(&self, role: Role, index: u32) -> Credential {
        self.issue_with(&format!("{}-{index}", role.name()), role.psids())
    }

    /// An end-entity credential named `<name>.v2x.emulated` with exactly
    /// `psids` as its appPermissions (e.g. for an attacker without
    /// permission for a PSID). Deterministic in the seed (or the OS
    /// secret) and the name.
    pub fn issue_with(&self, name: &str, psids: &[u64]) -> Credential {
        let key = derive(&self.source, &format!("ee:{name}"));
        let spec = CertificateSpec {
            name: format!("{name}.v2x.emulated"),
            psids: psids.to_vec(),
            valid_from_s: self.params.valid_from_s,
            validity_hours: self.params.end_entity_validity_hours,
            ca: false,
        };
        let issuer = IssuerKey::Ca {
            certificate: &self.authority.certificate_coer,
            key: &self.authority.key,
        };
        Credential::new(issue_certificate(&spec, key.verifying_key(), issuer), key)
    }

    /// The validity this PKI issues with.
    pub fn params(&self) -> PkiParams {
        self.params
    }
}

/// Why a PEM private key was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("not a PKCS#8 PEM P-256 private key: {0}")]
pub struct PemError(String);

/// A private key as PKCS#8 PEM (LF line endings).
pub fn signing_key_to_pem(key: &SigningKey) -> String {
    key.to_pkcs8_pem(LineEnding::LF)
        .expect("a P-256 key always encodes")
        .to_string()
}

/// A private key from PKCS#8 PEM.
pub fn signing_key_from_pem(pem: &str) -> Result<SigningKey, PemError> {
    SigningKey::from_pkcs8_pem(pem).map_err(|e| PemError(e.to_string()))
}
