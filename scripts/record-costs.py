#!/usr/bin/env python3
"""What each recording mode of `monitor run` costs per hour, measured.

    python3 scripts/record-costs.py [--seconds 60] [--long 600] [--long-mode split] [--out DIR]

For each mode (full; full with --split; decimate:10; timing) it runs a real-time
`monitor run` of --seconds (case 2, HRNTSMC, default scheduling), and samples every
--every seconds, from /proc:
  * the monitor's CPU time (utime + stime of the monitor process alone, not its
    children), from the first sample (after start-up) to the last (just before it
    exits), scaled to an hour;
  * the resident set (VmRSS) of the monitor, plant-proc and controller-proc.
Bytes per hour are the recording's bytes (every run*.mcap, and timing.hlog) over the
run's plant time, scaled to an hour. Then one --long run (default 600 s) of
--long-mode shows the resident sets at its start and its end.

It prints a Markdown table and writes DIR/costs.json. The load average (uptime) is
printed beside each row: on a shared machine CPU numbers are noisy.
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
TICK = os.sysconf("SC_CLK_TCK")

MODES = {
    "full": [],
    "split": ["--split", "30s"],
    "decimate:10": ["--record", "decimate:10"],
    "timing": ["--record", "timing"],
}


def load():
    return open("/proc/loadavg").read().split()[0]


def cpu_s(pid):
    """utime + stime of `pid` alone [s]."""
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def rss_kib(pid):
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return None


def children(pid):
    try:
        kids = open(f"/proc/{pid}/task/{pid}/children").read().split()
    except OSError:
        return {}
    out = {}
    for k in kids:
        try:
            name = open(f"/proc/{k}/comm").read().strip()
        except OSError:
            continue
        out[name] = int(k)
    return out


def sample(pid):
    s = {"t": time.monotonic(), "cpu_s": cpu_s(pid), "rss_kib": {"monitor": rss_kib(pid)}}
    for name, k in children(pid).items():
        try:
            s["rss_kib"][name] = rss_kib(k)
        except OSError:
            pass
    return s


def run(name, extra, seconds, out, every):
    d = out / name.replace(":", "-")
    cmd = [str(REL / "monitor"), "run", "--clock", "realtime", "--duration", f"{seconds}s",
           "--out", str(d), "--force", "--no-progress", "--json", "--allow-fall", *extra]
    load_before = load()
    d.mkdir(parents=True, exist_ok=True)
    # To files, not pipes: nothing reads a pipe while the run goes, and a long run's JSON
    # report is larger than a pipe's buffer.
    stdout_path, stderr_path = out / f"{d.name}.stdout", out / f"{d.name}.stderr"
    p = subprocess.Popen(cmd, stdout=open(stdout_path, "w"), stderr=open(stderr_path, "w"))
    samples = []
    start = time.monotonic()
    # The first sample once the links are up and the loop runs (about 3 s in).
    time.sleep(min(5.0, seconds / 4))
    while p.poll() is None:
        try:
            s = sample(p.pid)
        except (OSError, ValueError):
            break
        if len(s["rss_kib"]) >= 3:
            samples.append(s)
        time.sleep(every)
    p.wait()
    stdout, stderr = stdout_path.read_text(), stderr_path.read_text()
    wall = time.monotonic() - start
    if p.returncode != 0:
        sys.exit(f"{name}: monitor exited {p.returncode}:\n{stderr[-2000:]}")
    report = json.loads(stdout)
    mcap = sum(f.stat().st_size for f in d.glob("run*.mcap"))
    hlog = (d / "timing.hlog").stat().st_size
    first, last = samples[0], samples[-1]
    span = last["t"] - first["t"]
    cpu_per_h = (last["cpu_s"] - first["cpu_s"]) / span * 3600
    per_h = 3600 / report["duration_s"]
    return {
        "mode": name,
        "args": extra,
        "seconds": seconds,
        "wall_s": round(wall, 1),
        "files": len(list(d.glob("run*.mcap"))),
        "mcap_bytes": mcap,
        "hlog_bytes": hlog,
        "mcap_bytes_per_hour": mcap * per_h,
        "hlog_bytes_per_hour": hlog * per_h,
        "monitor_cpu_s_per_hour": cpu_per_h,
        "monitor_cpu_percent": cpu_per_h / 36,
        "rss_kib_first": first["rss_kib"],
        "rss_kib_last": last["rss_kib"],
        "rss_kib_max": {k: max(s["rss_kib"].get(k) or 0 for s in samples) for k in first["rss_kib"]},
        "rss_first_at_s": round(first["t"] - start, 1),
        "rss_last_at_s": round(last["t"] - start, 1),
        "samples": report["samples"],
        "recorder_dropped": report["dropped"].get("recorder_queue"),
        "missed_cycles": report["missed_cycles"],
        "load_before": load_before,
        "load_after": load(),
    }


def mib(n):
    return f"{n / 2**20:.1f} MiB"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=int, default=60, help="length of each mode's run")
    ap.add_argument("--long", type=int, default=600, help="length of the long run (0: none)")
    ap.add_argument("--long-mode", default="split", choices=sorted(MODES))
    ap.add_argument("--modes", default=",".join(MODES))
    ap.add_argument("--every", type=float, default=2.0, help="sampling interval [s]")
    ap.add_argument("--out", default="out/record-costs")
    ap.add_argument("--no-build", action="store_true")
    a = ap.parse_args()
    out = ROOT / a.out
    out.mkdir(parents=True, exist_ok=True)
    if not a.no_build:
        print("building release binaries ...", file=sys.stderr)
        subprocess.run(["cargo", "build", "--release", "--workspace", "--locked"], check=True, cwd=ROOT)
    rows = []
    long = None

    def save():
        json.dump({"modes": rows, "long": long}, open(out / "costs.json", "w"), indent=2)

    for m in filter(None, a.modes.split(",")):
        print(f"{m}: {a.seconds} s ...", file=sys.stderr)
        rows.append(run(m, MODES[m], a.seconds, out, a.every))
        save()
    if a.long:
        print(f"long run, {a.long_mode}: {a.long} s ...", file=sys.stderr)
        (out / "long").mkdir(parents=True, exist_ok=True)
        long = run(a.long_mode, MODES[a.long_mode], a.long, out / "long", a.every * 5)
        save()

    print("| mode | options | MCAP per hour | timing.hlog per hour | monitor CPU per hour | "
          "samples dropped by the recorder | load (1 min) before/after |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['mode']} | `{' '.join(r['args']) or '(default)'}` | {mib(r['mcap_bytes_per_hour'])} "
              f"({r['files']} file{'s' if r['files'] != 1 else ''} in {r['seconds']} s) | "
              f"{mib(r['hlog_bytes_per_hour'])} | {r['monitor_cpu_s_per_hour']:.0f} s "
              f"({r['monitor_cpu_percent']:.1f} % of a core) | {r['recorder_dropped']} | "
              f"{r['load_before']} / {r['load_after']} |")
    if long:
        print()
        print(f"Long run ({long['mode']}, {long['seconds']} s): resident set [KiB] at "
              f"{long['rss_first_at_s']} s and at {long['rss_last_at_s']} s; load "
              f"{long['load_before']} / {long['load_after']}")
        print()
        print("| process | start | end |")
        print("|---|---|---|")
        for p in sorted(long["rss_kib_first"]):
            print(f"| {p} | {long['rss_kib_first'][p]} | {long['rss_kib_last'].get(p)} |")


if __name__ == "__main__":
    main()
