"""attribute's headline: the GUFIC-against-GIC variance split over the physically valid contact
models, equal to a plain sum-of-squares split of summary.csv written here; UFIC and the
non-physical models shown apart; the effects as ranges."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest

from gufic_bench.commands.cli import main
from tests.analysis_dirs import result_dir

MODELS = {("e1", "a"): 0.3, ("e1", "b"): -0.2, ("e2", "a"): 0.5, ("e2", "b"): -0.4,
          ("e2", "bad"): 3.0}  # fmt: skip
CTRL = {"gufic": -1.0, "gic": 1.0, "ufic": 4.0}


def _summary(seed: int = 0) -> pd.DataFrame:
    """3 controllers x 5 models (one declared non-physical, one with a suspect run) x 4
    members; GIC − GUFIC differs per model (an interaction)."""
    rng = np.random.default_rng(seed)
    rows = []
    for (b, m), c, k in itertools.product(MODELS, CTRL, range(4)):
        inter = 0.15 * (m == "b") * (c == "gic") + 2.0 * (m == "bad") * (c == "gic")
        y = 5.0 + MODELS[(b, m)] + CTRL[c] + inter + rng.normal(0, 0.05)
        status = "suspect" if (b, m, c, k) == ("e1", "b", "gic", 3) else "ok"
        rows.append({"scenario": "s", "controller": c, "backend": b, "contact_model": m,
                     "status": status, "force_rmse_n": y, "force_rmse_contact_n": y + 1.0 + rng.normal(0, 0.05),
                     "preset": "published", "member": k, "dt": 0.001})  # fmt: skip
    return pd.DataFrame(rows)


def _independent_split(df: pd.DataFrame, metric: str) -> dict[str, float]:
    """Sequential sums of squares of a balanced design from group means: engine, model within
    engine, controller, controller x model, members."""
    y = df[metric]
    grand = y.mean()
    total = float(((y - grand) ** 2).sum())
    g = df.groupby
    e = g("backend")[metric].transform("mean")
    em = g(["backend", "contact_model"])[metric].transform("mean")
    c = g("controller")[metric].transform("mean")
    cell = g(["controller", "backend", "contact_model"])[metric].transform("mean")
    return {
        "engine": float(((e - grand) ** 2).sum()) / total,
        "contact model within engine": float(((em - e) ** 2).sum()) / total,
        "controller": float(((c - grand) ** 2).sum()) / total,
        "controller x contact model": float(((cell - em - c + grand) ** 2).sum()) / total,
        "members": float(((y - cell) ** 2).sum()) / total,
    }


def _rss(y: np.ndarray, factors: list[pd.Series]) -> float:
    """Residual sum of squares of y on an intercept and one-hot columns of the factors."""
    x = np.column_stack([np.ones(len(y)), *(pd.get_dummies(f).to_numpy(float) for f in factors)])
    beta = np.linalg.lstsq(x, y, rcond=None)[0]
    return float(((y - x @ beta) ** 2).sum())


def test_the_headline_split_equals_an_independent_split_of_summary_csv(tmp_path, capsys):
    df = _summary()
    d = result_dir(tmp_path / "r", df, declared={("s", "e2", "bad"): {"signorini": "margin"}})
    assert main(["attribute", str(d)]) == 0
    out = capsys.readouterr().out
    split = pd.read_csv(d / "attribution.csv")
    assert list(split["comparison"].drop_duplicates()) == [
        "GUFIC vs GIC, valid models", "GUFIC vs GIC, all models", "all runs"]  # fmt: skip
    # the independent computation reads summary.csv itself: GUFIC and GIC on the models whose
    # every run is ok and which declare nothing (e1/b has a suspect run, e2/bad is declared)
    raw = pd.read_csv(d / "summary.csv")
    bad = raw[raw.status != "ok"][["backend", "contact_model"]].drop_duplicates()
    keep = ~raw.set_index(["backend", "contact_model"]).index.isin(
        [*map(tuple, bad.to_numpy()), ("e2", "bad")])  # fmt: skip
    valid = raw[keep & raw.controller.isin(["gufic", "gic"])]
    assert sorted(set(zip(valid.backend, valid.contact_model, strict=True))) == [
        ("e1", "a"), ("e2", "a"), ("e2", "b")]  # fmt: skip
    for metric in ("force_rmse_n", "force_rmse_contact_n"):
        head = split[(split.comparison == "GUFIC vs GIC, valid models") & (split.metric == metric)]
        got = head.set_index("factor")["share"]
        want = _independent_split(valid, metric)
        assert set(got.index) == set(want)
        for factor, share in want.items():
            assert got[factor] == pytest.approx(share, abs=1e-10), (metric, factor)
        assert (head["models"] == 3).all()
    # shown apart: the pair over every model and every run, UFIC included (their ok runs; one
    # suspect run unbalances them, so the controller's share is the residual it removes after
    # engine and model, by plain least squares)
    pair = raw[raw.controller.isin(["gufic", "gic"]) & (raw.status == "ok")]
    everything = raw[raw.status == "ok"]
    for name, rows in (("GUFIC vs GIC, all models", pair), ("all runs", everything)):
        got = split[(split.comparison == name) & (split.metric == "force_rmse_n")].set_index("factor")
        y = rows["force_rmse_n"].to_numpy()
        model = rows.backend + "/" + rows.contact_model
        before = _rss(y, [model])
        after = _rss(y, [model, rows.controller])
        total = float(((y - y.mean()) ** 2).sum())
        assert got.loc["controller", "share"] == pytest.approx((before - after) / total, rel=1e-9)
        assert got.loc["members", "share"] == pytest.approx(
            _rss(y, [model + rows.controller]) / total, rel=1e-9)  # fmt: skip
    # printed first, in words, with the effect as a range over the valid models
    first = out.index("GUFIC against GIC over the physically valid contact models")
    assert first < out.index("shown apart: GUFIC against GIC over every contact model")
    assert first < out.index("shown apart: every run")
    assert "s, GUFIC against GIC over 3 physically valid models: the controller explains" in out
    assert "e1 b: 1 of 12 runs suspect" in out and "e2 bad: declared non-physical (signorini)" in out
    v = pd.read_csv(d / "verdicts.csv")
    force = v[v.claim == "GIC − GUFIC force_rmse_n"]
    means = valid.groupby(["backend", "contact_model", "controller"])["force_rmse_n"].mean().unstack()
    effect = means["gic"] - means["gufic"]
    assert force["effect_min"].iloc[0] == pytest.approx(effect.min(), rel=1e-12)
    assert force["effect_max"].iloc[0] == pytest.approx(effect.max(), rel=1e-12)
    assert force["interval_low"].iloc[0] == pytest.approx(force["low"].min(), rel=1e-12)
    assert f"{effect.min():.3f}–{effect.max():.3f} N over 3 models" in out


def test_the_headline_is_judged_at_each_preset_apart(tmp_path):
    """Two laws in one directory: a headline split per preset, each over its own valid models;
    the split of every run has a preset factor."""
    pub, pap = _summary(0), _summary(1).assign(preset="paper")
    pap["force_rmse_n"] += np.where(pap.controller == "gufic", 1.5, 0.0)
    d = result_dir(tmp_path / "r", pd.concat([pub, pap], ignore_index=True))
    assert main(["attribute", str(d)]) == 0
    split = pd.read_csv(d / "attribution.csv")
    head = split[split.comparison == "GUFIC vs GIC, valid models"]
    assert set(head["where"]) == {"preset=published", "preset=paper"}
    every = split[(split.comparison == "all runs") & (split.metric == "force_rmse_n")]
    assert {"preset", "controller x preset"} <= set(every["factor"])
