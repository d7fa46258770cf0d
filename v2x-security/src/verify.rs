//! The sans-IO verifier: a received SPDU and the receiver's clock in, the
//! unsecured payload or a typed refusal out.
//!
//! Checks, in this order (the first that fails names the refusal):
//! 1. version and form (signedData, sha256, embedded data, the profile of
//!    [`crate::spdu`]); generationTime present;
//! 2. signer resolved: the certificate given, or its digest in the cache of
//!    certificates learned from earlier SPDUs or known from a trust folder
//!    ([`Verifier::learn_certificate`]);
//! 3. a new certificate's chain to the trust anchor: its issuer is a known
//!    CA (the anchor or an intermediate added with [`Verifier::add_ca`]),
//!    its validity lies inside the issuer's, its permissions inside the
//!    issuer's certIssuePermissions, the issuer's signature holds;
//!    verified once, then cached (count-bounded, oldest evicted first);
//!    one certificate is one entry whatever its encoding (its
//!    [`identity`](crate::canonical::identity)): another encoding of a
//!    certificate verified already (ECDSA s -> n - s, another rSig form)
//!    needs no chain verification, its HashedId8 joins the entry as an
//!    alias (at most [`MAX_ALIASES`]);
//! 4. the certificate valid at generationTime;
//! 5. the PSID in its appPermissions;
//! 6. generationTime within the window around the receiver's `now`;
//! 7. not a replay (bounded memory of the SPDUs accepted recently);
//! 8. the ECDSA signature (IEEE 1609.2 5.3.1.2.2).
//!
//! An SPDU enters the replay memory only once its signature verified, so
//! forged copies cannot make a genuine SPDU look replayed. Its signature
//! input is the 1609.2 hash of the certificate encoding it names (in
//! canonical form, [`crate::canonical`]), as its signer computed it.
//!
//! Only the anchor and CAs added with [`Verifier::add_ca`] issue
//! certificates; end entities (learned, known, pinned) never do.

mod cache;
mod error;

use std::collections::{HashMap, HashSet, VecDeque};
use std::sync::Arc;

use rasn_its::ieee1609dot2::base_types::Signature;
use rasn_its::ieee1609dot2::Certificate;

use crate::canonical::{certificate_hash, identity};
use crate::cert::{
    certificate_signature_point, certificate_signature_point_table, decode_certificate, sha256,
    verify_certificate_signature, verify_digest, verify_digest_table, CertInfo, Id8, Issuer,
};
use crate::sign::SignerForm;
use crate::spdu::{parse_signed, SignerRef};
use crate::table::KeyTable;

pub use cache::MAX_ALIASES;
use cache::{Cache, Checked, Entry, Identity};
use error::cert_error;
pub use error::VerifyError;

/// The [`VerifyError::CertificateChainInvalid`] reason of a certificate
/// whose issuer's signature was checked and does not verify (the one
/// refusal of a chain that cost an ECDSA verification).
pub const CHAIN_SIGNATURE_INVALID: &str = "issuer signature does not verify";

/// The verifier's limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VerifierConfig {
    /// End-entity certificates learned from SPDUs kept at most, whatever
    /// their memory (least recently used evicted first). Default: no count,
    /// only `certificate_bytes` bounds them.
    pub max_certificates: usize,
    /// Memory for the certificates learned from SPDUs (each entry's
    /// estimate, well under 2 KiB for a certificate of this PKI; least
    /// recently used evicted first).
    pub certificate_bytes: usize,
    /// Memory for signers' key tables ([`KeyTable::SIZE`] each; module
    /// docs of the cache: a signer gets one from its second SPDU while
    /// there is room, tables idle for a second make room).
    pub table_bytes: usize,
    /// Oldest generationTime accepted, before `now`.
    pub max_age_us: u64,
    /// Furthest generationTime accepted, after `now` (clock skew).
    pub max_ahead_us: u64,
    /// SPDUs remembered for replay detection.
    pub replay_capacity: usize,
}

