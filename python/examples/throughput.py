"""Agent-steps per second from Python, random advisories on a case study.

    python python/examples/throughput.py --scenario a --envs 16 --seconds 20

An agent-step is one aircraft observed, rewarded and advanced one decision
step, the unit of the Rust benchmark `cargo bench -p agents --bench env`
(`agent_steps/random_case_a`), so the two figures compare directly. Prints
the batched `VecEnv` (arrays, GIL released, environments on rayon's
threads) and the PettingZoo `ParallelEnv` (dicts, one environment).
"""

import argparse
import time

import numpy as np

import maasa_env


def vec_env(scenario: str, envs: int, seconds: float, seed: int) -> float:
    vec = maasa_env.VecEnv(scenario, num_envs=envs, seed=seed, autoreset=True)
    rng = np.random.default_rng(seed)
    a = vec.reset()
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        steps += int(a["active"].sum())
        a = vec.step(rng.integers(0, 3, size=(envs, vec.num_agents)))
    return steps / (time.perf_counter() - start)


def parallel_env(scenario: str, seconds: float, seed: int) -> float:
    env = maasa_env.parallel_env(scenario)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        if not env.agents:
            env.reset()
            continue
        steps += len(env.agents)
        env.step({a: int(rng.integers(0, 3)) for a in env.agents})
    return steps / (time.perf_counter() - start)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenario", default="a")
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--seconds", type=float, default=20.0)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    v = vec_env(args.scenario, args.envs, args.seconds, args.seed)
    s = parallel_env(args.scenario, args.seconds, args.seed)
    print(f"case {args.scenario}, random advisories")
    print(f"VecEnv, {args.envs} environments: {v:,.0f} agent-steps/s")
    print(f"ParallelEnv (dicts), 1 environment: {s:,.0f} agent-steps/s")


if __name__ == "__main__":
    main()
