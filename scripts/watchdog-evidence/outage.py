"""Command outage: a stall of T ticks (1 ms each) at seq AT, the force held, watchdog out of the way.
Bisection in process with `monitor sweep` (bit-identical to lockstep), boundaries confirmed by
`monitor run --clock lockstep --stall-at AT --stall-ticks T`, peaks from lockstep recordings."""
import json, subprocess, sys; sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
from lib import *
CONFIGS = [(1, "chsmc"), (1, "hntsmc"), (1, "hrntsmc"), (2, "chsmc"), (2, "hntsmc"), (2, "hrntsmc"),
           (3, "hntsmc"), (3, "hrntsmc-lesomeas")]
ATS = [500, 2000, 10000]
GRID = [5, 10, 20, 50, 100, 150, 200, 300, 500, 1000, 2000]
PEAK_T = [10, 20, 50, 100, 200]

def scen(case, c, at, T):
    p = f"{EV}/scen/c{case}-{c}-at{at}-T{T}.toml"
    ctl = "hrntsmc" if c.startswith("hrntsmc") else c
    txt = f'base = {{ case = {case}, controller = "{ctl}" }}\n'
    if c.endswith("lesomeas"):
        txt += '[readings]\nleso_init = "measured"\n'
    txt += f"[faults.stall]\nat_seq = {at}\nticks = {T}\n[safety]\nwatchdog_cycles = 1000000\n"
    open(p, "w").write(txt)
    return p, ctl

def sweep(case, c, at, T):
    out = f"{EV}/out/outage-sweep/c{case}-{c}/at{at}/T{T}"
    if not os.path.exists(f"{out}/sweep.csv"):
        p, ctl = scen(case, c, at, T)
        cmd = [MON, "sweep", "--scenario", p, "--controller", ctl, "--jobs", "1", "--quiet", "--no-maps", "--no-check", "--out", out]
        LOG.write(" ".join(cmd) + "\n"); LOG.flush()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    row = list(csv.DictReader(open(f"{out}/sweep.csv")))[0]
    assert int(row["missed_cycles"]) == T or row["stable"] != "true" or row["trip_rule"], (case, c, at, T, row["missed_cycles"])
    return dict(up=row["stable"] == "true" and not row["trip_rule"], stable=row["stable"] == "true", fell_at_s=row["fell_at_s"],
                trip=row["trip_rule"], trip_tick=row["trip_tick"], peak_e3=float(row["peak_cart_error"]), max_u=float(row["max_abs_u"]))

def base_args(case, c):
    a = ["--scenario", f"{EV}/c3-hrntsmc-leso-measured.toml"] if c.endswith("lesomeas") else ["--case", str(case), "--controller", c]
    return a + ["--allow-fall", "--watchdog-cycles", "1000000"]

def confirm(case, c, at, T):
    r = run(f"outage/c{case}-{c}/at{at}/T{T}", base_args(case, c) + ["--stall-at", str(at), "--stall-ticks", str(T)])
    s = summary(r); s["up"] = s["stable"] and not s["trips"]
    return s

def peaks(case, c, at, T):
    t0, t1 = at / 1000, at / 1000 + T / 1000 + 5
    name = f"outage-peaks/c{case}-{c}/at{at}/T{T}"
    r = run(name, base_args(case, c) + ["--stall-at", str(at), "--stall-ticks", str(T), "--duration", f"{t1 + 0.01:.3f}s"], record="full")
    w = truth_window(name, t0, t1)
    b = truth_window(f"base/c{case}-{c}", t0, t1)
    n = min(len(w), len(b))
    end = [row for row in w if abs(row[0] - (at + T) / 1000) < 5e-4]
    if os.path.exists(f"{EV}/out/{name}/run.mcap"): os.remove(f"{EV}/out/{name}/run.mcap")
    D = 57.29577951308232
    return dict(T=T, at=at, fell_in_window=not r["stable"], trips=[t["rule"] for t in r.get("trips", [])],
                peak_x1_deg=max(abs(x[1]) for x in w) * D, base_peak_x1_deg=max(abs(x[1]) for x in b) * D,
                peak_x3_m=max(abs(x[2]) for x in w), base_peak_x3_m=max(abs(x[2]) for x in b),
                dev_x1_deg=max(abs(w[i][1] - b[i][1]) for i in range(n)) * D, dev_x3_m=max(abs(w[i][2] - b[i][2]) for i in range(n)),
                held_u=w[0][3], x1_start_deg=w[0][1] * D,
                x1_end_deg=end[0][1] * D if end else None, x3_dev_end_m=(end[0][2] - b[[row[0] for row in b].index(end[0][0])][2]) if end else None)

