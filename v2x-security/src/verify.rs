//! The sans-IO verifier: a received SPDU and the receiver's clock in, the
//! unsecured payload or a typed refusal out.
//!
//! Checks, in this order (the first that fails names the refusal):
//! 1. version and form (signedData, sha256, embedded data, the profile of
//!    [`crate::spdu`]); generationTime present;
//! 2. signer resolved: the certificate given, or its digest in the cache of
//!    certificates learned from earlier SPDUs;
//! 3. a new certificate's chain to the trust anchor: its issuer is a known
//!    CA (the anchor or an intermediate added with [`Verifier::add_ca`]),
//!    its validity lies inside the issuer's, the issuer's signature holds;
//!    verified once, then cached (count-bounded, oldest evicted first);
//! 4. the certificate valid at generationTime;
//! 5. the PSID in its appPermissions;
//! 6. generationTime within the window around the receiver's `now`;
//! 7. not a replay (bounded memory of the SPDUs accepted recently);
//! 8. the ECDSA signature (IEEE 1609.2 5.3.1.2.2).
//!
//! An SPDU enters the replay memory only once its signature verified, so
//! forged copies cannot make a genuine SPDU look replayed.

use std::collections::{HashMap, HashSet, VecDeque};
use std::sync::Arc;

use rasn_its::ieee1609dot2::Certificate;

use crate::cert::{
    decode_certificate, sha256, verify_certificate_signature, verify_certificate_signature_table,
    verify_digest, verify_digest_table, CertError, CertInfo, Id8, Issuer,
};
use crate::guard::ParseError;
use crate::sign::SignerForm;
use crate::spdu::{parse_signed, FormError, SignerRef};
use crate::table::KeyTable;

/// Why an SPDU or certificate was refused. [`VerifyError::name`] gives the
/// stable snake_case name, after the IEEE 1609.2 SPDU result codes the ODE
/// logs.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum VerifyError {
    /// Protocol version other than 3.
    #[error("unsupported IEEE 1609.2 version {0}")]
    UnsupportedVersion(u8),
    /// Not signedData (unsecured, encrypted, ...).
    #[error("not signed data (content {0:#04x})")]
    NotSigned(u8),
    /// Not valid COER for the structure.
    #[error(transparent)]
    InvalidInput(ParseError),
    /// A critical field this implementation does not process (e.g. an
    /// implicit certificate, sha384, headerInfo extensions).
    #[error("unsupported critical information field: {0}")]
    Unsupported(&'static str),
    /// headerInfo without generationTime.
    #[error("no generationTime")]
    GenerationTimeNotAvailable,
    /// A digest signer whose certificate is not in the cache.
    #[error("signer certificate {} not known", hex::encode(.0))]
    SignerCertificateNotFound(Id8),
    /// The certificate does not chain to the trust anchor.
    #[error("certificate {} does not chain to the trust anchor: {reason}", hex::encode(.id))]
    CertificateChainInvalid {
        /// The certificate.
        id: Id8,
        /// Which link failed.
        reason: &'static str,
    },
    /// generationTime before the certificate's validity.
    #[error("certificate not yet valid at generationTime")]
    CertificateNotYetValid,
    /// generationTime after the certificate's validity.
    #[error("certificate expired at generationTime")]
    CertificateExpired,
    /// The PSID is not in the certificate's appPermissions.
    #[error("PSID {0:#x} not permitted by the signer certificate")]
    UnauthorizedPsid(u64),
    /// generationTime further in the past than the window allows.
    #[error("generationTime {age_us} µs old")]
    GenerationTimeTooOld {
        /// now - generationTime.
        age_us: u64,
    },
    /// generationTime further in the future than the window allows.
    #[error("generationTime {ahead_us} µs in the future")]
    GenerationTimeInFuture {
        /// generationTime - now.
        ahead_us: u64,
    },
    /// The same SPDU was accepted before.
    #[error("replayed SPDU")]
    ReplayedSpdu,
    /// The signature does not verify.
    #[error("signature verification failed")]
    CryptoVerificationFailure,
}

