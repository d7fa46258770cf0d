//! A blocking TraCI client over TCP on the loopback address, on top of the
//! sans-IO codec in [`crate::message`]. It connects only to 127.0.0.1 (SUMO
//! runs on this machine), retrying while SUMO starts, turns Nagle off (each
//! step is one small request and one reply), and bounds every read by a
//! timeout so that a SUMO that hangs is an error, not a hang.

use std::io::{self, Read, Write};
use std::net::{Ipv4Addr, SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use crate::message::{self, Request, Response, ResponseError};
use crate::value::DecodeError;

/// Why an exchange with SUMO failed.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// No connection could be made before the deadline.
    #[error("cannot connect to SUMO on 127.0.0.1:{port} within {waited:?}")]
    Connect {
        /// The port.
        port: u16,
        /// How long it tried.
        waited: Duration,
        /// The last error.
        #[source]
        source: io::Error,
    },
    /// SUMO closed the connection (it exited or crashed).
    #[error("SUMO closed the TraCI connection")]
    Closed,
    /// SUMO did not answer within the read timeout.
    #[error("SUMO did not answer within {0:?}")]
    Timeout(Duration),
    /// Another socket error.
    #[error("TraCI socket: {0}")]
    Io(#[from] io::Error),
    /// A reply that is malformed, or a refusal.
    #[error(transparent)]
    Response(#[from] ResponseError),
}

impl From<DecodeError> for ClientError {
    fn from(e: DecodeError) -> Self {
        ClientError::Response(e.into())
    }
}

/// Which way a recorded message went.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// From the client to SUMO.
    Sent,
    /// From SUMO to the client.
    Received,
}

/// A TraCI connection to SUMO on 127.0.0.1.
#[derive(Debug)]
pub struct Client {
    stream: TcpStream,
    timeout: Duration,
    recording: Option<Vec<(Direction, Vec<u8>)>>,
}

/// Default bound on one reply.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(30);

impl Client {
    /// Connects to 127.0.0.1:`port`, retrying every 20 ms for up to `wait`
    /// (SUMO opens its port only after loading the network).
    pub fn connect(port: u16, wait: Duration) -> Result<Self, ClientError> {
        let addr = SocketAddr::from((Ipv4Addr::LOCALHOST, port));
        let start = Instant::now();
        loop {
            match TcpStream::connect_timeout(&addr, Duration::from_secs(1)) {
                Ok(stream) => {
                    stream.set_nodelay(true)?;
                    let mut c = Client {
                        stream,
                        timeout: DEFAULT_TIMEOUT,
                        recording: None,
                    };
                    c.set_timeout(DEFAULT_TIMEOUT)?;
                    return Ok(c);
                }
                Err(source) if start.elapsed() >= wait => {
                    return Err(ClientError::Connect {
                        port,
                        waited: start.elapsed(),
                        source,
                    })
                }
                Err(_) => std::thread::sleep(Duration::from_millis(20)),
            }
        }
    }

    /// Bounds each reply by `timeout` (default [`DEFAULT_TIMEOUT`]): the
    /// whole reply, not each read, so a peer that trickles octets cannot
    /// stretch one exchange without end.
    pub fn set_timeout(&mut self, timeout: Duration) -> Result<(), ClientError> {
        self.stream.set_read_timeout(Some(timeout))?;
        self.stream.set_write_timeout(Some(timeout))?;
        self.timeout = timeout;
        Ok(())
    }

    /// Keeps a copy of every message sent and received from now on (the
    /// captures in `tests/data` were made this way).
    pub fn record(&mut self) {
        self.recording.get_or_insert_with(Vec::new);
    }

    /// The messages recorded so far, emptied.
    pub fn take_recording(&mut self) -> Vec<(Direction, Vec<u8>)> {
        self.recording
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    fn io(&self, e: io::Error) -> ClientError {
        match e.kind() {
            io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut => {
                ClientError::Timeout(self.timeout)
            }
            io::ErrorKind::UnexpectedEof
            | io::ErrorKind::ConnectionReset
            | io::ErrorKind::ConnectionAborted
            | io::ErrorKind::BrokenPipe => ClientError::Closed,
            _ => ClientError::Io(e),
        }
    }

    /// Sends `requests` as one message and returns SUMO's responses, one per
    /// request.
    pub fn exchange(&mut self, requests: &[Request]) -> Result<Vec<Response>, ClientError> {
        let out = message::encode(requests);
        self.stream.write_all(&out).map_err(|e| self.io(e))?;
        if let Some(rec) = &mut self.recording {
            rec.push((Direction::Sent, out));
        }
        let deadline = Instant::now() + self.timeout;
        let mut header = [0u8; 4];
        self.read_by(&mut header, deadline)?;
        let len = message::message_len(header)?;
        let mut msg = vec![0u8; len];
        msg[..4].copy_from_slice(&header);
        self.read_by(&mut msg[4..], deadline)?;
        let responses = message::decode(requests, &msg[4..]);
        if let Some(rec) = &mut self.recording {
            rec.push((Direction::Received, msg));
        }
        Ok(responses?)
    }

    /// Fills `buf` from the stream by `deadline`, each read's timeout what
    /// is left of it.
    fn read_by(&mut self, mut buf: &mut [u8], deadline: Instant) -> Result<(), ClientError> {
        while !buf.is_empty() {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(ClientError::Timeout(self.timeout));
            }
            self.stream.set_read_timeout(Some(left))?;
            match self.stream.read(buf) {
                Ok(0) => return Err(ClientError::Closed),
                Ok(n) => buf = &mut buf[n..],
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(self.io(e)),
            }
        }
        Ok(())
    }

    /// Sends one request.
    pub fn request(&mut self, request: Request) -> Result<Response, ClientError> {
        let mut r = self.exchange(std::slice::from_ref(&request))?;
        Ok(r.pop().unwrap_or(Response::Ok))
    }

    /// getVersion: (API version, SUMO's version string).
    pub fn version(&mut self) -> Result<(i32, String), ClientError> {
        match self.request(Request::GetVersion)? {
            Response::Version { api, sumo } => Ok((api, sumo)),
            _ => Err(DecodeError::UnexpectedCommand {
                expected: 0,
                got: 0xff,
            }
            .into()),
        }
    }

    /// Closes the simulation; SUMO exits after answering.
    pub fn close(&mut self) -> Result<(), ClientError> {
        self.request(Request::Close).map(|_| ())
    }
}
