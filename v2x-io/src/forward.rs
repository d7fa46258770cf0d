//! Forwarding what a node accepted to UDP receivers outside the emulation
//! (`--forward SINK`): the USDOT ODE's UDP receivers, V2X Hub's
//! MessageReceiver plugin, or anything that takes J2735 over UDP.
//!
//! A sink is a form, a type filter and an address. The forms:
//!
//! - `bare`: the UPER MessageFrame alone (what V2X Hub's MessageReceiver
//!   and the ODE's BSM receiver take);
//! - `dot2`: the IEEE 1609.2 `Ieee1609Dot2Data` as received, signed or not;
//! - `wsmp`: the whole WSM (WSMP header, 1609.2, MessageFrame).
//!
//! The ODE finds the message in a datagram by its start flag, the
//! MessageFrame's first two octets (the messageId: `00 14` BSM, `00 1f`
//! TIM, ...): the first occurrence at offset 0, else the first at an offset
//! of 2 or more; its generic receiver takes whichever known type's flag
//! comes first. It keeps a signed SPDU from the `03 81 00` before the flag.
//! [`ode_locate`] and [`ode_detect`] are that rule; every datagram is checked
//! against it before it is sent, and one in which the rule would find a
//! false start (a flag inside a header: a WSMP header with PSID 0x20 holds
//! `00 20`, PSM's flag) is not sent but counted as `misframed`.
//!
//! Sends are non-blocking on a connected UDP socket per sink: a receiver
//! that is down costs a counter (`ECONNREFUSED` comes back as the socket's
//! pending error and is counted against the datagram it refused), never a
//! wait, never an error of the node.

use std::collections::BTreeMap;
use std::fmt;
use std::io;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::str::FromStr;

use v2x_codec::frame::{ID_BSM, ID_TIM};
use v2x_codec::ieee1609dot2::{self, Dot2Content};

/// What part of a received WSM a sink gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Form {
    /// The UPER MessageFrame alone.
    Bare,
    /// The 1609.2 `Ieee1609Dot2Data` as received (signed or unsecured).
    Dot2,
    /// The whole WSM.
    Wsmp,
}

impl Form {
    /// The form's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Form::Bare => "bare",
            Form::Dot2 => "dot2",
            Form::Wsmp => "wsmp",
        }
    }
}

/// Which messages a sink takes, by messageId.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Filter {
    /// Every message.
    All,
    /// BasicSafetyMessage only.
    Bsm,
    /// TravelerInformation only.
    Tim,
    /// The types the ODE's generic receiver decodes ([`ODE_TYPES`]).
    OdeTypes,
}

impl Filter {
    /// Whether a message with this messageId passes.
    pub fn admits(self, message_id: u16) -> bool {
        match self {
            Filter::All => true,
            Filter::Bsm => message_id == ID_BSM,
            Filter::Tim => message_id == ID_TIM,
            Filter::OdeTypes => ODE_TYPES.iter().any(|(id, _)| *id == message_id),
        }
    }
}

/// The message types (messageId, name) whose start flags the ODE's generic
/// UDP receiver looks for (its `SupportedMessageType`): our QueueWarning
/// and SpeedHarmonization (testMessage08/09) are not among them.
pub const ODE_TYPES: [(u16, &str); 10] = [
    (18, "MAP"),
    (19, "SPAT"),
    (20, "BSM"),
    (28, "RTCM"),
    (29, "SRM"),
    (30, "SSM"),
    (31, "TIM"),
    (32, "PSM"),
    (33, "RSM"),
    (41, "SDSM"),
];

/// The ODE's start-flag rule: where a receiver looking for `message_id`'s
/// flag (its two octets, big-endian) takes the message to start: the first
/// occurrence if it is at offset 0, else the first at offset 2 or more.
pub fn ode_locate(datagram: &[u8], message_id: u16) -> Option<usize> {
    let flag = message_id.to_be_bytes();
    let find = |from: usize| {
        datagram
            .get(from..)?
            .windows(2)
            .position(|w| w == flag)
            .map(|i| i + from)
    };
    match find(0)? {
        0 => Some(0),
        _ => find(2),
    }
}

/// The ODE generic receiver's choice: the known type ([`ODE_TYPES`]) whose
/// flag [`ode_locate`] finds first, as (messageId, offset).
pub fn ode_detect(datagram: &[u8]) -> Option<(u16, usize)> {
    ODE_TYPES
        .iter()
        .filter_map(|(id, _)| ode_locate(datagram, *id).map(|at| (*id, at)))
        .min_by_key(|(_, at)| *at)
}

