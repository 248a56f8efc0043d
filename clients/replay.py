#!/usr/bin/env python3
"""Replay a CSV of device positions to `limen serve` at 1 kHz and record the replies.

A reference client for driver authors, standard library only (docs/protocol.md).

    python3 clients/replay.py --server 127.0.0.1:7400 --input hip.csv --output replies.csv
    python3 clients/replay.py ... --key-file limen.key   (or LIMEN_KEY set: tagged datagrams)

Input: CSV with columns t,x,y,z (seconds, metres, device frame: x right, y up, z towards
the operator); a header row is optional. Output: one row per sent state with the round
trip time and every field of the reply (empty fields when no reply came within --timeout-ms): the
joint command q1..q8, of which the first joint_count are the arm's joints in chain order.
"""
import argparse
import csv
import hashlib
import hmac
import os
import socket
import stat
import struct
import sys
import time

MAGIC = 0x4E4D494C
VERSION = 4
TAG_LEN = 16
HEADER = struct.Struct("<IBBHI")            # magic, version, kind, flags, seq
TRAILER = struct.Struct("<Q16s")            # session, tag: 24 bytes at the end of every datagram
DEVICE_STATE = struct.Struct("<IBBHIQ3dQ16s")   # header + t_us + x, y, z + trailer: 68 bytes
HELLO = struct.Struct("<IBBHIQQ16s")        # header + nonce + trailer: 44 bytes
HELLO_REPLY = struct.Struct("<IBBHIQIIQ16s")  # header + nonce + device_seq + command_seq + trailer: 52
JOINT_SLOTS = 8
# header + t_us + server_time_us + force[3] + theta[4] + q[8] + active, state, flags,
# force_scale, joint_count + 3 reserved bytes + trailer: 184 bytes
REPLY = struct.Struct("<IBBHIQQ3d4d8dHBBfB3xQ16s")
assert DEVICE_STATE.size == 68 and REPLY.size == 184 and HELLO.size == 44 and HELLO_REPLY.size == 52


def load_key(path):
    """The 32-byte key in a key file (64 hex digits, mode 0600), or in LIMEN_KEY; None."""
    if path:
        mode = stat.S_IMODE(os.stat(path).st_mode)
        if mode & 0o077:
            sys.exit(f"{path}: a key file must be for its owner only (mode {mode:04o}); chmod 600 {path}")
        with open(path) as f:
            text = f.read()
    elif os.environ.get("LIMEN_KEY"):
        text = os.environ["LIMEN_KEY"]
    else:
        return None
    try:
        key = bytes.fromhex(text.strip())
    except ValueError:
        key = b""
    if len(key) != 32:
        sys.exit("a key is 64 hexadecimal digits (make one with `limen key new FILE`)")
    return key


def tag(key, data):
    """The tag of a datagram's bytes before the tag: HMAC-SHA256, first 16 bytes; zero without a key."""
    if key is None:
        return bytes(TAG_LEN)
    return hmac.new(key, data, hashlib.sha256).digest()[:TAG_LEN]


def seal(key, datagram):
    return datagram[:-TAG_LEN] + tag(key, datagram[:-TAG_LEN])


def verified(key, datagram):
    return key is None or hmac.compare_digest(datagram[-TAG_LEN:], tag(key, datagram[:-TAG_LEN]))


def hello(sock, server, key, timeout=5.0):
    """Ask limen for its session; returns (session, first seq to use)."""
    nonce = int.from_bytes(os.urandom(8), "little")
    ask = seal(key, HELLO.pack(MAGIC, VERSION, 6, 0, 0, nonce, 0, bytes(TAG_LEN)))
    until = time.monotonic() + timeout
    while time.monotonic() < until:
        sock.sendto(ask, server)
        try:
            data, _ = sock.recvfrom(512)
        except socket.timeout:
            continue
        if len(data) != HELLO_REPLY.size or not verified(key, data):
            continue
        magic, version, kind, flags, _, got, device_seq, _, session, _ = HELLO_REPLY.unpack(data)
        if (magic, version, kind, got) == (MAGIC, VERSION, 7, nonce):
            return session, ((device_seq + 1) & 0xFFFFFFFF) if flags & 1 else 1
    sys.exit(f"no hello reply from limen at {server[0]}:{server[1]} (is it running, with the same key?)")

COLUMNS = (["seq", "rtt_us", "force_x", "force_y", "force_z", "theta1", "theta2", "theta3",
            "theta4"] + [f"q{k}" for k in range(1, JOINT_SLOTS + 1)]
           + ["active", "state", "flags", "force_scale", "joint_count"])


def read_positions(path):
    rows = []
    with open(path, newline="") as f:
        for line_no, row in enumerate(csv.reader(f), start=1):
            if not row or row[0].startswith("#"):
                continue
            try:
                rows.append([float(v) for v in row[:4]])
            except ValueError:
                if line_no == 1:
                    continue  # header row
                sys.exit(f"{path}:{line_no}: expected t,x,y,z numbers, got {row}")
    if not rows:
        sys.exit(f"{path}: no positions")
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--server", default="127.0.0.1:7400", help="limen serve address host:port")
    ap.add_argument("--input", required=True, help="CSV t,x,y,z (device frame, metres)")
    ap.add_argument("--output", required=True, help="CSV of the replies")
    ap.add_argument("--rate", type=float, default=1000.0, help="packets per second")
    ap.add_argument("--key-file", help="the pre-shared key (default: LIMEN_KEY, else none)")
    ap.add_argument("--timeout-ms", type=float, default=5.0,
                    help="how long to wait for each reply before counting it lost (default 5)")
    args = ap.parse_args()
    host, port = args.server.rsplit(":", 1)
    server = (host, int(port))
    positions = read_positions(args.input)
    key = load_key(args.key_file)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(0.05)
    session, first = hello(sock, server, key)
    sock.settimeout(args.timeout_ms / 1000.0)
    period = 1.0 / args.rate
    start = time.perf_counter()
    out = []
    lost = 0
    for k, (t, x, y, z) in enumerate(positions):
        seq = (first + k) & 0xFFFFFFFF
        due = start + k * period
        while time.perf_counter() < due:
            pass
        t_us = int(t * 1e6)
        sent = time.perf_counter()
        state = DEVICE_STATE.pack(MAGIC, VERSION, 1, 0, seq, t_us, x, y, z, session, bytes(TAG_LEN))
        sock.sendto(seal(key, state), server)
        reply = None
        while True:
            try:
                data, _ = sock.recvfrom(512)
            except socket.timeout:
                break
            if len(data) != REPLY.size or not verified(key, data):
                continue
            fields = REPLY.unpack(data)
            if (fields[0] == MAGIC and fields[1] == VERSION and fields[2] == 2 and fields[4] == seq
                    and fields[-2] == session):
                reply = fields
                break
        if reply is None:
            lost += 1
            out.append([seq] + [""] * (len(COLUMNS) - 1))
            continue
        rtt_us = (time.perf_counter() - sent) * 1e6
        out.append([seq, f"{rtt_us:.1f}"] + list(reply[7:-2]))
    with open(args.output, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        w.writerows(out)
    print(f"{len(positions)} states sent, {len(positions) - lost} replies, {lost} lost; wrote {args.output}")


if __name__ == "__main__":
    main()
