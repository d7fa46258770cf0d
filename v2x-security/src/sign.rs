//! Signing SPDUs: `signedData` with hashId sha256, `tbsData` = the
//! unsecured MessageFrame + `headerInfo { psid, generationTime }`, and
//! J2945/1's signer rule as a small state machine.

use rasn::types::{FixedOctetString, Integer, OctetString};
use rasn_its::ieee1609dot2::base_types::{
    HashAlgorithm, HashedId3, HashedId8, Opaque, Psid, Signature, Time64,
};
use rasn_its::ieee1609dot2::{
    HeaderInfo, Ieee1609Dot2Content, Ieee1609Dot2Data, SequenceOfCertificate, SignedData,
    SignedDataPayload, SignerIdentifier, ToBeSignedData,
};

use crate::cert::{sha256, sign_digest, signing_digest, Id8};
use crate::pki::Credential;
use crate::time::SECOND_US;

/// How an SPDU names its signer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SignerForm {
    /// `digest`: the certificate's HashedId8.
    Digest,
    /// `certificate`: the full certificate.
    Certificate,
}

impl SignerForm {
    /// `digest` or `certificate`.
    pub const fn name(self) -> &'static str {
        match self {
            SignerForm::Digest => "digest",
            SignerForm::Certificate => "certificate",
        }
    }
}

/// SAE J2945/1 (6.1.2.2): the full certificate on the first SPDU and
/// whenever a second has passed since it was last sent, the digest
/// otherwise. Call [`SignerPolicy::form`] once per SPDU with its
/// generation time.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SignerPolicy {
    interval_us: u64,
    last_certificate_us: Option<u64>,
}

impl Default for SignerPolicy {
    fn default() -> Self {
        Self::new(SECOND_US)
    }
}

impl SignerPolicy {
    /// A policy that sends the certificate every `interval_us`.
    pub fn new(interval_us: u64) -> Self {
        SignerPolicy {
            interval_us,
            last_certificate_us: None,
        }
    }

    /// The form for an SPDU generated at `now_us`; records a certificate.
    /// A clock that went back also gets the certificate.
    pub fn form(&mut self, now_us: u64) -> SignerForm {
        let due = match self.last_certificate_us {
            None => true,
            Some(last) => now_us < last || now_us - last >= self.interval_us,
        };
        if due {
            self.last_certificate_us = Some(now_us);
            SignerForm::Certificate
        } else {
            SignerForm::Digest
        }
    }

    /// Forget the last certificate (e.g. on restart): the next SPDU
    /// carries it.
    pub fn reset(&mut self) {
        self.last_certificate_us = None;
    }
}

/// A node's signer: its credential and its [`SignerPolicy`].
#[derive(Debug, Clone)]
pub struct Signer {
    credential: Credential,
    certificate_hash: [u8; 32],
    /// HashedId8 of the certificate (a digest signer's SignerIdentifier).
    id: Id8,
    policy: SignerPolicy,
}

impl Signer {
    /// A signer with J2945/1's default policy.
    pub fn new(credential: Credential) -> Self {
        Self::with_policy(credential, SignerPolicy::default())
    }

    /// A signer with its own policy.
    pub fn with_policy(credential: Credential, policy: SignerPolicy) -> Self {
        let certificate_hash = sha256(&credential.certificate_coer);
        Signer {
            id: credential.id(),
            credential,
            certificate_hash,
            policy,
        }
    }

    /// The signer certificate's HashedId8.
    pub fn id(&self) -> Id8 {
        self.id
    }

    /// The credential.
    pub fn credential(&self) -> &Credential {
        &self.credential
    }

    /// Signs `frame` (an unsecured MessageFrame) as generated at `now_us`
    /// (Time64), with the signer form the policy picks. Returns the COER
    /// `Ieee1609Dot2Data` and the form used.
    pub fn sign(&mut self, frame: &[u8], psid: u64, now_us: u64) -> (Vec<u8>, SignerForm) {
        let form = self.policy.form(now_us);
        (self.sign_with(frame, psid, now_us, form), form)
    }

    /// The form the signer policy gives an SPDU signed at `now_us` (its
    /// clock moves as for [`Signer::sign`]).
    pub fn policy_form(&mut self, now_us: u64) -> SignerForm {
        self.policy.form(now_us)
    }

    /// Signs `frame` with a given signer form and generation time (the
    /// policy is not consulted). The PSID is not checked against the
    /// certificate's permissions: receivers do that.
    pub fn sign_with(
        &self,
        frame: &[u8],
        psid: u64,
        generation_time_us: u64,
        form: SignerForm,
    ) -> Vec<u8> {
        self.sign_requesting(frame, psid, generation_time_us, form, None)
    }

    /// [`Signer::sign_with`], asking in headerInfo's `p2pcdLearningRequest`
    /// for the certificate whose HashedId3 is `request` (`None`: no
    /// field), IEEE 1609.2 peer-to-peer certificate distribution.
    pub fn sign_requesting(
        &self,
        frame: &[u8],
        psid: u64,
        generation_time_us: u64,
        form: SignerForm,
        request: Option<[u8; 3]>,
    ) -> Vec<u8> {
        let inner = Ieee1609Dot2Data {
            protocol_version: 3,
            content: Ieee1609Dot2Content::UnsecuredData(Opaque(OctetString::from(frame))),
        };
        let payload = SignedDataPayload::builder()
            .data(inner)
            .build()
            .expect("data is present");
        let mut header_info = HeaderInfo::builder()
            .psid(Psid(Integer::from(psid)))
            .generation_time(Time64(generation_time_us))
            .build();
        header_info.p2pcd_learning_request = request.map(|r| HashedId3(FixedOctetString::new(r)));
        let tbs_data = ToBeSignedData {
            payload,
            header_info,
        };
        let tbs = rasn::coer::encode(&tbs_data).expect("ToBeSignedData encodes");
        let signature = sign_digest(
            &self.credential.key,
            &signing_digest(&tbs, &self.certificate_hash),
        );
        let signer = match form {
            SignerForm::Digest => {
                SignerIdentifier::Digest(HashedId8(FixedOctetString::new(self.id())))
            }
            SignerForm::Certificate => {
                SignerIdentifier::Certificate(SequenceOfCertificate(vec![self
                    .credential
                    .certificate
                    .clone()]))
            }
        };
        let data = Ieee1609Dot2Data {
            protocol_version: 3,
            content: Ieee1609Dot2Content::SignedData(Box::new(SignedData {
                hash_id: HashAlgorithm::Sha256,
                tbs_data,
                signer,
                signature: Signature::EcdsaNistP256(signature),
            })),
        };
        rasn::coer::encode(&data).expect("SignedData encodes")
    }
}

/// The HashedId3 of the certificate whose HashedId8 is `id` (both are the
/// low-order octets of its hash).
pub fn hashed_id3(id: &Id8) -> [u8; 3] {
    [id[5], id[6], id[7]]
}

/// The HashedId3 an SPDU's headerInfo asks peers for
/// (`p2pcdLearningRequest`), if any.
pub fn p2pcd_request(header: &HeaderInfo) -> Option<[u8; 3]> {
    header.p2pcd_learning_request.as_ref().map(|h| *h.0)
}
