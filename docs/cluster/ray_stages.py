"""The `paper` profile of `cargo xtask reproduce` as Ray tasks over a shared folder.

    python docs/cluster/ray_stages.py --profile paper --out /shared/maasa --address auto

Wave 0 (trainings and baseline tests) runs as one task a stage, then wave 1
(tests of the learned policies), then the report is collected. Each task
runs the release `xtask` binary (built on every node, or on a shared path)
and takes 2 CPUs; a failed task is retried and resumes its stage.
"""

import argparse
import json
import subprocess

import ray


@ray.remote(num_cpus=2, max_retries=3)
def stage(xtask: str, profile: str, out: str, index: int) -> int:
    subprocess.run([xtask, "reproduce", "--profile", profile, "--out", out, "--quiet", "--stage-index", str(index)],
                   check=True)
    return index


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--profile", default="paper")
    p.add_argument("--out", required=True)
    p.add_argument("--xtask", default="target/release/xtask")
    p.add_argument("--address", default=None)
    args = p.parse_args()
    listing = subprocess.run([args.xtask, "reproduce", "--profile", args.profile, "--list-stages", "--json"],
                             check=True, capture_output=True, text=True).stdout
    stages = json.loads(listing)
    ray.init(address=args.address)
    for wave in (0, 1):
        ray.get([stage.remote(args.xtask, args.profile, args.out, s["index"]) for s in stages if s["wave"] == wave])
    subprocess.run([args.xtask, "reproduce", "--profile", args.profile, "--out", args.out, "--collect", "--quiet"],
                   check=True)


if __name__ == "__main__":
    main()
