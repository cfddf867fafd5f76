"""maasa_env.network (NumPy, and PyTorch where it is installed) against the
Rust network, on the weights of checkpoints `cargo xtask train` wrote, for
both frameworks and both attention forms."""

import json

import numpy as np
import pytest

import maasa_env
import maasa_env.network as network
from test_env import TINY, xtask

FORMS = [("maasa", "scaled"), ("maasa", "authors"), ("d2mav-a", "scaled"), ("d2mav-a", "authors")]


@pytest.fixture(scope="module", params=FORMS, ids=["-".join(f) for f in FORMS])
def run(request, tmp_path_factory):
    """A two-episode training run of each framework and attention form."""
    framework, attention = request.param
    folder = tmp_path_factory.mktemp(f"{framework}-{attention}")
    sector = folder / "tiny.toml"
    sector.write_text(TINY)
    out = folder / "run"
    xtask("train", "--scenario", str(sector), "--episodes", "2", "--out", str(out), "--quiet",
          "--framework", framework, "--attention", attention)
    return framework, attention, out


def batches(rng, count):
    """Random batches in VecEnv's layout: B agents, K intruder slots, any mask
    (agents with no intruder, and B = 1, among them)."""
    for i in range(count):
        b, k = (1, 1) if i == 0 else (int(rng.integers(1, 24)), int(rng.integers(0, 7)))
        own = rng.normal(0, 1, (b, maasa_env.OWNSHIP_FEATURES)).astype(np.float32)
        intruders = rng.normal(0, 1, (b, k, maasa_env.INTRUDER_FEATURES)).astype(np.float32)
        mask = rng.random((b, k)) < 0.6
        yield own, intruders, mask


def test_the_program_has_the_checkpoints_form(run):
    framework, attention, out = run
    meta, models = network.load_checkpoint(str(maasa_env.Policy.load(out).weights))
    prog = network.program_of(meta)
    assert (prog["framework"], prog["attention"], len(models)) == (framework, attention, 3)
    assert (prog["outputs"]["intent"] is not None) == (framework == "maasa")


def test_numpy_gives_the_rust_networks_outputs(run):
    """100 random batches a model, within 1e-5 of the Rust network."""
    framework, _, out = run
    policy = maasa_env.Policy.load(out)
    rng = np.random.default_rng(5)
    for m in range(policy.models):
        ours = network.Network.from_checkpoint(policy.weights, model=m)
        for own, intruders, mask in batches(rng, 100):
            probs, value, intent = policy.forward(m, own, intruders, mask)
            p, v, i = ours(own, intruders, mask)
            np.testing.assert_allclose(p, probs, atol=1e-5, rtol=0)
            np.testing.assert_allclose(v, value, atol=1e-5, rtol=1e-5)
            if framework == "maasa":
                np.testing.assert_allclose(i, intent, atol=1e-5, rtol=0)
            else:
                assert i is None and intent is None


def test_a_wrong_weight_is_caught():
    """A network run with another layer's weights is not within the tolerance,
    and weights of the wrong shape are refused with the parameter's name."""
    prog = network.program("maasa")
    rng = np.random.default_rng(1)
    w = {}
    for s in prog["layers"]:
        w[f"{s['name']}.weight"] = rng.normal(0, s["inputs"] ** -0.5, (s["outputs"], s["inputs"]))
        if s["bias"]:
            w[f"{s['name']}.bias"] = rng.normal(0, 0.1, s["outputs"])
    own, intruders, mask = next(batches(np.random.default_rng(2), 2))
    p, v, _ = network.Network(prog, w)(own, intruders, mask)
    w2 = dict(w, **{"fc2.bias": w["fc2.bias"] + 0.5})
    p2, v2, _ = network.Network(prog, w2)(own, intruders, mask)
    assert np.abs(p - p2).max() > 1e-3 and np.abs(v - v2).max() > 1e-3
    with pytest.raises(ValueError, match="`fc2.weight` has shape"):
        network.Network(prog, dict(w, **{"fc2.weight": w["fc2.weight"][:, :3]}))
    with pytest.raises(ValueError, match="no `own1.bias`"):
        network.Network(prog, {k: v for k, v in w.items() if k != "own1.bias"})


