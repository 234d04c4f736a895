"""Environments (floor, boxes, clearance): files in JSON and YAML, their schema as documented,
round trips, and one-line errors for every kind of bad input."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import excite.collision.environment as environment_module
from excite.collision import Box, Environment, load_environment
from excite.exceptions import InvalidValueError


def documented_example() -> str:
    """The YAML example of the module docstring (the schema as the user reads it)."""
    doc = environment_module.__doc__ or ""
    block = doc.split("::", 1)[1]
    lines = [line[4:] for line in block.splitlines() if line.startswith("    ")]
    return "\n".join(lines)


def test_the_documented_example_loads(tmp_path: Path):
    path = tmp_path / "cell.yaml"
    path.write_text(documented_example())
    env = load_environment(path)
    assert env.floor_z == 0.0 and env.clearance == 0.02
    (table,) = env.boxes
    assert table.name == "table" and table.size == (1.2, 0.8, 0.05)
    assert table.position == (0.6, 0.0, -0.1) and table.rpy == (0.0, 0.0, 0.3)
    np.testing.assert_allclose(table.rotation @ [1.0, 0.0, 0.0], [np.cos(0.3), np.sin(0.3), 0.0])


def test_json_and_yaml_round_trip(tmp_path: Path):
    env = Environment(
        floor_z=-0.05,
        boxes=(Box((0.1, 0.2, 0.3), (1.0, 0.0, 0.5), (0.1, 0.2, 0.3)), Box((1, 1, 1), name="wall")),
        clearance=0.03,
    )
    assert [b.name for b in env.boxes] == ["box1", "wall"]  # default names
    assert Environment.from_dict(env.to_dict()) == env
    (tmp_path / "e.json").write_text(json.dumps(env.to_dict()))
    assert load_environment(tmp_path / "e.json") == env
    import yaml

    (tmp_path / "e.yml").write_text(yaml.safe_dump(env.to_dict()))
    assert load_environment(tmp_path / "e.yml") == env


def test_yaml_numbers_without_a_dot_and_a_json_byte_order_mark(tmp_path: Path):
    """5e-3 is a number (PyYAML's YAML 1.1 had read it as text, refused as 'must be a number'),
    and a JSON file saved with a UTF-8 byte-order mark loads."""
    path = tmp_path / "sci.yaml"
    path.write_text(
        "clearance: 5e-3\nfloor_z: -1E-1\nboxes:\n  - {size: [1e-1, 2e-1, 3], position: [1, +2e0, 3]}\n"
    )
    env = load_environment(path)
    assert env.clearance == 0.005 and env.floor_z == -0.1
    assert env.boxes[0].size == (0.1, 0.2, 3.0) and env.boxes[0].position == (1.0, 2.0, 3.0)
    path.write_text("boxes:\n  - {size: [1, 1, 1], name: 1e3}\n")  # a number, as in YAML 1.2
    with pytest.raises(InvalidValueError, match="name"):
        load_environment(path)
    bom = tmp_path / "bom.json"
    bom.write_bytes(b"\xef\xbb\xbf" + json.dumps({"floor_z": -0.2}).encode())
    assert load_environment(bom) == Environment(floor_z=-0.2)


def test_defaults_and_no_floor(tmp_path: Path):
    assert Environment() == Environment(0.0, (), 0.02)
    path = tmp_path / "none.yaml"
    path.write_text("floor_z: null\n")
    assert load_environment(path) == Environment(floor_z=None)
    path.write_text("")  # an empty file: the defaults
    assert load_environment(path) == Environment()
    assert Box((1, 2, 3)).position == (0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[1, 2]", "must be a mapping with keys"),
        ('{"floor": 0}', r"unknown keys \['floor'\]; expected \['floor_z', 'clearance', 'boxes'\]"),
        ('{"clearance": -0.01}', "clearance must be >= 0 m"),
        ('{"clearance": "big"}', "clearance must be a number"),
        ('{"floor_z": true}', "floor_z must be a number"),
        ('{"boxes": {"size": [1, 1, 1]}}', "boxes must be a list"),
        ('{"boxes": 0}', "boxes must be a list, got 0"),
        ('{"boxes": ""}', "boxes must be a list"),
        ('{"boxes": [{"position": [0, 0, 0]}]}', r"boxes\[0\] needs a size"),
        ('{"boxes": [{"size": [1, 0, 1]}]}', r"boxes\[0\] size \(m\) must be 3 positive numbers"),
        ('{"boxes": [{"size": [1, 1]}]}', r"boxes\[0\] size \(m\) must be 3 positive numbers"),
        ('{"boxes": [{"size": [1, 1, 1], "rpy": [0, 0]}]}', r"boxes\[0\] rpy \(rad\) must be 3"),
        (
            '{"boxes": [{"name": "t", "size": [1, 1, 1], "position": [0, "a", 0]}]}',
            r"boxes\[0\] \('t'\) position \(m\) must be 3 finite numbers",
        ),
        (
            '{"boxes": [{"size": [1, 1, 1], "colour": "red"}]}',
            r"boxes\[0\] has unknown keys \['colour'\]",
        ),
        ('{"boxes": [{"size": [1, 1, 1], "name": 3}]}', "name must be text"),
        ('{"boxes": [{"size": [1, 1, 1], "name": "floor"}]}', "unique and not 'floor'"),
        (
            '{"boxes": [{"size": [1, 1, 1], "name": "a"}, {"size": [1, 1, 1], "name": "a"}]}',
            r"repeated: \['a'\]",
        ),
        ('{"boxes": [7]}', r"boxes\[0\] must be a mapping"),
    ],
)
def test_bad_content_is_a_one_line_error(tmp_path: Path, text: str, message: str):
    path = tmp_path / "env.json"
    path.write_text(text)
    with pytest.raises(InvalidValueError, match=message) as info:
        load_environment(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


@pytest.mark.parametrize(
    ("name", "text", "message"),
    [
        (
            "env.json",
            "{not json",
            "cannot parse environment file .*env.json: Expecting property name",
        ),
        (
            "env.yaml",
            "boxes: [\n  - size: [1, 1",
            "cannot parse environment file .*env.yaml: while parsing",
        ),
        ("env.txt", "{}", "must end in .json, .yaml or .yml"),
        ("env.json", None, "cannot read environment file .*env.json: No such file"),
    ],
)
def test_bad_files_are_one_line_errors(tmp_path: Path, name: str, text: str | None, message: str):
    path = tmp_path / name
    if text is not None:
        path.write_text(text)
    with pytest.raises(InvalidValueError, match=message) as info:
        load_environment(path)
    assert "\n" not in str(info.value)


def test_constructor_validation():
    with pytest.raises(
        InvalidValueError, match=re.escape("box size (m) must be 3 positive numbers")
    ):
        Box((1.0, -1.0, 1.0))
    with pytest.raises(InvalidValueError, match="floor_z must be finite"):
        Environment(floor_z=float("nan"))
    with pytest.raises(InvalidValueError, match="boxes must be Box objects"):
        Environment(boxes=({"size": [1, 1, 1]},))  # type: ignore[arg-type]


def test_cli_env_file_replaces_a_models_environment_with_a_warning(tmp_path, monkeypatch):
    """--env replaces the environment a model was trained with (its boxes go): said, not silent;
    --floor, --no-floor and --clearance override the file's values."""
    import argparse
    import warnings as w
    from dataclasses import replace

    from excite.cli.arguments import safety_of
    from excite.trajectory import Limits

    path = tmp_path / "e.yaml"
    path.write_text("floor_z: 0.1\nclearance: 0.03\n")
    args = argparse.Namespace(
        env=str(path), floor=-0.5, no_floor=False, clearance=None, payload_size=None,
        paper=False, no_collisions=False, max_payload=None,
    )  # fmt: skip
    trained = replace(Limits(), environment=Environment(boxes=(Box((0.2, 0.2, 0.2), (1, 1, 1)),)))
    with pytest.warns(UserWarning, match=r"replaces the one of the model \(floor z = 0.0 m, 1 box"):
        limits = safety_of(args, trained)
    assert limits.environment == Environment(floor_z=-0.5, clearance=0.03)  # --floor over the file
    with w.catch_warnings():
        w.simplefilter("error")  # the default environment has nothing to lose
        safety_of(args, Limits())
