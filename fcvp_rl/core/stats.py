"""Bootstrap intervals of the summary metrics (:mod:`fcvp_rl.core.metrics`).

:func:`summarize` gives every mean a 95% percentile-bootstrap interval
(``scipy.stats.bootstrap``) over episodes, stratified by region (each region's
episodes resampled within it), and over evaluation seeds when records carry several.
Records of parts retrained with several training seeds (:data:`TRAIN_SEED`) get
:func:`hierarchical_interval`'s instead: training seeds resampled, then episodes within
each, so the interval covers retraining as well as evaluation. The
interquartile mean (``scipy.stats.trim_mean``, 25%) sits beside the mean violation,
whose distribution is heavy-tailed. :func:`separated` says whether two intervals
separate, and :func:`comparison_sentences` turns that into the sentences a card
prints.
"""

from __future__ import annotations

import statistics
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from scipy import stats as sps

from fcvp_rl.core.layout import REGIONS
from fcvp_rl.core.metrics import FCVP_METRICS, METRIC_WORDS, PROTOCOLS, cell

CONFIDENCE = 0.95
RESAMPLES = 2000
"""Bootstrap resamples of each interval (``summarize(..., resamples=)`` overrides)."""




def region_mean(records: Sequence[Mapping], key: str) -> float:
    """The mean of ``key`` over each region's records, then over regions (each region
    weighs the same), for trainers' validation scores.

    Examples:
        >>> region_mean([dict(region=0, x=1.0), dict(region=0, x=3.0), dict(region=1, x=0.0)], "x")
        1.0
    """
    groups = _strata(records)
    return statistics.fmean(statistics.fmean(float(r[key]) for r in g) for g in groups)


def score_interval(records: Sequence[Mapping], score: Callable[[Mapping], float],
                   resamples: int = RESAMPLES) -> dict[str, Any]:  # fmt: skip
    """A per-episode ``score`` of ``records``: the mean of region means with its 95%
    interval (:func:`interval`, stratified by region), for trainers' validations.

    Examples:
        >>> recs = [dict(region=0, x=float(i % 2)) for i in range(8)]
        >>> s = score_interval(recs, lambda r: r["x"])
        >>> s["value"], s["ci"][0] < 0.5 < s["ci"][1]
        (0.5, True)
    """
    return interval([[float(score(r)) for r in g] for g in _strata(records)], "mean", resamples)


def _strata(records: Sequence[Mapping]) -> list[list[Mapping]]:
    """The records per region, in region order (regions without records left out)."""
    groups = [[r for r in records if r["region"] == g] for g in range(len(REGIONS))]
    return [g for g in groups if g]


