#!/usr/bin/env python3
"""Writes the seed corpus of every fuzz target into fuzz/corpus/<target>/.

Seeds come from the real J2735 vectors in ../shared/vectors (read in place,
never copied into the project) and from the frames the emulators produced in
pcaps/*.pcap (radiotap + 802.11 + LLC/SNAP + WSMP + 1609.2 + MessageFrame):
UPER MessageFrames (BSMs, the TIMs of tim_hex.txt, the emulators'
QueueWarnings) and their inner values for the codec targets, WSMs for the framing target, link
frames for the link and agent targets; for spdu_verify and trust_folder, the
targets write their own genuine seeds (signed SPDUs, PKI folders). Run from
anywhere; idempotent.
"""
import hashlib
import os
import pathlib
import struct
import subprocess

FUZZ = pathlib.Path(__file__).resolve().parent
ROOT = FUZZ.parent
VECTORS = ROOT.parent / "shared" / "vectors"
SNAP = bytes.fromhex("aaaa03000000 88dc".replace(" ", ""))
PER_SOURCE = 150  # seeds taken from each pcap


def hex_lines(name):
    path = VECTORS / name
    if not path.exists():
        return []
    return [bytes.fromhex(l.strip()) for l in path.read_text().splitlines() if l.strip()]


def pcap_packets(path):
    data = path.read_bytes()
    endian = "<" if data[:4] in (b"\xd4\xc3\xb2\xa1", b"\x4d\x3c\xb2\xa1") else ">"
    at = 24
    while at + 16 <= len(data):
        _, _, incl, _ = struct.unpack(endian + "IIII", data[at : at + 16])
        yield data[at + 16 : at + 16 + incl]
        at += 16 + incl


def p_length(buf, at):
    first = buf[at]
    if first < 0x80:
        return first, at + 1
    return ((first & 0x3F) << 8) | buf[at + 1], at + 2


def frame_of_wsm(wsm):
    """The MessageFrame inside an unsecured WSM, or None."""
    try:
        at = 1
        if wsm[0] & 0x08:
            count, at = p_length(wsm, at)
            for _ in range(count):
                at += 1
                n, at = p_length(wsm, at)
                at += n
        at += 1  # TPID
        first = wsm[at]
        at += 1 if first < 0x80 else 2 if first < 0xC0 else 3 if first < 0xE0 else 4
        _, at = p_length(wsm, at)
        if wsm[at : at + 2] != b"\x03\x80":
            return None
        n = wsm[at + 2]
        at += 3
        if n & 0x80:
            k = n & 0x7F
            n = int.from_bytes(wsm[at : at + k], "big")
            at += k
        return wsm[at : at + n]
    except IndexError:
        return None


def frame_value(frame):
    """The value octets of a UPER MessageFrame (extension bit, 15-bit
    messageId, length determinant), or None; the uper targets also decode
    their input as each message type alone."""
    try:
        n, at = p_length(frame, 2)
        return frame[at : at + n] if at + n == len(frame) else None
    except IndexError:
        return None


def link_frame(wsm, sender, seq, tx_us):
    header = b"V2XL" + bytes([1, 40, 0, 0])
    header += struct.pack(">IIQiiihBB", sender, seq, tx_us, 400000000, -830000000, 500, 2000, 172, 0)
    return header + wsm


def dot2_vectors():
    """The real SPDUs and certificate of dot2/signed_hex.txt, and the ODE
    ones without the trailing 00 their store adds."""
    path = VECTORS / "dot2" / "signed_hex.txt"
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        if line.strip():
            octets = bytes.fromhex(line.split()[1])
            out.append(octets)
            if octets.endswith(b"\x00"):
                out.append(octets[:-1])
    return out


def seeds_from_target(target, variable, out, what):
    """Has fuzz target `target` write its own seeds into `out` (the path in
    the environment variable `variable`; signing takes the crate's code, so
    the fuzz binary does it). Builds it if needed; without cargo-fuzz it
    prints why and the target starts from the other seeds. Returns how many
    `genuine-*` seeds `out` holds."""
    env = dict(os.environ, RUSTC_BOOTSTRAP="1", **{variable: str(out)})
    try:
        subprocess.run(
            ["cargo", "fuzz", "run", target, str(out), "--", "-runs=0"],
            cwd=FUZZ, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )
    except (OSError, subprocess.CalledProcessError) as e:
        print(f"make_corpus.py: no {what} for {target} ({e})")
    return len(list(out.glob("genuine-*")))


