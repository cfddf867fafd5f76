"""maasa_env against PettingZoo's API tests and against the Rust framework.

The parity fixtures in data/ were written by the Rust command line:
    cargo xtask eval --scenario a --policy hold --episodes 4 --json
    cargo xtask eval --scenario b --policy hold --episodes 2 --los-detection intruders-at-steps --json
"""

import json
import pathlib

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import maasa_env

DATA = pathlib.Path(__file__).parent / "data"
HOLD = 1


def play_hold(env, seed=None):
    """One episode under Hold; returns (score, los_pairs) from the environment's own counters."""
    env.reset(seed=seed)
    while env.agents:
        env.step({a: HOLD for a in env.agents})
    stats = env.episode_stats()
    return stats["score"], stats["los_pairs"]


def test_pettingzoo_parallel_api():
    parallel_api_test(maasa_env.parallel_env("a", max_intruders=10, seed=3), num_cycles=3000)


def test_pettingzoo_seed():
    parallel_seed_test(lambda: maasa_env.parallel_env("a", max_intruders=10))


@pytest.mark.parametrize(
    "fixture, scenario, kwargs",
    [("hold-a-4.json", "a", {}), ("hold-b-2-paper-check.json", "b", {"los_detection": "intruders-at-steps"})],
)
def test_hold_matches_the_rust_eval(fixture, scenario, kwargs):
    want = json.loads((DATA / fixture).read_text())
    env = maasa_env.parallel_env(scenario, **kwargs)
    scores, pairs = [], 0
    # reset(seed=S) and then reset() play `cargo xtask eval --seed S`'s episodes 0, 1, ...
    for i in range(want["episodes"]):
        s, p = play_hold(env, maasa_env.TEST_SEED_BASE if i == 0 else None)
        assert env.episode_stats()["seed"] == maasa_env.episode_seed(maasa_env.TEST_SEED_BASE, i)
        scores.append(s)
        pairs += p
    assert np.mean(scores) == pytest.approx(want["mean_score"], abs=1e-12)
    assert pairs == want["los_pairs"]
    assert 50 * want["episodes"] - sum(scores) == want["aircraft_lost"]


def test_reset_without_seed_continues_the_runs_sequence():
    """reset(seed=S) then reset() plays episodes 0, 1, ... of base S, as `cargo xtask eval --seed S`."""
    env = maasa_env.parallel_env("a")
    env.reset(seed=maasa_env.TEST_SEED_BASE)
    env.reset()
    assert env.episode_stats()["seed"] == maasa_env.episode_seed(maasa_env.TEST_SEED_BASE, 1)


def test_spaces_and_infos():
    env = maasa_env.parallel_env("a", max_intruders=10, models=5)
    obs, infos = env.reset(seed=1)
    agent = env.agents[0]
    assert env.observation_space(agent) is env.observation_space(agent)
    assert env.action_space(agent).n == 3
    assert obs[agent]["own"].shape == (maasa_env.OWNSHIP_FEATURES,)
    assert obs[agent]["intruders"].shape == (10, maasa_env.INTRUDER_FEATURES)
    assert env.observation_space(agent).contains(obs[agent])
    seen_models = set()
    for _ in range(300):
        before = {a: o["mask"].astype(bool) for a, o in obs.items()}
        acted = list(env.agents)
        obs, rewards, terms, truncs, infos = env.step({a: HOLD for a in acted})
        for a in acted:
            intent = infos[a]["intent"]
            # Under Hold every intruder took action 1; padding is -1 exactly where the mask is off.
            assert np.all(intent[before[a]] == HOLD)
            assert np.all(intent[~before[a]] == -1)
            seen_models.add(infos[a]["model"])
            if terms[a] and rewards[a] <= -1:
                assert not np.any(obs[a]["mask"])  # an ended aircraft has no observation
        if not env.agents:
            break
    assert seen_models <= set(range(5)) and len(seen_models) > 1


def test_vec_env_equals_one_env_at_a_time():
    """Four environments stepped together on rayon's threads play the episodes one env plays in turn."""
    base, n_envs = 11, 4
    vec = maasa_env.VecEnv("a", num_envs=n_envs, seed=base)
    a = vec.reset()
    assert a["own"].shape == (n_envs, vec.num_agents, maasa_env.OWNSHIP_FEATURES)
    assert a["intruders"].shape == (n_envs, vec.num_agents, vec.max_intruders, maasa_env.INTRUDER_FEATURES)
    while not a["done"].all():
        a = vec.step(np.ones((n_envs, vec.num_agents), np.int64))
        assert not (a["active"] & a["done"][:, None]).any()
    single = maasa_env.parallel_env("a")
    for i in range(n_envs):
        score, pairs = play_hold(single, base if i == 0 else None)
        assert (a["score"][i], a["los_pairs"][i]) == (score, pairs)
    with pytest.raises(ValueError, match="every episode is over"):
        vec.step(np.ones((n_envs, vec.num_agents), np.int64))


