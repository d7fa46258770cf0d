//! A TraCI peer that misbehaves on a real TCP socket on 127.0.0.1: one that
//! trickles its reply an octet at a time (each read within the timeout, the
//! whole reply far beyond it) is cut off at the timeout, and one whose
//! error text is 100 kB long yields an error of bounded length.

use std::io::{Read, Write};
use std::net::TcpListener;
use std::time::{Duration, Instant};

use v2x_traci::client::{Client, ClientError};
use v2x_traci::constants::{CMD_GETVERSION, RTYPE_ERR};
use v2x_traci::message::MAX_ERROR_TEXT;

/// A one-connection peer on a free port: reads one request, then runs
/// `reply` on the socket.
fn peer(reply: impl FnOnce(&mut std::net::TcpStream) + Send + 'static) -> u16 {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    std::thread::spawn(move || {
        let (mut s, _) = listener.accept().unwrap();
        let mut header = [0u8; 4];
        s.read_exact(&mut header).unwrap();
        let mut rest = vec![0u8; u32::from_be_bytes(header) as usize - 4];
        s.read_exact(&mut rest).unwrap();
        reply(&mut s);
    });
    port
}

/// A GetVersion status reply with `result` and `description`.
fn status_reply(result: u8, description: &[u8]) -> Vec<u8> {
    let mut command = vec![CMD_GETVERSION, result];
    command.extend_from_slice(&(description.len() as u32).to_be_bytes());
    command.extend_from_slice(description);
    // Extended command length: 0, then 4 octets of (1 + 4 + id + content).
    let mut framed = vec![0u8];
    framed.extend_from_slice(&((command.len() + 5) as u32).to_be_bytes());
    framed.extend_from_slice(&command);
    let mut msg = ((framed.len() + 4) as u32).to_be_bytes().to_vec();
    msg.extend_from_slice(&framed);
    msg
}

#[test]
fn a_trickled_reply_is_cut_off_at_the_timeout_not_per_read() {
    let port = peer(|s| {
        for b in status_reply(RTYPE_ERR, &[b'x'; 40]) {
            if s.write_all(&[b]).is_err() {
                return;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    });
    let mut c = Client::connect(port, Duration::from_secs(5)).unwrap();
    c.set_timeout(Duration::from_millis(500)).unwrap();
    let started = Instant::now();
    let err = c.version().unwrap_err();
    let took = started.elapsed();
    assert!(matches!(err, ClientError::Timeout(_)), "{err}");
    // 50 octets at 100 ms each would take 5 s.
    assert!(took < Duration::from_secs(2), "took {took:?}");
}

#[test]
fn a_long_error_text_is_cut() {
    let port = peer(|s| {
        let _ = s.write_all(&status_reply(RTYPE_ERR, &[b'e'; 100_000]));
    });
    let mut c = Client::connect(port, Duration::from_secs(5)).unwrap();
    let err = c.version().unwrap_err().to_string();
    assert!(err.len() < MAX_ERROR_TEXT + 200, "{} octets", err.len());
    assert!(err.contains("octets cut"), "{err}");
}
