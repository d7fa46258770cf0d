//! `v2x decode` and `v2x encode`: frames to JSON lines and back.
//!
//! Decode reads one frame per input line (hex or base64), or one raw binary
//! frame, optionally wrapped in WSMP and/or IEEE 1609.2, and prints one JSON
//! object per frame: the domain view in SI units (`--format json`) or X.697
//! JER (`--format jer`). A line that fails prints
//! `{"error": "...", "kind": "...", "line": N}`; the other lines are still
//! decoded and the command exits 1 at the end. A signed 1609.2 SPDU also
//! reports its signer, PSID and generation time, and with `--trust DIR`
//! whether it verifies (see [`crate::cli_dot2`]); a signed SPDU whose
//! payload is no J2735 MessageFrame still prints its 1609.2 fields, with the
//! frame's error as `frame_error`. Encode is the inverse.

use std::io::{self, BufRead, BufWriter, Read, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use base64::Engine as _;
use clap::{Args, ValueEnum};
use serde_json::{json, Value};
use v2x_codec::ieee1609dot2;
use v2x_codec::wsmp::WsmRepr;
use v2x_codec::{decode_frame, encode_frame, jer, Message, WireMessage};

use crate::cli_dot2::{trust_verifier, Dot2Options};

/// JSON flavour of decode output and encode input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// Domain view in SI units with a "type" field.
    Json,
    /// {"messageId": N, "value": <X.697 JER of the inner message>}.
    Jer,
}

/// How decode input is given.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum InputKind {
    /// Per line, hex or base64; WSMP / 1609.2 wrappers are detected and removed.
    Auto,
    /// Per line, hex of a bare MessageFrame.
    Hex,
    /// Per line, base64 of a bare MessageFrame.
    Base64,
    /// The whole input is one binary MessageFrame.
    Bin,
    /// Per line, hex or base64 of a WSM (WSMP + 1609.2) or of bare Ieee1609Dot2Data.
    Wsm,
    /// A pcap file of radiotap + 802.11 + LLC/SNAP + WSM frames (what the
    /// emulators capture); one output line per frame, with its `time_s`.
    Pcap,
}

/// Arguments of `v2x decode`.
#[derive(Debug, Args)]
pub struct DecodeArgs {
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Json)]
    pub format: Format,
    /// Input encoding.
    #[arg(long, value_enum, default_value_t = InputKind::Auto)]
    pub input: InputKind,
    /// Verify signed 1609.2 SPDUs against this PKI folder (root.oer, aa.oer
    /// and any end-entity .oer, as `v2x pki init` or a run writes them).
    #[arg(long)]
    pub trust: Option<PathBuf>,
    /// Verify at this Unix time (ms) instead of each SPDU's generationTime.
    #[arg(long, requires = "trust")]
    pub at_unix_ms: Option<u64>,
    /// Input file; `-` or absent reads standard input.
    pub file: Option<PathBuf>,
}

/// Wrapping of encode output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Wrap {
    /// Bare MessageFrame.
    None,
    /// Unsecured Ieee1609Dot2Data (03 80 <len> <frame>).
    Dot2,
    /// WSMP v3 around unsecured Ieee1609Dot2Data.
    Wsm,
}

/// Arguments of `v2x encode`.
#[derive(Debug, Args)]
pub struct EncodeArgs {
    /// Input format.
    #[arg(long, value_enum, default_value_t = Format::Json)]
    pub format: Format,
    /// Wrap each frame in 1609.2 or WSMP + 1609.2.
    #[arg(long, value_enum, default_value_t = Wrap::None)]
    pub wrap: Wrap,
    /// PSID of the WSM when `--wrap wsm` (default 0x20; hex with 0x or decimal).
    #[arg(long, default_value = "0x20", value_parser = parse_psid)]
    pub psid: u32,
    /// Input file; `-` or absent reads standard input.
    pub file: Option<PathBuf>,
}

fn parse_psid(s: &str) -> Result<u32, String> {
    let parsed = match s.strip_prefix("0x").or_else(|| s.strip_prefix("0X")) {
        Some(hex) => u32::from_str_radix(hex, 16),
        None => s.parse(),
    };
    parsed.map_err(|e| format!("PSID {s:?}: {e}"))
}

/// A line-level failure: what went wrong and a stable kind for counting.
#[derive(Debug)]
struct LineError {
    kind: &'static str,
    message: String,
}

impl LineError {
    fn new(kind: &'static str, message: impl Into<String>) -> Self {
        LineError {
            kind,
            message: message.into(),
        }
    }
}

impl From<v2x_codec::DecodeError> for LineError {
    fn from(e: v2x_codec::DecodeError) -> Self {
        LineError::new(e.kind(), e.to_string())
    }
}

impl From<v2x_codec::FramingError> for LineError {
    fn from(e: v2x_codec::FramingError) -> Self {
        LineError::new(e.kind(), e.to_string())
    }
}

