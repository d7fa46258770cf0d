//! The emulated PKI on disk: a folder of COER certificates and PKCS#8 PEM
//! keys, written by `v2x pki init` (and, certificates only, by a run into
//! `OUT/pki/`), read back by the runners and by `v2x decode --trust`.
//!
//! ```text
//! root.oer  root.key.pem         root CA (self-signed): the trust anchor
//! aa.oer    aa.key.pem           authorization CA, issued by the root
//! rsu-0.oer rsu-0.key.pem ...    end entities <name>.oer / <name>.key.pem
//! ```
//!
//! Every file is written by an atomic rename from a temporary file created
//! new (`O_EXCL`, `O_NOFOLLOW`: never through a symlink planted at its
//! name), keys with mode 0600 on unix from their creation on.
//! Reading checks what a mistake on disk would break later, and what a
//! file planted in the folder could abuse: each file is a COER certificate
//! (or PKCS#8 PEM key), each key belongs to its certificate; the root is a
//! self-signed CA, trusted as it is; the authorization CA chains to the
//! root, has certIssuePermissions and permissions inside the root's; every
//! end entity chains to the authorization CA (its permissions inside the
//! CA's) and has no certIssuePermissions (an end entity never issues); no
//! two files hold the same certificate (in two encodings: its signature's
//! s -> n - s, another rSig form). Each refusal is a [`PkiFileError`]
//! naming the file; nothing refused is trusted. [`check_certificates`] does
//! the same on octets in memory (what the `trust_folder` fuzz target
//! drives).

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use v2x_security::{
    decode_certificate, signing_key_from_pem, CertInfo, Certificate, Credential, Pki, PkiParams,
    Role, SigningKey,
};

mod trust;

pub use trust::check_certificates;

/// The root CA's certificate file.
pub const ROOT_CERT: &str = "root.oer";
/// The root CA's key file.
pub const ROOT_KEY: &str = "root.key.pem";
/// The authorization CA's certificate file.
pub const AA_CERT: &str = "aa.oer";
/// The authorization CA's key file.
pub const AA_KEY: &str = "aa.key.pem";

