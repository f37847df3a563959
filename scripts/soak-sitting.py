#!/usr/bin/env python3
"""A soak beside the machine's floor, in one sitting, for BENCHMARKS.md.

    python3 scripts/soak-sitting.py [--duration 10m] [--floor 60s] [--rt-fifo 80] [--load cpu:N] [--out DIR]

In order, with the same scheduling (SCHED_FIFO at --rt-fifo, mlockall):
1. cyclictest (rt-tests), one thread at 1 kHz for --floor, when it is installed;
2. `monitor baseline`: the bare loop on the plant's pacer, for --floor;
3. `monitor soak` for --duration (its own 10 s floor first), its report kept in --out.

It builds the release binaries first and prints a Markdown table: lateness of the three
(p50, p99, p99.9, max, in us), the soak's achieved rate, missed cycles with their causes, the
round trip and its segments, overruns, the resident memory at the start and the end, and the
verdict. The numbers are this machine's at this moment; the ratios to the floor are what to
compare across sittings.
"""

import argparse
import json
import pathlib
import re
import shutil
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
REL = ROOT / "target" / "release"


def seconds(text):
    m = re.fullmatch(r"(\d+)(ms|s|m|h)", text)
    if not m:
        sys.exit(f"--duration/--floor: {text!r} is not like 60s, 10m or 1h")
    n, unit = int(m.group(1)), m.group(2)
    return n * {"ms": 0.001, "s": 1, "m": 60, "h": 3600}[unit]


def steal_ms():
    """The machine's steal time so far [ms], summed over its CPUs (/proc/stat): time a vCPU was
    ready to run while the hypervisor ran something else. None off Linux."""
    try:
        fields = open("/proc/stat").readline().split()
    except OSError:
        return None
    # cpu user nice system idle iowait irq softirq steal ...; in USER_HZ (100 on Linux).
    return int(fields[8]) * 10 if len(fields) > 8 else None


def phase(steal, name, since):
    now = steal_ms()
    if since is not None and now is not None:
        steal[name] = now - since
    return now