impl From<v2x_codec::dot2::Dot2Error> for LineError {
    fn from(e: v2x_codec::dot2::Dot2Error) -> Self {
        LineError::new(e.kind(), e.to_string())
    }
}

impl From<v2x_codec::ConversionError> for LineError {
    fn from(e: v2x_codec::ConversionError) -> Self {
        LineError::new("conversion", e.to_string())
    }
}

impl From<v2x_codec::EncodeError> for LineError {
    fn from(e: v2x_codec::EncodeError) -> Self {
        LineError::new("encode", e.to_string())
    }
}

/// Counts of a decode or encode run.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Summary {
    /// Lines that produced output.
    pub ok: usize,
    /// Lines that failed.
    pub failed: usize,
    /// Whether the input, a capture, ended in a record cut short (its
    /// writer stopped part-way through it): read up to it, not a failure.
    pub cut_short: bool,
}

fn open_input(file: &Option<PathBuf>) -> anyhow::Result<Box<dyn BufRead>> {
    Ok(match file {
        Some(path) if path.as_os_str() != "-" => Box::new(io::BufReader::new(
            std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?,
        )),
        _ => Box::new(io::BufReader::new(io::stdin())),
    })
}

/// Text of one line to bytes: hex (optionally `0x`-prefixed, spaces allowed)
/// or base64.
fn text_to_bytes(line: &str, kind: InputKind) -> Result<Vec<u8>, LineError> {
    let compact: String = line.split_whitespace().collect();
    let hex_text = compact
        .strip_prefix("0x")
        .or_else(|| compact.strip_prefix("0X"))
        .unwrap_or(&compact);
    let looks_hex = hex_text.len() % 2 == 0 && hex_text.bytes().all(|b| b.is_ascii_hexdigit());
    match kind {
        InputKind::Hex => {
            hex::decode(hex_text).map_err(|e| LineError::new("input", format!("not hex: {e}")))
        }
        InputKind::Base64 => base64::engine::general_purpose::STANDARD
            .decode(&compact)
            .map_err(|e| LineError::new("input", format!("not base64: {e}"))),
        _ if looks_hex => {
            hex::decode(hex_text).map_err(|e| LineError::new("input", format!("not hex: {e}")))
        }
        _ => base64::engine::general_purpose::STANDARD
            .decode(&compact)
            .map_err(|_| LineError::new("input", "neither hex nor base64")),
    }
}

/// Whether `bytes` start like a WSM (WSMP v3, TPID 0) or a bare
/// Ieee1609Dot2Data rather than a MessageFrame. A J2735 MessageFrame's first
/// octet is 0x00 for every messageId below 256.
fn looks_wrapped(bytes: &[u8]) -> bool {
    matches!(bytes.first(), Some(0x03 | 0x0B))
}

/// Context of a wrapped frame, reported beside the message.
#[derive(Debug, Clone, Copy)]
struct Wrapping {
    psid: Option<u32>,
    security: v2x_codec::ieee1609dot2::Security,
}

/// The MessageFrame, the wrapping, and the `Ieee1609Dot2Data` octets.
fn unwrap(bytes: &[u8]) -> Result<(&[u8], Wrapping, &[u8]), LineError> {
    // WSMP's second octet is the TPID (0) or an element count; 1609.2's is
    // the content tag (0x80..).
    if bytes.get(1).is_some_and(|b| *b >= 0x80) {
        let content = ieee1609dot2::parse(bytes)?;
        let wrapping = Wrapping {
            psid: None,
            security: content.security(),
        };
        return Ok((content.payload(), wrapping, bytes));
    }
    let unwrapped = ieee1609dot2::unwrap_wsm(bytes)?;
    let wsm = v2x_codec::wsmp::Wsm::new_checked(bytes)
        .map_err(|e| LineError::new("wsmp", e.to_string()))?;
    let start = wsm.header_len();
    let dot2 = &bytes[start..start + unwrapped.wsmp.payload_len];
    let wrapping = Wrapping {
        psid: Some(unwrapped.wsmp.psid),
        security: unwrapped.content.security(),
    };
    Ok((unwrapped.content.payload(), wrapping, dot2))
}

fn decode_message(frame: &[u8], format: Format) -> Result<Value, LineError> {
    let wire = decode_frame(frame)?;
    Ok(match format {
        Format::Jer => jer::to_jer(&wire)?,
        Format::Json => serde_json::to_value(Message::from_wire(&wire)?)
            .map_err(|e| LineError::new("encode", e.to_string()))?,
    })
}

