#!/usr/bin/env python3
"""A run across two hosts over zenoh (`monitor run --remote`, `bridge serve`) against the same run
on one host, in one sitting.

Paths, each measured the same way:

* shm: the local run, every link in shared memory (`monitor run`);
* loopback: `bridge serve` on tcp/127.0.0.1 with an iceoryx2 root of its own (two "hosts" that
  share only the loopback interface);
* netns: `bridge serve` in one network namespace, the monitor in another, joined by a veth pair
  (needs root and `ip`; skipped with the reason otherwise);
* netns+netem: the same with `tc qdisc ... netem delay` on both veth ends, where the kernel has
  netem (skipped with the reason otherwise);
* loopback/netns, controller on the workstation (real time only): split 2, `--controller-on
  workstation`, the loop itself across the network; its round trip has a `network` segment.

For each: a real-time run (`--duration D`, the README's defaults otherwise): exit code, upright,
missed cycles, the loop's round trip (the rig box's clock: the plant and the controller are both
there in split 1), the network's round trip that `bridge attach` times every 100 ms (the
monitor's clock), and what each bridge and the monitor lost; then a lockstep run of the same
plant time: its speed in ticks per second of wall time.

Usage: python3 scripts/bench-bridge.py [--duration 30s] [--delay-ms 1] [--out DIR]
It needs `cargo build --release --workspace` first, and the Python `mcap` package (`.ci/run`
installs it into target/ci-tools/python).
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BIN = ROOT / "target/release"
sys.path.insert(0, str(ROOT / "target/ci-tools/python"))
from mcap.reader import make_reader  # noqa: E402


def truth_lag_us(mcap_path):
    """The truth's publish (its stamp) to the monitor's read (its log time) [us], p50/p99/p99.9.

    On one machine both are the same CLOCK_MONOTONIC, so this is the sample's whole way: shared
    memory, or both bridges and the network. (Across two real hosts it would compare two clocks:
    the report leaves it out there.) A truth's CDR: a 4-byte header, seq, t_ns, stamp_ns (u64 LE).
    """
    lags = []
    with open(mcap_path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages():
            if channel.topic.rsplit("/", 1)[-1] == "truth":
                stamp = int.from_bytes(message.data[20:28], "little")
                lags.append((message.log_time - stamp) / 1e3)
    if not lags:
        return None
    lags.sort()
    q = lambda p: lags[min(len(lags) - 1, int(p * len(lags)))]  # noqa: E731
    return q(0.5), q(0.99), q(0.999)


def sh(args, check=True):
    p = subprocess.run(args, capture_output=True, text=True)
    if check and p.returncode != 0:
        raise RuntimeError(f"{' '.join(args)}: {p.stderr.strip()}")
    return p


class Netns:
    """Two namespaces joined by a veth pair; `delay_ms` of netem on both ends if asked."""

    def __init__(self, tag, delay_ms=None):
        self.rig, self.mon = f"hilb{tag}r", f"hilb{tag}m"
        self.ip = f"10.232.{tag}.1"
        try:
            self._make(tag, delay_ms)
        except RuntimeError:
            self.close()
            raise

    def _make(self, tag, delay_ms):
        sh(["ip", "netns", "add", self.rig])
        sh(["ip", "netns", "add", self.mon])
        sh(["ip", "link", "add", f"vb{tag}r", "type", "veth", "peer", "name", f"vb{tag}m"])
        for ns, dev, host in [(self.rig, f"vb{tag}r", 1), (self.mon, f"vb{tag}m", 2)]:
            sh(["ip", "link", "set", dev, "netns", ns])
            sh(["ip", "-n", ns, "addr", "add", f"10.232.{tag}.{host}/24", "dev", dev])
            sh(["ip", "-n", ns, "link", "set", dev, "up"])
            sh(["ip", "-n", ns, "link", "set", "lo", "up"])
            if delay_ms:
                sh(["ip", "netns", "exec", ns, "tc", "qdisc", "add", "dev", dev, "root",
                    "netem", "delay", f"{delay_ms}ms"])

    def close(self):
        for ns in (self.rig, self.mon):
            sh(["ip", "netns", "del", ns], check=False)


def monitor(args, out, wrap=()):
    if out.exists():
        shutil.rmtree(out)
    cmd = [*wrap, str(BIN / "monitor"), "run", "--out", str(out), "--no-progress", *args]
    t = time.monotonic()
    p = subprocess.run(cmd, capture_output=True, text=True, env=os.environ.copy())
    wall = time.monotonic() - t
    if not (out / "report.json").exists():
        sys.exit(f"{' '.join(cmd)}: exit {p.returncode}, no report: {p.stderr.strip()[-500:]}")
    report = json.loads((out / "report.json").read_text())
    return p.returncode, report, wall, p.stderr


def serve(listen, root, log, wrap=()):
    env = dict(os.environ, PENDULUM_HIL_IPC_ROOT=str(root))
    return subprocess.Popen([*wrap, str(BIN / "bridge"), "serve", "--listen", listen, "--runs",
                             "1", "--dir", str(log.parent / "rig-box")],
                            env=env, stderr=open(log, "w"), stdout=subprocess.DEVNULL)


def row(path, code, report, wall, clock, mcap_path):
    t = report.get("timing", {})
    rt = t.get("round_trip", {})
    remote = report.get("remote") or {}
    net = remote.get("network") or {}
    lost_bridges = sum(c.get("lost", 0) for side in ("rig", "monitor")
                       for c in remote.get(side, []))
    lost_monitor = sum(v for k, v in report.get("dropped", {}).items() if k.endswith("@monitor"))
    return {
        "path": path, "clock": clock, "exit": code, "upright": report.get("stable"),
        "ticks": report.get("ticks"), "missed": report.get("missed_cycles"),
        "loop_p50": rt.get("p50"), "loop_p99": rt.get("p99"),
        "loop_p999": rt.get("p999"),
        "network_segment": (t.get("network") or {}) if (t.get("network") or {}).get("count") else None,
        "net_p50": net.get("p50"), "net_p99": net.get("p99"), "net_p999": net.get("p999"),
        "net_max": net.get("max"), "pings": net.get("count"),
        "lost_bridges": lost_bridges if remote else None, "lost_monitor": lost_monitor,
        "ticks_per_s": (report.get("ticks") or 0) / wall,
        "lag": truth_lag_us(mcap_path),
    }


def fmt(v, digits=0):
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "NO"
    if isinstance(v, float):
        return f"{v:,.{digits}f}"
    return str(v)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--duration", default="30s")
    ap.add_argument("--delay-ms", type=float, default=1.0)
    ap.add_argument("--out", default=str(ROOT / "out/bench-bridge"))
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    for b in ("monitor", "bridge", "plant-proc", "controller-proc"):
        if not (BIN / b).exists():
            sys.exit(f"{BIN / b} not found: cargo build --release --workspace first")
    rows, skipped = [], []
    port = 17600
    for clock in ("realtime", "lockstep"):
        args = ["--duration", a.duration, "--clock", clock]
        code, rep, wall, _ = monitor(args, out / f"shm-{clock}")
        rows.append(row("shm", code, rep, wall, clock, out / f"shm-{clock}" / "run.mcap"))
        paths = [("loopback", None, False)]
        netns = os.geteuid() == 0 and shutil.which("ip")
        if netns:
            paths += [("netns", 0, False), ("netns+netem", a.delay_ms, False)]
        else:
            skipped.append("netns: needs root and `ip`")
        if clock == "realtime":
            paths += [("loopback, controller on the workstation", None, True)]
            if netns:
                paths += [("netns, controller on the workstation", 0, True)]
        for path, delay, split2 in paths:
            port += 1
            d = out / f"{path.replace(', controller on the workstation', '-split2')}-{clock}"
            if d.exists():
                shutil.rmtree(d)
            d.mkdir(parents=True)
            # Short: an iceoryx2 root has at most 32 bytes (it holds Unix sockets).
            root = Path(f"/tmp/hilbb-{os.getpid()}-{port}")
            ns = None
            try:
                if path.startswith("loopback"):
                    endpoint, rig_wrap, mon_wrap = f"tcp/127.0.0.1:{port}", (), ()
                else:
                    try:
                        ns = Netns(port % 250, delay)
                    except RuntimeError as e:
                        skipped.append(f"{path}: {e}")
                        continue
                    endpoint = f"tcp/{ns.ip}:{port}"
                    rig_wrap = ("ip", "netns", "exec", ns.rig)
                    mon_wrap = ("ip", "netns", "exec", ns.mon)
                s = serve(endpoint, root, d / "serve.log", rig_wrap)
                time.sleep(0.5)
                extra = ["--controller-on", "workstation"] if split2 else []
                code, rep, wall, err = monitor([*args, "--remote", endpoint, *extra], d / "run",
                                               mon_wrap)
                s.wait(timeout=60)
                rows.append(row(path, code, rep, wall, clock, d / "run" / "run.mcap"))
            finally:
                if ns:
                    ns.close()
                shutil.rmtree(root, ignore_errors=True)
    head = ("| path | clock | exit | upright | ticks | missed cycles | loop round trip p50 / p99 / "
            "p99.9 [us] | its network segment p50 / p99 / p99.9 [us] | truth: plant publish -> "
            "monitor read p50 / p99 / p99.9 [us] | network round trip p50 / p99 / p99.9 / max [us] "
            "(pings) | lost at the bridges | lost at the monitor | ticks / s |")
    print(head)
    print("|---" * (head.count("|") - 1) + "|")
    for r in rows:
        loop = f"{fmt(r['loop_p50'], 1)} / {fmt(r['loop_p99'], 1)} / {fmt(r['loop_p999'], 1)}"
        net = (f"{fmt(r['net_p50'])} / {fmt(r['net_p99'])} / {fmt(r['net_p999'])} / "
               f"{fmt(r['net_max'])} ({fmt(r['pings'])})") if r["pings"] is not None else "-"
        lag = " / ".join(fmt(v, 1) for v in r["lag"]) if r["lag"] else "-"
        seg = r["network_segment"]
        seg = " / ".join(fmt(seg[k], 1) for k in ("p50", "p99", "p999")) if seg else "-"
        print(f"| {r['path']} | {r['clock']} | {r['exit']} | {fmt(r['upright'])} | {r['ticks']} | "
              f"{r['missed']} | {loop} | {seg} | {lag} | {net} | {fmt(r['lost_bridges'])} | "
              f"{fmt(r['lost_monitor'])} | {fmt(r['ticks_per_s'])} |")
    for s in skipped:
        print(f"skipped: {s}")
    (out / "rows.json").write_text(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
