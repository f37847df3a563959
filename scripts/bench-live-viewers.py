#!/usr/bin/env python3
"""The live view's cost, in one sitting: real-time runs of the main job's default (paper case 2,
HRNTSMC) without --live, with --live and no viewer, with one and four viewers (Foxglove's npm
client, scripts/readers/live-client.mjs, subscribed to every channel, on this same host), and
with one viewer that subscribes to everything and then never reads. The configurations take
turns, ROUNDS times, so that the machine's drift falls on all of them alike. For each: the
loop's tick lateness p99/p99.9 and round trip p99 (report.json), the missed cycles, the
monitor's own CPU time per second of run (utime+stime from /proc, its children not counted),
and what the viewers were sent and missed (report.json's live).

    cargo build --release --workspace --bins && npm ci --prefix scripts/readers
    python3 scripts/bench-live-viewers.py [ROUNDS] [SECONDS]
"""
import base64
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MONITOR = os.path.join(ROOT, "target/release/monitor")
CLIENT = os.path.join(ROOT, "scripts/readers/live-client.mjs")
TICKS = os.sysconf("SC_CLK_TCK")
CONFIGS = ["no --live", "0 viewers", "1 viewer", "4 viewers", "1 stalled viewer"]


def cpu_s(pid):
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS


def stalled_viewer(addr):
    """A WebSocket client that asks for the Foxglove subprotocol, subscribes to channels 1-5
    and 101-103, and never reads again."""
    host, port = addr.rsplit(":", 1)
    s = socket.create_connection((host, int(port)))
    key = base64.b64encode(os.urandom(16)).decode()
    s.sendall(
        (f"GET / HTTP/1.1\r\nHost: {addr}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
         f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
         "Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n").encode())
    head = b""
    while b"\r\n\r\n" not in head:
        head += s.recv(1)
    subs = [{"id": i, "channelId": c} for i, c in enumerate([1, 2, 3, 4, 5, 101, 102, 103])]
    payload = json.dumps({"op": "subscribe", "subscriptions": subs}).encode()
    mask = os.urandom(4)
    frame = bytes([0x81, 0x80 | 126]) + len(payload).to_bytes(2, "big") + mask
    frame += bytes(b ^ mask[i % 4] for i, b in enumerate(payload))
    s.sendall(frame)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    return s


def one_run(config, seconds, out):
    args = [MONITOR, "run", "--duration", f"{seconds}s", "--out", out, "--no-progress",
            "--allow-trip", "watchdog", "--allow-fall"]
    viewers = {"no --live": None, "0 viewers": 0, "1 viewer": 1, "4 viewers": 4,
               "1 stalled viewer": "stalled"}[config]
    if viewers is not None:
        args += ["--live", "127.0.0.1:0"]
        if viewers != 0:
            args += ["--live-wait", "30s"]
    mon = subprocess.Popen(args, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    clients, held = [], []
    addr = None
    if viewers is not None:
        for line in mon.stderr:
            if " at ws://" in line:
                addr = line.split(" at ws://")[1].split()[0].split("/")[0]
                break
    threading.Thread(target=lambda: mon.stderr.read(), daemon=True).start()
    if viewers == "stalled":
        held.append(stalled_viewer(addr))
    elif viewers:
        for i in range(viewers):
            clients.append(subprocess.Popen(
                ["node", CLIENT, f"ws://{addr}", os.path.join(out, f"viewer{i}.json")],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
    cpu = 0.0
    while mon.poll() is None:
        try:
            cpu = cpu_s(mon.pid)
        except OSError:
            pass
        time.sleep(0.1)
    for c in clients:
        c.wait(timeout=60)
    for s in held:
        s.close()
    r = json.load(open(os.path.join(out, "report.json")))
    live = r.get("live") or {}
    return {
        "p99": r["timing"]["tick_lateness"]["p99"],
        "p999": r["timing"]["tick_lateness"]["p999"],
        "rt99": r["timing"]["round_trip"]["p99"],
        "missed": r["missed_cycles"],
        "cpu": cpu / seconds,
        "sent": sum(v["sent"] for v in live.get("viewers", [])),
        "dropped": sum(v["dropped"] for v in live.get("viewers", [])),
        "exit": mon.returncode,
    }


def main():
    rounds = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    seconds = int(sys.argv[2]) if len(sys.argv) > 2 else 20
    results = {c: [] for c in CONFIGS}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(rounds):
            for c in CONFIGS:
                out = os.path.join(tmp, f"{k}-{c.replace(' ', '_')}")
                results[c].append(one_run(c, seconds, out))
                print(f"round {k + 1} {c}: {results[c][-1]}", file=sys.stderr)
    print(f"{rounds} rounds of {seconds} s each, medians (min-max):")
    print("| configuration | lateness p99 [us] | p99.9 [us] | round trip p99 [us] | missed "
          "| monitor CPU [%] | sent to viewers | viewers missed |")
    print("|---|---|---|---|---|---|---|---|")
    for c in CONFIGS:
        rs = results[c]

        def cell(key, fmt="{:.0f}", scale=1.0):
            vs = [r[key] * scale for r in rs]
            return f"{fmt.format(statistics.median(vs))} ({fmt.format(min(vs))}-{fmt.format(max(vs))})"

        print(f"| {c} | {cell('p99')} | {cell('p999')} | {cell('rt99')} | {cell('missed')} "
              f"| {cell('cpu', '{:.1f}', 100.0)} | {cell('sent')} | {cell('dropped')} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
