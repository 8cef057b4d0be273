"""params.yaml validation: defaults, types, unknown keys, and the repository's own file."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pytest

from steerfuse.config import Params, load_params
from steerfuse.config.loader import from_mapping
from steerfuse.errors import SteerfuseError

REPO = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Inner:
    rate: float = 1.0
    name: str = "a"


@dataclass(frozen=True)
class Outer:
    inner: Inner = field(default_factory=Inner)
    sizes: tuple[int, int] = (1, 2)
    flag: bool = False


def test_repository_params_load_and_match_defaults_types() -> None:
    params = load_params(REPO / "params.yaml")
    assert isinstance(params, Params)
    assert params.calibration.camera.width == 346


def test_missing_keys_take_defaults_and_ints_become_floats() -> None:
    obj = from_mapping(Outer, {"inner": {"rate": 3}})
    assert obj.inner.rate == 3.0 and isinstance(obj.inner.rate, float)
    assert obj.inner.name == "a" and obj.sizes == (1, 2)


@pytest.mark.parametrize(
    ("data", "fragment"),
    [
        ({"inner": {"rat": 1}}, "inner.rat: unknown setting"),
        ({"inner": {"rate": "fast"}}, "inner.rate: must be a number"),
        ({"sizes": [1]}, "sizes: must have 2 items"),
        ({"flag": 1}, "flag: must be true or false"),
        ({"inner": 5}, "inner: must be a mapping"),
    ],
)
def test_bad_values_are_named(data: dict, fragment: str) -> None:
    with pytest.raises(SteerfuseError, match=fragment):
        from_mapping(Outer, data, source="p.yaml")


def test_bad_file_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(SteerfuseError, match="not found"):
        load_params(tmp_path / "absent.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1,\n")
    with pytest.raises(SteerfuseError, match=r"bad\.yaml: not valid YAML"):
        load_params(bad)
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text("nonsense: 1\n")
    with pytest.raises(SteerfuseError, match=r"unknown\.yaml: nonsense: unknown setting"):
        load_params(unknown)


@pytest.mark.parametrize(
    ("movie", "fragment"),
    [
        ({"fps": 0}, "fps must be positive"),
        ({"height_px": 10}, "height_px must be at least 64"),
        ({"clip_duration_s": 0}, "clip_duration_s > 0"),
    ],
)
def test_movie_section_is_validated(movie: dict, fragment: str) -> None:
    with pytest.raises(SteerfuseError, match=fragment):
        from_mapping(Params, {"movie": movie}, source="p.yaml")
    assert load_params().movie.fps == 40.0  # the repository's params.yaml has the section