/// Why a PKI folder could not be written or read. Every variant names the
/// file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PkiFileError {
    /// A file the folder must have is not there.
    #[error("{}: missing", .path.display())]
    Missing {
        /// The file.
        path: PathBuf,
    },
    /// Reading or writing failed.
    #[error("{}: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// Not a COER certificate, or one this emulation cannot use (implicit,
    /// not P-256).
    #[error("{}: not a COER certificate: {reason}", .path.display())]
    NotCertificate {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// Not a PKCS#8 PEM P-256 private key.
    #[error("{}: bad PEM: {reason}", .path.display())]
    BadPem {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// The key is not the private key of the certificate beside it.
    #[error("{}: key does not match the public key of {}", .path.display(), .certificate.display())]
    KeyMismatch {
        /// The key file.
        path: PathBuf,
        /// The certificate file.
        certificate: PathBuf,
    },
    /// The certificate is not issued by the CA it should chain to.
    #[error("{}: does not chain to {}: {reason}", .path.display(), .issuer.display())]
    NotChained {
        /// The certificate file.
        path: PathBuf,
        /// The CA certificate file it should chain to.
        issuer: PathBuf,
        /// Which check failed.
        reason: String,
    },
    /// A root or authorization CA certificate without certIssuePermissions.
    #[error("{}: not a CA certificate (no certIssuePermissions)", .path.display())]
    NotCa {
        /// The certificate file.
        path: PathBuf,
    },
    /// An end-entity file holding a CA certificate: trusted, it would issue.
    #[error("{}: a CA certificate (certIssuePermissions) where an end entity is expected", .path.display())]
    CaAsEndEntity {
        /// The certificate file.
        path: PathBuf,
    },
    /// Two files hold the same certificate (two encodings of it, or the
    /// same octets).
    #[error("{}: the same certificate as {} (another encoding of it)", .path.display(), .other.display())]
    SameCertificate {
        /// The later file.
        path: PathBuf,
        /// The file read first.
        other: PathBuf,
    },
    /// An end-entity name that is not a plain file stem.
    #[error("{}: end-entity name {name:?} is not of letters, digits, '-' and '_'", .dir.display())]
    BadName {
        /// The folder.
        dir: PathBuf,
        /// The name.
        name: String,
    },
}

/// A certificate read from a file.
#[derive(Debug, Clone)]
pub struct CertFile {
    /// The file it was read from.
    pub path: PathBuf,
    /// Decoded.
    pub certificate: Certificate,
    /// Its COER octets, as in the file.
    pub coer: Vec<u8>,
    /// What it says.
    pub info: CertInfo,
}

/// The certificates of a PKI folder (no keys): what a receiver trusts.
#[derive(Debug, Clone)]
pub struct PkiCertificates {
    /// `root.oer`.
    pub root: CertFile,
    /// `aa.oer`, checked to chain to the root.
    pub authority: CertFile,
    /// Every other `<name>.oer`, by name, each checked to chain to the
    /// authorization CA.
    pub end_entities: BTreeMap<String, CertFile>,
}

/// A PKI folder read back with its keys.
#[derive(Debug, Clone)]
pub struct LoadedPki {
    pki: Pki,
    end_entities: BTreeMap<String, Credential>,
    from_folder: bool,
}

impl LoadedPki {
    /// The PKI: the loaded root and authorization CA, issuing from the
    /// loaded AA key.
    pub fn pki(&self) -> &Pki {
        &self.pki
    }

    /// The end entities the folder holds, by name (`rsu-0`, ...).
    pub fn end_entities(&self) -> &BTreeMap<String, Credential> {
        &self.end_entities
    }

    /// `pki` without a folder's end entities: every credential is issued
    /// from it.
    pub fn issuing(pki: Pki) -> Self {
        LoadedPki {
            pki,
            end_entities: BTreeMap::new(),
            from_folder: false,
        }
    }

    /// Whether the root and authorization CA were read from a folder.
    pub fn is_from_folder(&self) -> bool {
        self.from_folder
    }

    /// Whether the credential `<role>-<index>` has a key derived from a
    /// seed: no folder and a seeded PKI, or a folder that does not hold it
    /// (issued on the fly with a seed-derived key).
    pub fn is_seeded(&self, role: Role, index: u32) -> bool {
        let name = format!("{}-{index}", role.name());
        !self.end_entities.contains_key(&name) && (self.from_folder || self.pki.is_seeded())
    }

    /// The credential `<role>-<index>`: the folder's if it has one, else
    /// issued now from the loaded authorization CA (deterministic in the
    /// seed and the name, like [`Pki::issue`]).
    pub fn credential(&self, role: Role, index: u32) -> Credential {
        self.credential_with(role, index, role.psids())
    }

    /// As [`LoadedPki::credential`], one issued now permitting `psids`
    /// ([`Pki::issue_with`]).
    pub fn credential_with(&self, role: Role, index: u32, psids: &[u64]) -> Credential {
        let name = format!("{}-{index}", role.name());
        match self.end_entities.get(&name) {
            Some(credential) => credential.clone(),
            None => self.pki.issue_with(&name, psids),
        }
    }
}

fn is_valid_name(name: &str) -> bool {
    !name.is_empty()
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
        && !matches!(name, "root" | "aa")
}

fn check_names(dir: &Path, end_entities: &[(String, Credential)]) -> Result<(), PkiFileError> {
    match end_entities.iter().find(|(name, _)| !is_valid_name(name)) {
        Some((name, _)) => Err(PkiFileError::BadName {
            dir: dir.to_owned(),
            name: name.clone(),
        }),
        None => Ok(()),
    }
}

/// Creates `path` for writing: a new file (`O_EXCL`: never one that is
/// there, and so never through a symlink planted at its name), not through
/// a symlink in its last component (`O_NOFOLLOW`), mode 0600 from its
/// creation on when `secret` (0666 less the umask otherwise), on unix.
fn create_new(path: &Path, secret: bool) -> std::io::Result<std::fs::File> {
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create_new(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NOFOLLOW);
        if secret {
            options.mode(0o600);
        }
    }
    #[cfg(not(unix))]
    let _ = secret;
    options.open(path)
}

