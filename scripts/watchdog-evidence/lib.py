"""Helpers: one lockstep `monitor run` per call, its own --out, results from report.json and
(for window peaks) the truth channel exported by `monitor export`."""
import csv, json, os, shutil, subprocess, sys
EV = __import__("os").environ.get("EVIDENCE_DIR", "out/watchdog-evidence")
MON = __import__("os").environ.get("MONITOR", "target/release/monitor")
LOG = open(f"{EV}/commands.log", "a")

def run(out, args, record="timing", keep=False):
    out = f"{EV}/out/{out}"
    if os.path.exists(f"{out}/report.json"):
        return json.load(open(f"{out}/report.json"))
    if os.path.exists(out):
        shutil.rmtree(out)
    cmd = [MON, "run", "--clock", "lockstep", "--no-progress", "--record", record, "--out", out] + args
    LOG.write(" ".join(cmd) + "\n"); LOG.flush()
    p = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if p.returncode not in (0, 3):
        sys.exit(f"rc {p.returncode}: {' '.join(cmd)}\n{p.stderr}")
    r = json.load(open(f"{out}/report.json"))
    r["_rc"] = p.returncode
    json.dump(r, open(f"{out}/report.json", "w"))
    return r

def truth_window(out, t0, t1):
    """(t, x1, x3, u) rows of the truth channel over plant time [t0, t1] s."""
    d = f"{EV}/out/{out}"
    c = f"{d}/csv_{t0:g}_{t1:g}"
    if not os.path.exists(f"{c}/truth.csv"):
        subprocess.run([MON, "export", f"{d}/run.mcap", "--csv", c, "--from", f"{t0}", "--to", f"{t1}"],
                       check=True, stdout=subprocess.DEVNULL)
        for f in os.listdir(c):
            if f != "truth.csv":
                os.remove(f"{c}/{f}")
    rows = []
    with open(f"{c}/truth.csv") as f:
        rd = csv.reader(f); h = next(rd)
        it, i1, i3, iu = h.index("t_ns [ns]"), h.index("x[0] [rad]"), h.index("x[2] [m]"), h.index("u_applied [N]")
        for r in rd:
            rows.append((int(r[it]) / 1e9, float(r[i1]), float(r[i3]), float(r[iu])))
    return rows

def summary(r):
    trips = [f"{t['rule']}@{t['tick']}" for t in r.get("trips", [])]
    return dict(stable=r["stable"], fell_at_s=r["fell_at_s"], trips=trips, rc=r.get("_rc"),
                missed=r["missed_cycles"], peak_e3=r["peak_cart_error"], max_u=r["max_abs_u"])
