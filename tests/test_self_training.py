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
