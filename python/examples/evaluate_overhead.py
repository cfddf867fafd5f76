"""The wall time of Python's evaluation against the command line's, on one run folder.

    python python/examples/evaluate_overhead.py RUN SECTOR [--episodes 10] [--repeats 3]

Times, in one process and the same episodes (greedy advisories, medians of
``--repeats``): ``cargo xtask eval --greedy`` (the release binary, process
start included), ``maasa_env.evaluate`` of the run folder, of a loaded
``maasa_env.Policy`` (its Rust networks) and of a Python callable around
``Policy.act`` (the GIL held at each call); and checks the four give the
same score and aircraft lost.
"""

import argparse
import json
import pathlib
import statistics
import subprocess
import time

import maasa_env

ROOT = pathlib.Path(__file__).resolve().parents[2]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("sector")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    subprocess.run(["cargo", "build", "-q", "--release", "-p", "xtask"], cwd=ROOT, check=True)
    binary = ROOT / "target" / "release" / "xtask"
    policy = maasa_env.Policy.load(a.run)

    def cli():
        out = subprocess.run(
            [binary, "eval", "--scenario", a.sector, "--policy", a.run, "--episodes", str(a.episodes), "--greedy", "--json"],
            capture_output=True, text=True, check=True,
        ).stdout
        return json.loads(out)

    ways = {
        "cargo xtask eval --greedy": cli,
        "evaluate(run folder, greedy=True)": lambda: maasa_env.evaluate(a.sector, a.run, episodes=a.episodes, greedy=True),
        "evaluate(Policy)": lambda: maasa_env.evaluate(a.sector, policy, episodes=a.episodes),
        "evaluate(callable of Policy.act)": lambda: maasa_env.evaluate(
            a.sector, lambda *obs: policy(*obs), episodes=a.episodes,
            intruders=policy.intruders, max_intruders=policy.max_intruders),
    }
    times, results = {k: [] for k in ways}, {}
    for _ in range(a.repeats):
        for name, run in ways.items():
            start = time.perf_counter()
            results[name] = run()
            times[name].append(time.perf_counter() - start)
    base = statistics.median(times["cargo xtask eval --greedy"])
    for name in ways:
        m = statistics.median(times[name])
        r = results[name]
        print(f"{name:36s} {m:6.2f} s  {m / base:4.2f}×  score {r['mean_score']:.2f}, {r['aircraft_lost']} lost")
    same = {(r["mean_score"], r["aircraft_lost"]) for r in results.values()}
    assert len(same) == 1, f"the four evaluations disagree: {same}"


if __name__ == "__main__":
    main()