/// The ODE's header strip: from the `03 81 00` of a signed SPDU before the
/// message's start, else from the start; `None` when the flag is not found.
pub fn ode_strip(datagram: &[u8], message_id: u16) -> Option<&[u8]> {
    let at = ode_locate(datagram, message_id)?;
    let signed = datagram[..at]
        .windows(3)
        .position(|w| w == [0x03, 0x81, 0x00]);
    Some(&datagram[signed.unwrap_or(at)..])
}

/// Port of the ODE's BSM receiver.
pub const ODE_BSM_PORT: u16 = 46800;
/// Port of the ODE's TIM receiver.
pub const ODE_TIM_PORT: u16 = 47900;
/// Port of the ODE's generic receiver.
pub const ODE_GENERIC_PORT: u16 = 44990;
/// Port of V2X Hub's MessageReceiver plugin.
pub const V2XHUB_PORT: u16 = 26789;

/// The presets: name, form, filter, default port.
pub const PRESETS: [(&str, Form, Filter, u16); 4] = [
    ("ode-bsm", Form::Bare, Filter::Bsm, ODE_BSM_PORT),
    ("ode-tim", Form::Dot2, Filter::Tim, ODE_TIM_PORT),
    (
        "ode-generic",
        Form::Dot2,
        Filter::OdeTypes,
        ODE_GENERIC_PORT,
    ),
    ("v2xhub", Form::Bare, Filter::All, V2XHUB_PORT),
];

/// A `--forward` argument: `FORM:HOST:PORT` (FORM `bare`, `dot2` or
/// `wsmp`, every message), or a preset `NAME[:HOST[:PORT]]` (host default
/// 127.0.0.1, port the receiver's). An IPv6 host goes in brackets.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SinkSpec {
    /// The argument as given (the sink's name in reports).
    pub name: String,
    /// What part of the WSM it gets.
    pub form: Form,
    /// Which messages.
    pub filter: Filter,
    /// Where to.
    pub addr: SocketAddr,
    /// Whether the receiver is the ODE's generic one (which picks the type
    /// by the first known flag, rather than looking for one type's).
    pub ode_generic: bool,
}

/// Why a `--forward` argument is not a sink.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SinkSpecError {
    /// Neither a form nor a preset.
    #[error("unknown sink form or preset {0:?} (bare, dot2, wsmp: FORM:HOST:PORT; or ode-bsm, ode-tim, ode-generic, v2xhub [:HOST[:PORT]])")]
    UnknownForm(String),
    /// A form without `HOST:PORT`.
    #[error("{0}: a form needs HOST:PORT, e.g. {0}:127.0.0.1:9000")]
    MissingAddress(String),
    /// A host or port that does not resolve.
    #[error("bad address {0:?}: {1}")]
    BadAddress(String, String),
}

impl FromStr for SinkSpec {
    type Err = SinkSpecError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (head, rest) = match s.split_once(':') {
            Some((h, r)) => (h, Some(r)),
            None => (s, None),
        };
        let form = match head {
            "bare" => Some(Form::Bare),
            "dot2" => Some(Form::Dot2),
            "wsmp" => Some(Form::Wsmp),
            _ => None,
        };
        let (form, filter, host_port, ode_generic) = if let Some(form) = form {
            let rest = rest
                .filter(|r| !r.is_empty())
                .ok_or_else(|| SinkSpecError::MissingAddress(head.to_string()))?;
            (form, Filter::All, rest.to_string(), false)
        } else {
            let (name, form, filter, port) = PRESETS
                .iter()
                .find(|(name, ..)| *name == head)
                .ok_or_else(|| SinkSpecError::UnknownForm(head.to_string()))?;
            let host_port = match rest {
                None | Some("") => format!("127.0.0.1:{port}"),
                Some(r) if has_port(r) => r.to_string(),
                Some(r) => format!("{r}:{port}"),
            };
            (*form, *filter, host_port, *name == "ode-generic")
        };
        let addr = host_port
            .to_socket_addrs()
            .map_err(|e| SinkSpecError::BadAddress(host_port.clone(), e.to_string()))?
            .next()
            .ok_or_else(|| SinkSpecError::BadAddress(host_port.clone(), "no address".into()))?;
        Ok(SinkSpec {
            name: s.to_string(),
            form,
            filter,
            addr,
            ode_generic,
        })
    }
}

/// Whether `host[:port]` names a port: `h:p`, `[v6]:p`.
fn has_port(s: &str) -> bool {
    if let Some(rest) = s.strip_prefix('[') {
        return rest
            .split_once(']')
            .is_some_and(|(_, p)| p.starts_with(':'));
    }
    s.contains(':')
}

