//! `v2x pki init` and `v2x pki show`: the emulated PKI as a folder on
//! disk (see `v2x_sim::pki_files` for its layout and checks).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Args, Subcommand};
use serde_json::{json, Value};
use v2x_security::cert::Issuer;
use v2x_security::{Pki, Role};
use v2x_sim::pki_files::{read_certificate, write_pki, CertFile};

use crate::cli_dot2::iso_utc;

/// Arguments of `v2x pki`.
#[derive(Debug, Args)]
pub struct PkiArgs {
    /// What to do.
    #[command(subcommand)]
    pub command: PkiCommand,
}

/// `v2x pki` subcommands.
#[derive(Debug, Subcommand)]
pub enum PkiCommand {
    /// Write a PKI folder: root and authorization CA, rsu-*, uav-0 and
    /// vehicle-* certificates (COER) and keys (PKCS#8 PEM).
    Init(InitArgs),
    /// Print one COER certificate as JSON.
    Show(ShowArgs),
}

/// The most vehicle certificates `pki init` writes: the ego and every
/// background car a scenario may have.
pub const MAX_VEHICLES: u32 = v2x_scenario::ranges::MAX_TRAFFIC_VEHICLES + 1;
/// The most RSU certificates `pki init` writes.
pub const MAX_RSUS: u32 = 10_000;

/// Arguments of `v2x pki init`.
#[derive(Debug, Args)]
pub struct InitArgs {
    /// The folder to write (created; must be empty unless --force).
    #[arg(long)]
    pub out: PathBuf,
    /// Derive the keys from this seed (the same seed, the same bytes):
    /// reproducible, and so known to anyone with the seed; for tests only.
    /// Default: keys from the OS's random source.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Vehicle certificates vehicle-0..N-1 (at most the ego and
    /// `traffic.vehicles`' bound).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(..=i64::from(MAX_VEHICLES)))]
    pub vehicles: u32,
    /// RSU certificates rsu-0..N-1.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(..=i64::from(MAX_RSUS)))]
    pub rsus: u32,
    /// Write into a non-empty folder (overwriting the files of the same name).
    #[arg(long)]
    pub force: bool,
}

/// Arguments of `v2x pki show`.
#[derive(Debug, Args)]
pub struct ShowArgs {
    /// A COER certificate file (`.oer`).
    pub file: PathBuf,
}

/// `v2x pki`.
pub fn pki_cmd(args: PkiArgs) -> anyhow::Result<ExitCode> {
    match args.command {
        PkiCommand::Init(args) => init(&args)?,
        PkiCommand::Show(args) => {
            let cert = read_certificate(&args.file)?;
            println!(
                "{}",
                serde_json::to_string_pretty(&certificate_json(&cert))?
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn is_empty_dir(dir: &Path) -> anyhow::Result<bool> {
    match std::fs::read_dir(dir) {
        Ok(mut entries) => Ok(entries.next().is_none()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(true),
        Err(e) => Err(e).with_context(|| format!("reading {}", dir.display())),
    }
}

fn init(args: &InitArgs) -> anyhow::Result<()> {
    if !args.force && !is_empty_dir(&args.out)? {
        anyhow::bail!(
            "{} is not empty (pass --force to write into it)",
            args.out.display()
        );
    }
    let pki = match args.seed {
        Some(seed) => Pki::from_seed(seed),
        None => Pki::random()?,
    };
    let holders = (0..args.rsus)
        .map(|i| (Role::Rsu, i))
        .chain([(Role::Uav, 0)])
        .chain((0..args.vehicles).map(|i| (Role::Vehicle, i)));
    let end_entities: Vec<_> = holders
        .map(|(role, i)| (format!("{}-{i}", role.name()), pki.issue(role, i)))
        .collect();
    write_pki(&args.out, &pki, &end_entities)?;
    let keys = match args.seed {
        Some(seed) => format!(
            "keys derived from seed {seed}: reproducible by anyone with the seed, for tests only"
        ),
        None => "keys from the OS's random source".to_owned(),
    };
    eprintln!(
        "v2x pki: wrote root, aa and {} end entities to {} ({keys})",
        end_entities.len(),
        args.out.display(),
    );
    Ok(())
}

/// A certificate as `v2x pki show` prints it.
pub fn certificate_json(cert: &CertFile) -> Value {
    let info = &cert.info;
    let time32 = |us: u64| json!({"time32": us / 1_000_000, "utc": iso_utc(us)});
    json!({
        "id": hex::encode(info.id),
        "name": info.name,
        "issuer": match info.issuer {
            Issuer::SelfSigned => "self".to_owned(),
            Issuer::Digest(id) => hex::encode(id),
        },
        "valid_from": time32(info.valid_from_us),
        "valid_to": time32(info.valid_until_us),
        "psids": info.app_psids.iter().map(|p| format!("{p:#x}")).collect::<Vec<_>>(),
        "ca": info.is_ca,
        "public_key": hex::encode(info.public_key_sec1()),
    })
}