def cyclictest(secs, prio):
    if shutil.which("cyclictest") is None:
        return None
    # -q: only the summary; -h: a histogram in us up to the given bound, for the percentiles.
    out = subprocess.run(
        ["cyclictest", "-m", "-p", str(prio), "-i", "1000", "-t", "1", "-q",
         "-h", "20000", "-D", f"{int(secs)}s"],
        check=True, capture_output=True, text=True).stdout
    hist = {}
    overflow_max = None
    for line in out.splitlines():
        if re.match(r"^\d{6}", line):
            us, n = line.split()[:2]
            if int(n):
                hist[int(us)] = int(n)
        m = re.search(r"# Max Latencies: (\d+)", line)
        if m:
            overflow_max = int(m.group(1))
    total = sum(hist.values())
    def q(p):
        acc = 0
        for us in sorted(hist):
            acc += hist[us]
            if acc >= p * total:
                return float(us)
        return float("nan")
    return {"p50": q(0.5), "p99": q(0.99), "p999": q(0.999),
            "max": float(overflow_max if overflow_max is not None else max(hist, default=0)),
            "count": total}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", default="10m")
    ap.add_argument("--floor", default="60s")
    ap.add_argument("--rt-fifo", type=int, default=80)
    ap.add_argument("--load", default=None)
    ap.add_argument("--out", default="out/soak-sitting")
    ap.add_argument("extra", nargs="*", help="more options for monitor soak (after --)")
    a = ap.parse_args()
    subprocess.run(["cargo", "build", "--release", "--workspace", "--locked", "-q"], check=True, cwd=ROOT)
    floor_s = seconds(a.floor)
    steal = {}
    t = steal_ms()
    ct = cyclictest(floor_s, a.rt_fifo)
    t = phase(steal, "cyclictest", t)
    base = json.loads(subprocess.run(
        [REL / "monitor", "baseline", "--json", "--duration", a.floor, "--rt-fifo", str(a.rt_fifo), "--mlockall"],
        check=True, capture_output=True, text=True).stdout)
    cmd = [REL / "monitor", "soak", "--duration", a.duration, "--rt-fifo", str(a.rt_fifo), "--mlockall",
           "--out", a.out, "--force", "--no-progress", "--json"]
    if a.load:
        cmd += ["--load", a.load]
    cmd += a.extra
    t = phase(steal, "monitor baseline", t)
    soak = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    phase(steal, "monitor soak (with its own floor first)", t)
    if soak.returncode not in (0, 3):
        sys.exit(f"monitor soak exited {soak.returncode}:\n{soak.stderr}")
    r = json.loads(soak.stdout)

    print(f"Sitting: soak {a.duration}, floor {a.floor}, SCHED_FIFO {a.rt_fifo} + mlockall"
          + (f", load {a.load}" if a.load else "") + f"; soak exit code {soak.returncode}\n")
    print("| lateness [us] | p50 | p99 | p99.9 | max | ticks |\n|---|---|---|---|---|---|")
    if ct:
        print(f"| cyclictest -m -p {a.rt_fifo} -i 1000 | {ct['p50']:.0f} | {ct['p99']:.0f} | {ct['p999']:.0f} | {ct['max']:.0f} | {ct['count']} |")
    b = base["lateness"]
    print(f"| monitor baseline | {b['p50']:.1f} | {b['p99']:.1f} | {b['p999']:.1f} | {b['max']:.1f} | {base['ticks']} ({base['overruns']} overruns) |")
    if r.get("floor"):
        f = r["floor"]["baseline"]
        fl = f["lateness"]
        print(f"| the soak's own floor, just before it | {fl['p50']:.1f} | {fl['p99']:.1f} | {fl['p999']:.1f} | {fl['max']:.1f} | {f['ticks']} ({f['overruns']} overruns) |")
    t = r["timing"]
    lat = t["tick_lateness"]
    print(f"| plant in the soak | {lat['p50']:.1f} | {lat['p99']:.1f} | {lat['p999']:.1f} | {lat['max']:.1f} | {r['ticks']} ({r['overruns']} overruns) |")
    print("\n| soak timer [us] | p50 | p99 | p99.9 | max | count |\n|---|---|---|---|---|---|")
    for tag in sorted(t):
        q = t[tag]
        print(f"| {tag} | {q['p50']:.1f} | {q['p99']:.1f} | {q['p999']:.1f} | {q['max']:.1f} | {q['count']} |")
    print(f"\n- achieved rate: {r['achieved_rate_hz']:.3f} Hz over {r['ticks']} ticks")
    st = r.get("stalls") or {}
    if st.get("count"):
        print(f"- stalls: {st['count']} ({st['ticks']} ticks, the longest {st['longest_ms']:.1f} ms)")
    minutes = r["ticks"] / 60000
    print(f"- overruns per minute: baseline {base['overruns'] / (base['ticks'] / 60000):.1f}, "
          f"soak {r['overruns'] / minutes:.1f}; missed cycles per minute in the soak "
          f"{r['missed_cycles'] / minutes:.1f}")
    print(f"- missed cycles: {r['missed_cycles']}" + (
        f", by cause: {json.dumps(r['missed_by_cause'])}" if "missed_by_cause" in r else ""))
    for p, m in sorted(r.get("resident_kb", {}).items()):
        print(f"- {p} resident memory: {m['start_kb']} kB at the start, {m['end_kb']} kB at the end")
    for p, f in sorted(r.get("in_force", {}).items()):
        print(f"- {p}: {f['policy']} {f['priority']}, CPUs {f['affinity']}, {f.get('locked_kb')} kB locked, timer slack {f.get('timer_slack_ns')} ns")
    if "machine" in r:
        m = r["machine"]
        print(f"- machine: {m.get('cpu_model')} ({m['cpus']} CPUs), kernel {m.get('kernel')}, "
              f"governor {'/'.join(m['governors']) or 'none'}, VM {m.get('virtual_machine') or 'no'}")
    for name, ms in steal.items():
        print(f"- steal time during {name}: {ms} ms (all CPUs, /proc/stat)")
    print("- verdict: " + ("every limit held" if all(c["held"] for c in r["verdict"]["checks"]) else "LIMIT BROKEN"))
    for c in r["verdict"]["checks"]:
        print(f"  - {'held' if c['held'] else 'BROKEN'}: {c['limit']} {c['bound']}: {c['measured']}")


if __name__ == "__main__":
    main()
