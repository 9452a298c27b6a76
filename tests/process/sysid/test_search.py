"""Order search: one-QR ARX losses equal direct fits on the common samples; criteria; PEM grid."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import lfilter

from axlebox.errors import InputError, OrderError
from axlebox.process import PolyModel, arx_search, pem_search
from axlebox.process.sysid.criteria import CRITERIA
from axlebox.process.sysid.search import _VECTOR

from ._systems import Record, simulate_arx


def _direct_loss(y: np.ndarray, u: np.ndarray, na: int, nb: int, nk: int, start: int) -> float:
    n = y.size
    cols = [-y[start - i : n - i] for i in range(1, na + 1)]
    cols += [u[start - k : n - k] for k in range(nk, nk + nb)]
    phi = np.column_stack(cols)
    theta, *_ = np.linalg.lstsq(phi, y[start:], rcond=None)
    e = y[start:] - phi @ theta
    return float(e @ e) / (n - start)


def test_arx_search_losses_match_direct_least_squares(arx_data: Record) -> None:
    y, u = arx_data.y[:2000], arx_data.u[:2000]
    res = arx_search(y, u, na=range(0, 5), nb=range(0, 4), nk=range(0, 3), criterion="bic")
    start = max(4, 2 + 3 - 1)
    assert res.n_samples == 2000 - start
    for c in res.candidates:
        o = c.orders
        want = _direct_loss(y, u, o["na"], o["nb"], o["nk"], start)
        assert c.loss == pytest.approx(want, rel=1e-8), o
    assert res.best.orders == {"na": 2, "nb": 2, "nk": 1}
    assert res.model.orders["na"] == 2 and res.model.nk == 1


@pytest.mark.parametrize("name", sorted(CRITERIA))
def test_vectorised_criteria_equal_the_definitions(name: str) -> None:
    v = np.array([0.5, 0.1, 2.0])
    d = np.array([1.0, 5.0, 20.0])
    got = _VECTOR[name](v, d, 100)
    want = [CRITERIA[name](float(a), int(b), 100) for a, b in zip(v, d, strict=True)]
    np.testing.assert_allclose(got, want)


def test_arx_search_selects_true_delay_and_order() -> None:
    rng = np.random.default_rng(50)
    u = rng.standard_normal(2000)
    y = lfilter([0, 0, 0, 1.0, 0.5], [1.0, -1.5, 0.7], u) + 0.05 * rng.standard_normal(2000)
    res = arx_search(y, u, na=range(1, 6), nb=range(1, 6), nk=range(0, 6), criterion="bic")
    assert res.best.orders["nk"] == 3


def test_pluggable_and_validation_criteria(arx_data: Record) -> None:
    y, u = arx_data.y, arx_data.u
    calls: list[PolyModel] = []

    def by_params(model: PolyModel) -> float:
        calls.append(model)
        return abs(model.n_params - 3)  # prefers three parameters

    res = arx_search(y, u, na=range(0, 3), nb=range(1, 3), nk=[1], criterion=by_params)
    assert res.criterion == "by_params"
    assert res.best.n_params == 3 and len(calls) == len(res.candidates)
    fit = arx_search(
        y[:2000],
        u[:2000],
        na=range(0, 4),
        nb=range(1, 4),
        nk=[1],
        criterion="fit",
        validation=(y[2000:], u[2000:]),
    )
    assert fit.best.value < -70  # stored as −fit %
    with pytest.raises(InputError, match="needs validation"):
        arx_search(y, u, criterion="fit")


def test_pem_search_coarse_to_fine() -> None:
    rec = simulate_arx(1500, seed=51, sigma=0.05)
    res = pem_search(
        rec.y,
        rec.u,
        "oe",
        {"nb": range(1, 5), "nf": range(1, 5), "nk": [1]},
        criterion="bic",
        step=2,
    )
    assert res.best.orders == {"nb": 2, "nf": 2, "nk": 1}
    assert len(res.candidates) < 16  # not the whole grid
    assert res.n_samples == 1500


@pytest.mark.parametrize(
    ("kwargs", "err", "match"),
    [
        ({"criterion": "r2"}, InputError, "criterion must be one of"),
        ({"na": [-1, 2]}, OrderError, "na must be a non-empty range"),
        ({"nb": []}, OrderError, "nb must be a non-empty range"),
        ({"na": range(0, 60), "nb": range(0, 60)}, OrderError, "needs more than"),
    ],
)
def test_arx_search_bad_input(kwargs: dict, err: type, match: str) -> None:
    y = np.random.default_rng(1).standard_normal(100)
    u = np.random.default_rng(2).standard_normal(100)
    with pytest.raises(err, match=match):
        arx_search(y, u, **kwargs)


def test_pem_search_bad_grid() -> None:
    y = np.random.default_rng(1).standard_normal(100)
    with pytest.raises(OrderError, match="missing"):
        pem_search(y, y, "oe", {"nb": [1], "nk": [1]})
    with pytest.raises(InputError, match="structure must be"):
        pem_search(y, y, "nn", {"nb": [1]})


def test_delay_estimate_and_arx_seeded_pem_search() -> None:
    from axlebox.process.sysid.search import delay_estimate

    rng = np.random.default_rng(52)
    u = rng.standard_normal(1500)
    y = lfilter([0, 0, 0, 0, 1.0, 0.5], [1.0, -1.5, 0.7], u) + 0.1 * rng.standard_normal(1500)
    assert delay_estimate(y, u) == 4
    res = pem_search(y, u, "oe", {"nb": [2], "nf": [1, 2]})
    assert res.best.orders == {"nb": 2, "nf": 2, "nk": 4}
