#!/usr/bin/env python3
"""HIL benchmarks, each against a baseline measured in the same run.

    python3 scripts/bench-hil.py [--quick] [--rt-fifo PRIO] [--out DIR] [--parts lockstep,realtime,wire]

1. Lockstep steps/s with every link recorded (case 2, HRNTSMC, 100 s), against
   the plainest iceoryx2 two-process publish/subscribe ping-pong
   (`link/examples/bare_pingpong`, no project code) measured just before, with
   the project's own transport ping-pong (`link/examples/pingpong`) and the
   plant and controller alone (no monitor) and the same run with the monitor
   folding every sample but writing none (`--record timing`) beside them; the run's start-up
   (`monitor run` to the first tick) and shutdown (last tick to exit), its whole
   wall time, and the samples lost (must be 0).
2. Real-time tick lateness and round trip (p50/p99/p99.9/max), against a bare
   timer loop on the same pacer with the same scheduling, measured just before.
3. The wire: a real-time run through UdpRig and rig-emulator (--rig emulator),
   whose plant measures the UDP read round trip (Sample -> Reading) while the
   same run measures the shared-memory round trip (measurement -> command,
   through the controller); and lockstep steps/s with the sim rig and through
   the wire, one after the other.

It builds the release binaries first and prints a Markdown table for
BENCHMARKS.md. Numbers are for this machine and this moment: the ratios are
what to compare across runs.
"""

import argparse
import json
import os
import pathlib
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
REL = ROOT / "target" / "release"


def sh(args, **kw):
    return subprocess.run(args, check=True, capture_output=True, text=True, cwd=ROOT, **kw)


def json_of(args):
    out = sh(args).stdout
    return json.loads(out)