fn decode_bytes(
    bytes: &[u8],
    kind: InputKind,
    format: Format,
    dot2: &mut Dot2Options,
) -> Result<Value, LineError> {
    let wrapped = matches!(kind, InputKind::Wsm | InputKind::Pcap)
        || (kind == InputKind::Auto && looks_wrapped(bytes));
    let (frame, wrapping, spdu) = if wrapped {
        let (frame, w, spdu) = unwrap(bytes)?;
        (frame, Some(w), Some(spdu))
    } else {
        (bytes, None, None)
    };
    let signed = spdu.filter(|_| {
        wrapping.is_some_and(|w| w.security == ieee1609dot2::Security::SignedUnverified)
    });
    let signed_fields = signed.map(|spdu| dot2.signed_fields(spdu));
    let mut out = match (decode_message(frame, format), &signed_fields) {
        (Ok(value), _) => value,
        // The 1609.2 part is reported whatever the payload is.
        (Err(e), Some(_)) => json!({"frame_error": {"error": e.message, "kind": e.kind}}),
        (Err(e), None) => return Err(e),
    };
    if let (Some(w), Some(obj)) = (wrapping, out.as_object_mut()) {
        if let Some(psid) = w.psid {
            obj.insert("psid".into(), json!(psid));
        }
        obj.insert("security".into(), json!(w.security));
        for (key, value) in signed_fields.into_iter().flatten() {
            if key == "psid" && obj.get("psid").is_some_and(|p| *p != value) {
                // The WSMP header's PSID differs from the SPDU's.
                let wsmp = obj.remove("psid").expect("present");
                obj.insert("wsmp_psid".into(), wsmp);
            }
            obj.insert(key, value);
        }
    }
    Ok(out)
}

fn write_line(out: &mut impl Write, value: &Value) -> io::Result<()> {
    serde_json::to_writer(&mut *out, value)?;
    out.write_all(b"\n")
}

fn error_value(e: &LineError, line: usize) -> Value {
    json!({"error": e.message, "kind": e.kind, "line": line})
}

fn record(
    summary: &mut Summary,
    out: &mut impl Write,
    result: Result<Value, LineError>,
    line: usize,
) -> io::Result<()> {
    let value = match result {
        Ok(v) => {
            summary.ok += 1;
            v
        }
        Err(e) => {
            summary.failed += 1;
            error_value(&e, line)
        }
    };
    write_line(out, &value)
}

/// Longest input line (and binary input) `v2x decode` reads: 1 MiB, eight
/// times the hex of the largest datagram.
pub const MAX_LINE: usize = 1 << 20;

/// Decodes `input` to JSON lines on `out` (the testable core of `v2x decode`).
pub fn decode_stream(
    input: impl BufRead,
    out: &mut impl Write,
    kind: InputKind,
    format: Format,
) -> anyhow::Result<Summary> {
    decode_stream_with(input, out, kind, format, &mut Dot2Options::default())
}

/// [`decode_stream`], reporting (and, with a verifier, verifying) signed
/// 1609.2 SPDUs as `dot2` says.
pub fn decode_stream_with(
    mut input: impl BufRead,
    out: &mut impl Write,
    kind: InputKind,
    format: Format,
    dot2: &mut Dot2Options,
) -> anyhow::Result<Summary> {
    let mut summary = Summary::default();
    if kind == InputKind::Pcap {
        let mut reader = pcap_file::pcap::PcapReader::new(input).context("not a pcap file")?;
        let mut number = 0;
        while let Some(packet) = reader.next_packet() {
            if packet.as_ref().is_err_and(v2x_io::pcap::cut_short) {
                summary.cut_short = true;
                break;
            }
            number += 1;
            let result = packet
                .map_err(|e| LineError::new("input", format!("pcap: {e}")))
                .and_then(|p| {
                    let time_s = p.timestamp.as_secs_f64();
                    let wsm = v2x_io::pcap::wsm_from_radiotap(&p.data)
                        .map_err(|e| LineError::new("capture", e.to_string()))?;
                    let mut value = decode_bytes(wsm, InputKind::Wsm, format, dot2)?;
                    if let Some(obj) = value.as_object_mut() {
                        obj.insert("time_s".into(), json!(time_s));
                    }
                    Ok(value)
                });
            let stop = result
                .as_ref()
                .is_err_and(|e| e.message.starts_with("pcap:"));
            record(&mut summary, out, result, number)?;
            if stop {
                break;
            }
        }
        return Ok(summary);
    }
    if kind == InputKind::Bin {
        let mut bytes = Vec::new();
        let n = (&mut input)
            .take(MAX_LINE as u64 + 1)
            .read_to_end(&mut bytes)
            .context("reading input")?;
        let result = if n > MAX_LINE {
            Err(LineError::new(
                "input",
                format!("binary input longer than {MAX_LINE} octets"),
            ))
        } else {
            decode_bytes(&bytes, kind, format, dot2)
        };
        record(&mut summary, out, result, 1)?;
        return Ok(summary);
    }
    let mut buf = Vec::new();
    let mut line_no = 0;
    loop {
        buf.clear();
        let n = (&mut input)
            .take(MAX_LINE as u64 + 1)
            .read_until(b'\n', &mut buf)
            .context("reading input")?;
        if n == 0 {
            break;
        }
        line_no += 1;
        if n > MAX_LINE {
            // A line this long is no frame; stop reading rather than
            // buffer (or skip) an input that may never end (`/dev/zero`).
            let e = LineError::new("input", format!("line longer than {MAX_LINE} octets"));
            record(&mut summary, out, Err(e), line_no)?;
            break;
        }
        let result = match std::str::from_utf8(&buf) {
            Err(_) => Err(LineError::new("input", "line is not UTF-8 text")),
            Ok(text) if text.trim().is_empty() => continue,
            Ok(text) => {
                text_to_bytes(text.trim(), kind).and_then(|b| decode_bytes(&b, kind, format, dot2))
            }
        };
        record(&mut summary, out, result, line_no)?;
    }
    Ok(summary)
}

