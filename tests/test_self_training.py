"""collect.regrasp: learned: collection with the loop's own re-grasp policy (docs/grasping/self_training.md)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gws.app.config import ConfigError, load_config
from gws.data.plan import make_plan, plan_digest
from gws.planners.grasp_sampler import REGRASP_LIMITS, bin_centres


def _collect(cfg, explore: float):  # noqa: ANN001, ANN202
    from gws.app import collection as collect_mod

    cfg = dataclasses.replace(cfg, collect=dataclasses.replace(cfg.collect, regrasp="learned", regrasp_explore=explore))
    shard = next(s for s in make_plan(cfg, seed=7) if s.collection == "set2")
    collector = collect_mod.ShardCollector(cfg, shard)
    records = []
    real = collector._grasp

    def grasp(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        record, entry = real(*args, **kwargs)
        if entry is not None:
            records.append(record)
        return record, entry

    collector._grasp = grasp
    try:
        ep = collector.episode(shard.episodes[0])
    except BaseException:
        collector.close()
        raise
    return collector, ep, records


def _on_grid(delta: np.ndarray) -> bool:
    centres = bin_centres(REGRASP_LIMITS)
    return all(np.isclose(centres[d], delta[d]).any() for d in range(4))


def test_learned_collection_applies_the_policy_on_the_pre_lift_window(tiny_cfg) -> None:  # noqa: ANN001
    from gws.app.collection import pre_lift

    collector, ep, records = _collect(tiny_cfg[1], explore=0.0)
    try:
        assert [it.kind for it in ep.interactions][0] == "initial" and len(ep.interactions) >= 3
        assert all(it.lifted and it.success is not None for it in ep.interactions)  # every grasp labelled
        policy_choices = [d for who, d in collector.choices if who == "policy"]
        assert len(policy_choices) == len(ep.interactions) - 1  # one decision per re-grasp, no exploration
        for n, delta in enumerate(policy_choices):
            previous = records[n]
            seen = pre_lift(previous)
            assert seen.success is None and seen.t[-1] <= previous.events["lift"] < previous.t[-1]
            h = collector.encoder.encode(seen)
            np.testing.assert_array_equal(h, collector.encoder.encode(previous))  # H reads the pre-lift window
            np.testing.assert_allclose(delta, collector.policy.adjustment(h, seen, np.random.default_rng(0)))
            assert _on_grid(delta)
            want = collector.clip(previous.pose.offset(*(float(v) for v in delta)))
            np.testing.assert_allclose(records[n + 1].pose.as_array(), want.as_array(), atol=1e-9)
            np.testing.assert_allclose(ep.interactions[n + 1].adjustment[3], delta[3])
    finally:
        collector.close()


def test_full_exploration_draws_uniform_adjustments(tiny_cfg) -> None:  # noqa: ANN001
    collector, ep, _ = _collect(tiny_cfg[1], explore=1.0)
    try:
        chosen = [d for who, d in collector.choices if who == "explore"]
        assert len(chosen) == len(ep.interactions) - 1 and not any(who == "policy" for who, _ in collector.choices)
        assert all(np.all(np.abs(d) <= REGRASP_LIMITS) and not _on_grid(d) for d in chosen)
    finally:
        collector.close()


def test_the_default_is_the_papers_random_regrasp_with_the_old_digest(tiny_cfg) -> None:  # noqa: ANN001
    cfg = tiny_cfg[1]
    assert cfg.collect.regrasp == "random"
    plan = make_plan(cfg, seed=7)
    learned = dataclasses.replace(cfg, collect=dataclasses.replace(cfg.collect, regrasp="learned"))
    explore = dataclasses.replace(cfg, collect=dataclasses.replace(cfg.collect, regrasp_explore=0.5))
    assert plan_digest(explore, 7, plan) == plan_digest(cfg, 7, plan)  # random: the new keys are not the data's
    assert plan_digest(learned, 7, plan) != plan_digest(cfg, 7, plan)


def test_a_bad_regrasp_choice_is_refused_in_one_line(tmp_path) -> None:  # noqa: ANN001
    bad = tmp_path / "bad.yaml"
    bad.write_text("collect: {regrasp: policy}\n")
    with pytest.raises(ConfigError, match="collect.regrasp"):
        load_config(bad)
    bad.write_text("collect: {regrasp_explore: 1.5}\n")
    with pytest.raises(ConfigError, match="collect.regrasp_explore"):
        load_config(bad)


def test_the_rounds_paired_comparison_from_per_object_counts_is_the_episode_bootstrap() -> None:
    import importlib.util
    from pathlib import Path

    from gws.app.stats import paired_bootstrap

    path = Path(__file__).resolve().parents[1] / "docs" / "grasping" / "self_training.py"
    spec = importlib.util.spec_from_file_location("self_training", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    rng = np.random.default_rng(3)
    objs = np.repeat([f"o{i}" for i in range(6)], 4)
    a, b = rng.random(24) < 0.6, rng.random(24) < 0.4
    counts = {n: (int(a[objs == n].sum()), 4) for n in set(objs)}
    base = {n: (int(b[objs == n].sum()), 4) for n in set(objs)}
    got = mod.paired_vs(counts, {**base, "other": (1, 3)}, n_boot=2000)  # an object only one side ran: left out
    want = paired_bootstrap(a, b, objs, n_boot=2000, rng=np.random.default_rng(0))
    assert got["n"] == 24 and got["objects"] == 6
    assert np.isclose(got["difference"], 100 * want.difference)
    np.testing.assert_allclose(got["ci95"], [100 * v for v in want.interval], atol=100 / 24 + 1e-9)


def test_the_collections_learned_regrasp_decides_behind_the_truth_boundary(tiny_cfg, monkeypatch) -> None:  # noqa: ANN001
    from gws.app import collection as collect_mod
    from gws.skills.decisions import TruthLeak

    cfg = tiny_cfg[1]
    cfg = dataclasses.replace(cfg, collect=dataclasses.replace(cfg.collect, regrasp="learned", regrasp_explore=0.0))
    shard = next(s for s in make_plan(cfg, seed=7) if s.collection == "set2")
    collector = collect_mod.ShardCollector(cfg, shard)
    try:
        world = collector.world
        monkeypatch.setattr(collector.policy, "adjustment", lambda h, record, rng: world.object_pose())  # a spy
        with pytest.raises(TruthLeak, match="collection: learned re-grasp"):
            collector.episode(shard.episodes[0])
    finally:
        collector.close()
