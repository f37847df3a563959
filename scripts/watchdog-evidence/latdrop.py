import json, sys; sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
from lib import *
from latency import CONFIGS, sweep, base_args

def up(r): return r["stable"] == "true" and not r["trip_rule"]
res = {}
# 2. command latency
for case, c in CONFIGS:
    rows, _ = sweep(f"latency-sweep/c{case}-{c}/coarse", case, c, ["--cmd-latency", "0ms..150ms:5ms"])
    vals = [(float(r["cmd_latency_ms"]), up(r), r) for r in rows]
    first_fell = next((v for v, u, _ in vals if not u), None)
    lo = max((v for v, u, _ in vals if u and (first_fell is None or v < first_fell)), default=None)
    fine = []
    if first_fell is not None and lo is not None:
        rows2, _ = sweep(f"latency-sweep/c{case}-{c}/fine", case, c, ["--cmd-latency", f"{lo:g}ms..{first_fell:g}ms:1ms"])
        fine = [(float(r["cmd_latency_ms"]), up(r), r) for r in rows2]
        ff = next(v for v, u, _ in fine if not u)
        lo = max(v for v, u, _ in fine if u and v < ff); first_fell = ff
    conf = {}
    for L in (lo, first_fell):
        if L is None: continue
        r = run(f"latency/c{case}-{c}/L{L:g}ms", base_args(case, c) + ["--cmd-latency", f"{int(L * 1000)}us"])
        s = summary(r); s["up"] = s["stable"] and not s["trips"]; conf[f"{L:g}"] = s
    fell_row = next((r for v, u, r in fine + vals if v == first_fell), None)
    res[f"{case}-{c}"] = dict(largest_up_ms=lo, smallest_fell_ms=first_fell,
                             up_above_edge=[v for v, u, _ in vals if u and first_fell is not None and v > first_fell],
                             fell_row={k: fell_row[k] for k in ("fell_at_s", "trip_rule", "trip_tick")} if fell_row else None,
                             lockstep_confirm=conf)
    print("lat", case, c, res[f"{case}-{c}"], flush=True)
json.dump(res, open(f"{EV}/latency.json", "w"), indent=1)

# 3. dropout bursts, p = 1e-3 per sample, 8 seeds
BURSTS = "1,2,5,10,20,50,100,150,200,300,500,1000"
dres = {}
for case, c in CONFIGS:
    rows, _ = sweep(f"dropout-sweep/c{case}-{c}/coarse", case, c, ["--dropout-prob", "1e-3", "--dropout-burst", BURSTS, "--seeds", "8"])
    by = {}
    for r in rows:
        b = int(float(r[[k for k in r if "burst" in k][0]]))
        by.setdefault(b, []).append(up(r))
    allup = [b for b in sorted(by) if all(by[b])]
    first_any_fell = next((b for b in sorted(by) if not all(by[b])), None)
    lo = max((b for b in allup if first_any_fell is None or b < first_any_fell), default=None)
    fine = {}
    if lo is not None and first_any_fell is not None and first_any_fell - lo > 1:
        step = max(1, (first_any_fell - lo) // 20)
        rows2, _ = sweep(f"dropout-sweep/c{case}-{c}/fine", case, c, ["--dropout-prob", "1e-3", "--dropout-burst", ",".join(str(b) for b in range(lo, first_any_fell + 1, step)), "--seeds", "8"])
        for r in rows2:
            b = int(float(r[[k for k in r if "burst" in k][0]]))
            fine.setdefault(b, []).append(up(r))
        first_any_fell = next(b for b in sorted(fine) if not all(fine[b]))
        lo = max(b for b in fine if all(fine[b]) and b < first_any_fell)
    dres[f"{case}-{c}"] = dict(largest_burst_all_up=lo, smallest_burst_some_fell=first_any_fell,
                              up_fraction={str(b): sum(v) / len(v) for b, v in sorted({**by, **fine}.items())})
    print("drop", case, c, dres[f"{case}-{c}"], flush=True)
json.dump(dres, open(f"{EV}/dropout.json", "w"), indent=1)