/// `v2x decode`.
pub fn decode_cmd(args: DecodeArgs) -> anyhow::Result<ExitCode> {
    let mut dot2 = Dot2Options {
        verifier: args.trust.as_deref().map(trust_verifier).transpose()?,
        at_us: args
            .at_unix_ms
            .map(|ms| v2x_security::time::time64_from_unix_us(ms.saturating_mul(1_000))),
    };
    let input = open_input(&args.file)?;
    let stdout = io::stdout();
    let mut out = BufWriter::new(stdout.lock());
    let summary = decode_stream_with(input, &mut out, args.input, args.format, &mut dot2)?;
    out.flush()?;
    if summary.cut_short {
        let name = args.file.as_deref().unwrap_or("-".as_ref()).display();
        eprintln!(
            "v2x decode: {name}: the capture ends in a record cut short (its writer stopped \
             part-way through it); read up to it"
        );
    }
    if summary.failed > 0 {
        eprintln!(
            "v2x decode: {} of {} frame(s) failed",
            summary.failed,
            summary.ok + summary.failed
        );
        Ok(ExitCode::from(1))
    } else {
        Ok(ExitCode::SUCCESS)
    }
}

fn encode_value(value: &Value, format: Format, wrap: Wrap, psid: u32) -> Result<String, LineError> {
    let wire: WireMessage = match format {
        Format::Jer => jer::from_jer(value)?,
        Format::Json => {
            let message: Message = serde_json::from_value(value.clone())
                .map_err(|e| LineError::new("input", e.to_string()))?;
            message.to_wire()?
        }
    };
    let frame = encode_frame(&wire)?;
    let bytes = match wrap {
        Wrap::None => frame,
        Wrap::Dot2 => {
            let mut out = Vec::new();
            ieee1609dot2::emit_unsecured(&frame, &mut out);
            out
        }
        Wrap::Wsm => {
            let mut out = Vec::new();
            ieee1609dot2::wrap_wsm(&frame, &WsmRepr::new(psid, 0), &mut out)?;
            out
        }
    };
    Ok(hex::encode_upper(bytes))
}

/// Encodes JSON lines from `input` to hex lines on `out`; a failing line
/// prints its error object instead.
pub fn encode_stream(
    mut input: impl BufRead,
    out: &mut impl Write,
    format: Format,
    wrap: Wrap,
    psid: u32,
) -> anyhow::Result<Summary> {
    let mut summary = Summary::default();
    let mut buf = String::new();
    let mut line_no = 0;
    loop {
        buf.clear();
        if input.read_line(&mut buf).context("reading input")? == 0 {
            break;
        }
        line_no += 1;
        if buf.trim().is_empty() {
            continue;
        }
        let result = serde_json::from_str::<Value>(buf.trim())
            .map_err(|e| LineError::new("input", format!("not JSON: {e}")))
            .and_then(|v| encode_value(&v, format, wrap, psid));
        match result {
            Ok(hex) => {
                summary.ok += 1;
                writeln!(out, "{hex}")?;
            }
            Err(e) => {
                summary.failed += 1;
                write_line(out, &error_value(&e, line_no))?;
            }
        }
    }
    Ok(summary)
}

/// `v2x encode`.
pub fn encode_cmd(args: EncodeArgs) -> anyhow::Result<ExitCode> {
    let input = open_input(&args.file)?;
    let stdout = io::stdout();
    let mut out = BufWriter::new(stdout.lock());
    let summary = encode_stream(input, &mut out, args.format, args.wrap, args.psid)?;
    out.flush()?;
    if summary.failed > 0 {
        eprintln!(
            "v2x encode: {} of {} line(s) failed",
            summary.failed,
            summary.ok + summary.failed
        );
        Ok(ExitCode::from(1))
    } else {
        Ok(ExitCode::SUCCESS)
    }
}