impl VerifyError {
    /// Every name [`VerifyError::name`] can return, for counters.
    pub const NAMES: [&'static str; 14] = [
        "spdu_parsing_unsupported_version",
        "spdu_parsing_not_signed",
        "spdu_parsing_invalid_input",
        "spdu_parsing_unsupported_critical_information_field",
        "spdu_parsing_generation_time_not_available",
        "signer_certificate_not_found",
        "certificate_chain_invalid",
        "spdu_certificate_not_yet_valid",
        "spdu_certificate_expired",
        "spdu_consistency_unauthorized_psid",
        "spdu_relevance_generation_time_too_old",
        "spdu_relevance_generation_time_in_future",
        "spdu_relevance_replayed_spdu",
        "spdu_crypto_verification_failure",
    ];

    /// The stable snake_case name of the refusal.
    pub const fn name(&self) -> &'static str {
        match self {
            VerifyError::UnsupportedVersion(_) => "spdu_parsing_unsupported_version",
            VerifyError::NotSigned(_) => "spdu_parsing_not_signed",
            VerifyError::InvalidInput(_) => "spdu_parsing_invalid_input",
            VerifyError::Unsupported(_) => "spdu_parsing_unsupported_critical_information_field",
            VerifyError::GenerationTimeNotAvailable => "spdu_parsing_generation_time_not_available",
            VerifyError::SignerCertificateNotFound(_) => "signer_certificate_not_found",
            VerifyError::CertificateChainInvalid { .. } => "certificate_chain_invalid",
            VerifyError::CertificateNotYetValid => "spdu_certificate_not_yet_valid",
            VerifyError::CertificateExpired => "spdu_certificate_expired",
            VerifyError::UnauthorizedPsid(_) => "spdu_consistency_unauthorized_psid",
            VerifyError::GenerationTimeTooOld { .. } => "spdu_relevance_generation_time_too_old",
            VerifyError::GenerationTimeInFuture { .. } => {
                "spdu_relevance_generation_time_in_future"
            }
            VerifyError::ReplayedSpdu => "spdu_relevance_replayed_spdu",
            VerifyError::CryptoVerificationFailure => "spdu_crypto_verification_failure",
        }
    }
}

impl From<ParseError> for VerifyError {
    fn from(e: ParseError) -> Self {
        match e {
            ParseError::Unsupported(what) => VerifyError::Unsupported(what),
            other => VerifyError::InvalidInput(other),
        }
    }
}

impl From<FormError> for VerifyError {
    fn from(e: FormError) -> Self {
        match e {
            FormError::Version(v) => VerifyError::UnsupportedVersion(v),
            FormError::NotSigned(tag) => VerifyError::NotSigned(tag),
            FormError::Parse(p) => p.into(),
        }
    }
}

fn cert_error(e: CertError) -> VerifyError {
    match e {
        CertError::Implicit => VerifyError::Unsupported("implicit certificate"),
        CertError::Unsupported(what) => VerifyError::Unsupported(what),
        CertError::InvalidKey => {
            VerifyError::InvalidInput(ParseError::malformed("verifyKeyIndicator", "not on P-256"))
        }
    }
}

/// The [`VerifyError::CertificateChainInvalid`] reason of a certificate
/// whose issuer's signature was checked and does not verify (the one
/// refusal of a chain that cost an ECDSA verification).
pub const CHAIN_SIGNATURE_INVALID: &str = "issuer signature does not verify";

/// The verifier's limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VerifierConfig {
    /// End-entity certificates kept (oldest evicted first). Each costs
    /// about [`KeyTable::SIZE`] (90 KiB) for its key's table, once it
    /// has signed a second SPDU.
    pub max_certificates: usize,
    /// Oldest generationTime accepted, before `now`.
    pub max_age_us: u64,
    /// Furthest generationTime accepted, after `now` (clock skew).
    pub max_ahead_us: u64,
    /// SPDUs remembered for replay detection.
    pub replay_capacity: usize,
}

impl Default for VerifierConfig {
    /// The project's defaults (not from a standard): 256 certificates
    /// (about 23 MiB of key tables at most),
    /// generationTime from 2 s before to 0.5 s after `now` (a few BSM
    /// intervals; J2945/1 leaves the window to the application), 4096
    /// SPDUs of replay memory (2 s of traffic from 200 senders at 10 Hz).
    fn default() -> Self {
        VerifierConfig {
            max_certificates: 256,
            max_age_us: 2_000_000,
            max_ahead_us: 500_000,
            replay_capacity: 4096,
        }
    }
}