impl Default for VerifierConfig {
    /// The project's defaults (not from a standard): 16 MiB of learned
    /// certificates (thousands of signers), 128 MiB of key tables,
    /// generationTime from 2 s before to 0.5 s after `now` (a few BSM
    /// intervals; J2945/1 leaves the window to the application), 65,536
    /// SPDUs of replay memory (2 s of traffic from 3,000 senders at 10 Hz,
    /// about 5 MiB at most: entries leave as they age out of the window,
    /// so a quiet road holds few; 4,096 overflowed at 1,000 cars).
    fn default() -> Self {
        VerifierConfig {
            max_certificates: usize::MAX,
            certificate_bytes: 16 << 20,
            table_bytes: 128 << 20,
            max_age_us: 2_000_000,
            max_ahead_us: 500_000,
            replay_capacity: 65_536,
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
    /// Certificates heard in another encoding of one verified already
    /// (ECDSA s -> n - s, another rSig form): its HashedId8 added to the
    /// entry, no chain verification, no new entry.
    #[serde(default)]
    pub certificate_variants: u64,
    /// Signer key tables built (from a certificate's second SPDU, while the
    /// table budget had room).
    #[serde(default)]
    pub key_tables_built: u64,
    /// Key tables dropped: idle ones making room, and those of evicted
    /// certificates.
    #[serde(default)]
    pub key_tables_dropped: u64,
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

/// Where a resolved signer's certificate is.
#[derive(Debug, Clone)]
enum Source {
    /// The anchor or a CA.
    Trusted,
    /// In the cache, under this identity.
    Cached(Identity),
    /// Verified for this SPDU, not kept (a cache of no certificates).
    Transient(Box<CertInfo>),
}

/// The sans-IO verifier (module docs).
#[derive(Debug, Clone)]
pub struct Verifier {
    config: VerifierConfig,
    /// The anchor and intermediate CAs: the only issuers, never evicted.
    trusted: HashMap<Id8, CertInfo>,
    /// The trusted CAs' key tables (built once, shared by clones): every
    /// new certificate's issuer signature is checked with one.
    ca_tables: HashMap<Id8, Arc<KeyTable>>,
    /// End-entity certificates, learned, known or pinned.
    cache: Cache,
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
            cache: Cache::default(),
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
    /// already trusted and whose permissions lie inside that CA's. Returns
    /// its HashedId8.
    pub fn add_ca(&mut self, certificate_coer: &[u8]) -> Result<Id8, VerifyError> {
        let certificate = decode_certificate(certificate_coer)?;
        let (info, _) = self.check_chain(&certificate, certificate_coer)?;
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

    /// Learns an end-entity certificate (COER) whose chain verifies to a
    /// trusted CA (as an SPDU's signer certificate would), to keep it
    /// (never evicted, not counted in the cache's limit) so that SPDUs
    /// naming it by digest resolve: e.g. those of a trust folder. It
    /// issues nothing; a certificate with certIssuePermissions is refused.
    /// Returns its HashedId8.
    pub fn learn_certificate(&mut self, certificate_coer: &[u8]) -> Result<Id8, VerifyError> {
        let certificate = decode_certificate(certificate_coer)?;
        let (info, checked) = self.check_chain(&certificate, certificate_coer)?;
        if info.is_ca {
            return Err(VerifyError::CertificateChainInvalid {
                id: info.id,
                reason: "a CA certificate where an end entity is expected",
            });
        }
        let id = info.id;
        let key = identity(&certificate, certificate_coer);
        let limits = self.limits();
        self.cache
            .insert(key, Entry::new(info, Some(checked), true), limits);
        Ok(id)
    }

    /// Knows a certificate as it is, without checking its chain: for test
    /// vectors whose CA is not available, never for a trust folder (use
    /// [`Verifier::learn_certificate`]). It is kept as an end entity (it
    /// issues nothing, whatever its permissions); its validity and
    /// permissions are still checked on every SPDU it signs.
    pub fn pin_certificate(&mut self, certificate_coer: &[u8]) -> Result<Id8, VerifyError> {
        let certificate = decode_certificate(certificate_coer)?;
        let info = CertInfo::new(&certificate, certificate_coer).map_err(cert_error)?;
        let id = info.id;
        let key = identity(&certificate, certificate_coer);
        let limits = self.limits();
        self.cache.insert(key, Entry::new(info, None, true), limits);
        Ok(id)
    }

    fn limits(&self) -> cache::Limits {
        cache::Limits {
            max_learned: self.config.max_certificates,
            learned_bytes: self.config.certificate_bytes,
            table_bytes: self.config.table_bytes,
        }
    }

    /// Octets held by the certificates learned from SPDUs and by all key
    /// tables (estimates, bounded by `certificate_bytes` and `table_bytes`).
    pub fn cache_bytes(&self) -> (usize, usize) {
        self.cache.bytes()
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
        VerifierStats {
            key_tables_built: self.cache.tables_built,
            key_tables_dropped: self.cache.tables_dropped,
            ..self.stats
        }
    }

    /// Certificates learned from SPDUs in the cache now (not counting
    /// trusted CAs, nor those learned with
    /// [`Verifier::learn_certificate`] or pinned): one per certificate,
    /// whatever encodings of it were heard.
    pub fn cached_certificates(&self) -> usize {
        self.cache.learned()
    }

    /// End-entity certificates known for good (learned with
    /// [`Verifier::learn_certificate`] or pinned).
    pub fn known_certificates(&self) -> usize {
        self.cache.pinned()
    }

    /// The HashedId8s that name the certificate `certificate_coer` in the
    /// cache (its encodings heard), first heard first; empty when it is
    /// not there.
    pub fn aliases_of(&self, certificate_coer: &[u8]) -> Vec<Id8> {
        let Ok(certificate) = decode_certificate(certificate_coer) else {
            return Vec::new();
        };
        let key = identity(&certificate, certificate_coer);
        self.cache
            .get(&key)
            .map(|e| e.aliases.iter().map(|(id, _)| *id).collect())
            .unwrap_or_default()
    }

    /// Whether the certificate `id` is trusted or cached (an SPDU it signs
    /// costs one signature verification, no chain verification). Changes
    /// no counter.
    pub fn knows(&self, id: &Id8) -> bool {
        self.trusted.contains_key(id) || self.cache.resolve(id).is_some()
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
        let (signer, signer_form, signer_hash, source) = match &parsed.signer {
            SignerRef::Digest(id) => match self.lookup(id) {
                Some((source, hash)) => (*id, SignerForm::Digest, hash, source),
                None => return Err(VerifyError::SignerCertificateNotFound(*id)),
            },
            SignerRef::Certificate { certificate, bytes } => {
                let hash = certificate_hash(certificate, bytes);
                let id = crate::cert::id8_of_hash(&hash);
                let source = match self.lookup(&id) {
                    // Known under this hash; rSig forms hash alike, so the
                    // form sent must name the point that verified.
                    Some((Source::Cached(key), known))
                        if known == hash
                            && self
                                .cache
                                .get(&key)
                                .is_some_and(|entry| entry.accepts(certificate, true)) =>
                    {
                        Source::Cached(key)
                    }
                    Some((Source::Trusted, known)) if known == hash => Source::Trusted,
                    _ => self.learn(certificate, bytes, id, hash)?,
                };
                (id, SignerForm::Certificate, hash, source)
            }
        };
        let transient;
        let (info, table) = match source {
            Source::Cached(key) => {
                let limits = self.limits();
                let entry = self.cache.use_entry(&key, now_us, limits);
                (&entry.info, entry.table.as_deref())
            }
            Source::Trusted => (self.trusted.get(&signer).expect("resolved above"), None),
            Source::Transient(info) => {
                transient = info;
                (&*transient, None)
            }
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
        // 8. signature: SHA-256(SHA-256(tbsData) || SHA-256(certificate)),
        // the certificate as the SPDU names it.
        let mut input = [0u8; 64];
        input[..32].copy_from_slice(&tbs_hash);
        input[32..].copy_from_slice(&signer_hash);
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

    /// A trusted or known certificate by HashedId8, with the 1609.2 hash of
    /// the encoding it names, counted as a cache hit or miss.
    fn lookup(&mut self, id: &Id8) -> Option<(Source, [u8; 32])> {
        let found = match self.trusted.get(id) {
            Some(info) => Some((Source::Trusted, info.hash)),
            None => self
                .cache
                .resolve(id)
                .map(|(key, _, hash)| (Source::Cached(key), hash)),
        };
        if found.is_some() {
            self.stats.cache_hits += 1;
        } else {
            self.stats.cache_misses += 1;
        }
        found
    }

    /// A signer certificate whose encoding is not known: another encoding
    /// of a certificate verified already becomes an alias of its entry,
    /// anything else has its chain checked and is cached.
    fn learn(
        &mut self,
        certificate: &Certificate,
        bytes: &[u8],
        id: Id8,
        hash: [u8; 32],
    ) -> Result<Source, VerifyError> {
        let key = identity(certificate, bytes);
        if self
            .cache
            .get(&key)
            .is_some_and(|entry| entry.accepts(certificate, false))
        {
            self.cache.add_alias(&key, id, hash);
            self.stats.certificate_variants += 1;
            return Ok(Source::Cached(key));
        }
        let (info, checked) = self.check_chain(certificate, bytes)?;
        let limits = self.limits();
        let entry = Entry::new(info.clone(), Some(checked), false);
        match self.cache.insert(key, entry, limits) {
            Some(evicted) => {
                self.stats.cache_evictions += evicted;
                Ok(Source::Cached(key))
            }
            // Not kept (a cache of none): this SPDU alone is checked with it.
            None => Ok(Source::Transient(Box::new(info))),
        }
    }

    /// Checks `certificate`'s link to a trusted CA; its info and the point
    /// of the issuer's signature.
    fn check_chain(
        &mut self,
        certificate: &Certificate,
        bytes: &[u8],
    ) -> Result<(CertInfo, Checked), VerifyError> {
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
        if !issuer.issue.cover(&info) {
            return Err(invalid(
                "permissions outside the issuer's certIssuePermissions",
            ));
        }
        let point = match self.ca_tables.get(&issuer_id) {
            Some(table) => certificate_signature_point_table(certificate, table, &issuer.hash),
            None => certificate_signature_point(certificate, &issuer.key, Some(&issuer.hash)),
        };
        let (Some(point), Some(Signature::EcdsaNistP256(signature))) =
            (point, &certificate.signature)
        else {
            return Err(invalid(CHAIN_SIGNATURE_INVALID));
        };
        self.stats.chains_verified += 1;
        let s = *signature.s_sig;
        Ok((info, Checked { point, s }))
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
