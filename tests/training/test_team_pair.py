"""tools/team_pair.py: two trained teams from separate evaluations, paired per field."""

from __future__ import annotations

import csv
import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("team_pair", ROOT / "tools" / "team_pair.py")
team_pair = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(team_pair)

FIELDS = ["policy", "seed", "targets_share", "immobilised_share"]


def _write(path: Path, team: str, shares: dict[str, list[float]], heuristic=1.0):
    """One evaluation CSV: a heuristic row per field, then the team's runs."""
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, FIELDS)
        w.writeheader()
        for seed in shares:
            w.writerow({"policy": "heuristic_grid", "seed": seed, "targets_share": heuristic,
                        "immobilised_share": 0.0})
        for run in range(len(next(iter(shares.values())))):
            for seed, values in shares.items():
                w.writerow({"policy": f"{team}_{run + 1}", "seed": seed,
                            "targets_share": values[run],
                            "immobilised_share": 1.0 - values[run]})


def test_pairs_per_field_means_and_names_mismatches(tmp_path, capsys):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    _write(a, "new", {"11": [1.0, 0.5, 1.0], "12": [1.0, 1.0, 1.0], "13": [0.5, 0.5, 0.5]})
    _write(b, "old", {"11": [0.5, 0.5, 0.5], "12": [1.0, 0.5, 0.0], "13": [0.5, 0.5, 0.5]})
    assert team_pair.main([str(a), "new", str(b), "old"]) == 0
    out = capsys.readouterr().out
    # Field means: new 5/6, 1, 1/2; old 1/2 each: differences +1/3, +1/2, 0, mean +0.278.
    assert "targets_share: new 0.778, old 0.500, difference +0.278" in out
    assert "immobilised_share: new 0.222, old 0.500, difference -0.278" in out
    with pytest.raises(SystemExit, match="no rows of a trained team 'newer'"):
        team_pair.main([str(a), "newer", str(b), "old"])
    _write(b, "old", {"11": [0.5], "14": [0.5], "13": [0.5]})
    with pytest.raises(SystemExit, match="same fields"):
        team_pair.main([str(a), "new", str(b), "old"])
    _write(b, "old", {"11": [0.5], "12": [0.5], "13": [0.5]}, heuristic=0.5)
    with pytest.raises(SystemExit, match="heuristic rows differ on 3 of 3"):
        team_pair.main([str(a), "new", str(b), "old"])