/// What the verifier has done, for metrics (a node's `metrics.json` has it
/// as `verify`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct VerifierStats {
    /// SPDUs that verified.
    pub verified: u64,
    /// SPDUs refused (any reason).
    pub refused: u64,
    /// Signer certificates found in the cache.
    pub cache_hits: u64,
    /// Signer certificates not in the cache (new certificates and unknown
    /// digests).
    pub cache_misses: u64,
    /// Certificates evicted from the full cache.
    pub cache_evictions: u64,
    /// Certificate chains verified (signatures of CAs checked).
    pub chains_verified: u64,
    /// Replay-memory entries evicted because it was full (not by age).
    pub replay_evictions: u64,
}

/// A verified SPDU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Verified<'a> {
    /// The unsecured payload (the MessageFrame octets).
    pub payload: &'a [u8],
    /// The headerInfo PSID.
    pub psid: u64,
    /// generationTime, Time64 µs.
    pub generation_time_us: u64,
    /// HashedId8 of the signer certificate.
    pub signer: Id8,
    /// How the SPDU named its signer.
    pub signer_form: SignerForm,
}

/// Replay key: the signer and the first 16 octets of SHA-256(tbsData).
type ReplayKey = [u8; 24];

/// A cached certificate. Its key's [`KeyTable`] is built when it signs a
/// second SPDU: a certificate seen once does not pay for it.
#[derive(Debug, Clone)]
struct Entry {
    info: CertInfo,
    uses: u32,
    table: Option<Box<KeyTable>>,
}

/// The sans-IO verifier (module docs).
#[derive(Debug, Clone)]
pub struct Verifier {
    config: VerifierConfig,
    /// The anchor, intermediates and pinned certificates: never evicted.
    trusted: HashMap<Id8, CertInfo>,
    /// The trusted CAs' key tables (built once, shared by clones): every
    /// new certificate's issuer signature is checked with one.
    ca_tables: HashMap<Id8, Arc<KeyTable>>,
    /// Learned end-entity certificates.
    cache: HashMap<Id8, Entry>,
    cache_order: VecDeque<Id8>,
    seen: HashSet<ReplayKey>,
    seen_order: VecDeque<(ReplayKey, u64)>,
    stats: VerifierStats,
}

impl Verifier {
    /// A verifier that trusts `trust_anchor`, a self-signed root whose own
    /// signature must verify.
    pub fn new(trust_anchor: &Certificate, config: VerifierConfig) -> Result<Self, VerifyError> {
        let bytes = crate::cert::encode_certificate(trust_anchor);
        let info = CertInfo::new(trust_anchor, &bytes).map_err(cert_error)?;
        if info.issuer != Issuer::SelfSigned
            || !verify_certificate_signature(trust_anchor, &info.key, None)
        {
            return Err(VerifyError::CertificateChainInvalid {
                id: info.id,
                reason: "trust anchor is not a valid self-signed certificate",
            });
        }
        let mut ca_tables = HashMap::new();
        ca_tables.insert(
            info.id,
            Arc::new(KeyTable::new(&(*info.key.as_affine()).into())),
        );
        let mut trusted = HashMap::new();
        trusted.insert(info.id, info);
        Ok(Verifier {
            config,
            trusted,
            ca_tables,
            cache: HashMap::new(),
            cache_order: VecDeque::new(),
            seen: HashSet::new(),
            seen_order: VecDeque::new(),
            stats: VerifierStats::default(),
        })
    }

    /// A verifier for `pki`'s certificates: its root as the trust anchor,
    /// its authorization CA added.
    pub fn from_pki(pki: &crate::pki::Pki, config: VerifierConfig) -> Result<Self, VerifyError> {
        let mut verifier = Verifier::new(&pki.root.certificate, config)?;
        verifier.add_ca(&pki.authority.certificate_coer)?;
        Ok(verifier)
    }

    /// Adds an intermediate CA certificate (COER) that chains to a CA
    /// already trusted. Returns its HashedId8.
    pub fn add_ca(&mut self, certificate_coer: &[u8]) -> Result<Id8, VerifyError> {
        let certificate = decode_certificate(certificate_coer)?;
        let info = self.check_chain(&certificate, certificate_coer)?;
        if !info.is_ca {
            return Err(VerifyError::CertificateChainInvalid {
                id: info.id,
                reason: "not a CA certificate",
            });
        }
        let id = info.id;
        let table = KeyTable::new(&(*info.key.as_affine()).into());
        self.ca_tables.insert(id, Arc::new(table));
        self.trusted.insert(id, info);
        Ok(id)
    }

