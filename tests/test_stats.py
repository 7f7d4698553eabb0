"""Intervals over training seeds (:func:`fcvp_rl.core.stats.hierarchical_interval`) on
hand-made data: one seed is the episode bootstrap, seeds that disagree widen the
interval, and ``summarize`` takes it for records of several training seeds."""

from __future__ import annotations

import numpy as np
import pytest

from fcvp_rl.core.metrics import episode_metrics
from fcvp_rl.core.stats import TRAIN_SEED, hierarchical_interval, interval, summarize


def _episodes(rng, mean, n=30):
    return list(rng.normal(mean, 1.0, size=n))


def test_one_training_seed_gives_the_stratified_episode_interval():
    rng = np.random.default_rng(1)
    regions = [_episodes(rng, 0.0), _episodes(rng, 2.0)]
    ours = hierarchical_interval([regions], resamples=4000)
    theirs = interval(regions, "mean", resamples=4000)
    assert ours["value"] == pytest.approx(theirs["value"])
    assert ours["ci"] == pytest.approx(theirs["ci"], abs=0.05)


def test_seeds_that_disagree_widen_the_interval_to_cover_them():
    rng = np.random.default_rng(2)
    same = [[_episodes(rng, 1.0), _episodes(rng, 3.0)] for _ in range(3)]
    spread = [[_episodes(rng, 1.0 + d), _episodes(rng, 3.0 + d)] for d in (-2.0, 0.0, 2.0)]
    narrow, wide = hierarchical_interval(same), hierarchical_interval(spread)
    pooled = interval([sum((s[r] for s in spread), []) for r in range(2)], "mean")
    assert (wide["ci"][1] - wide["ci"][0]) > 2 * (narrow["ci"][1] - narrow["ci"][0])
    # the episode bootstrap over the pooled seeds misses the retraining spread
    assert (wide["ci"][1] - wide["ci"][0]) > 2 * (pooled["ci"][1] - pooled["ci"][0])
    assert wide["ci"][0] < 2.0 < wide["ci"][1]  # the middle seed's mean
    assert hierarchical_interval(spread) == wide  # seeded: the same numbers, the same interval


def test_bad_seeds_raise():
    with pytest.raises(ValueError, match="no training seeds"):
        hierarchical_interval([])
    with pytest.raises(ValueError, match="same regions"):
        hierarchical_interval([[[1.0], [2.0]], [[1.0]]])


def test_summarize_takes_the_hierarchical_interval_for_several_training_seeds():
    records = []
    for seed, shift in enumerate((0.0, 5.0, 10.0)):
        for region in range(2):
            for e in range(10):
                force = [2.0 + shift + 0.1 * e] * 4  # violation shift + 0.1 e over tau = 2
                rec = episode_metrics(force, [0.5] * 4, [False] * 4, 2.0, 150.0, 4)
                records.append(dict(rec, region=region, **{TRAIN_SEED: seed}))
    retrained = summarize(records)["all"]["paper"]["force_violation"]
    plain = summarize([{k: v for k, v in r.items() if k != TRAIN_SEED} for r in records])
    low, high = retrained["ci"]
    assert high - low > 3 * np.subtract(*plain["all"]["paper"]["force_violation"]["ci"][::-1])