/// Writes `bytes` to `path` through a temporary file in the same folder and
/// a rename, so a reader never sees half a file. The temporary file is
/// created new ([`create_new`]): whatever is at its name (a leftover, or a
/// symlink planted there) is unlinked first, never written through, and if
/// something appears there again the write fails. The rename replaces a
/// symlink at `path` itself, not its target.
fn write_atomic(path: &Path, bytes: &[u8], secret: bool) -> Result<(), PkiFileError> {
    let file_name = path.file_name().map(|n| n.to_string_lossy().into_owned());
    let tmp = path.with_file_name(format!(".{}.tmp", file_name.unwrap_or_default()));
    let io = |source| PkiFileError::Io {
        path: tmp.clone(),
        source,
    };
    match std::fs::remove_file(&tmp) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(io(e)),
    }
    let mut file = create_new(&tmp, secret).map_err(io)?;
    let written = file.write_all(bytes).and_then(|()| file.sync_all());
    drop(file);
    let result = written.and_then(|()| std::fs::rename(&tmp, path));
    if result.is_err() {
        // Best effort: a failed write leaves no temporary file behind (the
        // one this call created: it was created new).
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(|source| PkiFileError::Io {
        path: path.to_owned(),
        source,
    })
}

fn write_folder(
    dir: &Path,
    pki: &Pki,
    end_entities: &[(String, Credential)],
    keys: bool,
) -> Result<(), PkiFileError> {
    check_names(dir, end_entities)?;
    std::fs::create_dir_all(dir).map_err(|source| PkiFileError::Io {
        path: dir.to_owned(),
        source,
    })?;
    let parts = [("root", &pki.root), ("aa", &pki.authority)]
        .into_iter()
        .chain(end_entities.iter().map(|(n, c)| (n.as_str(), c)));
    for (name, credential) in parts {
        write_atomic(
            &dir.join(format!("{name}.oer")),
            &credential.certificate_coer,
            false,
        )?;
        if keys {
            let pem = credential.key_pem();
            write_atomic(&dir.join(format!("{name}.key.pem")), pem.as_bytes(), true)?;
        }
    }
    Ok(())
}

/// Writes `pki`'s root and authorization CA and `end_entities` (name,
/// credential) to `dir` (created if needed): `<name>.oer` and
/// `<name>.key.pem` each, `root.oer` first.
pub fn write_pki(
    dir: &Path,
    pki: &Pki,
    end_entities: &[(String, Credential)],
) -> Result<(), PkiFileError> {
    write_folder(dir, pki, end_entities, true)
}

/// Like [`write_pki`], certificates only (what a run publishes: the
/// receivers' trust and the senders' certificates, no private keys).
pub fn write_certificates(
    dir: &Path,
    pki: &Pki,
    end_entities: &[(String, Credential)],
) -> Result<(), PkiFileError> {
    write_folder(dir, pki, end_entities, false)
}

fn read(path: &Path) -> Result<Vec<u8>, PkiFileError> {
    std::fs::read(path).map_err(|source| {
        if source.kind() == std::io::ErrorKind::NotFound {
            PkiFileError::Missing {
                path: path.to_owned(),
            }
        } else {
            PkiFileError::Io {
                path: path.to_owned(),
                source,
            }
        }
    })
}

/// Reads one COER certificate file.
pub fn read_certificate(path: &Path) -> Result<CertFile, PkiFileError> {
    parse_certificate(path, read(path)?)
}

/// The certificate `coer`, read from `path` (named in errors).
pub(crate) fn parse_certificate(path: &Path, coer: Vec<u8>) -> Result<CertFile, PkiFileError> {
    let not_cert = |reason: String| PkiFileError::NotCertificate {
        path: path.to_owned(),
        reason,
    };
    let certificate = decode_certificate(&coer).map_err(|e| not_cert(e.to_string()))?;
    let info = CertInfo::new(&certificate, &coer).map_err(|e| not_cert(e.to_string()))?;
    Ok(CertFile {
        path: path.to_owned(),
        certificate,
        coer,
        info,
    })
}

