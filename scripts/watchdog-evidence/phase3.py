"""Worst phase, denser: stall starts every 250 ms over 0.25-5 s (every 50 ms over 0.05-3 s for case 3 HRNTSMC),
skipping starts already in phase.json/phase2.json; 1 ms bisection of T in [1, 1000] ticks, in process."""
import json, sys, os; sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
from outage import CONFIGS, sweep
EV = __import__("os").environ.get("EVIDENCE_DIR", "out/watchdog-evidence")
done = {}
for f in ("phase.json", "phase2.json"):
    if os.path.exists(f"{EV}/{f}"): done.update(json.load(open(f"{EV}/{f}")))
res = json.load(open(f"{EV}/phase3.json")) if os.path.exists(f"{EV}/phase3.json") else {}
order = [c for c in CONFIGS if c[1].endswith("lesomeas")] + [c for c in CONFIGS if not c[1].endswith("lesomeas")]
for case, c in order:
    ats = list(range(50, 3001, 50)) if c.endswith("lesomeas") else list(range(250, 5001, 250))
    for at in ats:
        k = f"{case}-{c}-{at}"
        if k in res or k in done: continue
        if not sweep(case, c, at, 1)["up"]: a, b = 0, 1
        elif sweep(case, c, at, 1000)["up"]: a, b = 1000, None
        else:
            a, b = 1, 1000
            while b - a > 1:
                m = (a + b) // 2
                if sweep(case, c, at, m)["up"]: a = m
                else: b = m
        res[k] = dict(case=case, controller=c, at=at, largest_up=a, smallest_fell=b)
        json.dump(res, open(f"{EV}/phase3.json", "w"), indent=1)
        print(k, a, b, flush=True)