def test_vec_env_autoreset():
    vec = maasa_env.VecEnv("a", num_envs=2, seed=5, autoreset=True, max_steps=40)
    a = vec.reset()
    first = a["seed"].copy()
    for _ in range(40):
        a = vec.step(np.ones((2, vec.num_agents), np.int64))
    assert a["done"].all() and a["truncated"].any()
    a = vec.step(np.ones((2, vec.num_agents), np.int64))
    assert not a["done"].any()
    assert list(a["seed"]) == [maasa_env.episode_seed(5, 2), maasa_env.episode_seed(5, 3)]
    assert list(first) == [maasa_env.episode_seed(5, 0), maasa_env.episode_seed(5, 1)]
    assert not a["reward"].any()


def test_render_html():
    env = maasa_env.parallel_env("a", render_mode="html")
    env.reset(seed=2)
    for _ in range(5):
        env.step({a: HOLD for a in env.agents})
    page = env.render()
    assert page.lstrip().lower().startswith("<!doctype html")
    assert maasa_env.parallel_env("a").render() is None


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"scenario": "zz"}, "zz"),
        ({"scenario": "a", "models": 9}, "models must be 1 to 5"),
        ({"scenario": "a", "max_intruders": 0}, "max_intruders"),
        ({"scenario": "a", "intruders": "all"}, "unknown intruders `all`"),
        ({"scenario": "a", "los_detection": "sometimes"}, "unknown los_detection"),
        ({"scenario": "a", "los_reward": float("nan")}, "los_reward"),
        ({"scenario": "a", "delay_reward": 0.5}, "delay_reward must be a number <= 0"),
        ({"scenario": "a", "render_mode": "human"}, "render_mode"),
        ({"scenario": "a", "shield": "tcas"}, "unknown shield `tcas`"),
        ({"scenario": "a", "shield": "mvp:sometimes"}, "unknown shield substitution `sometimes`"),
    ],
)
def test_bad_arguments_raise(kwargs, message):
    with pytest.raises(ValueError, match=message):
        maasa_env.parallel_env(**kwargs)


def test_bad_sector_file_names_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[traffic]\naircraft = -3\n")
    with pytest.raises(ValueError, match="broken.toml"):
        maasa_env.parallel_env(str(path))


def test_bad_steps_raise():
    env = maasa_env.parallel_env("a")
    with pytest.raises(ValueError, match="reset"):
        env.step({})
    env.reset(seed=1)
    with pytest.raises(ValueError, match="action 7"):
        env.step({a: 7 for a in env.agents})
    with pytest.raises(ValueError, match="no action for"):
        env.step({})
    vec = maasa_env.VecEnv("a", num_envs=2)
    vec.reset()
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.ones((3, vec.num_agents), np.int64))
    with pytest.raises(ValueError, match="num_envs"):
        maasa_env.VecEnv("a", num_envs=0)
    short = maasa_env.VecEnv("a", max_steps=1)
    short.reset()
    short.step(np.ones((1, short.num_agents), np.int64))
    with pytest.raises(ValueError, match="every episode is over"):
        short.step(np.ones((1, short.num_agents), np.int64))


def test_a_shield_keeps_hold_separated_and_counts_its_overrides():
    """Hold on C loses aircraft; under shield="mvp" (agents::Shield, as `cargo
    xtask eval --policy hold --shield mvp`) or with the rule named
    ("mvp:always") the same episodes lose none."""
    results = {}
    for shield in (None, "mvp", "mvp:always"):
        core = maasa_env._core.VecEnv("c", num_envs=2, seed=maasa_env.TEST_SEED_BASE, shield=shield)
        out = core.reset(seed=maasa_env.TEST_SEED_BASE)
        while not out["done"].all():
            out = core.step(np.ones((core.num_envs, core.num_agents), dtype=np.int64))
        results[shield] = (out["score"].copy(), out["los_pairs"].copy(), out["overrides"].copy())
    _, pairs, overrides = results[None]
    assert pairs.sum() > 0 and overrides.sum() == 0
    for shield in ("mvp", "mvp:always"):
        s_score, s_pairs, s_overrides = results[shield]
        assert s_pairs.sum() == 0 and (s_score == 50).all(), shield
        assert (s_overrides > 0).all(), shield


ROOT = pathlib.Path(__file__).resolve().parents[2]
TINY = """name = "tiny"
[traffic]
aircraft = 3
interarrival_minutes = [1.0, 2.0]
[[routes]]
id = "e"
waypoints = [{ lat = 41.0, lon = -93.2 }, { lat = 41.0, lon = -92.8 }]
[[routes]]
id = "n"
waypoints = [{ lat = 40.85, lon = -93.0 }, { lat = 41.15, lon = -93.0 }]
"""


