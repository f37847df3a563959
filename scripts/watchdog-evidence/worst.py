"""The worst stall start per config over all phase scans; lockstep confirmation of its edge; held force there."""
import json, sys, os; sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
from lib import *
from outage import CONFIGS, confirm
allp = {}
for f in ("phase.json", "phase2.json", "phase3.json"):
    allp.update(json.load(open(f"{EV}/{f}")))
for k, v in json.load(open(f"{EV}/outage.json")).items():
    allp.setdefault(k, dict(case=v["case"], controller=v["controller"], at=v["at"], largest_up=v["largest_up"], smallest_fell=v["smallest_fell"]))
res = {}
for case, c in CONFIGS:
    pts = sorted((v["largest_up"], v["at"], v["smallest_fell"]) for v in allp.values() if v["case"] == case and v["controller"] == c)
    lo, at, fell = pts[0]
    conf = {str(T): confirm(case, c, at, T) for T in (lo, fell) if T}
    b = truth_window(f"base/c{case}-{c}", (at - 1) / 1000, at / 1000)
    res[f"{case}-{c}"] = dict(starts=len(pts), starts_range=[min(p[1] for p in pts), max(p[1] for p in pts)], worst_at=at, largest_up=lo, smallest_fell=fell,
                             median_largest_up=sorted(p[0] for p in pts)[len(pts) // 2],
                             held_u=b[0][3], x1_at_deg=b[-1][1] * 57.29577951308232, lockstep_confirm=conf,
                             five_worst=[dict(at=p[1], largest_up=p[0]) for p in pts[:5]])
    print(case, c, res[f"{case}-{c}"], flush=True)
json.dump(res, open(f"{EV}/worst.json", "w"), indent=1)