    /// Trusts a certificate as it is, without checking its chain (e.g. a
    /// test vector whose CA is not available). Its validity and
    /// permissions are still checked on every SPDU it signs.
    pub fn pin_certificate(&mut self, certificate_coer: &[u8]) -> Result<Id8, VerifyError> {
        let certificate = decode_certificate(certificate_coer)?;
        let info = CertInfo::new(&certificate, certificate_coer).map_err(cert_error)?;
        let id = info.id;
        self.trusted.insert(id, info);
        Ok(id)
    }

    /// Its limits.
    pub fn config(&self) -> VerifierConfig {
        self.config
    }

    /// The same trust with other limits (meant for a verifier that has
    /// verified nothing yet: entries beyond smaller limits leave as new
    /// ones arrive).
    pub fn with_config(mut self, config: VerifierConfig) -> Self {
        self.config = config;
        self
    }

    /// What the verifier has done.
    pub fn stats(&self) -> VerifierStats {
        self.stats
    }

    /// Certificates in the cache now (not counting trusted CAs).
    pub fn cached_certificates(&self) -> usize {
        self.cache.len()
    }

    /// Whether the certificate `id` is trusted or cached (an SPDU it signs
    /// costs one signature verification, no chain verification). Changes
    /// no counter.
    pub fn knows(&self, id: &Id8) -> bool {
        self.trusted.contains_key(id) || self.cache.contains_key(id)
    }

