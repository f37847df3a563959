import json, sys, csv, os; sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
from lib import *
from latency import CONFIGS, base_args
d = json.load(open(f"{EV}/dropout.json"))
for case, c in CONFIGS:
    v = d[f"{case}-{c}"]; lo, fell = v["largest_burst_all_up"], v["smallest_burst_some_fell"]
    rows = []
    for part in ("coarse", "fine"):
        p = f"{EV}/out/dropout-sweep/c{case}-{c}/{part}/sweep.csv"
        if os.path.exists(p): rows += list(csv.DictReader(open(p)))
    bk = [k for k in rows[0] if "burst" in k][0]
    fr = [r for r in rows if int(float(r[bk])) == fell and not (r["stable"] == "true" and not r["trip_rule"])]
    seed = int(fr[0]["seed"])
    v["fell_seeds_at_smallest"] = sorted({int(r["seed"]) for r in fr})
    v["fell_row"] = {k: fr[0][k] for k in ("seed", "fell_at_s", "trip_rule", "trip_tick")}
    conf = {}
    for B in (lo, fell):
        r = run(f"dropout/c{case}-{c}/B{B}-seed{seed}", base_args(case, c) + ["--dropout-prob", "1e-3", "--dropout-burst", str(B), "--seed", str(seed)])
        s = summary(r); s["up"] = s["stable"] and not s["trips"]; s["lost_meas"] = r["dropped"]; conf[f"B{B}-seed{seed}"] = s
    v["lockstep_confirm"] = conf
    print(case, c, lo, fell, v["fell_row"], {k: (s["up"], s["fell_at_s"]) for k, s in conf.items()}, flush=True)
json.dump(d, open(f"{EV}/dropout.json", "w"), indent=1)
