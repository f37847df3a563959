import json, sys; sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
from lib import *
res = {}
for case in (1, 2, 3):
    for c in ("chsmc", "hntsmc", "hrntsmc"):
        r = run(f"base/c{case}-{c}", ["--case", str(case), "--controller", c, "--allow-fall", "--watchdog-cycles", "1000000"], record="full")
        res[f"{case}-{c}"] = summary(r)
        print(case, c, res[f"{case}-{c}"], r["metrics"]["iae_x1"], flush=True)
json.dump(res, open(f"{EV}/baseline.json", "w"), indent=1)