def test_torch_gives_the_rust_networks_outputs(run):
    torch = pytest.importorskip("torch")
    framework, _, out = run
    policy = maasa_env.Policy.load(out)
    meta, models = network.load_checkpoint(policy.weights)
    module = network.torch_module(network.program_of(meta), models[0])
    for name, value in module.checkpoint_weights().items():
        np.testing.assert_array_equal(value, models[0][name])
    with torch.no_grad():
        for own, intruders, mask in batches(np.random.default_rng(9), 100):
            probs, value, intent = policy.forward(0, own, intruders, mask)
            p, v, i = module(own, intruders, mask)
            np.testing.assert_allclose(p.numpy(), probs, atol=1e-5, rtol=0)
            np.testing.assert_allclose(v.numpy(), value, atol=1e-5, rtol=1e-5)
            if framework == "maasa":
                np.testing.assert_allclose(i.numpy(), intent, atol=1e-5, rtol=0)
    # Changed in PyTorch, saved as our checkpoint, flown by Rust as changed.
    with torch.no_grad():
        module.layers["fc2"].bias.add_(0.25)
    saved = out.parent / "changed-in-torch.safetensors"
    network.save_checkpoint(str(saved), [module.checkpoint_weights()] + models[1:], framework, meta.get("attention", "scaled"))
    own, intruders, mask = next(batches(np.random.default_rng(10), 2))
    with torch.no_grad():
        p, v, _ = module(own, intruders, mask)
    probs, value, _ = maasa_env.Policy.load(saved).forward(0, own, intruders, mask)
    np.testing.assert_allclose(p.numpy(), probs, atol=1e-5, rtol=0)
    np.testing.assert_allclose(v.numpy(), value, atol=1e-5, rtol=1e-5)


def test_bad_names_models_and_inputs_are_refused(run):
    _, _, out = run
    with pytest.raises(ValueError, match="unknown framework `bogus`"):
        network.program("bogus")
    with pytest.raises(ValueError, match="unknown attention `nope`"):
        network.program("maasa", "nope")
    weights = maasa_env.Policy.load(out).weights
    with pytest.raises(ValueError, match="model 9: it holds models 0 to 2"):
        network.Network.from_checkpoint(weights, model=9)
    own, intruders, mask = next(batches(np.random.default_rng(3), 2))
    own[0, 0] = np.nan
    with pytest.raises(ValueError, match="must be finite"):
        network.Network.from_checkpoint(weights)(own, intruders, mask)


def test_saved_weights_load_and_fly_as_the_rust_policy(run, tmp_path):
    """Weights saved from Python (as a network trained there would be) load
    back unchanged, give the same forward in Rust, and `cargo xtask eval`
    flies them on the same episodes as the checkpoint they came from."""
    framework, attention, out = run
    policy = maasa_env.Policy.load(out)
    meta, models = network.load_checkpoint(policy.weights)
    saved = tmp_path / "from-python.safetensors"
    network.save_checkpoint(str(saved), models, framework, attention, scenario="tiny")
    meta2, models2 = network.load_checkpoint(str(saved))
    assert (meta2["framework"], meta2.get("attention", "scaled"), meta2["scenario"]) == (framework, attention, "tiny")
    for a, b in zip(models, models2):
        assert a.keys() == b.keys()
        for k in a:
            np.testing.assert_array_equal(a[k], b[k])
    again = maasa_env.Policy.load(saved)
    own, intruders, mask = next(batches(np.random.default_rng(4), 2))
    for got, want in zip(again.forward(1, own, intruders, mask), policy.forward(1, own, intruders, mask)):
        if want is None:
            assert got is None
        else:
            np.testing.assert_array_equal(got, want)
    sector = out.parent / "tiny.toml"
    flown = [json.loads(xtask("eval", "--scenario", str(sector), "--policy", str(p), "--episodes", "2", "--json"))
             for p in (policy.weights, saved)]
    for field in ("mean_score", "aircraft_lost", "los_pairs", "mean_delay_s", "min_separation_nmi"):
        assert flown[0][field] == flown[1][field], field


def test_bad_weights_are_refused_by_name_and_nothing_is_written(run, tmp_path):
    _, _, out = run
    _, models = network.load_checkpoint(maasa_env.Policy.load(out).weights)
    target = tmp_path / "bad.safetensors"
    name = sorted(models[0])[0]
    broken = [dict(m) for m in models]
    del broken[0][name]
    with pytest.raises(ValueError, match=f"model 0 lacks or mis-shapes {name}"):
        network.save_checkpoint(str(target), broken)
    broken = [dict(m) for m in models]
    broken[1] = dict(broken[1], **{"nowhere.weight": np.zeros(3)})
    with pytest.raises(ValueError, match="model 1: no parameter `nowhere.weight`"):
        network.save_checkpoint(str(target), broken)
    broken = [dict(m) for m in models]
    broken[0][name] = np.full_like(broken[0][name], np.inf)
    with pytest.raises(ValueError, match=f"tensor {name} holds inf"):
        network.save_checkpoint(str(target), broken)
    assert list(tmp_path.iterdir()) == []
