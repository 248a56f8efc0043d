#!/usr/bin/env python3
"""Replay a CSV of device positions to `limen serve` at 1 kHz and record the replies.

A reference client for driver authors, standard library only (docs/protocol.md).

    python3 clients/replay.py --server 127.0.0.1:7400 --input hip.csv --output replies.csv

Input: CSV with columns t,x,y,z (seconds, metres, device frame: x right, y up, z towards
the operator); a header row is optional. Output: one row per sent state with the round
trip time and every field of the reply (empty fields when no reply came within 5 ms): the
joint command q1..q8, of which the first joint_count are the arm's joints in chain order.
"""
import argparse
import csv
import socket
import struct
import sys
import time

MAGIC = 0x4E4D494C
VERSION = 3
HEADER = struct.Struct("<IBBHI")            # magic, version, kind, flags, seq
DEVICE_STATE = struct.Struct("<IBBHIQ3d")   # header + t_us + x, y, z: 44 bytes
JOINT_SLOTS = 8
# header + t_us + server_time_us + force[3] + theta[4] + q[8] + active, state, flags,
# force_scale, joint_count + 3 reserved bytes: 160 bytes
REPLY = struct.Struct("<IBBHIQQ3d4d8dHBBfB3x")
assert DEVICE_STATE.size == 44 and REPLY.size == 160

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
    args = ap.parse_args()
    host, port = args.server.rsplit(":", 1)
    server = (host, int(port))
    positions = read_positions(args.input)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(0.005)
    period = 1.0 / args.rate
    start = time.perf_counter()
    out = []
    lost = 0
    for seq, (t, x, y, z) in enumerate(positions):
        due = start + seq * period
        while time.perf_counter() < due:
            pass
        t_us = int(t * 1e6)
        sent = time.perf_counter()
        sock.sendto(DEVICE_STATE.pack(MAGIC, VERSION, 1, 0, seq, t_us, x, y, z), server)
        reply = None
        while True:
            try:
                data, _ = sock.recvfrom(512)
            except socket.timeout:
                break
            if len(data) != REPLY.size:
                continue
            fields = REPLY.unpack(data)
            if fields[0] == MAGIC and fields[1] == VERSION and fields[2] == 2 and fields[4] == seq:
                reply = fields
                break
        if reply is None:
            lost += 1
            out.append([seq] + [""] * (len(COLUMNS) - 1))
            continue
        rtt_us = (time.perf_counter() - sent) * 1e6
        out.append([seq, f"{rtt_us:.1f}"] + list(reply[7:]))
    with open(args.output, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        w.writerows(out)
    print(f"{len(positions)} states sent, {len(positions) - lost} replies, {lost} lost; wrote {args.output}")


if __name__ == "__main__":
    main()