def genuine_spdus(out):
    """The spdu_verify target's genuine signed SPDUs (its own PKI's, both
    signer forms, sequences), SPDU_VERIFY_SEEDS."""
    return seeds_from_target("spdu_verify", "SPDU_VERIFY_SEEDS", out, "genuine SPDUs")


def trust_folders(out):
    """The trust_folder target's seed folders (TRUST_FOLDER_SEEDS): genuine
    certificates of its own PKI, and the planted files the checks refuse
    (another encoding of a certificate, a CA in an end-entity slot, another
    PKI's authority)."""
    return seeds_from_target("trust_folder", "TRUST_FOLDER_SEEDS", out, "seed folders")


def length_prefixed(*files):
    """One trust_folder input: each file a 2-octet length and its octets."""
    return b"".join(struct.pack(">H", len(f)) + f for f in files)


def ifm_datagrams():
    """ifm_datagram inputs: a source pick (0 loopback, 1 outside the default
    allow-list) and a V2X Hub Immediate Forward datagram around real TIMs and
    BSMs from the shared vectors, and a short SPaT."""
    def ifm(ty, psid, channel, signature, payload):
        return (
            f"Version=0.7\nType={ty}\nPSID={psid}\nPriority=7\nTxMode=CONT\n"
            f"TxChannel={channel}\nTxInterval=0\nDeliveryStart=\nDeliveryStop=\n"
            f"Signature={signature}\nEncryption=False\nPayload={payload}\n"
        ).encode()
    tims = [t.hex().upper() for t in hex_lines("tim_hex.txt")][:6]
    bsms = [b.hex().upper() for b in hex_lines("bsm_hex.txt")][:3]
    out = []
    for pick in (0, 1):
        out += [bytes([pick]) + ifm("TIM", "0x8003", 178, "True", t) for t in tims]
        out += [bytes([pick]) + ifm("BSM", "0x20", 172, "False", b) for b in bsms]
        out.append(bytes([pick]) + ifm("SPAT", "0x8002", 183, "True", "0013"))
    return out


def write(target, seeds):
    out = FUZZ / "corpus" / target
    out.mkdir(parents=True, exist_ok=True)
    for s in seeds:
        (out / hashlib.sha1(s).hexdigest()).write_bytes(s)
    return len(set(seeds))


def main():
    frames = hex_lines("bsm_hex.txt") + hex_lines("tim_hex.txt")
    wsms = []
    for pcap in sorted((ROOT / "pcaps").glob("*.pcap")):
        taken = 0
        for pkt in pcap_packets(pcap):
            i = pkt.find(SNAP)
            if i < 0:
                continue
            wsm = pkt[i + len(SNAP) :]
            wsms.append(wsm)
            f = frame_of_wsm(wsm)
            if f:
                frames.append(f)
            taken += 1
            if taken >= PER_SOURCE:
                break
    # The inner messages alone, TIMs (messageId 31) among them.
    values = [v for v in map(frame_value, frames) if v]
    links = [link_frame(w, 1 + i % 3, i, 1_767_225_600_000_000 + i * 100_000) for i, w in enumerate(wsms)]
    counts = {
        "uper_decode": write("uper_decode", frames + values),
        "uper_roundtrip": write("uper_roundtrip", frames + values),
        "wsmp_dot2": write("wsmp_dot2", wsms + [w[4:] for w in wsms]),
        "link_frame": write("link_frame", links),
        "obu_datagram": write("obu_datagram", [b"\x03" + w for w in wsms] + [b"\x00" + l for l in links]),
        "spdu_verify": write("spdu_verify", dot2_vectors()),
        "ifm_datagram": write("ifm_datagram", ifm_datagrams()),
    }
    counts["spdu_verify"] += genuine_spdus(FUZZ / "corpus" / "spdu_verify")
    # The real certificate in every slot (it chains to no root here).
    certs = [v for v in dot2_vectors() if len(v) == 148]
    counts["trust_folder"] = write("trust_folder", [length_prefixed(*([c] * k)) for c in certs for k in (1, 2, 3)])
    counts["trust_folder"] += trust_folders(FUZZ / "corpus" / "trust_folder")
    print(" ".join(f"{k}={v}" for k, v in counts.items()))


if __name__ == "__main__":
    main()