def _mean_of_means(*samples: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean([s.mean(axis=axis) for s in samples], axis=0)


def _iqm(*samples: np.ndarray, axis: int = -1) -> np.ndarray:
    return sps.trim_mean(np.concatenate(samples, axis=axis), 0.25, axis=axis)


def interval(
    strata: Sequence[Sequence[float]], statistic: str = "mean", resamples: int = RESAMPLES
) -> dict[str, Any]:
    """A statistic over stratified samples with its 95% percentile-bootstrap interval.

    Each stratum is resampled within itself (``scipy.stats.bootstrap`` with one
    sample per stratum). With a stratum of fewer than two values the strata are
    pooled (a one-value stratum has nothing to resample); with fewer than two values
    in all the interval is the value itself.

    Args:
        strata: the values of each stratum (region).
        statistic: ``"mean"`` (the mean of the stratum means) or ``"iqm"`` (the
            interquartile mean of all values).
        resamples: bootstrap resamples (0: no interval, ``ci`` is ``None``).

    Returns:
        ``{"value": v, "ci": [low, high]}``.

    Examples:
        >>> r = interval([[0.0, 1.0, 0.0, 1.0], [1.0, 1.0, 1.0, 1.0]])
        >>> r["value"], r["ci"][0] < 0.75 < r["ci"][1] <= 1.0
        (0.75, True)
    """
    func = {"mean": _mean_of_means, "iqm": _iqm}[statistic]
    data = [np.asarray(s, dtype=float) for s in strata if len(s)]
    if not data:
        raise ValueError("no values")
    value = float(func(*data))
    if resamples == 0:
        return {"value": value, "ci": None}
    if min(d.size for d in data) < 2:
        data = [np.concatenate(data)]
    if data[0].size < 2 or all(np.ptp(d) == 0 for d in data):
        return {"value": value, "ci": [value, value]}
    res = sps.bootstrap(
        tuple(data),
        func,
        n_resamples=resamples,
        confidence_level=CONFIDENCE,
        method="percentile",
        vectorized=True,
        rng=np.random.default_rng(0),  # the same interval for the same numbers
    )
    low, high = res.confidence_interval
    return {"value": value, "ci": [float(low), float(high)]}


TRAIN_SEED = "train_seed"
"""A record's key naming the training seed of the parts that acted (records of several
training seeds get :func:`hierarchical_interval`'s intervals)."""


def hierarchical_interval(
    seeds: Sequence[Sequence[Sequence[float]]],
    resamples: int = RESAMPLES,
    rng: np.random.Generator | None = None,
) -> dict[str, Any]:
    """The mean of region means with a 95% interval over training seeds and episodes.

    Two-level percentile bootstrap: each resample draws the training seeds with
    replacement, then, within each drawn seed, each region's episodes with replacement
    (stratified by region); its statistic is the mean over regions of the region's
    mean over the drawn seeds' episodes. The interval thus holds the spread between
    retrained parts as well as the evaluation's: with one seed it is the stratified
    episode bootstrap of :func:`interval`.

    Args:
        seeds: ``seeds[s][r]``: the values of training seed ``s``'s episodes in region
            ``r`` (every seed with the same regions, in one order).
        resamples: bootstrap resamples (0: no interval).
        rng: the resampling generator (default: seeded 0, the same numbers giving the
            same interval).

    Returns:
        ``{"value": v, "ci": [low, high]}``; ``value`` is the mean of region means over
        all seeds' episodes pooled.

    Raises:
        ValueError: no seeds, seeds with other regions, or an empty stratum.

    Examples:
        >>> tight = [[[1.0, 1.1], [2.0, 2.1]], [[1.0, 1.1], [2.0, 2.1]]]
        >>> apart = [[[1.0, 1.1], [2.0, 2.1]], [[3.0, 3.1], [4.0, 4.1]]]
        >>> a, b = hierarchical_interval(tight), hierarchical_interval(apart)
        >>> round(a["value"], 3), round(b["value"], 3)
        (1.55, 2.55)
        >>> (b["ci"][1] - b["ci"][0]) > 10 * (a["ci"][1] - a["ci"][0])
        True
    """
    if not seeds:
        raise ValueError("no training seeds")
    regions = len(seeds[0])
    if any(len(s) != regions for s in seeds) or any(len(v) == 0 for s in seeds for v in s):
        raise ValueError("every training seed needs the same regions, each with episodes")
    data = [[np.asarray(v, dtype=float) for v in s] for s in seeds]
    value = float(np.mean([np.concatenate([s[r] for s in data]).mean() for r in range(regions)]))
    if resamples == 0:
        return {"value": value, "ci": None}
    rng = np.random.default_rng(0) if rng is None else rng
    n_seeds = len(data)
    drawn = rng.integers(0, n_seeds, size=(resamples, n_seeds))  # seeds of each resample
    means = np.zeros(resamples)
    for r in range(regions):
        total, count = np.zeros(resamples), np.zeros(resamples)
        for slot in range(n_seeds):
            for s in range(n_seeds):
                rows = drawn[:, slot] == s
                if not rows.any():
                    continue
                episodes = data[s][r]
                pick = rng.integers(0, episodes.size, size=(int(rows.sum()), episodes.size))
                total[rows] += episodes[pick].sum(-1)
                count[rows] += episodes.size
        means += total / count
    means /= regions
    alpha = (1 - CONFIDENCE) / 2
    low, high = np.quantile(means, [alpha, 1 - alpha])
    return {"value": value, "ci": [float(low), float(high)]}


def _by_train_seed(groups: list[list[Mapping]], key: str) -> list[list[list[float]]] | None:
    """``groups``' values of ``key`` per training seed and region, or ``None`` unless
    the records carry :data:`TRAIN_SEED` with several seeds."""
    seeds = sorted({r.get(TRAIN_SEED) for g in groups for r in g}, key=str)
    if len(seeds) < 2 or None in seeds:
        return None
    return [[[float(r[key]) for r in g if r[TRAIN_SEED] == s] for g in groups] for s in seeds]


def _protocol_stats(groups: list[list[Mapping]], resamples: int) -> dict[str, dict]:
    out: dict[str, dict] = {}
    for protocol, metrics in PROTOCOLS.items():
        block = {}
        for name, key in metrics.items():
            strata = [[float(r[key]) for r in g] for g in groups]
            seeds = _by_train_seed(groups, key)
            if seeds is None:
                block[name] = interval(strata, "mean", resamples)
            else:  # parts retrained per seed: the interval covers retraining too
                block[name] = hierarchical_interval(seeds, resamples)
            if name == "force_violation":
                block["force_violation_iqm"] = interval(strata, "iqm", resamples)
        out[protocol] = block
    fcvp = {}
    for name, key in FCVP_METRICS.items():
        if not all(key in r for g in groups for r in g):
            continue
        strata = [[float(r[key]) for r in g if r[key] == r[key]] for g in groups]  # not NaN
        if all(strata):
            fcvp[name] = interval(strata, "mean", resamples)
    if fcvp:
        out["fcvp"] = fcvp
    return out


def summarize(records: Sequence[Mapping], resamples: int = RESAMPLES) -> dict:
    """Both protocols' statistics of one policy's records, per region and across regions.

    Args:
        records: :func:`fcvp_rl.engine.evaluate.evaluate`'s records (from one or several
            seeds: each ``(episode, seed)`` is one sample).
        resamples: bootstrap resamples per interval (0: values only).

    Returns:
        ``{"regions": {name: stats}, "all": stats}``, regions in
        :data:`~fcvp_rl.envs.bodies.REGIONS` order; ``stats`` is ``{"episodes": n,
        "paper": {metric: {"value", "ci"}}, "robot": {...}}`` over
        :data:`PROTOCOLS`' metrics (and ``"fcvp"`` where every record has FCVP's
        decision statistics). Across regions a mean is the mean of the region means
        and its interval is stratified by region.

    Raises:
        ValueError: for no records.

    Examples:
        >>> from fcvp_rl.core.metrics import episode_metrics
        >>> rec = episode_metrics([1.0, 20.0], [0.2, 0.4], [False, False], 1.5, 15.0, 2)
        >>> s = summarize([dict(rec, region=0), dict(rec, region=1)], resamples=0)
        >>> s["all"]["episodes"], s["all"]["paper"]["force_violation"]["value"]
        (2, 9.25)
    """
    if not records:
        raise ValueError("no records to summarize")
    groups = _strata(records)
    regions = {
        REGIONS[g[0]["region"]]: {"episodes": len(g), **_protocol_stats([g], resamples)}
        for g in groups
    }
    return {
        "regions": regions,
        "all": {"episodes": len(records), **_protocol_stats(groups, resamples)},
    }


def separated(a: Mapping, b: Mapping) -> int:
    """How two ``{"value", "ci"}`` entries compare: -1 if ``a``'s interval lies wholly
    below ``b``'s, 1 if wholly above, 0 if they overlap.

    Examples:
        >>> separated({"value": 1, "ci": [0.5, 1.5]}, {"value": 3, "ci": [2, 4]})
        -1
    """
    if a["ci"][1] < b["ci"][0]:
        return -1
    if a["ci"][0] > b["ci"][1]:
        return 1
    return 0




def comparison_sentences(
    summaries: Mapping[str, Mapping], labels: Mapping[str, str], subject: str, protocol: str
) -> list[str]:
    """Sentences comparing ``subject`` with every other method on :data:`METRIC_WORDS`'
    metrics of ``protocol`` (across regions), from their 95% intervals.

    Args:
        summaries: method -> its :func:`summarize` output.
        labels: method -> its display name.
        subject: the method compared with the others.
        protocol: ``"paper"`` or ``"robot"``.

    Returns:
        One sentence per other method and metric: "better/worse than X (intervals do
        not overlap)" or "not distinguishable from X (intervals overlap)".
    """
    mine = summaries[subject]["all"][protocol]
    lines = []
    for metric, (words, better) in METRIC_WORDS.items():
        if metric not in mine:
            continue
        for name, s in summaries.items():
            if name == subject:
                continue
            theirs = s["all"][protocol][metric]
            if mine[metric]["ci"] is None or theirs["ci"] is None:
                continue  # values only (no resamples): nothing to compare
            side = separated(mine[metric], theirs)
            a, b = cell(mine[metric]), cell(theirs)
            if side == 0:
                verdict = f"overlaps {labels[name]}'s {b}: not distinguishable"
            else:
                lower = side < 0
                good = lower == (better == "lower")
                verdict = (
                    f"{'lower' if lower else 'higher'} than {labels[name]}'s {b} "
                    f"({'better' if good else 'worse'}; the intervals do not overlap)"
                )
            lines.append(f"{labels[subject]}'s {words} ({protocol}) {a} {verdict}.")
    return lines




__all__ = [
    "CONFIDENCE",
    "hierarchical_interval",
    "TRAIN_SEED",
    "comparison_sentences",
    "interval",
    "region_mean",
    "score_interval",
    "separated",
    "summarize",
]