    /// Verifies `spdu` (a COER `Ieee1609Dot2Data`) at the receiver's time
    /// `now_us` (Time64).
    pub fn verify<'a>(&mut self, spdu: &'a [u8], now_us: u64) -> Result<Verified<'a>, VerifyError> {
        let result = self.verify_inner(spdu, now_us);
        match result {
            Ok(_) => self.stats.verified += 1,
            Err(_) => self.stats.refused += 1,
        }
        result
    }

    fn verify_inner<'a>(
        &mut self,
        spdu: &'a [u8],
        now_us: u64,
    ) -> Result<Verified<'a>, VerifyError> {
        // 1. version and form
        let parsed = parse_signed(spdu)?;
        let generation_time_us = parsed
            .header
            .generation_time
            .as_ref()
            .map(|t| t.0)
            .ok_or(VerifyError::GenerationTimeNotAvailable)?;
        let psid = u64::try_from(&parsed.header.psid.0)
            .map_err(|_| VerifyError::UnauthorizedPsid(u64::MAX))?;
        // 2. + 3. signer resolved, chain checked once
        let (signer, signer_form) = match &parsed.signer {
            SignerRef::Digest(id) => match self.lookup(id) {
                Some(info) => (info.id, SignerForm::Digest),
                None => return Err(VerifyError::SignerCertificateNotFound(*id)),
            },
            SignerRef::Certificate { certificate, bytes } => {
                let hash = sha256(bytes);
                let id = crate::cert::id8_of_hash(&hash);
                if self.lookup(&id).is_none_or(|info| info.hash != hash) {
                    let info = self.check_chain(certificate, bytes)?;
                    self.insert(info);
                }
                (id, SignerForm::Certificate)
            }
        };
        let (info, table) = match self.cache.get_mut(&signer) {
            Some(entry) => {
                entry.uses = entry.uses.saturating_add(1);
                if entry.uses >= 2 && entry.table.is_none() {
                    entry.table = Some(Box::new(KeyTable::new(
                        &(*entry.info.key.as_affine()).into(),
                    )));
                }
                (&entry.info, entry.table.as_deref())
            }
            None => (self.trusted.get(&signer).expect("resolved above"), None),
        };
        // 4. validity at generationTime
        if generation_time_us < info.valid_from_us {
            return Err(VerifyError::CertificateNotYetValid);
        }
        if generation_time_us >= info.valid_until_us {
            return Err(VerifyError::CertificateExpired);
        }
        // 5. PSID permitted
        if !info.permits(psid) {
            return Err(VerifyError::UnauthorizedPsid(psid));
        }
        // 6. relevance window
        if generation_time_us < now_us && now_us - generation_time_us > self.config.max_age_us {
            return Err(VerifyError::GenerationTimeTooOld {
                age_us: now_us - generation_time_us,
            });
        }
        if generation_time_us > now_us && generation_time_us - now_us > self.config.max_ahead_us {
            return Err(VerifyError::GenerationTimeInFuture {
                ahead_us: generation_time_us - now_us,
            });
        }
        // 7. replay
        let tbs_hash = sha256(parsed.tbs_data);
        let mut key = [0u8; 24];
        key[..8].copy_from_slice(&signer);
        key[8..].copy_from_slice(&tbs_hash[..16]);
        if self.seen.contains(&key) {
            return Err(VerifyError::ReplayedSpdu);
        }
        // 8. signature: SHA-256(SHA-256(tbsData) || SHA-256(certificate))
        let mut input = [0u8; 64];
        input[..32].copy_from_slice(&tbs_hash);
        input[32..].copy_from_slice(&info.hash);
        let digest = sha256(&input);
        let valid = match table {
            Some(table) => verify_digest_table(table, &digest, &parsed.signature),
            None => verify_digest(&info.key, &digest, &parsed.signature),
        };
        if !valid {
            return Err(VerifyError::CryptoVerificationFailure);
        }
        self.remember(key, generation_time_us, now_us);
        Ok(Verified {
            payload: parsed.payload,
            psid,
            generation_time_us,
            signer,
            signer_form,
        })
    }

    /// A trusted or cached certificate, counted as a cache hit or miss.
    fn lookup(&mut self, id: &Id8) -> Option<&CertInfo> {
        let found = self
            .trusted
            .get(id)
            .or_else(|| self.cache.get(id).map(|entry| &entry.info));
        if found.is_some() {
            self.stats.cache_hits += 1;
        } else {
            self.stats.cache_misses += 1;
        }
        found
    }

    /// Checks `certificate`'s link to a trusted CA.
    fn check_chain(
        &mut self,
        certificate: &Certificate,
        bytes: &[u8],
    ) -> Result<CertInfo, VerifyError> {
        let info = CertInfo::new(certificate, bytes).map_err(cert_error)?;
        let invalid = |reason| VerifyError::CertificateChainInvalid {
            id: info.id,
            reason,
        };
        let Issuer::Digest(issuer_id) = info.issuer else {
            return Err(invalid(
                "self-signed certificate that is not the trust anchor",
            ));
        };
        let Some(issuer) = self.trusted.get(&issuer_id) else {
            return Err(invalid("issuer is not a trusted CA"));
        };
        if !issuer.is_ca {
            return Err(invalid("issuer has no certIssuePermissions"));
        }
        if info.valid_from_us < issuer.valid_from_us || info.valid_until_us > issuer.valid_until_us
        {
            return Err(invalid("validity outside the issuer's"));
        }
        let signed = match self.ca_tables.get(&issuer_id) {
            Some(table) => verify_certificate_signature_table(certificate, table, &issuer.hash),
            None => verify_certificate_signature(certificate, &issuer.key, Some(&issuer.hash)),
        };
        if !signed {
            return Err(invalid(CHAIN_SIGNATURE_INVALID));
        }
        self.stats.chains_verified += 1;
        Ok(info)
    }

    fn insert(&mut self, info: CertInfo) {
        if self.config.max_certificates == 0 {
            return;
        }
        while self.cache.len() >= self.config.max_certificates {
            let Some(oldest) = self.cache_order.pop_front() else {
                break;
            };
            if self.cache.remove(&oldest).is_some() {
                self.stats.cache_evictions += 1;
            }
        }
        let id = info.id;
        let entry = Entry {
            info,
            uses: 0,
            table: None,
        };
        if self.cache.insert(id, entry).is_none() {
            self.cache_order.push_back(id);
        }
    }

    fn remember(&mut self, key: ReplayKey, generation_time_us: u64, now_us: u64) {
        // Entries older than the window cannot be replayed: the window
        // refuses them first.
        let horizon = now_us.saturating_sub(self.config.max_age_us);
        while let Some(&(old, t)) = self.seen_order.front() {
            let full = self.seen_order.len() >= self.config.replay_capacity;
            if t >= horizon && !full {
                break;
            }
            if full && t >= horizon {
                self.stats.replay_evictions += 1;
            }
            self.seen_order.pop_front();
            self.seen.remove(&old);
        }
        if self.config.replay_capacity > 0 {
            self.seen.insert(key);
            self.seen_order.push_back((key, generation_time_us));
        }
    }
}
