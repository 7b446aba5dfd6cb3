"""The probability table: shape, lookups, JSON, validation, swapping, derivation."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from agents.insbot.table import (
    CENTRE,
    DEFAULT_TABLE_PATH,
    PERIPHERY,
    ProbabilityTable,
    TableError,
    cell_index,
    derive_table,
    load_default_table,
    load_table,
    save_table,
    swap_dark_bright,
    table_from_dict,
    table_to_dict,
    tables_equal,
)


def _numbered() -> ProbabilityTable:
    """A table whose every cell is distinct, so lookups can be told apart."""
    periphery = np.array([[0.5, 0.5 - 0.01 * n, 0.01 * n] for n in range(5)])
    centre = np.array(
        [
            [[0.5, 0.4 - 0.1 * s - 0.01 * n, 0.1 + 0.1 * s + 0.01 * n] for n in range(5)]
            for s in range(3)
        ]
    )
    return ProbabilityTable(
        periphery=periphery,
        periphery_stay=np.linspace(0.1, 0.5, 5),
        centre=centre,
        centre_stay=np.linspace(0.3, 0.99, 15).reshape(3, 5),
    )


def test_table_has_15_plus_45_probabilities() -> None:
    t = derive_table()
    assert t.periphery.size == 15 and t.centre.size == 45
    assert t.periphery_stay.size + t.centre_stay.size == 20
    assert not t.centre.flags.writeable


@pytest.mark.parametrize(
    ("position", "shelter", "neighbours", "row"),
    [
        (PERIPHERY, 0, 0, 0),
        (PERIPHERY, 2, 3, 3),  # the shelter does not matter at the periphery
        (PERIPHERY, 1, 4, 4),
        (PERIPHERY, 0, 9, 4),  # >= 4
        (CENTRE, 0, 0, 5),
        (CENTRE, 1, 2, 12),
        (CENTRE, 2, 4, 19),
        (CENTRE, 2, 7, 19),
    ],
)
def test_cell_index(position: int, shelter: int, neighbours: int, row: int) -> None:
    got = cell_index(np.array([position]), np.array([shelter]), np.array([neighbours]))
    assert got.tolist() == [row]


def test_lookup_of_specific_cells() -> None:
    t = _numbered()
    probs, stay = t.lookup(
        np.array([PERIPHERY, CENTRE, CENTRE]), np.array([2, 1, 2]), np.array([3, 0, 6])
    )
    np.testing.assert_array_equal(probs, [t.periphery[3], t.centre[1, 0], t.centre[2, 4]])
    np.testing.assert_array_equal(
        stay, [t.periphery_stay[3], t.centre_stay[1, 0], t.centre_stay[2, 4]]
    )


def test_json_round_trip(tmp_path: Path) -> None:
    t = derive_table(theta_dark=0.004, join_rate=0.1)
    path = tmp_path / "table.json"
    save_table(t, path)
    back = load_table(path)
    assert tables_equal(t, back)
    assert back.parameters == t.parameters
    assert json.loads(path.read_text())["centre"]["p_stay"][2][0] == t.centre_stay[2, 0]


def _document() -> dict[str, Any]:
    return table_to_dict(derive_table())


def _broken(change: str) -> dict[str, Any]:
    d = _document()
    if change == "shape":
        d["centre"]["probabilities"] = d["centre"]["probabilities"][:2]
    elif change == "row-length":
        d["periphery"]["probabilities"][0] = [0.5, 0.5]
    elif change == "sum":
        d["centre"]["probabilities"][1][2] = [0.5, 0.3, 0.3]
    elif change == "negative":
        d["periphery"]["probabilities"][4] = [1.2, -0.2, 0.0]
    elif change == "stay-above-1":
        d["centre"]["p_stay"][0][0] = 1.5
    elif change == "nan":
        d["periphery"]["p_stay"][0] = float("nan")
    elif change == "missing":
        del d["centre"]["p_stay"]
    elif change == "format":
        d["format"] = "something else"
    elif change == "version":
        d["version"] = 2
    elif change == "order":
        d["shelters"] = ["none", "dark", "bright"]
    elif change == "text":
        d["periphery"]["p_stay"] = "high"
    return d


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ("shape", r"centre.probabilities must have shape \(3, 5, 3\)"),
        ("row-length", "periphery.probabilities must"),
        ("sum", r"centre.probabilities at index \(1, 2\) sums to 1.1"),
        ("negative", r"outside \[0, 1\] at index \(4, 0\)"),
        ("stay-above-1", r"centre.p_stay holds a value outside \[0, 1\]"),
        ("nan", "periphery.p_stay holds a value outside"),
        ("missing", "centre must be an object"),
        ("format", "format must be"),
        ("version", "version must be 1"),
        ("order", "shelters must be"),
        ("text", "periphery.p_stay must be an array"),
    ],
)
def test_bad_files_are_rejected(tmp_path: Path, change: str, message: str) -> None:
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(_broken(change)))
    with pytest.raises(TableError, match=message) as raised:
        load_table(path)
    assert isinstance(raised.value, ValueError)
    assert str(path) in str(raised.value)


def test_non_json_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "bad.json"
    path.write_text("{not json")
    with pytest.raises(TableError, match="not JSON"):
        load_table(path)
    with pytest.raises(TableError, match="JSON object"):
        table_from_dict([1, 2])


def test_constructor_validates_too() -> None:
    t = derive_table()
    with pytest.raises(TableError, match="periphery_stay must have shape"):
        ProbabilityTable(t.periphery, t.centre_stay, t.centre, t.centre_stay)


def test_swap_exchanges_exactly_dark_and_bright() -> None:
    t = _numbered()
    s = swap_dark_bright(t)
    np.testing.assert_array_equal(s.centre[1], t.centre[2])
    np.testing.assert_array_equal(s.centre[2], t.centre[1])
    np.testing.assert_array_equal(s.centre_stay[1], t.centre_stay[2])
    np.testing.assert_array_equal(s.centre_stay[2], t.centre_stay[1])
    np.testing.assert_array_equal(s.centre[0], t.centre[0])
    np.testing.assert_array_equal(s.centre_stay[0], t.centre_stay[0])
    np.testing.assert_array_equal(s.periphery, t.periphery)
    np.testing.assert_array_equal(s.periphery_stay, t.periphery_stay)
    assert tables_equal(swap_dark_bright(s), t)
    assert not tables_equal(s, t)


def test_derived_p_stay_is_higher_under_dark_and_rises_with_neighbours() -> None:
    t = derive_table()
    none, bright, dark = t.centre_stay
    assert np.all(dark > bright) and np.all(bright > none)
    for row in (none, bright, dark, t.periphery_stay):
        assert np.all(np.diff(row) > 0)


def test_derived_join_falls_with_neighbours_and_other_cells_are_flat() -> None:
    t = derive_table()
    for s in (1, 2):
        assert np.all(np.diff(t.centre[s, :, 2]) < 0)  # eq. 2.3: fewer places left
    assert np.all(t.centre[0, :, 2] == t.centre[0, 0, 2])
    assert np.all(t.centre[:, :, 1] == t.centre[0, 0, 1])


def test_derived_cells_by_hand() -> None:
    t = derive_table(
        theta_bright=0.03,
        theta_dark=0.006,
        lam=2.0,
        f=2.0,
        capacity=8.0,
        join_rate=0.08,
        stop_rate_open=0.01,
        turn_rate=0.25,
        decision_s=0.5,
    )
    # Dark shelter, 4 neighbours: O = 0.006 / (1 + 2 * 0.5**2) = 0.004; K(1 - 4/8) = 0.04.
    assert t.centre_stay[2, 4] == pytest.approx(math.exp(-0.004 * 0.5))
    stop, turn = 1 - math.exp(-0.04 * 0.5), 1 - math.exp(-0.25 * 0.5)
    np.testing.assert_allclose(t.centre[2, 4], [1 - stop - turn, turn, stop])
    assert t.centre[0, 2, 2] == pytest.approx(1 - math.exp(-0.01 * 0.5))


def test_crowd_sets_only_the_four_or_more_class_by_hand() -> None:
    """The class "4 or more" read as 11 neighbours: eqs 2.3-2.4 at n = 11, others unchanged."""
    kw = {"theta_dark": 0.006, "lam": 2.0, "f": 2.0, "capacity": 16.0, "join_rate": 0.08}
    four, crowd = derive_table(**kw), derive_table(**kw, crowd=11.0)
    # O = 0.006 / (1 + 2 * (11/16)**2) = 0.0031...; K(1 - 11/16) = 0.025
    assert crowd.centre_stay[2, 4] == pytest.approx(math.exp(-0.006 / (1 + 2 * (11 / 16) ** 2) / 2))
    assert crowd.centre[2, 4, 2] == pytest.approx(1 - math.exp(-0.025 * 0.5))
    assert crowd.centre_stay[2, 4] > four.centre_stay[2, 4]
    np.testing.assert_array_equal(crowd.centre_stay[:, :4], four.centre_stay[:, :4])
    np.testing.assert_array_equal(crowd.centre[:, :4], four.centre[:, :4])
    assert tables_equal(derive_table(**kw, crowd=4.0), four)
    with pytest.raises(TableError, match="crowd must be >= 4"):
        derive_table(crowd=3.0)


def test_derive_table_full_shelter_never_joins() -> None:
    t = derive_table(capacity=2.0)
    assert np.all(t.centre[1:, 2:, 2] == 0.0)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"theta_dark": -0.1}, "theta_dark must be a finite number >= 0"),
        ({"turn_rate": float("inf")}, "turn_rate"),
        ({"capacity": 0.0}, "capacity"),
        ({"turn_rate": 3.0, "join_rate": 3.0}, "exceed 1"),
    ],
)
def test_derive_table_rejects_bad_rates(kwargs: dict[str, float], message: str) -> None:
    with pytest.raises(TableError, match=message):
        derive_table(**kwargs)


def test_default_file_is_derive_table_of_its_parameters() -> None:
    t = load_default_table()
    assert DEFAULT_TABLE_PATH.name == "table_default.json"
    assert t.parameters
    assert tables_equal(t, derive_table(**t.parameters))