/// The parts of one received WSM, as slices of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WsmParts<'a> {
    /// The whole WSM.
    pub wsm: &'a [u8],
    /// The 1609.2 data.
    pub dot2: &'a [u8],
    /// The MessageFrame.
    pub frame: &'a [u8],
    /// Its messageId.
    pub message_id: u16,
}

/// Why a WSM could not be split into forms.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PartsError {
    /// WSMP or 1609.2 did not parse.
    #[error("framing: {0}")]
    Framing(String),
    /// The frame is shorter than a messageId, or its first octet is not 0
    /// (the extension bit and the messageId's high bits of a known type).
    #[error("not a MessageFrame")]
    NotAFrame,
}

/// Splits `wsm` into its forms.
pub fn wsm_parts(wsm: &[u8]) -> Result<WsmParts<'_>, PartsError> {
    let u = ieee1609dot2::unwrap_wsm(wsm).map_err(|e| PartsError::Framing(e.to_string()))?;
    let frame = match u.content {
        Dot2Content::Unsecured(p) => p,
        Dot2Content::SignedUnverified { payload, .. } => payload,
    };
    if frame.len() < 2 {
        return Err(PartsError::NotAFrame);
    }
    // The MessageFrame's extension bit is 0, then 15 bits of messageId.
    let message_id = u16::from_be_bytes([frame[0], frame[1]]);
    if message_id & 0x8000 != 0 {
        return Err(PartsError::NotAFrame);
    }
    Ok(WsmParts {
        wsm,
        dot2: u.dot2,
        frame,
        message_id,
    })
}

impl<'a> WsmParts<'a> {
    /// The datagram of `form`, and the offset of the MessageFrame in it.
    pub fn form(&self, form: Form) -> (&'a [u8], usize) {
        let offset = |outer: &[u8]| self.frame.as_ptr() as usize - outer.as_ptr() as usize;
        match form {
            Form::Bare => (self.frame, 0),
            Form::Dot2 => (self.dot2, offset(self.dot2)),
            Form::Wsmp => (self.wsm, offset(self.wsm)),
        }
    }
}

/// Whether the ODE's rule finds the MessageFrame at `at` in `datagram`:
/// by its own flag, or (generic receiver) as the first known flag.
pub fn ode_finds(datagram: &[u8], message_id: u16, at: usize, generic: bool) -> bool {
    if generic {
        ode_detect(datagram) == Some((message_id, at))
    } else {
        ode_locate(datagram, message_id) == Some(at)
    }
}

/// What a sink did.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize)]
pub struct SinkStats {
    /// The `--forward` argument.
    pub sink: String,
    /// Its address.
    pub addr: String,
    /// Its form.
    pub form: String,
    /// Datagrams sent (taken by the kernel, and no refusal came back).
    pub sent: u64,
    /// Datagrams refused or not sent, by kind in `errors`.
    pub failed: u64,
    /// Failures by kind: `connection_refused` (ICMP port unreachable:
    /// nothing listens), `would_block` (the socket buffer was full), ...
    pub errors: BTreeMap<String, u64>,
    /// Accepted messages the sink's filter passed over.
    pub filtered: u64,
    /// Messages not sent because the ODE's start-flag rule would not find
    /// them where they start in this form.
    pub misframed: u64,
}

impl fmt::Display for SinkStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} sent={} failed={}", self.sink, self.sent, self.failed)?;
        if !self.errors.is_empty() {
            let kinds: Vec<String> = self
                .errors
                .iter()
                .map(|(k, n)| format!("{k}={n}"))
                .collect();
            write!(f, " ({})", kinds.join(" "))?;
        }
        write!(
            f,
            " filtered={} misframed={}",
            self.filtered, self.misframed
        )
    }
}

/// One sink: its spec, socket and counters.
#[derive(Debug)]
pub struct Sink {
    spec: SinkSpec,
    socket: UdpSocket,
    stats: SinkStats,
}

fn error_kind(e: &io::Error) -> String {
    match e.kind() {
        io::ErrorKind::ConnectionRefused => "connection_refused".into(),
        io::ErrorKind::WouldBlock => "would_block".into(),
        io::ErrorKind::HostUnreachable => "host_unreachable".into(),
        io::ErrorKind::NetworkUnreachable => "network_unreachable".into(),
        io::ErrorKind::PermissionDenied => "permission_denied".into(),
        io::ErrorKind::InvalidInput => "invalid_input".into(),
        other => format!("{other:?}").to_lowercase(),
    }
}