def xtask(*args):
    """The Rust command line (built by `cargo test` in CI; built here otherwise)."""
    import subprocess

    out = subprocess.run(["cargo", "run", "-q", "-p", "xtask", "--", *args], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out.stdout


@pytest.mark.parametrize("policy, kwargs, flags", [
    ("mvp", {"episodes": 4}, ["--episodes", "4"]),
    ("rule", {"episodes": 3, "shield": "mvp", "los_detection": "intruders-at-steps"},
     ["--episodes", "3", "--shield", "mvp", "--los-detection", "intruders-at-steps"]),
    ("hold", {"episodes": 2, "shield": "planner"}, ["--episodes", "2", "--shield", "planner"]),
])
def test_evaluate_gives_the_command_lines_numbers_for_a_baseline(policy, kwargs, flags):
    rust = json.loads(xtask("eval", "--scenario", "a", "--policy", policy, "--json", *flags))
    assert maasa_env.evaluate("a", policy, **kwargs) == rust
    # The record says the shield it flew under, and leaves it out when alone.
    assert rust.get("shield") == kwargs.get("shield")


def test_the_planner_flown_as_a_policy_loses_what_its_plans_lose():
    """`evaluate` flies the planner through the environment; `cargo xtask
    eval --policy planner` sums up its plans: the same aircraft reach their
    goal and are lost (on a real sector, where it does lose some)."""
    sector = str(ROOT / "scenarios" / "data" / "real" / "jp-central.toml")
    plans = json.loads(xtask("eval", "--scenario", sector, "--policy", "planner", "--episodes", "3", "--json"))
    flown = maasa_env.evaluate(sector, "planner", episodes=3)
    assert plans["aircraft_lost"] > 0
    assert (flown["mean_score"], flown["aircraft_lost"]) == (plans["mean_score"], plans["aircraft_lost"])


def test_evaluate_gives_the_command_lines_numbers_for_a_trained_run(tmp_path):
    sector = tmp_path / "tiny.toml"
    sector.write_text(TINY)
    run = tmp_path / "run"
    xtask("train", "--scenario", str(sector), "--episodes", "2", "--out", str(run), "--quiet")
    rust = json.loads(xtask("eval", "--scenario", str(sector), "--policy", str(run), "--episodes", "5", "--json"))
    ours = maasa_env.evaluate(str(sector), str(run), episodes=5)
    assert ours == rust
    assert ours["weights"].endswith("checkpoint.safetensors") or ours["weights"].endswith("best.safetensors")


def test_evaluate_refuses_what_it_cannot_fly():
    with pytest.raises(ValueError, match="unknown policy `nowhere`"):
        maasa_env.evaluate("a", "nowhere")
    with pytest.raises(ValueError, match="episodes must be 1 to 10000000, got 0"):
        maasa_env.evaluate("a", "mvp", episodes=0)
    with pytest.raises(ValueError, match="episodes must be 1 to 10000000"):
        maasa_env.evaluate("a", "mvp", episodes=2**63)
    with pytest.raises(ValueError, match="models must be 1 to 5"):
        maasa_env.evaluate("a", "mvp", models=9)


def test_evaluate_flies_a_python_callable_on_the_same_episodes():
    seen = []

    def hold(model, own, intruders, mask):
        seen.append((model, own.shape, intruders.shape, mask.shape, own.dtype, mask.dtype))
        return np.full(own.shape[0], HOLD)

    ours = maasa_env.evaluate("a", hold, episodes=3)
    rust_hold = maasa_env.evaluate("a", "hold", episodes=3)
    assert ours["policy"] == "python" and ours["weights"] is None
    for key in ("mean_score", "aircraft_lost", "los_pairs", "min_separation_nmi", "mean_delay_s", "warnings"):
        assert ours[key] == rust_hold[key], key
    model, own, intruders, mask, own_dtype, mask_dtype = seen[0]
    assert model in (0, 1, 2) and own[1] == maasa_env.OWNSHIP_FEATURES
    assert intruders[1:] == (mask[1], maasa_env.INTRUDER_FEATURES) and own_dtype == np.float32 and mask_dtype == bool


def test_a_failing_callable_is_raised_after_the_evaluation():
    with pytest.raises(ValueError, match="the policy raised"):
        maasa_env.evaluate("a", lambda *args: 1 / 0, episodes=1)
    with pytest.raises(ValueError, match="returned action 7"):
        maasa_env.evaluate("a", lambda m, own, i, k: [7] * own.shape[0], episodes=1)
    with pytest.raises(ValueError, match="actions for"):
        maasa_env.evaluate("a", lambda m, own, i, k: [], episodes=1)


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory):
    """A two-episode training run on the tiny sector: (sector file, run folder)."""
    folder = tmp_path_factory.mktemp("trained")
    sector = folder / "tiny.toml"
    sector.write_text(TINY)
    run = folder / "run"
    xtask("train", "--scenario", str(sector), "--episodes", "2", "--out", str(run), "--quiet")
    return sector, run


