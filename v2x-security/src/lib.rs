//! IEEE 1609.2 security for the emulation, sans-IO: every time is an
//! argument (a 1609.2 `Time64`, TAI µs since 2004, see [`time`]), nothing
//! reads a clock or a file.
//!
//! - [`pki`]: an emulated PKI derived from a seed (root CA, authorization
//!   CA, explicit end-entity certificates per [`Role`] with appPermissions
//!   and validity), PKCS#8 PEM keys on strings.
//! - [`cert`]: COER encode/decode of certificates, HashedId8, issuing and
//!   checking certificate signatures; [`canonical`]: the canonical form
//!   1609.2 hashes a certificate in, and the identity no re-encoding of its
//!   signature changes (one cache entry per certificate).
//! - [`sign`]: [`Signer`] builds `signedData` SPDUs (hashId sha256, tbsData =
//!   the unsecured MessageFrame + headerInfo { psid, generationTime }, ECDSA
//!   P-256 with RFC 6979 nonces over SHA-256(tbsData) || SHA-256(signer
//!   certificate)); [`SignerPolicy`] is J2945/1's digest-or-certificate rule.
//! - [`verify`]: [`Verifier`], with a bounded certificate cache and replay
//!   memory, refusing with a typed [`VerifyError`] whose
//!   [`name`](VerifyError::name) follows the 1609.2 SPDU result codes.
//! - [`spdu`]: the signed-SPDU profile this crate reads, and guarded decode /
//!   encode of any `Ieee1609Dot2Data`; [`guard`]: the check that keeps
//!   rasn's SEQUENCE OF pre-allocation away from untrusted counts.
//! - [`table`]: the fixed-base tables of the generator and of cached
//!   signers' keys, on the crate's own P-256 arithmetic (field, Jacobian
//!   points, signed-digit tables, wNAF, variable-time inversion; safe Rust,
//!   p256 as the tests' reference), which signing and verification use.
//!
//! Emulated, not implemented: implicit certificates (ECQV), encryption,
//! CRLs and revocation, P2PCD, geographic validity, SSP checks, brainpool
//! and P-384 curves.

pub mod canonical;
pub mod cert;
pub mod digest;
mod ecc;
pub mod guard;
pub mod pki;
pub mod sign;
pub mod spdu;
pub mod table;
pub mod time;
pub mod verify;

pub use cert::{decode_certificate, encode_certificate, hashed_id8, CertInfo, Id8};
pub use guard::ParseError;
pub use pki::{
    signing_key_from_pem, signing_key_to_pem, Credential, Pki, PkiParams, RandomError, Role,
};
pub use sign::{hashed_id3, p2pcd_request, Signer, SignerForm, SignerPolicy};
pub use spdu::{decode_spdu, encode_spdu, parse_signed, FormError, SignedSpdu, SignerRef};
pub use verify::{
    Verified, Verifier, VerifierConfig, VerifierStats, VerifyError, CHAIN_SIGNATURE_INVALID,
};

// The key types in this crate's API (p256's).
pub use p256::ecdsa::{SigningKey, VerifyingKey};
// The rasn-its types in this crate's API.
pub use rasn_its::ieee1609dot2::{Certificate, Ieee1609Dot2Data};

/// rasn-its structures that appear inside SPDUs, for callers that build or
/// inspect them.
pub mod spdu_types {
    pub use rasn_its::ieee1609dot2::{
        HeaderInfo, Ieee1609Dot2Content, SequenceOfCertificate, SignedData, SignerIdentifier,
        ToBeSignedData,
    };
}
