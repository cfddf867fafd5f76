#!/usr/bin/env python3
"""The real-airspace tables of docs/real-airspace.md, from the committed
records in docs/study/runs/real-*/ (eval --json outputs). Prints Markdown."""
import collections, glob, json, os

here = os.path.dirname(os.path.abspath(__file__))
runs = os.path.join(here, "runs")

def load(folder):
    out = collections.defaultdict(dict)
    for f in sorted(glob.glob(os.path.join(runs, folder, "*.json"))):
        name = os.path.basename(f)[:-5]
        out[name] = json.load(open(f))
    return out

base = load("real-baselines")
warn = load("real-warnings")
plan = load("real-planner")
sectors = sorted({k.rsplit("-", 2)[0] for k in warn})

print("| sector | Hold | Random | rule | MVP | planner | MVP lost | planner lost (unresolved) | MVP / planner delay, s |")
print("|---|---|---|---|---|---|---|---|---|")
for s in sectors:
    h, m = warn[f"{s}-hold-reachable"], warn[f"{s}-mvp-reachable"]
    r, u = base[f"{s}-random"], base[f"{s}-rule"]
    p = plan.get(f"{s}-planner")
    ps = f"{p['mean_score']:.2f}" if p else "—"
    pl = f"{p['aircraft_lost']} ({p['unresolved']})" if p else "—"
    pd = f"{p['mean_delay_s']:.0f}" if p else "—"
    print(f"| {s} | {h['mean_score']:.2f} | {r['mean_score']:.2f} | {u['mean_score']:.2f} | {m['mean_score']:.2f} | {ps} | {m['aircraft_lost']} | {pl} | {m['mean_delay_s']:.0f} / {pd} |")

print()
print("| sector | LOS pairs under Hold | both airborne ≥ 3 min | late, paper | late, reachable | late, zones | MVP paper / reachable / zones |")
print("|---|---|---|---|---|---|---|")
tot = collections.Counter()
for s in sectors:
    w = {r: warn[f"{s}-hold-{r}"]["warnings"] for r in ("paper", "reachable", "zones")}
    mvp = " / ".join(f"{warn[f'{s}-mvp-{r}']['mean_score']:.2f}" for r in ("paper", "reachable", "zones"))
    for r in w:
        tot[r] += w[r]["late"]
    tot["long"] += w["zones"]["airborne_long"]
    tot["all"] += w["zones"]["losses"]
    print(f"| {s} | {w['zones']['losses']} | {w['zones']['airborne_long']} | {w['paper']['late']} | {w['reachable']['late']} | {w['zones']['late']} | {mvp} |")
print(f"| all | {tot['all']} | {tot['long']} | {tot['paper']} | {tot['reachable']} | {tot['zones']} | |")

import gzip, csv, io
print()
print("| run | training score per 100 episodes | best 150-ep. rolling mean (episode) | test: score, aircraft lost, delay s |")
print("|---|---|---|---|")
for d in sorted(glob.glob(os.path.join(runs, "real-learning", "*"))):
    rows = list(csv.DictReader(io.TextIOWrapper(gzip.open(os.path.join(d, "episodes.csv.gz")))))
    s = [float(r["score"]) for r in rows]
    blocks = " ".join(f"{sum(s[i:i + 100]) / len(s[i:i + 100]):.1f}" for i in range(0, len(s), 100))
    b = json.load(open(os.path.join(d, "best.json")))
    t = os.path.join(d, "test.json")
    test = "—"
    if os.path.exists(t):
        v = json.load(open(t))
        test = f"{v['mean_score']:.2f}, {v['aircraft_lost']}, {v['mean_delay_s']:.0f}"
    print(f"| {os.path.basename(d)} | {blocks} | {b['rolling_mean']:.2f} ({b['episode'] + 1}) | {test} |")

# Kickstarted runs against the baselines and the plain runs, per sector.
print()
print("| sector | rule | MVP | planner | plain PPO, test (seed) | kickstarted, test: score, lost, delay s (run) |")
print("|---|---|---|---|---|---|")
by_sector = {}
for d in sorted(glob.glob(os.path.join(runs, "real-learning", "*"))):
    t = os.path.join(d, "test.json")
    if not os.path.exists(t):
        continue
    cfg = json.load(open(os.path.join(d, "config.json")))
    v = json.load(open(t))
    kind = "ks" if cfg["config"].get("kickstart") else "plain"
    if kind == "plain" and cfg["config"]["env"]["intruders"] != "reachable":
        continue
    by_sector.setdefault(cfg["scenario"], {"ks": [], "plain": []})[kind].append((os.path.basename(d), v, cfg))
for s, runs_of in sorted(by_sector.items()):
    if not runs_of["ks"]:
        continue
    rule = base[f"{s}-rule"]["mean_score"]
    mvp = warn[f"{s}-mvp-reachable"]["mean_score"]
    planner = plan[f"{s}-planner"]["mean_score"]
    plain = ", ".join(f"{v['mean_score']:.2f} (s{c['config']['seed']})" for _, v, c in runs_of["plain"]) or "—"
    ks = "; ".join(
        f"{v['mean_score']:.2f}, {v['aircraft_lost']}, {v['mean_delay_s']:.0f} ({n})" for n, v, _ in runs_of["ks"]
    )
    print(f"| {s} | {rule:.2f} | {mvp:.2f} | {planner:.2f} | {plain} | {ks} |")
