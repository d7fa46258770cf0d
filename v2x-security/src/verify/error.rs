//! Why an SPDU or certificate was refused.

use crate::cert::{CertError, Id8};
use crate::guard::ParseError;
use crate::spdu::FormError;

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

pub(super) fn cert_error(e: CertError) -> VerifyError {
    match e {
        CertError::Implicit => VerifyError::Unsupported("implicit certificate"),
        CertError::Unsupported(what) => VerifyError::Unsupported(what),
        CertError::InvalidKey => {
            VerifyError::InvalidInput(ParseError::malformed("verifyKeyIndicator", "not on P-256"))
        }
    }
}
