//! The checks of a PKI folder's certificates (the parent module's docs),
//! on their octets: what [`load_certificates`](super::load_certificates)
//! reads is checked here, and what the `trust_folder` fuzz target drives.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use v2x_security::canonical::identity;
use v2x_security::cert::{verify_certificate_signature, Issuer};
use v2x_security::{Verifier, VerifierConfig};

use super::{
    is_valid_name, parse_certificate, CertFile, PkiCertificates, PkiFileError, AA_CERT, ROOT_CERT,
};

/// The checks of a PKI folder `dir` (module docs) on its certificates'
/// octets: `root` (`root.oer`), `authority` (`aa.oer`) and `end_entities`
/// (`<name>.oer`, each name as [`write_pki`] accepts). Errors name the
/// files as in `dir`; nothing is read.
pub fn check_certificates(
    dir: &Path,
    root: Vec<u8>,
    authority: Vec<u8>,
    end_entities: Vec<(String, Vec<u8>)>,
) -> Result<PkiCertificates, PkiFileError> {
    let root = parse_certificate(&dir.join(ROOT_CERT), root)?;
    let authority = parse_certificate(&dir.join(AA_CERT), authority)?;
    let mut seen = Identities::default();
    seen.check(&root)?;
    seen.check(&authority)?;
    let mut verifier = anchored(&root, &authority, VerifierConfig::default())?;
    let mut checked = BTreeMap::new();
    for (name, coer) in end_entities {
        let path = dir.join(format!("{name}.oer"));
        if !is_valid_name(&name) {
            return Err(PkiFileError::BadName {
                dir: dir.to_owned(),
                name,
            });
        }
        let cert = parse_certificate(&path, coer)?;
        seen.check(&cert)?;
        if cert.info.is_ca {
            return Err(PkiFileError::CaAsEndEntity { path });
        }
        check_issued_by(&cert, &authority)?;
        learn(&mut verifier, &cert, &authority)?;
        checked.insert(name, cert);
    }
    Ok(PkiCertificates {
        root,
        authority,
        end_entities: checked,
    })
}

/// The certificates of a folder by identity (one per certificate whatever
/// its encoding), to refuse a second file holding one of them.
#[derive(Default)]
struct Identities(BTreeMap<[u8; 32], PathBuf>);

impl Identities {
    fn check(&mut self, cert: &CertFile) -> Result<(), PkiFileError> {
        let key = identity(&cert.certificate, &cert.coer);
        match self.0.get(&key) {
            Some(other) => Err(PkiFileError::SameCertificate {
                path: cert.path.clone(),
                other: other.clone(),
            }),
            None => {
                self.0.insert(key, cert.path.clone());
                Ok(())
            }
        }
    }
}

/// A verifier trusting `root` (self-signed, a CA) with `authority` added
/// (a CA chaining to it).
fn anchored(
    root: &CertFile,
    authority: &CertFile,
    config: VerifierConfig,
) -> Result<Verifier, PkiFileError> {
    let chain_error = |cert: &CertFile, reason: String| PkiFileError::NotChained {
        path: cert.path.clone(),
        issuer: root.path.clone(),
        reason,
    };
    for cert in [root, authority] {
        if !cert.info.is_ca {
            return Err(PkiFileError::NotCa {
                path: cert.path.clone(),
            });
        }
    }
    let mut verifier =
        Verifier::new(&root.certificate, config).map_err(|e| chain_error(root, e.to_string()))?;
    verifier
        .add_ca(&authority.coer)
        .map_err(|e| chain_error(authority, e.to_string()))?;
    Ok(verifier)
}

/// Has `verifier` learn the end entity `cert` (its chain verified).
fn learn(
    verifier: &mut Verifier,
    cert: &CertFile,
    authority: &CertFile,
) -> Result<(), PkiFileError> {
    verifier
        .learn_certificate(&cert.coer)
        .map(|_| ())
        .map_err(|e| PkiFileError::NotChained {
            path: cert.path.clone(),
            issuer: authority.path.clone(),
            reason: e.to_string(),
        })
}

impl PkiCertificates {
    /// A verifier trusting the root, with the authorization CA added and
    /// every end-entity certificate learned (its chain verified; it issues
    /// nothing), so that SPDUs naming them by digest resolve.
    pub fn verifier(&self, config: VerifierConfig) -> Result<Verifier, PkiFileError> {
        let mut verifier = anchored(&self.root, &self.authority, config)?;
        for cert in self.end_entities.values() {
            if cert.info.is_ca {
                return Err(PkiFileError::CaAsEndEntity {
                    path: cert.path.clone(),
                });
            }
            learn(&mut verifier, cert, &self.authority)?;
        }
        Ok(verifier)
    }
}

/// Checks that `cert` is issued by `issuer` (digest and signature).
fn check_issued_by(cert: &CertFile, issuer: &CertFile) -> Result<(), PkiFileError> {
    let not_chained = |reason: &str| PkiFileError::NotChained {
        path: cert.path.clone(),
        issuer: issuer.path.clone(),
        reason: reason.to_owned(),
    };
    if cert.info.issuer != Issuer::Digest(issuer.info.id) {
        return Err(not_chained("issuer digest is not the CA's HashedId8"));
    }
    if !verify_certificate_signature(&cert.certificate, &issuer.info.key, Some(&issuer.info.hash)) {
        return Err(not_chained("issuer signature does not verify"));
    }
    Ok(())
}
