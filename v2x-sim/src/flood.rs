//! The `verify_flood` attacker's frames: signed SPDUs that each cost the
//! receiver an ECDSA verification before it can refuse them, made without
//! signing (the attacker pays a few octets of randomness a frame, the
//! receiver a verification). In turn:
//!
//! - **made-up certificate**: an SPDU carrying a certificate that names the
//!   receivers' authorization CA as its issuer (a genuine RSU certificate
//!   with its signature's `s` replaced by random octets, so each frame's
//!   certificate is new): a chain verification each;
//! - **bad signature**: an SPDU naming the genuine RSU certificate by its
//!   digest, with a random signature `s`: a signature verification each,
//!   once the receiver knows that certificate.
//!
//! Both carry the PSID the RSU's certificate permits and a fresh
//! generationTime, so that no cheap check refuses them first.

use bytes::Bytes;
use rand::RngCore;
use rand_chacha::ChaCha8Rng;
use v2x_codec::ieee1609dot2;
use v2x_codec::wsmp::{WsmRepr, WsmpOptions};
use v2x_node::node::dbm_i8;
use v2x_node::security::time64;
use v2x_node::Instant;
use v2x_security::{Credential, Signer, SignerForm, SigningKey};

/// One kind of flood frame: a signed WSM and where to patch it.
#[derive(Debug, Clone)]
struct Template {
    wsm: Vec<u8>,
    /// Offset of the 8-octet generationTime.
    time_at: usize,
    /// Offsets of 32-octet fields made random each frame.
    random_at: Vec<usize>,
}

impl Template {
    fn new(signer: &Signer, form: SignerForm, psid: u32, channel: u8, tx_power_dbm: f64) -> Self {
        // A generationTime whose octets appear nowhere else in the frame.
        let t0: u64 = 0x0123_4567_89AB_CDEF;
        let spdu = signer.sign_with(&[0u8; 64], u64::from(psid), t0, form);
        let header = WsmRepr {
            options: WsmpOptions {
                channel: Some(channel),
                data_rate: Some(12),
                tx_power_dbm: Some(dbm_i8(tx_power_dbm)),
            },
            ..WsmRepr::new(psid, 0)
        };
        let mut wsm = Vec::new();
        ieee1609dot2::wrap_wsm_dot2(&spdu, &header, &mut wsm).expect("a small SPDU frames");
        let time_at = find(&wsm, &t0.to_be_bytes()).expect("generationTime is in the SPDU");
        // The SPDU's signature s: its last 32 octets.
        let mut random_at = vec![wsm.len() - 32];
        if form == SignerForm::Certificate {
            let cert = &signer.credential().certificate_coer;
            let at = find(&wsm, cert).expect("the certificate is in the SPDU");
            random_at.push(at + cert.len() - 32);
        }
        Template {
            wsm,
            time_at,
            random_at,
        }
    }

    fn frame(&self, now: Instant, rng: &mut ChaCha8Rng) -> Bytes {
        let mut wsm = self.wsm.clone();
        wsm[self.time_at..self.time_at + 8].copy_from_slice(&time64(now).to_be_bytes());
        for &at in &self.random_at {
            rng.fill_bytes(&mut wsm[at..at + 32]);
        }
        wsm.into()
    }
}

fn find(haystack: &[u8], needle: &[u8]) -> Option<usize> {
    haystack.windows(needle.len()).position(|w| w == needle)
}

/// The flood's frames (module docs).
#[derive(Debug, Clone)]
pub struct VerifyFlood {
    made_up: Template,
    bad_signature: Template,
    next_is_made_up: bool,
}

impl VerifyFlood {
    /// Frames about `rsu`, the genuine RSU's credential (only its
    /// certificate is used: the signatures are made with `key`, a key of
    /// the attacker's), with `psid`, on `channel` at `tx_power_dbm`.
    pub fn new(
        rsu: &Credential,
        key: SigningKey,
        psid: u32,
        channel: u8,
        tx_power_dbm: f64,
    ) -> Self {
        let signer = Signer::new(Credential {
            certificate: rsu.certificate.clone(),
            certificate_coer: rsu.certificate_coer.clone(),
            key,
        });
        VerifyFlood {
            made_up: Template::new(
                &signer,
                SignerForm::Certificate,
                psid,
                channel,
                tx_power_dbm,
            ),
            bad_signature: Template::new(&signer, SignerForm::Digest, psid, channel, tx_power_dbm),
            next_is_made_up: true,
        }
    }

    /// The next frame, generated at `now`.
    pub fn frame(&mut self, now: Instant, rng: &mut ChaCha8Rng) -> Bytes {
        let made_up = self.next_is_made_up;
        self.next_is_made_up = !made_up;
        if made_up {
            self.made_up.frame(now, rng)
        } else {
            self.bad_signature.frame(now, rng)
        }
    }
}
