#!/usr/bin/env python3
"""A reference external agent (hardware in the loop): one agent of the paper, outside the
co-simulation, on zenoh alone (and numpy). It reads its inbox, runs its own copy of the
paper's loss counting, seeker (eq. 11) and control law (eq. 10) at 1 kHz of wall time, and
beacons at --beacon-hz; it prints a JSON line of its state every --report-s. See README.md."""
import argparse
import hashlib
import hmac
import json
import math
import queue
import struct
import sys
import time

import numpy as np
import zenoh

REC = struct.Struct("<HBBQIIIQ7d")  # the 88-byte beacon record (cosim/docs/wire.md)
TAG, MAGIC, VERSION, KIND = 16, 0x5A43, 2, 1
MU, A, W0, K, WL, WH, RX, TIMEOUT, DT = 50.0, 0.5, 400.0, 55.0, 4.0, 25.0, 150.0, 0.1, 1e-3


def J(r, est=None):
    """The paper's index (eq. 8, J in percent); with ``est``, g(r) (1 - estimated outage)."""
    g = 100.0 * (1 - np.exp(-(r / 50.0) ** 4)) * np.exp(-(r / 150.0) ** 4)
    return g * (1 - est) if est is not None else g * np.exp(-3.0 / 1e7 * r ** 3)


def channel(mac_key, kind, key):
    return hmac.new(mac_key, kind.encode() + b"\0" + key.encode() + b"\0", hashlib.sha256)


def tag(ch, body):
    h = ch.copy()
    h.update(body)
    return h.digest()[:TAG]


def main():
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--run-id", required=True), p.add_argument("--id", type=int, required=True)
    p.add_argument("--n", type=int, default=10), p.add_argument("--x0", type=float, nargs=2, required=True)
    p.add_argument("--connect", default="tcp/127.0.0.1:7447"), p.add_argument("--secret-file", required=True)
    p.add_argument("--beacon-hz", type=float, default=1000.0), p.add_argument("--j-source", default="model")
    p.add_argument("--duration", type=float, default=60.0, help="s of the run (from its first inbox) to take part in")
    p.add_argument("--wait", type=float, default=120.0, help="s to wait for the run's first inbox")
    p.add_argument("--report-s", type=float, default=0.5)
    a = p.parse_args()
    secret = bytes.fromhex(open(a.secret_file).read().strip())
    mac_key = hmac.digest(secret, b"cosim v2 " + a.run_id.encode(), "sha256")
    run = int.from_bytes(hashlib.blake2b(a.run_id.encode(), digest_size=8).digest(), "little")
    root = f"cosim/{a.run_id}/ext/{a.id}"
    ch_in, ch_out = channel(mac_key, "ext-inbox", root + "/inbox"), channel(mac_key, "ext-beacon", root + "/beacon")
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"'), conf.insert_json5("connect/endpoints", json.dumps([a.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false"), conf.insert_json5("connect/timeout_ms", "60000")
    n, me, x, u = a.n, a.id, np.array(a.x0, float), np.zeros(2)
    pos, heard, last_seq = np.zeros((n, 2)), np.full(n, -1e9), np.full(n, -1, np.int64)
    est, link, rhat, xi, eta = np.zeros(n), np.zeros(n, bool), np.zeros(n), np.zeros(n), np.zeros(n)
    q = queue.SimpleQueue()
    born = died = seq = bad = got = 0
    first_rhat, t_off = {}, None
    with zenoh.open(conf) as z:
        sub = z.declare_subscriber(root + "/inbox", lambda s: q.put(s.payload.to_bytes()))
        pub = z.declare_publisher(root + "/beacon")
        start = last = time.monotonic()
        next_beacon = next_report = start
        while time.monotonic() - start < (a.wait if t_off is None else t_off - start + a.duration):
            now = time.monotonic()
            while not q.empty():  # the inbox: records the radio delivered, then a tag over them
                m = q.get()
                body = m[:-TAG]
                if len(m) < TAG or (len(body) % REC.size) or not hmac.compare_digest(tag(ch_in, body), m[-TAG:]):
                    bad += 1
                    continue
                for off in range(0, len(body), REC.size):
                    _, _, _, _, j, life, s, _tick, ts, bx, by, *_ = REC.unpack_from(body, off)
                    if not 0 <= j < n or j == me:
                        continue
                    q_seq = (life << 32) | s
                    gap = q_seq - last_seq[j] - 1 if last_seq[j] >= 0 and q_seq > last_seq[j] else 0
                    est[j] = est[j] * 0.98 ** (min(gap, 500) + 1) + (1 - 0.98 ** min(gap, 500)) * 0.98
                    last_seq[j], pos[j], heard[j], got = max(q_seq, last_seq[j]), (bx, by), now, got + 1
                    t_off = now - ts if t_off is None else t_off  # the run's clock, from its first beacon
            steps = min(int((now - last) / DT), 50)  # catch up on the 1 kHz grid of wall time
            for _ in range(steps):
                last += DT
                t = last - (t_off if t_off is not None else start)
                d = pos - x
                r = np.hypot(d[:, 0], d[:, 1])
                nb = (last - heard <= TIMEOUT) & (r <= RX) & (np.arange(n) != me)
                new, gone = nb & ~link, link & ~nb
                rhat[new], xi[new], eta[new] = r[new], 0.0, J(r[new])
                for j in np.flatnonzero(new):
                    first_rhat.setdefault(int(j), float(r[j]))
                born, died, link = born + int(new.sum()), died + int(gone.sum()), nb
                dith = A * math.sin(W0 * t)
                jj = J(rhat + dith) if a.j_source == "model" else J(r, est)
                eta += DT * WH * (jj - eta) * link
                xi += DT * WL * ((jj - eta) * dith - xi) * link
                rhat[:] = np.clip(rhat + DT * K * xi * link, 1.0, 450.0)
                w = link / np.where(link, r, 1.0)
                u = MU / (1 + link.sum()) * ((1 - (rhat + dith) * w) * link) @ d
                x = x + DT * u
            last = max(last, now - 0.05)
            if now >= next_beacon:  # a beacon: its tick is the host's (cosim/docs/hil.md)
                t = now - (t_off if t_off is not None else start)
                body = REC.pack(MAGIC, VERSION, KIND, run, me, 0, seq, 0, t, x[0], x[1], u[0], u[1], x[0], x[1])
                pub.put(body + tag(ch_out, body))
                seq, next_beacon = seq + 1, max(next_beacon + 1 / a.beacon_hz, now - 0.01)
            if now >= next_report:
                next_report += a.report_s
                print(json.dumps({"t": now - (t_off or start), "synced": t_off is not None, "links": int(link.sum()),
                                  "born": born, "died": died, "r_hat_mean": float(rhat[link].mean()) if link.any()
                                  else None, "r_hat_first": first_rhat,
                                  "r_hat": {int(j): float(rhat[j]) for j in np.flatnonzero(link)}, "x": x.tolist(), "beacons": seq,
                                  "inbox_records": got, "inbox_bad": bad}), flush=True)
            time.sleep(max(0.0, min(next_beacon, last + DT) - time.monotonic()))
        sub.undeclare(), pub.undeclare()
    return 0


if __name__ == "__main__":
    sys.exit(main())