/// Reads the PEM key at `path` and checks it is `cert`'s.
fn read_key(path: &Path, cert: &CertFile) -> Result<SigningKey, PkiFileError> {
    let bytes = read(path)?;
    let bad_pem = |reason: String| PkiFileError::BadPem {
        path: path.to_owned(),
        reason,
    };
    let text = std::str::from_utf8(&bytes).map_err(|_| bad_pem("not UTF-8 text".into()))?;
    let key = signing_key_from_pem(text).map_err(|e| bad_pem(e.to_string()))?;
    if *key.verifying_key() != cert.info.key {
        return Err(PkiFileError::KeyMismatch {
            path: path.to_owned(),
            certificate: cert.path.clone(),
        });
    }
    Ok(key)
}

/// The end-entity names of the `<name>.oer` files in `dir`, sorted.
fn end_entity_names(dir: &Path) -> Result<Vec<String>, PkiFileError> {
    let io = |source| PkiFileError::Io {
        path: dir.to_owned(),
        source,
    };
    let mut names = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let file_name = entry.map_err(io)?.file_name();
        let Some(name) = file_name.to_str().and_then(|n| n.strip_suffix(".oer")) else {
            continue;
        };
        if is_valid_name(name) {
            names.push(name.to_owned());
        }
    }
    names.sort();
    Ok(names)
}

/// Reads the certificates of the PKI folder `dir` (keys are not needed) and
/// checks them ([`check_certificates`]).
pub fn load_certificates(dir: &Path) -> Result<PkiCertificates, PkiFileError> {
    let root = read(&dir.join(ROOT_CERT))?;
    let authority = read(&dir.join(AA_CERT))?;
    let mut end_entities = Vec::new();
    for name in end_entity_names(dir)? {
        let coer = read(&dir.join(format!("{name}.oer")))?;
        end_entities.push((name, coer));
    }
    check_certificates(dir, root, authority, end_entities)
}

/// The issuing parameters of a loaded authorization CA: its start and
/// length of validity, end entities for the default length or the CA's,
/// whichever is shorter. For a folder written from `Pki::from_seed`, these
/// are the default parameters, so certificates issued on the fly are the
/// ones the seeded PKI issues.
fn params_of(authority: &CertInfo) -> PkiParams {
    let default = PkiParams::default();
    let hours = (authority.valid_until_us - authority.valid_from_us) / 3_600_000_000;
    let ca_hours = u16::try_from(hours).unwrap_or(u16::MAX);
    PkiParams {
        valid_from_s: u32::try_from(authority.valid_from_us / 1_000_000).unwrap_or(u32::MAX),
        ca_validity_hours: ca_hours,
        end_entity_validity_hours: default.end_entity_validity_hours.min(ca_hours),
    }
}

/// Reads the PKI folder `dir` with its keys: root and authorization CA
/// (certificates, keys, the chain), every end-entity pair present (each
/// `<name>.oer` needs its `<name>.key.pem`). End entities the folder does
/// not hold are issued from the loaded authorization CA with keys derived
/// from `seed`.
pub fn load_pki(dir: &Path, seed: u64) -> Result<LoadedPki, PkiFileError> {
    let certificates = load_certificates(dir)?;
    let credential = |cert: &CertFile, key_file: &str| -> Result<Credential, PkiFileError> {
        let key = read_key(&dir.join(key_file), cert)?;
        Ok(Credential {
            certificate: cert.certificate.clone(),
            certificate_coer: cert.coer.clone(),
            key,
        })
    };
    let root = credential(&certificates.root, ROOT_KEY)?;
    let authority = credential(&certificates.authority, AA_KEY)?;
    let mut end_entities = BTreeMap::new();
    for (name, cert) in &certificates.end_entities {
        let loaded = credential(cert, &format!("{name}.key.pem"))?;
        end_entities.insert(name.clone(), loaded);
    }
    let params = params_of(&certificates.authority.info);
    Ok(LoadedPki {
        pki: Pki::from_parts(root, authority, seed, params),
        end_entities,
        from_folder: true,
    })
}
