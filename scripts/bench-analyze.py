#!/usr/bin/env python3
"""`monitor analyze` on a long recording, against the Python mcap reader in the same run.

    python3 scripts/bench-analyze.py [--duration 3600] [--file FILE] [--runs 3] [--no-python]

1. Builds the release binaries.
2. Records a lockstep run of --duration seconds at 1 kHz (case 2, HRNTSMC: four data links,
   about 4 messages per tick) into out/bench-analyze/run-<duration>s, unless --file names one
   (an existing recording of that duration is reused).
3. Reads the file once so that it is in the page cache (both readers then read from memory).
4. Times `monitor analyze FILE --json` --runs times: wall time, and CPU time (user + system).
5. Times the Python `mcap` reader (CRC validation on) decoding every message with
   mcap-ros2-support, once, in the same run (skipped, with the reason, when the packages are
   missing; install them with `pip install --target target/ci-tools/python -r
   scripts/readers/requirements.txt`).

Prints a Markdown table for BENCHMARKS.md. The numbers are for this machine and this moment:
the ratio to the Python reader, measured in the same run, is what compares across days.
"""

import argparse
import json
import os
import pathlib
import resource
import statistics
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
MONITOR = ROOT / "target" / "release" / "monitor"
PYTHON_SITE = ROOT / "target" / "ci-tools" / "python"

PY_READ = r"""
import sys, time
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
t0 = time.perf_counter()
n = 0
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
    for _schema, _channel, _message, decoded in reader.iter_decoded_messages():
        n += 1
print(n, time.perf_counter() - t0)
"""


def sh(args, **kw):
    return subprocess.run(args, check=True, capture_output=True, text=True, cwd=ROOT, **kw)


def cpu_of_children():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=int, default=3600, help="seconds of the recorded run")
    ap.add_argument("--file", help="an existing recording to analyse instead")
    ap.add_argument("--runs", type=int, default=3, help="timed runs of monitor analyze")
    ap.add_argument("--no-python", action="store_true", help="skip the Python reader")
    ap.add_argument("--out", default="out/bench-analyze")
    a = ap.parse_args()

    print("building the release binaries ...", file=sys.stderr)
    sh(["cargo", "build", "--release", "--workspace", "--locked"])
    if a.file:
        path = pathlib.Path(a.file)
    else:
        run_dir = ROOT / a.out / f"run-{a.duration}s"
        path = run_dir / "run.mcap"
        if not (run_dir / "report.json").exists():
            print(f"recording {a.duration} s in lockstep into {run_dir} ...", file=sys.stderr)
            sh([str(MONITOR), "run", "--clock", "lockstep", "--duration", f"{a.duration}s",
                "--out", str(run_dir), "--no-progress", "--json"])
    size = path.stat().st_size
    with open(path, "rb") as f:
        while f.read(1 << 24):
            pass

    walls, cpus, report = [], [], None
    for i in range(a.runs):
        c0, t0 = cpu_of_children(), time.perf_counter()
        out = sh([str(MONITOR), "analyze", str(path), "--json"]).stdout
        walls.append(time.perf_counter() - t0)
        cpus.append(cpu_of_children() - c0)
        report = json.loads(out)
        print(f"analyze run {i}: {walls[-1]:.2f} s wall, {cpus[-1]:.2f} s CPU", file=sys.stderr)
    messages = sum(report["samples"].values())

    py = None
    if a.no_python:
        py_note = "skipped (--no-python)"
    else:
        env = dict(os.environ, PYTHONPATH=str(PYTHON_SITE))
        probe = subprocess.run([sys.executable, "-c", "import mcap, mcap_ros2"], env=env,
                               capture_output=True, text=True)
        if probe.returncode != 0:
            py_note = "skipped: the Python mcap and mcap-ros2-support packages are missing"
        else:
            print("the Python reader (this takes minutes) ...", file=sys.stderr)
            o = subprocess.run([sys.executable, "-c", PY_READ, str(path)], env=env, check=True,
                               capture_output=True, text=True)
            n, secs = o.stdout.split()
            py = (int(n), float(secs))
            py_note = ""

    best, med = min(walls), statistics.median(walls)
    print(f"\nFile: {path} ({size / 1e9:.2f} GB, {messages:,} messages; "
          f"{report['ticks']:,} ticks). {os.cpu_count()} CPUs; load average before: "
          f"{os.getloadavg()[0]:.1f}.\n")
    print("| reader | wall [s] | CPU [s] | messages/s | vs Python |")
    print("|---|---|---|---|---|")
    ratio = f"{py[1] / med:.0f}x faster" if py else "-"
    print(f"| `monitor analyze` (median of {a.runs}; best {best:.2f} s) | {med:.2f} | "
          f"{statistics.median(cpus):.2f} | {messages / med / 1e6:.1f} M | {ratio} |")
    if py:
        print(f"| Python `mcap` 1.6 + mcap-ros2-support 0.6, CRCs on, every message decoded | "
              f"{py[1]:.1f} | - | {py[0] / py[1] / 1e3:.0f} k | 1x |")
        if py[0] != messages:
            print(f"\nNOTE: the Python reader decoded {py[0]:,} messages, analyze {messages:,}.")
    else:
        print(f"| Python `mcap` | {py_note} | | | |")


if __name__ == "__main__":
    main()
