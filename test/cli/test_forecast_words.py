"""The forecast's sentence for every case of a void's threshold crossing (cli/forecast.py):
after the last campaign, by the last campaign, beyond the horizon, never; the interval's ends
likewise."""

from __future__ import annotations

import pytest

from crossover_twin.cli.forecast import crossing_interval, crossing_sentence, crossing_when

LAST, HORIZON = 2023.0, 2073.0


@pytest.mark.parametrize(
    ("year", "lo", "hi", "said"),
    [
        (2031.4, 2028.1, 2035.0, "passes 5 mm in 2031.4 (90 %: 2028.1 to 2035.0)"),
        (2031.4, 2028.1, 2090.0, "passes 5 mm in 2031.4 (90 %: 2028.1 or later)"),
        (2031.4, 2028.1, None, "passes 5 mm in 2031.4 (90 %: 2028.1 or later)"),
        (2021.5, 2019.0, 2024.2,
         "had passed 5 mm by 2021.5, before the last campaign (2023.0) (90 %: 2019.0 to 2024.2)"),
        (2100.0, 2060.0, None,
         "does not pass 5 mm before 2073 (the law is not extrapolated further) (90 %: 2060.0 or later)"),
        (2100.0, 2080.0, 2200.0,
         "does not pass 5 mm before 2073 (the law is not extrapolated further) (90 %: not before 2073)"),
        (None, None, None, "never passes 5 mm at the fitted growth (90 %: not before 2073)"),
    ],
)
def test_sentence(year: float | None, lo: float | None, hi: float | None, said: str) -> None:
    assert crossing_sentence(5.0, year, lo, hi, LAST, HORIZON) == said


def test_no_branch_says_in_after() -> None:
    """The old wording "passes 5 mm in after 2073" in no case."""
    for y in (None, 2000.0, 2023.0, 2050.0, 2073.0, 2074.0, float(10**6)):
        for b in (None, 2000.0, 2050.0, 2100.0):
            s = crossing_sentence(5.0, y, b, b, LAST, HORIZON)
            assert " in after" not in s and " in never" not in s


def test_table_cells() -> None:
    assert crossing_when(2031.44, LAST, HORIZON) == "2031.4"
    assert crossing_when(2023.0, LAST, HORIZON) == "2023.0 (by the last campaign)"
    assert crossing_when(2080.0, LAST, HORIZON) == "after 2073"
    assert crossing_when(None, LAST, HORIZON) == "never"
    assert crossing_interval(2028.1, 2035.0, HORIZON) == "2028.1 to 2035.0"
