//! `v2x`: command-line front end of the V2X queue-warning stack.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "v2x",
    version,
    about = "V2X queue warning and Dynamic Speed Harmonization emulation stack"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Decode UPER MessageFrames (hex, base64, binary, or WSMP/1609.2-wrapped) to JSON lines.
    Decode(v2x::cli_codec::DecodeArgs),
    /// Encode JSON lines (domain JSON or JER) to upper-case hex MessageFrames.
    Encode(v2x::cli_codec::EncodeArgs),
    /// Run a scenario in one process on virtual time.
    Run(v2x::run::RunArgs),
    /// Look at the emulated link a scenario describes (`v2x link characterize`).
    Link(v2x::cli_link::LinkArgs),
    /// Many runs over a grid of scenario parameters, in parallel, to CSV and figures.
    Sweep(v2x::sweep::SweepArgs),
    /// Figures of a sweep's results (line plots with 95 % CIs, heatmaps).
    Plot(v2x::plot::PlotArgs),
    /// The emulated IEEE 1609.2 PKI on disk (`v2x pki init`, `v2x pki show`).
    Pki(v2x::cli_pki::PkiArgs),
    /// Send the frames of captures with their original spacing to a UDP receiver (the ODE,
    /// V2X Hub, ...) or as link frames on the emulation's multicast group.
    Replay(v2x::cli_replay::ReplayArgs),
}

fn main() -> ExitCode {
    // Logs to stderr like the emulator binaries (`RUST_LOG`, `V2X_LOG_JSON`).
    v2x_emulators::init_logging();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Decode(args) => v2x::cli_codec::decode_cmd(args),
        Command::Encode(args) => v2x::cli_codec::encode_cmd(args),
        Command::Run(args) => v2x::run::execute(args).map(|()| ExitCode::SUCCESS),
        Command::Link(args) => v2x::cli_link::link_cmd(args),
        Command::Sweep(args) => v2x::sweep::execute(args).map(|()| ExitCode::SUCCESS),
        Command::Plot(args) => v2x::plot::execute(args).map(|()| ExitCode::SUCCESS),
        Command::Pki(args) => v2x::cli_pki::pki_cmd(args),
        Command::Replay(args) => v2x::cli_replay::replay_cmd(args),
    };
    match result {
        Ok(code) => code,
        // A closed pipe (`v2x decode ... | head`) is the reader's choice, not
        // an error.
        Err(error)
            if error
                .downcast_ref::<std::io::Error>()
                .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe) =>
        {
            ExitCode::SUCCESS
        }
        Err(error) => {
            eprintln!("v2x: {}", v2x_sim::error_text(error.as_ref()));
            ExitCode::from(2)
        }
    }
}