def test_a_loaded_policy_flies_as_the_run_folder_does(trained_run):
    sector, run = trained_run
    policy = maasa_env.Policy.load(run)
    assert (policy.models, policy.framework, policy.intruders, policy.max_intruders) == (3, "maasa", "reachable", 32)
    assert policy.weights.endswith(".safetensors")
    rust = json.loads(xtask("eval", "--scenario", str(sector), "--policy", str(run), "--episodes", "5", "--greedy", "--json"))
    # Flown by its Rust networks (every thread, no GIL), and as a Python callable of `act`.
    ours = maasa_env.evaluate(sector, policy, episodes=5)
    called = maasa_env.evaluate(sector, lambda *obs: policy(*obs), episodes=5)
    assert ours["weights"] == policy.weights and called["policy"] == "python"
    for key in ("mean_score", "aircraft_lost", "los_pairs", "min_separation_nmi", "mean_delay_s", "warnings"):
        assert ours[key] == rust[key], key
        assert called[key] == rust[key], key


def test_a_loaded_policy_acts_on_vec_env_arrays_with_its_intent(trained_run):
    sector, run = trained_run
    policy = maasa_env.Policy.load(run)
    env = maasa_env.VecEnv(str(sector), num_envs=2, seed=3, max_intruders=policy.max_intruders)
    arrays = env.reset()
    for _ in range(40):
        out = policy.act_env(arrays)
        active, mask = arrays["active"], arrays["mask"]
        assert out["actions"].shape == active.shape and set(np.unique(out["actions"])) <= {0, 1, 2}
        np.testing.assert_allclose(out["probs"][active].sum(-1), 1.0, rtol=1e-5)
        assert np.all(out["actions"][active] == out["probs"][active].argmax(-1))
        real = mask & active[..., None]
        np.testing.assert_allclose(out["intent"][real].sum(-1), 1.0, rtol=1e-5)
        assert np.all(out["intent"][~real] == 0)
        if real.any():
            break
        arrays = env.step(out["actions"])
    assert real.any(), "no intruder was seen in 40 steps"
    # The batched call and one agent at a time give the same distributions.
    m = int(arrays["model"][active][0])
    at = np.nonzero(active & (arrays["model"] == m))
    _, probs, intent = policy.act(m, arrays["own"][at], arrays["intruders"][at], arrays["mask"][at])
    _, one, one_intent = policy.act(m, arrays["own"][at][:1], arrays["intruders"][at][:1], arrays["mask"][at][:1])
    np.testing.assert_allclose(one, probs[:1], rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(one_intent, intent[:1], rtol=1e-6, atol=1e-7)


def test_sampled_advisories_repeat_with_the_seed(trained_run):
    _, run = trained_run
    own = np.zeros((64, maasa_env.OWNSHIP_FEATURES), np.float32)
    intruders = np.zeros((64, 4, maasa_env.INTRUDER_FEATURES), np.float32)
    mask = np.zeros((64, 4), bool)
    draw = lambda seed: maasa_env.Policy.load(run, seed=seed).act(0, own, intruders, mask, greedy=False)[0]
    assert np.array_equal(draw(5), draw(5))
    assert not np.array_equal(draw(5), draw(6))


def test_a_policy_refuses_what_it_cannot_read_or_act_on(trained_run, tmp_path):
    _, run = trained_run
    with pytest.raises(ValueError, match="no such run folder or checkpoint"):
        maasa_env.Policy.load(tmp_path / "nowhere")
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="bad.safetensors"):
        maasa_env.Policy.load(bad)
    with pytest.raises(ValueError, match="unknown precision"):
        maasa_env.Policy.load(run, precision="f8")
    policy = maasa_env.Policy.load(run)
    own, intruders, mask = np.zeros((2, 8)), np.zeros((2, 3, 10)), np.zeros((2, 3), bool)
    with pytest.raises(ValueError, match="model 3: this policy has models 0 to 2"):
        policy.act(3, own, intruders, mask)
    with pytest.raises(ValueError, match="own has 7 columns"):
        policy.act(0, np.zeros((2, 7)), intruders, mask)
    with pytest.raises(ValueError, match="mask has shape"):
        policy.act(0, own, intruders, np.zeros((2, 4), bool))
    with pytest.raises(ValueError, match="finite"):
        policy.act(0, np.full((2, 8), np.nan), intruders, mask)
    with pytest.raises(ValueError, match="tested with the sight it was trained with"):
        maasa_env.evaluate("a", str(run), episodes=1, intruders="paper")