impl Sink {
    /// A sink for `spec`: a non-blocking UDP socket connected to its address
    /// (connected, so that ICMP refusals come back as errors to count).
    pub fn open(spec: SinkSpec) -> io::Result<Self> {
        let bind: SocketAddr = if spec.addr.is_ipv4() {
            "0.0.0.0:0".parse().expect("literal")
        } else {
            "[::]:0".parse().expect("literal")
        };
        let socket = UdpSocket::bind(bind)?;
        socket.connect(spec.addr)?;
        socket.set_nonblocking(true)?;
        let stats = SinkStats {
            sink: spec.name.clone(),
            addr: spec.addr.to_string(),
            form: spec.form.name().to_string(),
            ..SinkStats::default()
        };
        Ok(Sink {
            spec,
            socket,
            stats,
        })
    }

    /// The sink's spec.
    pub fn spec(&self) -> &SinkSpec {
        &self.spec
    }

    /// A refusal that came back for an earlier datagram: that one failed.
    fn reconcile(&mut self) {
        if let Ok(Some(e)) = self.socket.take_error() {
            self.stats.sent = self.stats.sent.saturating_sub(1);
            self.fail(&e);
        }
    }

    fn fail(&mut self, e: &io::Error) {
        self.stats.failed += 1;
        *self.stats.errors.entry(error_kind(e)).or_default() += 1;
    }

    /// Sends `datagram` now, without waiting; failures are counted.
    pub fn send(&mut self, datagram: &[u8]) {
        self.reconcile();
        match self.socket.send(datagram) {
            Ok(_) => self.stats.sent += 1,
            Err(e) => {
                if e.kind() == io::ErrorKind::ConnectionRefused {
                    // The refusal of the previous datagram, reported on this
                    // send, which did not go out either.
                    self.stats.sent = self.stats.sent.saturating_sub(1);
                    self.fail(&e);
                }
                tracing::trace!(sink = %self.spec.name, error = %e, "forward failed");
                self.fail(&e);
            }
        }
    }

    /// Offers one accepted WSM: sent in the sink's form if its filter takes
    /// the message and the ODE's rule finds it.
    pub fn offer(&mut self, parts: &WsmParts<'_>) {
        if !self.spec.filter.admits(parts.message_id) {
            self.stats.filtered += 1;
            return;
        }
        let (datagram, at) = parts.form(self.spec.form);
        if !ode_finds(datagram, parts.message_id, at, self.spec.ode_generic) {
            self.stats.misframed += 1;
            tracing::debug!(sink = %self.spec.name, message_id = parts.message_id, "not forwarded: the start-flag rule would misframe it");
            return;
        }
        self.send(datagram);
    }

    /// The counters so far (a refusal already back counted).
    pub fn stats(&mut self) -> SinkStats {
        self.reconcile();
        self.stats.clone()
    }
}

/// The sinks of a node.
#[derive(Debug, Default)]
pub struct Forwarder {
    sinks: Vec<Sink>,
    /// Accepted WSMs that could not be split into forms.
    unparsed: u64,
}

impl Forwarder {
    /// Opens every sink.
    pub fn open(specs: &[SinkSpec]) -> io::Result<Self> {
        let sinks = specs
            .iter()
            .cloned()
            .map(Sink::open)
            .collect::<io::Result<Vec<_>>>()?;
        Ok(Forwarder { sinks, unparsed: 0 })
    }

    /// Whether there are no sinks.
    pub fn is_empty(&self) -> bool {
        self.sinks.is_empty()
    }

    /// Forwards one WSM the node accepted to every sink that takes it.
    pub fn forward(&mut self, wsm: &[u8]) {
        if self.sinks.is_empty() {
            return;
        }
        match wsm_parts(wsm) {
            Ok(parts) => {
                for sink in &mut self.sinks {
                    sink.offer(&parts);
                }
            }
            Err(e) => {
                self.unparsed += 1;
                tracing::debug!(error = %e, "accepted WSM not forwarded");
            }
        }
    }

    /// Every sink's counters.
    pub fn stats(&mut self) -> Vec<SinkStats> {
        self.sinks.iter_mut().map(Sink::stats).collect()
    }

