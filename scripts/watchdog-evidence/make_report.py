import json
EV = __import__("os").environ.get("EVIDENCE_DIR", "out/watchdog-evidence")
L = open(f"{EV}/commands.log").read().splitlines()
def cmd(outdir):
    hits = [l for l in L if f"--out {EV}/out/{outdir} " in l + " "]
    return hits[-1].replace(f"{EV}/", "") if hits else f"(not found: {outdir})"
B = json.load(open(f"{EV}/baseline.json")); O = json.load(open(f"{EV}/outage.json")); W = json.load(open(f"{EV}/worst.json"))
LA = json.load(open(f"{EV}/latency.json")); D = json.load(open(f"{EV}/dropout.json")); P = json.load(open(f"{EV}/outage-peaks.json"))
CONF = [(1, "chsmc"), (1, "hntsmc"), (1, "hrntsmc"), (2, "chsmc"), (2, "hntsmc"), (2, "hrntsmc"), (3, "hntsmc"), (3, "hrntsmc-lesomeas")]
NAME = lambda c: "HRNTSMC (LESO from x(0))" if c.endswith("lesomeas") else c.upper()
out = []
w = out.append
def fell(s):
    return f"fell at {s['fell_at_s']:.3f} s" + (f", trip {s['trips'][0]}" if s["trips"] else "")
w("| case | controller | outage @0.5 s | outage @2 s | outage @10 s | worst outage over all starts scanned | command latency | dropout burst (p=1e-3, 8 seeds) |")
w("|---|---|---|---|---|---|---|---|")
for case, c in CONF:
    o = [O[f"{case}-{c}-{at}"] for at in (500, 2000, 10000)]
    ws = W[f"{case}-{c}"]; la = LA[f"{case}-{c}"]; d = D[f"{case}-{c}"]
    w(f"| {case} | {NAME(c)} | " + " | ".join(f"{x['largest_up']} ms" for x in o) +
      f" | **{ws['largest_up']} ms** (start {ws['worst_at']/1000:g} s, held {ws['held_u']:.1f} N at {ws['x1_at_deg']:.1f} deg; {ws['starts']} starts, median {ws['median_largest_up']} ms)"
      f" | **{la['largest_up_ms']:g} ms** | **{d['largest_burst_all_up']}** samples |")
w(f"| 3 | CHSMC | - | - | - | - | - | - (falls with no fault at {B['3-chsmc']['fell_at_s']} s) |")
w(f"| 3 | HRNTSMC (LESO from zero, the cases-1-2 reading) | - | - | - | - | - | - (falls with no fault at {B['3-hrntsmc']['fell_at_s']} s) |")
T1 = "\n".join(out); out.clear()

# edges with the lockstep confirmations
w("| case | controller | stall start | largest T up | T+1 ms | lockstep commands (up; fell) |")
w("|---|---|---|---|---|---|")
for case, c in CONF:
    for at in (500, 2000, 10000):
        x = O[f"{case}-{c}-{at}"]; lo, hi = x["largest_up"], x["smallest_fell"]; cf = x["lockstep_confirm"]
        assert cf[str(lo)]["up"] and not cf[str(hi)]["up"]
        w(f"| {case} | {NAME(c)} | {at/1000:g} s | {lo} ms | {fell(cf[str(hi)])} | `{cmd(f'outage/c{case}-{c}/at{at}/T{lo}')}`; `--stall-ticks {hi}` |")
    ws = W[f"{case}-{c}"]; cf = ws["lockstep_confirm"]; lo, hi = ws["largest_up"], ws["smallest_fell"]; wat = ws["worst_at"]
    assert cf[str(lo)]["up"] and not cf[str(hi)]["up"]
    w(f"| {case} | {NAME(c)} | **{ws['worst_at']/1000:g} s (worst)** | {lo} ms | {fell(cf[str(hi)])} | `{cmd(f'outage/c{case}-{c}/at{wat}/T{lo}')}`; `--stall-ticks {hi}` |")
T2 = "\n".join(out); out.clear()

# growth
for at in (10000, 2000):
    w(f"| case | controller | held force | " + " | ".join(f"T = {T} ms" for T in (10, 20, 50, 100, 200)) + " | at the largest T up |")
    w("|---|---|---|" + "---|" * 6)
    for case, c in CONF:
        cells = []
        for T in (10, 20, 50, 100, 200):
            p = P.get(f"{case}-{c}-{at}-{T}")
            cells.append("fell" if p and p["fell_in_window"] else f"{p['dev_x1_deg']:.2f} deg / {1000*p['dev_x3_m']:.1f} mm")
        lo = O[f"{case}-{c}-{at}"]["largest_up"]; p = P[f"{case}-{c}-{at}-{lo}"]
        cells.append(f"T = {lo} ms: {p['dev_x1_deg']:.1f} deg / {p['dev_x3_m']:.2f} m (peak abs x1 {p['peak_x1_deg']:.1f} deg, abs x3 {p['peak_x3_m']:.2f} m)")
        w(f"| {case} | {NAME(c)} | {p['held_u']:.2f} N | " + " | ".join(cells) + " |")
    w("")
T3 = "\n".join(out); out.clear()

w("| case | controller | largest up | first that fell | lockstep commands (up; fell) |")
w("|---|---|---|---|---|")
for case, c in CONF:
    la = LA[f"{case}-{c}"]; cf = la["lockstep_confirm"]; lo, hi = la["largest_up_ms"], la["smallest_fell_ms"]
    assert cf[f"{lo:g}"]["up"] and not cf[f"{hi:g}"]["up"]
    w(f"| {case} | {NAME(c)} | {lo:g} ms | {hi:g} ms: {fell(cf[f'{hi:g}'])} | `{cmd(f'latency/c{case}-{c}/L{lo:g}ms')}`; `--cmd-latency {hi:g}ms` |")
T4 = "\n".join(out); out.clear()

w("| case | controller | largest burst, all 8 seeds up | first burst where a seed fell | lockstep commands (up; fell), the seed that fell |")
w("|---|---|---|---|---|")
for case, c in CONF:
    d = D[f"{case}-{c}"]; lo, hi = d["largest_burst_all_up"], d["smallest_burst_some_fell"]; cf = d["lockstep_confirm"]; s = d["fell_row"]["seed"]
    a, b = cf[f"B{lo}-seed{s}"], cf[f"B{hi}-seed{s}"]
    assert a["up"] and not b["up"]
    nm = [int(k) for k, f in d["up_fraction"].items() if f == 1 and int(k) > hi]
    w(f"| {case} | {NAME(c)} | {lo} | {hi} ({d['up_fraction'][str(hi)]*8:.0f} of 8 up; seed {s} {fell(b)})" + (f"; all 8 up again at {nm}" if nm else "") +
      f" | `{cmd(f'dropout/c{case}-{c}/B{lo}-seed{s}')}`; `--dropout-burst {hi}` |")
T5 = "\n".join(out); out.clear()
json.dump(dict(T1=T1, T2=T2, T3=T3, T4=T4, T5=T5), open(f"{EV}/tables.json", "w"))
print(T1); print(); print(T2); print(); print(T3); print(T4); print(); print(T5)
