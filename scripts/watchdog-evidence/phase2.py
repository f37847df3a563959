"""Worst phase: the largest outage that stays up, for stall starts across the transient (in-process sweeps, 1 ms bisection in [1, 1000] ticks)."""
import json, sys; sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
from outage import CONFIGS, sweep
import os
EV = __import__("os").environ.get("EVIDENCE_DIR", "out/watchdog-evidence")
res = json.load(open(f"{EV}/phase2.json")) if os.path.exists(f"{EV}/phase2.json") else {}
for case, c in CONFIGS:
    ats = list(range(100, 5001, 100)) + list(range(6000, 100000, 6000))
    if c.endswith("lesomeas"): ats = sorted(set(ats + list(range(25, 3001, 25))))
    for at in ats:
        k = f"{case}-{c}-{at}"
        if k in res: continue
        a, b = 0, 1001
        if not sweep(case, c, at, 1)["up"]: a, b = 0, 1
        elif sweep(case, c, at, 1000)["up"]: a, b = 1000, None
        else:
            a, b = 1, 1000
            while b - a > 1:
                m = (a + b) // 2
                if sweep(case, c, at, m)["up"]: a = m
                else: b = m
        res[k] = dict(case=case, controller=c, at=at, largest_up=a, smallest_fell=b)
        json.dump(res, open(f"{EV}/phase2.json", "w"), indent=1)
        print(k, a, b, flush=True)
