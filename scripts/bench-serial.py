#!/usr/bin/env python3
"""The loop's bytes and timing over its three rig paths, in one sitting: the simulation (shared
memory only), UDP to rig-emulator, and a serial line to rig-emulator --serial at 921 600 baud.

Each run is `monitor run --rig R --duration D` in real time (release build, case 1, HRNTSMC, the
README's defaults), idle and then beside `stress-ng --cpu N` (N = the cores). Per run it prints
the exit code, whether the pendulum stayed up, missed cycles, the rig's readings missing and its
read round trip, and the bytes a tick on each path:

* shared memory: the recorded payloads of the measurement and the command a tick (the loop's
  two links; what the monitor taps is the same samples again), from `run.mcap`;
* UDP: one Sample (24 B), Reading (96 B), Force (32 B) and Ack (40 B) datagram a tick, each with
  28 B of IPv4 and UDP header, times the driver's counted reads and writes per tick;
* serial: the emulator's counted bytes on the line each way (`rig.json` `line`), per tick.

Usage: python3 scripts/bench-serial.py [--duration 30s] [--busy/--no-busy] [--out DIR]
It needs `cargo build --release --workspace` first, and the Python `mcap` package (`.ci/run`
installs it into target/ci-tools/python).
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "target/ci-tools/python"))
from mcap.reader import make_reader  # noqa: E402

UDP_HEADER = 28
UDP_SIZES = {"sample": 24, "reading": 96, "force": 32, "ack": 40}


def shm_bytes_per_tick(mcap_path: Path) -> float:
    """Measurement and command payload bytes a tick, as recorded."""
    sizes = {"measurement": 0, "command": 0}
    ticks = 0
    with open(mcap_path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            topic = channel.topic.rsplit("/", 1)[-1]
            if topic in sizes:
                sizes[topic] += len(message.data)
            if topic == "truth":
                ticks += 1
    return sum(sizes.values()) / max(ticks, 1)


def run(rig: str, duration: str, out: Path) -> dict:
    if out.exists():
        shutil.rmtree(out)
    cmd = [str(ROOT / "target/release/monitor"), "run", "--rig", rig, "--duration", duration,
           "--out", str(out), "--no-progress"]
    p = subprocess.run(cmd, capture_output=True, text=True)
    report = json.loads((out / "report.json").read_text())
    plant = json.loads((out / "plant.json").read_text())
    ticks = plant["ticks"]
    stats = plant.get("rig_stats") or {}
    rt = plant.get("rig_round_trip") or {}
    row = {
        "rig": rig,
        "exit": p.returncode,
        "upright": report.get("stable"),
        "ticks": ticks,
        "missed": plant["missed_cycles"],
        "missing": stats.get("missing", 0),
        "rt_p50": rt.get("p50_us"),
        "rt_p99": rt.get("p99_us"),
        "shm": shm_bytes_per_tick(out / "run.mcap"),
    }
    if rig == "emulator":
        reads, writes = stats["reads"] / ticks, stats["writes"] / ticks
        row["to_rig"] = (reads * (UDP_SIZES["sample"] + UDP_HEADER)
                         + writes * (UDP_SIZES["force"] + UDP_HEADER))
        row["from_rig"] = (reads * (UDP_SIZES["reading"] + UDP_HEADER)
                           + writes * (UDP_SIZES["ack"] + UDP_HEADER))
    elif rig == "serial-emulator":
        line = json.loads((out / "rig.json").read_text())["line"]
        row["to_rig"] = line["bytes_in"] / ticks
        row["from_rig"] = line["bytes_out"] / ticks
    return row


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", default="30s")
    ap.add_argument("--busy", action=argparse.BooleanOptionalAction, default=True)
    ap.add_argument("--out", default=str(ROOT / "out/bench-serial"))
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    loads = ["idle"] + (["busy"] if a.busy else [])
    rows = []
    for load in loads:
        stress = None
        if load == "busy":
            stress = subprocess.Popen(["stress-ng", "--cpu", str(os.cpu_count()), "--quiet"])
        try:
            for rig in ["sim", "emulator", "serial-emulator"]:
                r = run(rig, a.duration, out / f"{load}-{rig}")
                r["load"] = load
                rows.append(r)
                print(json.dumps(r), flush=True)
        finally:
            if stress:
                stress.terminate()
                stress.wait()
    print()
    print("| load | rig | exit | upright | missed cycles | readings missing | rig read round trip p50 / p99 [us] "
          "| shared memory [B/tick] | to the rig [B/tick] | from the rig [B/tick] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        rt = "-" if r["rt_p50"] is None else f"{r['rt_p50']:.0f} / {r['rt_p99']:.0f}"
        to = f"{r['to_rig']:.1f}" if "to_rig" in r else "-"
        fr = f"{r['from_rig']:.1f}" if "from_rig" in r else "-"
        print(f"| {r['load']} | {r['rig']} | {r['exit']} | {r['upright']} | {r['missed']} | "
              f"{r['missing']} of {r['ticks']} | {rt} | {r['shm']:.0f} | {to} | {fr} |")


if __name__ == "__main__":
    main()