def bisect_outage(case, c, at):
    """The largest stall (ticks, 1..1000) starting at tick `at` that stays up, and the smallest that falls
    (None if 1000 stays up), by 1 ms bisection of in-process sweeps."""
    if not sweep(case, c, at, 1)["up"]: return 0, 1
    if sweep(case, c, at, 1000)["up"]: return 1000, None
    a, b = 1, 1000
    while b - a > 1:
        m = (a + b) // 2
        if sweep(case, c, at, m)["up"]: a = m
        else: b = m
    return a, b


def phase_sweep(name, configs, ats_of, skip=()):
    """For each (case, controller) of `configs` and stall start in `ats_of(case, c)`, the bisection, kept in
    EVIDENCE_DIR/`name` after each start (a rerun continues); starts already in the files `skip` are left out."""
    ev = os.environ.get("EVIDENCE_DIR", "out/watchdog-evidence")
    done = {}
    for f in skip:
        if os.path.exists(f"{ev}/{f}"): done.update(json.load(open(f"{ev}/{f}")))
    path = f"{ev}/{name}"
    res = json.load(open(path)) if os.path.exists(path) else {}
    for case, c in configs:
        for at in ats_of(case, c):
            k = f"{case}-{c}-{at}"
            if k in res or k in done: continue
            a, b = bisect_outage(case, c, at)
            res[k] = dict(case=case, controller=c, at=at, largest_up=a, smallest_fell=b)
            json.dump(res, open(path, "w"), indent=1)
            print(k, a, b, flush=True)


def main():
    res = json.load(open(f"{EV}/outage.json")) if os.path.exists(f"{EV}/outage.json") else {}
    for case, c in CONFIGS:
        for at in ATS:
            key = f"{case}-{c}-{at}"
            if key in res: continue
            grid = {T: sweep(case, c, at, T) for T in GRID}
            ups = [T for T in GRID if grid[T]["up"]]
            first_fell = next((T for T in GRID if not grid[T]["up"]), None)
            lo = max([T for T in ups if first_fell is None or T < first_fell], default=None)
            bis = {}
            if lo is not None and first_fell is not None:
                a, b = lo, first_fell
                while b - a > 1:
                    m = (a + b) // 2
                    s = sweep(case, c, at, m); bis[m] = s
                    if s["up"]: a = m
                    else: b = m
                lo, first_fell = a, b
            # 1 ms resolution checks of monotonicity just above the edge
            above = {T: sweep(case, c, at, T)["up"] for T in range(first_fell + 1, first_fell + 21)} if first_fell else {}
            conf = {str(T): confirm(case, c, at, T) for T in (lo, first_fell) if T}
            res[key] = dict(case=case, controller=c, at=at, largest_up=lo, smallest_fell=first_fell,
                            non_monotone=[T for T in ups if first_fell is not None and T > first_fell] + [T for T, u in above.items() if u],
                            grid={str(k): v for k, v in grid.items()}, bisect={str(k): v for k, v in bis.items()},
                            fell_detail=(grid.get(first_fell) or bis.get(first_fell)), lockstep_confirm=conf)
            json.dump(res, open(f"{EV}/outage.json", "w"), indent=1)
            print(key, "largest up", lo, "smallest fell", first_fell, "non-monotone", res[key]["non_monotone"], res[key]["fell_detail"],
                  {k: v["up"] for k, v in conf.items()}, flush=True)
    # peaks
    pk = json.load(open(f"{EV}/outage-peaks.json")) if os.path.exists(f"{EV}/outage-peaks.json") else {}
    for case, c in CONFIGS:
        for at in ATS:
            lo = res[f"{case}-{c}-{at}"]["largest_up"]
            Ts = (PEAK_T if at != 500 else []) + ([lo] if lo and lo not in PEAK_T else [])
            for T in Ts:
                k = f"{case}-{c}-{at}-{T}"
                if k in pk: continue
                pk[k] = peaks(case, c, at, T)
                json.dump(pk, open(f"{EV}/outage-peaks.json", "w"), indent=1)
                print(k, pk[k], flush=True)

if __name__ == "__main__":
    main()
