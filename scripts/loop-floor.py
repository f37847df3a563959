#!/usr/bin/env python3
"""The real-time loop against the machine's floor, idle and busy, in one sitting, for BENCHMARKS.md.

    python3 scripts/loop-floor.py [--duration 60s] [--before DIR] [--loads idle,busy] [--out DIR]

For each load (idle; busy: `stress-ng --cpu N` on every core, started and stopped here), in order:
1. cyclictest (rt-tests; skipped when not installed): one SCHED_FIFO 80 thread at 1 kHz, mlockall;
2. `monitor baseline --rt-fifo 80 --mlockall`: the bare loop on the plant's pacer;
3. `monitor run` (case 2, HRNTSMC, real time) with its defaults (SCHED_FIFO and mlockall where
   permitted, the controller anticipating each measurement);
4. the same with `--anticipate false` (the controller woken by the plant's notification);
5. the same with `--no-rt`;
6. with `--before DIR`, the `monitor` in DIR (an older build) with its own defaults.

It builds the release binaries first and prints a Markdown table: exit code, the first trip,
missed cycles (and the `wake` and `late_release` ones), stalls (and the longest), the tick
lateness p99/p99.9/max and the `wake` segment p99/p99.9 [us]. The numbers are this machine's at
this moment; compare rows of one sitting, not sittings.
"""

import argparse
import importlib.util
import json
import os
import pathlib
import shutil
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
REL = ROOT / "target" / "release"
spec = importlib.util.spec_from_file_location("soak_sitting", ROOT / "scripts" / "soak-sitting.py")
soak_sitting = importlib.util.module_from_spec(spec)
spec.loader.exec_module(soak_sitting)


def run(monitor, out, duration, extra):
    out = pathlib.Path(out)
    if out.exists():
        shutil.rmtree(out)
    cmd = [str(monitor), "run", "--duration", duration, "--no-progress", "--out", str(out)] + extra
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    rep = out / "report.json"
    if not rep.exists():
        return {"cmd": cmd, "rc": p.returncode, "error": p.stderr[-400:]}
    r = json.loads(rep.read_text())
    t = r["timing"]
    trips = r.get("trips") or []
    return {
        "cmd": " ".join(str(c) for c in cmd),
        "rc": p.returncode,
        "trip": f"{trips[0]['rule']}@{trips[0]['tick']}" if trips else "-",
        "stable": r["stable"],
        "missed": r["missed_cycles"],
        "by_cause": r.get("missed_by_cause", {}),
        "stalls": (r.get("stalls") or {}).get("count", 0),
        "longest_ms": (r.get("stalls") or {}).get("longest_ms", 0.0),
        "lat": t["tick_lateness"],
        "wake": t.get("wake"),
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", default="60s")
    ap.add_argument("--before", default=None, help="a directory with an older build's monitor")
    ap.add_argument("--loads", default="idle,busy")
    ap.add_argument("--out", default="out/loop-floor")
    a = ap.parse_args()
    subprocess.run(["cargo", "build", "--release", "--workspace", "--locked", "-q"], check=True, cwd=ROOT)
    secs = soak_sitting.seconds(a.duration)
    rows = []
    for load in a.loads.split(","):
        stress = None
        if load == "busy":
            if shutil.which("stress-ng") is None:
                sys.exit("busy: stress-ng is not installed (apt-get install stress-ng)")
            stress = subprocess.Popen(["stress-ng", "--cpu", str(os.cpu_count()), "--quiet"])
        try:
            ct = soak_sitting.cyclictest(secs, 80)
            if ct:
                rows.append((load, "cyclictest -m -p 80 -i 1000", None, ct))
            base = json.loads(subprocess.run(
                [REL / "monitor", "baseline", "--json", "--duration", a.duration, "--rt-fifo", "80", "--mlockall"],
                check=True, capture_output=True, text=True).stdout)
            rows.append((load, "monitor baseline --rt-fifo 80 --mlockall", base, base["lateness"]))
            variants = [("monitor run (defaults)", REL / "monitor", []),
                        ("monitor run --anticipate false", REL / "monitor", ["--anticipate", "false"]),
                        ("monitor run --no-rt", REL / "monitor", ["--no-rt"])]
            if a.before:
                variants.append((f"before: {a.before}/monitor run", pathlib.Path(a.before) / "monitor", []))
            for i, (name, mon, extra) in enumerate(variants):
                r = run(mon, f"{a.out}/{load}-{i}", a.duration, extra)
                rows.append((load, name, r, r.get("lat")))
        finally:
            if stress:
                stress.terminate()
                stress.wait()
    print(f"Sitting: {a.duration} each, loads {a.loads}\n")
    print("| load | loop | exit | first trip | missed cycles (wake, late release) | stalls (longest) "
          "| lateness p99 / p99.9 / max [us] | wake p99 / p99.9 [us] |")
    print("|---|---|---|---|---|---|---|---|")
    for load, name, r, lat in rows:
        lat_s = f"{lat['p99']:.0f} / {lat['p999']:.0f} / {lat['max']:.0f}" if lat else "-"
        if name.startswith("cyclictest"):
            print(f"| {load} | {name} | | | | | {lat_s} | |")
        elif name.startswith("monitor baseline"):
            print(f"| {load} | {name} | | | {r['overruns']} overruns | | {lat_s} | |")
        elif "error" in r:
            print(f"| {load} | {name} | {r['rc']} | no report: {r['error']!r} | | | | |")
        else:
            c = r["by_cause"]
            w = r["wake"]
            wake = f"{w['p99']:.0f} / {w['p999']:.0f}" if w else "-"
            print(f"| {load} | {name} | {r['rc']} | {r['trip']} | {r['missed']} ({c.get('wake', 0)}, "
                  f"{c.get('late_release', 0)}) | {r['stalls']} ({r['longest_ms']:.1f} ms) | {lat_s} | {wake} |")


if __name__ == "__main__":
    main()