def pair_alone(d):
    """Lockstep steps/s of plant-proc and controller-proc alone on the 100 s case 2: no monitor,
    nothing recorded."""
    d.mkdir(parents=True, exist_ok=True)
    scenario = d / "scenario.toml"
    scenario.write_text("base = { case = 2 }\n")
    prefix = f"bench-alone-{os.getpid()}-{time.monotonic_ns()}"
    common = ["--prefix", prefix, "--scenario", str(scenario), "--clock", "lockstep", "--wait", "spin"]
    ctrl = subprocess.Popen([str(REL / "controller-proc")] + common + ["--stats-out", str(d / "controller.json")],
                            stderr=subprocess.DEVNULL)
    try:
        sh([str(REL / "plant-proc")] + common + ["--stats-out", str(d / "plant.json")])
        ctrl.wait(timeout=30)
    finally:
        if ctrl.poll() is None:
            ctrl.kill()
    p = json.loads((d / "plant.json").read_text())
    return p["ticks"] / p["wall_s"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="shorter runs (smoke test of the script)")
    ap.add_argument("--rt-fifo", type=int, help="SCHED_FIFO priority for the baseline and the real-time run")
    ap.add_argument("--out", default="out/bench")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--parts", default="lockstep,realtime,wire")
    a = ap.parse_args()
    parts = set(a.parts.split(","))
    out = ROOT / a.out
    out.mkdir(parents=True, exist_ok=True)

    print("building release binaries ...", file=sys.stderr)
    sh(["cargo", "build", "--release", "--workspace", "--locked"])
    sh(["cargo", "build", "--release", "-p", "pendulum-link", "--example", "pingpong", "--example",
        "bare_pingpong", "--locked"])

    lock_s = "20s" if a.quick else "100s"
    rt_s = "5s" if a.quick else "30s"
    rt = ["--rt-fifo", str(a.rt_fifo)] if a.rt_fifo else []
    rows = []

    # 1. Lockstep against the bare ping-pong.
    for i in range(a.repeat if "lockstep" in parts else 0):
        bare = json_of([str(REL / "examples" / "bare_pingpong"), "--count", "200000"])
        pp = json_of([str(REL / "examples" / "pingpong"), "--mode", "spin", "--count", "100000", "--json"])
        alone = pair_alone(out / f"alone-{i}")
        d = out / f"lockstep-{i}"
        t0 = time.monotonic()
        rep = json_of([str(REL / "monitor"), "run", "--allow-fall", "--clock", "lockstep", "--duration", lock_s,
                       "--out", str(d), "--force", "--json", "--no-progress"])
        wall = time.monotonic() - t0
        # The same run with the monitor folding every sample but writing none to MCAP (only the
        # events): what the recording itself costs, against the row above.
        fold = json_of([str(REL / "monitor"), "run", "--allow-fall", "--clock", "lockstep", "--duration", lock_s,
                        "--record", "timing", "--out", str(out / f"lockstep-fold-{i}"), "--force", "--json",
                        "--no-progress"])
        lost = sum(rep["dropped"].values())
        rows.append(("lockstep", {
            "steps_per_s": rep["achieved_rate_hz"],
            "wall_s": wall,
            "startup_ms": rep.get("startup_ms"),
            "shutdown_ms": rep.get("shutdown_ms"),
            "bare_rt_per_s": bare["round_trips_per_s"],
            "bare_rt_ns": bare["mean_ns"],
            "project_rt_per_s": pp["round_trips_per_s"],
            "project_rt_ns": 1e9 / pp["round_trips_per_s"],
            "alone_steps_per_s": alone,
            "fold_steps_per_s": fold["achieved_rate_hz"],
            "fold_lost": sum(fold["dropped"].values()),
            "ratio": rep["achieved_rate_hz"] / bare["round_trips_per_s"],
            "lost": lost,
            "ticks": rep["ticks"],
        }))

    # 2. Real time against the bare timer loop.
    for i in range(a.repeat if "realtime" in parts else 0):
        base = json_of([str(REL / "monitor"), "baseline", "--duration", rt_s, "--json"] + rt)
        d = out / f"realtime-{i}"
        rep = json_of([str(REL / "monitor"), "run", "--allow-fall", "--duration", rt_s, "--out", str(d), "--json",
                       "--no-progress"] + rt)
        lat = rep["timing"]["tick_lateness"]
        rows.append(("realtime", {
            "base": base["lateness"],
            "plant": lat,
            "rtt": rep["timing"]["round_trip"],
            "exec": rep["timing"]["controller_exec"],
            "ratio_p99": lat["p99"] / max(base["lateness"]["p99"], 1e-9),
            "missed": rep["missed_cycles"],
            "lost": sum(rep["dropped"].values()),
            "rt": rep.get("rt", {}),
            "base_rt": base["rt"],
        }))

    # 3. The wire against shared memory, in the same run.
    for i in range(a.repeat if "wire" in parts else 0):
        d = out / f"wire-{i}"
        rep = json_of([str(REL / "monitor"), "run", "--allow-fall", "--rig", "emulator", "--duration", rt_s,
                       "--out", str(d), "--json", "--no-progress"] + rt)
        plant = json.loads((d / "plant.json").read_text())
        lock = {}
        for rig in ["sim", "emulator"]:
            r = json_of([str(REL / "monitor"), "run", "--allow-fall", "--rig", rig, "--clock", "lockstep",
                         "--duration", lock_s, "--out", str(out / f"wire-lockstep-{rig}-{i}"),
                         "--json", "--no-progress"])
            lock[rig] = r
        rows.append(("wire", {
            "wire": plant["rig_round_trip"],
            "shm": rep["timing"]["round_trip"],
            "missing": plant["rig_stats"]["missing"],
            "rejected": plant["rig_stats"]["rejected"],
            "trips": rep["trips"],
            "missed": rep["missed_cycles"],
            "lock_sim": lock["sim"]["achieved_rate_hz"],
            "lock_wire": lock["emulator"]["achieved_rate_hz"],
            "same_indexes": lock["sim"]["metrics"] == lock["emulator"]["metrics"],
        }))

    sched = f"SCHED_FIFO {a.rt_fifo}" if a.rt_fifo else "SCHED_OTHER"
    q = lambda d: f"{d['p50']:.0f} / {d['p99']:.0f} / {d['p999']:.0f} / {d['max']:.0f}"
    if "lockstep" in parts:
        print("\n### Lockstep with every link recorded vs the bare iceoryx2 ping-pong (same run)\n")
        print(f"case 2, HRNTSMC, {lock_s}, controller and plant spinning, monitor recording everything\n")
        print("| run | lockstep steps/s | bare ping-pong round trips/s | ratio | start-up [ms] | shutdown [ms] | "
              "wall [s] | samples lost (both runs) | bare / project round trip [ns] | plant + controller alone, steps/s (ratio) | "
              "folding, no samples written, steps/s (ratio) |")
        print("|---|---|---|---|---|---|---|---|---|---|---|")
        ms = lambda v: "-" if v is None else f"{v:.0f}"
        for i, (_, r) in enumerate(x for x in rows if x[0] == "lockstep"):
            print(f"| {i} | {r['steps_per_s']:.0f} | {r['bare_rt_per_s']:.0f} | {r['ratio']:.2f} | "
                  f"{ms(r['startup_ms'])} | {ms(r['shutdown_ms'])} | {r['wall_s']:.2f} | {r['lost'] + r['fold_lost']} | "
                  f"{r['bare_rt_ns']:.0f} / {r['project_rt_ns']:.0f} | "
                  f"{r['alone_steps_per_s']:.0f} ({r['alone_steps_per_s'] / r['bare_rt_per_s']:.2f}) | "
                  f"{r['fold_steps_per_s']:.0f} ({r['fold_steps_per_s'] / r['bare_rt_per_s']:.2f}) |")

    if "realtime" in parts:
        print("\n### Real time vs the bare timer loop (same run)\n")
        print(f"1 kHz, {rt_s} each, {sched}, controller waiting on events\n")
        print("| run | lateness [us] bare p50/p99/p99.9/max | plant p50/p99/p99.9/max | p99 ratio | round trip p50/p99/p99.9/max [us] | controller exec p50/p99 [us] | missed | lost |")
        print("|---|---|---|---|---|---|---|---|")
        for i, (_, r) in enumerate(x for x in rows if x[0] == "realtime"):
            print(f"| {i} | {q(r['base'])} | {q(r['plant'])} | {r['ratio_p99']:.2f} | {q(r['rtt'])} | "
                  f"{r['exec']['p50']:.1f} / {r['exec']['p99']:.1f} | {r['missed']} | {r['lost']} |")
    if "wire" in parts:
        print("\n### The wire vs shared memory (same run)\n")
        print(f"real time {rt_s}, --rig emulator, {sched}; lockstep {lock_s} with --rig sim and then --rig emulator\n")
        print("| run | UDP read round trip p50/p99/p99.9/max [us] | shm round trip p50/p99/p99.9/max [us] | missing readings | late answers | trips | lockstep steps/s sim / wire | lockstep indexes identical |")
        print("|---|---|---|---|---|---|---|---|")
        w = lambda d: f"{d['p50_us']:.0f} / {d['p99_us']:.0f} / {d['p999_us']:.0f} / {d['max_us']:.0f}"
        for i, (_, r) in enumerate(x for x in rows if x[0] == "wire"):
            trips = ", ".join(f"{t['rule']}@{t['tick']}" for t in r["trips"]) or "none"
            print(f"| {i} | {w(r['wire'])} | {q(r['shm'])} | {r['missing']} | {r['rejected']['out_of_order']} | "
                  f"{trips} | {r['lock_sim']:.0f} / {r['lock_wire']:.0f} | {r['same_indexes']} |")
    (out / "bench.json").write_text(json.dumps(rows, indent=2))
    print(f"\nraw results: {out / 'bench.json'}", file=sys.stderr)


if __name__ == "__main__":
    main()
