"""Paired arrival times: on the aircraft two policies both deliver over the
same test episodes, the mean of (arrival under A - arrival under B).

Each argument is DIR_A:DIR_B, two folders written by
`cargo xtask eval --episodes N --save-records DIR --records N` on the same
scenario and seeds. Same aircraft, same schedule and route: the difference
of arrival times is the difference of delays, free of which aircraft each
policy lost (a policy that loses the most delayed aircraft no longer
counts their delay).
"""
import glob
import json
import sys


def arrivals(folder):
    out = {}
    for path in glob.glob(folder + "/*.json"):
        record = json.load(open(path))
        for step in record["steps"]:
            for goal in step["goals"]:
                out[(record["seed"], goal["id"])] = goal["time"]
    return out


for pair in sys.argv[1:]:
    a_dir, b_dir = pair.split(":")
    a, b = arrivals(a_dir), arrivals(b_dir)
    both = a.keys() & b.keys()
    if not both:
        sys.exit(f"{pair}: no aircraft delivered by both")
    mean = sum(a[k] - b[k] for k in both) / len(both)
    print(f"{a_dir} - {b_dir}: {len(a)} and {len(b)} delivered, {len(both)} by both; mean arrival difference {mean:+.1f} s")
