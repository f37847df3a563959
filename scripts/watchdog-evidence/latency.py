"""Fixed command latency: in-process sweeps 0..150 ms by 5 ms, then 1 ms around each edge; edges confirmed by lockstep runs."""
import json, subprocess, sys; sys.path.insert(0, __import__("os").path.dirname(__import__("os").path.abspath(__file__)))
from lib import *
CONFIGS = [(1, "chsmc"), (1, "hntsmc"), (1, "hrntsmc"), (2, "chsmc"), (2, "hntsmc"), (2, "hrntsmc"),
           (3, "hntsmc"), (3, "hrntsmc-lesomeas")]

def scen(case, c, extra=""):
    p = f"{EV}/scen/c{case}-{c}-guarded.toml"
    ctl = "hrntsmc" if c.startswith("hrntsmc") else c
    txt = f'base = {{ case = {case}, controller = "{ctl}" }}\n'
    if c.endswith("lesomeas"): txt += '[readings]\nleso_init = "measured"\n'
    txt += "[safety]\nwatchdog_cycles = 1000000\n"
    open(p, "w").write(txt); return p, ctl

def sweep(name, case, c, flags):
    out = f"{EV}/out/{name}"
    if not os.path.exists(f"{out}/sweep.csv"):
        p, ctl = scen(case, c)
        cmd = [MON, "sweep", "--scenario", p, "--controller", ctl, "--jobs", "1", "--quiet", "--no-maps", "--no-check", "--out", out] + flags
        LOG.write(" ".join(cmd) + "\n"); LOG.flush()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return list(csv.DictReader(open(f"{out}/sweep.csv"))), list(csv.DictReader(open(f"{out}/points.csv")))

def base_args(case, c):
    a = ["--scenario", f"{EV}/c3-hrntsmc-leso-measured.toml"] if c.endswith("lesomeas") else ["--case", str(case), "--controller", c]
    return a + ["--allow-fall", "--watchdog-cycles", "1000000"]

if __name__ == "__main__":
    rows, pts = sweep("latency-sweep/probe", 2, "hrntsmc", ["--cmd-latency", "0ms,5ms"])
    print(rows[0].keys()); print(pts[0])
