#!/usr/bin/env python3
"""A/B of the in-process closed loop on a noisy machine: two builds of
`common/examples/closed_loop.rs` (e.g. before and after a speed change) run in
turn, ROUNDS times each, per controller, on 10 x 100 s of paper case 2
(1 000 010 steps a run); prints the best and median steps/s of each and checks
that both builds print the same index bits.

    git worktree add /tmp/before <commit> && (cd /tmp/before && \
        cargo build --release -p pendulum-common --example closed_loop)
    cargo build --release -p pendulum-common --example closed_loop
    python3 scripts/ab-closed-loop.py /tmp/before/target/release/examples/closed_loop \
        target/release/examples/closed_loop
"""
import subprocess
import sys
import time

ROUNDS = 25
STEPS = 10 * 100_001
KINDS = ["chsmc", "hntsmc", "hrntsmc"]


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    builds = {"A": sys.argv[1], "B": sys.argv[2]}
    times = {(b, k): [] for b in builds for k in KINDS}
    bits = {}
    for _ in range(ROUNDS):
        for k in KINDS:
            for b, exe in builds.items():
                t0 = time.perf_counter()
                out = subprocess.run([exe, k, "100", "10"], check=True, capture_output=True, text=True)
                times[(b, k)].append(time.perf_counter() - t0)
                bits[(b, k)] = out.stdout.strip()
    for k in KINDS:
        same = bits[("A", k)] == bits[("B", k)]
        for b, exe in builds.items():
            ts = sorted(times[(b, k)])
            print(f"{b} {k:8s} best {STEPS / ts[0] / 1e6:.2f} M steps/s, "
                  f"median {STEPS / ts[len(ts) // 2] / 1e6:.2f} M steps/s  ({exe})")
        print(f"  {k}: the same index bits from both builds: {'yes' if same else 'NO'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
