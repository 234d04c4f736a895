"""Generated hostile input, by class: every numeric or list option of the commands gets the
values a careless user or a script bug produces, and logs get random damage. Whatever happens,
the command ends with exit code 0 (a valid value) or 2 with exactly one line of error, and
never a traceback."""

from __future__ import annotations

import numpy as np
import pytest

from excite.cli import main

Q0 = "0.1,-0.4,0.3,0,0.2,0"
BAD_NUMBERS = ["nan", "inf", "-inf", "-1", "0", "1e309", "-0", "abc", "", "1,2", "0x10"]
BAD_LISTS = ["", ",", "nan,0,0,0,0,0", "1,2,3", "1,2,3,4,5,6,7", "a,b,c,d,e,f", "1e400,0,0,0,0,0"]

# (command and the arguments it needs, option, values)
CASES = [
    (["plan", "--q0", Q0], "--budget-ms", BAD_NUMBERS),
    (["plan", "--q0", Q0], "--rate", BAD_NUMBERS),
    (["plan"], "--q0", BAD_LISTS),
    (["design", "--q0", Q0, "--starts", "1"], "--harmonics", BAD_NUMBERS),
    (["design", "--q0", Q0], "--starts", BAD_NUMBERS),
    (["simulate", "--q0", Q0], "--rate", BAD_NUMBERS),
    (["simulate", "--q0", Q0], "--periods", BAD_NUMBERS),
    (["simulate", "--q0", Q0], "--noise", ["paper:nan", "paper:-1", "absolute:1,2", "x:1", ""]),
    (["simulate", "--q0", Q0], "--payload", ["-1", "nan", "1,2", "1,0,0,0,-1,1,1", "1e400"]),
    (["dataset", "--starts", "1"], "-n", BAD_NUMBERS),
    (["dataset", "-n", "2"], "--starts", BAD_NUMBERS),
    (["dataset", "-n", "2", "--starts", "1"], "--workers", BAD_NUMBERS),
    (["dataset", "-n", "2", "--starts", "1"], "--seed", BAD_NUMBERS),
]


def _run(capsys, argv: list[str]) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as exit_:  # argparse's own errors
        code = int(exit_.code or 0)
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err, (argv, err)
    assert code in (0, 2), (argv, code, err)
    if code == 2:
        lines = err.strip().splitlines()
        assert (lines and lines[-1].startswith(("excite", "usage"))) or "error" in err, err
        assert len([ln for ln in lines if "error" in ln]) == 1, (argv, err)
    return code, err


@pytest.mark.slow
@pytest.mark.parametrize("base, option, values", CASES, ids=[f"{c[0][0]}{c[1]}" for c in CASES])
def test_bad_option_values_are_refused_in_one_line(tmp_path, capsys, base, option, values):
    for k, value in enumerate(values):
        argv = [*base, f"{option}={value}"]
        if base[0] in ("simulate",):
            argv += ["--out", str(tmp_path / f"log{k}.csv")]
        if base[0] == "dataset":
            argv += ["--out", str(tmp_path / f"d{k}.sqlite")]
        code, err = _run(capsys, argv)
        if value in ("nan", "inf", "-inf", "abc", "", "1e309", "1,2"):
            assert code == 2, (argv, err)


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    path = tmp_path_factory.mktemp("fuzz") / "run.csv"
    assert main(["simulate", "--q0", Q0, "--rate", "100", "--out", str(path)]) == 0
    return path


@pytest.mark.slow
def test_randomly_damaged_logs_never_crash(tmp_path, capsys, log):
    """50 logs with random damage: bytes flipped, lines cut or duplicated, cells replaced."""
    rng = np.random.default_rng(0)
    text = log.read_bytes()
    lines = text.split(b"\n")
    for k in range(50):
        kind = k % 4
        if kind == 0:
            data = bytearray(text)
            for pos in rng.integers(0, len(data), 5):
                data[pos] = int(rng.integers(0, 256))
            damaged = bytes(data)
        elif kind == 1:
            damaged = text[: int(rng.integers(1, len(text)))]
        elif kind == 2:
            i = int(rng.integers(1, len(lines) - 1))
            damaged = b"\n".join([*lines[:i], lines[i], *lines[i:]])
        else:
            i = int(rng.integers(len(lines) - 200, len(lines) - 1))
            cells = lines[i].split(b",")
            cells[int(rng.integers(0, len(cells)))] = rng.choice(
                [b"nan", b"", b"1e400", b"x", b"--"]
            )
            damaged = b"\n".join([*lines[:i], b",".join(cells), *lines[i + 1 :]])
        path = tmp_path / f"damaged{k}.csv"
        path.write_bytes(damaged)
        _run(capsys, ["estimate", "--log", str(path), "--robot", "ur5e", "--json"])