    /// Accepted WSMs that could not be split into forms.
    pub fn unparsed(&self) -> u64 {
        self.unparsed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use v2x_codec::wsmp::WsmRepr;

    #[test]
    fn start_flag_rule() {
        assert_eq!(ode_locate(&[0x00, 0x14, 0x25], 20), Some(0));
        // Offset 1 is skipped (the ODE searches again from 2).
        assert_eq!(ode_locate(&[0x11, 0x00, 0x14, 0x00, 0x14], 20), Some(3));
        assert_eq!(ode_locate(&[0x03, 0x80, 0x05, 0x00, 0x14], 20), Some(3));
        assert_eq!(ode_locate(&[0x03, 0x80], 20), None);
        // PSID 0x20 after TPID 0 reads as PSM's flag to the generic receiver.
        let wsm_header = [
            0x03, 0x00, 0x20, 0x07, 0x03, 0x80, 0x04, 0x00, 0x14, 0x01, 0x00,
        ];
        assert_eq!(
            ode_locate(&wsm_header, 32),
            None,
            "00 20 at offset 1 is skipped"
        );
        assert_eq!(ode_detect(&wsm_header), Some((20, 7)));
        // With WSMP options the TPID and PSID come later: a false PSM start.
        let optioned = [
            0x0B, 0x03, 0x0F, 0x01, 0xAC, 0x00, 0x20, 0x07, 0x03, 0x80, 0x04, 0x00, 0x14,
        ];
        assert_eq!(ode_detect(&optioned), Some((32, 5)));
        assert!(!ode_finds(&optioned, 20, 11, true));
        assert!(ode_finds(&optioned, 20, 11, false));
    }

    #[test]
    fn forms_and_offsets() {
        let frame = [0x00, 0x14, 0x02, 0xAB, 0xCD];
        let mut wsm = Vec::new();
        ieee1609dot2::wrap_wsm(&frame, &WsmRepr::new(0x20, 0), &mut wsm).unwrap();
        let parts = wsm_parts(&wsm).unwrap();
        assert_eq!(parts.message_id, 20);
        assert_eq!(parts.form(Form::Bare), (&frame[..], 0));
        let (dot2, at) = parts.form(Form::Dot2);
        assert_eq!(&dot2[..3], [0x03, 0x80, 0x05]);
        assert_eq!(at, 3);
        assert_eq!(&dot2[at..], frame);
        let (w, at) = parts.form(Form::Wsmp);
        assert_eq!(&w[at..], frame);
        for form in [Form::Bare, Form::Dot2, Form::Wsmp] {
            let (d, at) = parts.form(form);
            assert!(ode_finds(d, 20, at, false), "{form:?}");
            assert_eq!(ode_strip(d, 20), Some(&frame[..]));
        }
        assert!(wsm_parts(b"junk").is_err());
    }

    #[test]
    fn sink_syntax() {
        let s: SinkSpec = "ode-bsm".parse().unwrap();
        assert_eq!(s.addr, "127.0.0.1:46800".parse().unwrap());
        assert_eq!((s.form, s.filter), (Form::Bare, Filter::Bsm));
        let s: SinkSpec = "ode-tim:127.0.0.2".parse().unwrap();
        assert_eq!(s.addr, "127.0.0.2:47900".parse().unwrap());
        let s: SinkSpec = "v2xhub:127.0.0.1:9999".parse().unwrap();
        assert_eq!(s.addr, "127.0.0.1:9999".parse().unwrap());
        let s: SinkSpec = "ode-generic:[::1]".parse().unwrap();
        assert_eq!(s.addr, "[::1]:44990".parse().unwrap());
        assert!(s.ode_generic);
        let s: SinkSpec = "wsmp:127.0.0.1:7000".parse().unwrap();
        assert_eq!((s.form, s.filter), (Form::Wsmp, Filter::All));
        assert!(matches!(
            "dot2".parse::<SinkSpec>(),
            Err(SinkSpecError::MissingAddress(_))
        ));
        assert!(matches!(
            "udp:1.2.3.4:5".parse::<SinkSpec>(),
            Err(SinkSpecError::UnknownForm(_))
        ));
        assert!(matches!(
            "bare:127.0.0.1:notaport".parse::<SinkSpec>(),
            Err(SinkSpecError::BadAddress(..))
        ));
    }

    #[test]
    fn a_sink_that_is_down_counts_failures() {
        // A port with nothing behind it: bind, learn the port, close.
        let port = UdpSocket::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let mut sink = Sink::open(format!("bare:127.0.0.1:{port}").parse().unwrap()).unwrap();
        for _ in 0..10 {
            sink.send(&[0x00, 0x14, 0x00]);
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
        let stats = sink.stats();
        assert_eq!(stats.sent, 0, "{stats}");
        assert_eq!(stats.failed, 10, "{stats}");
        assert_eq!(stats.errors.get("connection_refused"), Some(&10));
    }
}
