"""Every flag of every command gets an answer: a one-line named error or finite JSON.

The cases are generated from ``skfsi.cli.COMMANDS`` and each command's parser, so a
new command or flag is fuzzed the day it lands. For each flag that takes a value, the
values NaN, inf, -inf, 0, -1, 1e300 and a string (and, for path flags, whose metavar is
``FILE``, paths in a missing directory) must give either

* exit status 2, nothing on stdout and exactly one stderr line ``skfsi: error: ...``
  naming the flag: its option string (argparse's ``argument --flag: ...``) or its
  parameter symbol (the flag's metavar or dest) at the start of the message; or
* exit status 0 with one JSON object that a strict parser (no NaN/Infinity) accepts,
  and only ``skfsi: warning: ...`` lines on stderr,

within ``TIME_BOUND`` seconds (an alarm interrupts a hang). The commands run in-process
(``main(argv)``); a handful of cases also go through the real entry point.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time

import pytest
from numba.core import event as numba_event

from skfsi import cli

#: Seconds after which a case counts as a hang: skfsi's FE commands take ~0.5-5 s at load 1
#: (the refusals microseconds), 4x that on a loaded 2-core CI machine; a bound, not a speed
#: target (those are validation/'s benchmarks). numba's first compile is not counted (the
#: first valid run of a command on an empty cache compiles its kernels: not a hang).
TIME_BOUND = 60.0
VALUES = ("nan", "inf", "-inf", "0", "-1", "1e300", "not-a-number")
MISSING_DIR = "/nonexistent-skfsi-fuzz-dir"
PATHS = (f"{MISSING_DIR}/out.png", f"{MISSING_DIR}/out.vtu")
INTERNAL = {"outputs", "command", "command_", "parser_"}
#: Extra arguments that keep a command's valid cases cheap (the fuzzed flag comes last and
#: wins); e.g. the coupled ``snap`` command fuzzed at its closed-form level only.
_SWEEP_DIR = tempfile.mkdtemp(prefix="skfsi-fuzz-sweep-")
with open(os.path.join(_SWEEP_DIR, "grid.csv"), "w") as _f:
    _f.write("theta-deg\n30\n")
FAST_ARGS: dict[str, list[str]] = {
    "snap": ["--level", "0"],
    "design": ["--level", "1", "--reset-level", "1", "--axisymmetric"],  # the fold: ms
    "sweep": [
        os.path.join(_SWEEP_DIR, "grid.csv"),
        "--out",
        os.path.join(_SWEEP_DIR, "out"),
        "--level",
        "0",
        "--workers",
        "0",
    ],
    "loop": ["--xi", "0.6"],
}
#: Valid values of a command whose every run is long (the valve's whole loop, 30-50 s;
#: tests/test_valve.py runs one): parsed and the scene built, not run.
LONG_VALID = {("loop", "--sc-deg", "0"), ("loop", "--nu", "0"), ("loop", "--lip-mm", "0")}


#: Where a flag excludes one of FAST_ARGS (snap's and design's --within and --level), its
#: own (design: the open channel, no loop, so that --within may pick level 1).
FAST_FLAG_ARGS: dict[tuple[str, str], list[str]] = {
    ("snap", "--within"): [],
    ("design", "--within"): ["--reset-level", "1", "--no-in-valve", "--axisymmetric"],
}


def _subparsers():
    parser = cli.build_parser()
    (sub,) = [a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction"]
    return sub.choices


def _cases():
    cases = []
    subs = _subparsers()
    for entry in cli.COMMANDS:
        name = entry.name
        for action in subs[name]._actions:
            if not action.option_strings or action.nargs == 0:  # --help, --json
                continue
            flag = max(action.option_strings, key=len)
            names = {flag, flag.lstrip("-"), action.dest}
            if action.metavar:
                names.add(str(action.metavar))
            values = VALUES + (PATHS if action.metavar in ("FILE", "PATH") else ())  # PATH: --vtu
            cases += [(name, flag, v, tuple(sorted(names))) for v in values]
    return cases


CASES = _cases()
_SEEN: dict[tuple, str] = {}


def _strict_json(text: str):
    def refuse(constant):
        raise ValueError(f"non-finite number {constant} in JSON")

    return json.loads(text, parse_constant=refuse)


def _names_the_flag(message: str, flag: str, names: tuple[str, ...]) -> bool:
    if f"argument {flag}" in message:
        return True
    return any(re.match(rf"{re.escape(n)}( |=|:)", message) for n in names if n != flag)


class _Timeout(Exception):
    pass


_COMPILING = {"depth": 0, "seconds": 0.0, "since": 0.0}


class _CompileClock(numba_event.Listener):
    """Seconds numba spends compiling (outermost compiles only: they nest)."""

    def on_start(self, event) -> None:
        if _COMPILING["depth"] == 0:
            _COMPILING["since"] = time.perf_counter()
        _COMPILING["depth"] += 1

    def on_end(self, event) -> None:
        _COMPILING["depth"] -= 1
        if _COMPILING["depth"] == 0:
            _COMPILING["seconds"] += time.perf_counter() - _COMPILING["since"]


numba_event.register("numba:compile", _CompileClock())


def _compile_seconds() -> float:
    open_ = time.perf_counter() - _COMPILING["since"] if _COMPILING["depth"] else 0.0
    return _COMPILING["seconds"] + open_


class _Alarm:
    """SIGALRM handler that lets the case run on by the time numba spent compiling."""

    def __init__(self) -> None:
        self.compiled = _compile_seconds()

    def __call__(self, signum, frame):
        now = _compile_seconds()
        if now - self.compiled > 0.1:  # compiled meanwhile: re-arm for that long
            signal.setitimer(signal.ITIMER_REAL, now - self.compiled)
            self.compiled = now
            return
        raise _Timeout


def test_every_command_and_flag_is_fuzzed():
    """The generator sees every command of COMMANDS and every flag that takes a value."""
    commands = {c for c, _, _, _ in CASES}
    assert commands == {entry.name for entry in cli.COMMANDS}
    flags = {(c, f) for c, f, _, _ in CASES}
    assert ("theory", "--Rc-mm") in flags and ("shell", "--elements") in flags
    assert ("drag", "--vtu") in flags and ("valve", "--L") in flags
    assert ("design", "--Q-ml-min") in flags and ("design", "--h-mm") in flags
    paths = {(c, f) for c, f, v, _ in CASES if v.startswith(MISSING_DIR)}
    assert {("theory", "--plot"), ("shell", "--plot"), ("drag", "--vtu")} <= paths


@pytest.mark.parametrize(("command", "flag", "value", "names"), CASES)
def test_fuzz(capsys, tmp_path, monkeypatch, command, flag, value, names):
    # a legal directory name (sweep --out 0) is created in a scratch folder, not the repo
    monkeypatch.chdir(tmp_path)
    fast = FAST_FLAG_ARGS.get((command, flag), FAST_ARGS.get(command, []))
    argv = [command, "--json", *fast, f"{flag}={value}"]
    try:  # a flag value that parses to a scene already run is not computed again
        ns = cli.build_parser().parse_args(argv)
        key = (
            command,
            tuple(sorted((k, repr(v)) for k, v in vars(ns).items() if k not in INTERNAL)),
        )
    except SystemExit:
        key = None
    capsys.readouterr()
    if key is not None and key in _SEEN:
        return
    if (command, flag, value) in LONG_VALID:
        cli.scene_from_arguments(cli.build_parser().parse_args(argv))
        return
    old = signal.signal(signal.SIGALRM, _Alarm())
    signal.setitimer(signal.ITIMER_REAL, TIME_BOUND)
    try:
        code = cli.main(argv)
    except _Timeout:
        pytest.fail(f"{argv} did not answer within {TIME_BOUND} s")
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    if code == 2:
        assert out == ""
        assert len(lines) == 1, err
        assert lines[0].startswith("skfsi: error: "), err
        message = lines[0][len("skfsi: error: ") :]
        assert _names_the_flag(message, flag, names), (argv, message)
        assert "Traceback" not in err
    else:
        assert code == 0, (argv, code, err)
        result = _strict_json(out)
        assert isinstance(result, dict) and isinstance(result["warnings"], list)
        assert all(line.startswith("skfsi: warning: ") for line in lines), err
        if key is not None:
            _SEEN[key] = " ".join(argv)
    if value.startswith(MISSING_DIR):
        assert code == 2 and not os.path.exists(MISSING_DIR)


@pytest.mark.parametrize(
    ("argv", "name"),
    [
        (["theory", "--Rc-mm", "1e300"], "Rc"),
        (["theory", "--Rc-mm", "7.5"], "delta"),
        (["valve", "--xi", "0.999"], "xi"),
        (["valve", "--L", "1e300"], "L"),
        (["shell", "--elements", "100000"], "elements"),
        (["drag", "--plot", f"{MISSING_DIR}/x.png"], "argument --plot"),
        (["drag", "--vtu", "x.txt"], "argument --vtu"),
    ],
)
def test_entry_point_refuses_in_one_line(argv, name):
    """The real entry point: exit 2, one line, no traceback (the timeout: a hang)."""
    p = subprocess.run(
        [sys.executable, "-m", "skfsi", *argv], capture_output=True, text=True, timeout=120
    )
    assert p.returncode == 2 and p.stdout == ""
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"skfsi: error: {name}"), p.stderr


def test_entry_point_json_is_strict():
    p = subprocess.run(
        [sys.executable, "-m", "skfsi", "theory", "--json", "--Rc-mm", "7.6"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 0
    r = _strict_json(p.stdout)
    assert r["gamma_fe"] is None and r["F_fe"] is None
    assert "above the converged FE table" in p.stderr
