"""The README holds: its runnable commands run, and every other ``laneless`` command in it parses.

A fenced ```` ```bash ```` block right after a line ``<!-- runnable -->`` is runnable (the
README's opening comment says so): each of its commands (one a line, a trailing backslash
continues) is run in order through bash, in one temporary folder outside the repository
holding a copy of ``scenarios/`` (the commands are written for the clone's root), with this
interpreter's folder first on PATH (the venv's ``laneless`` and ``rerun``, as after
``source .venv/bin/activate``), and must exit 0 within its time limit. The set-up commands
(a venv, pip) must not be runnable: the test would re-install the project.

Every ``laneless`` command in any bash fence, runnable or not, is checked against the real
argument parser: the subcommand exists and each ``--option`` is one of its options.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import NamedTuple

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
MARKER = "<!-- runnable -->"
#: Each runnable command's time limit [s]; the whole set runs in well under a minute.
TIMEOUT_S = 120.0
#: What a new user types first: every one of these must be a runnable command of the README.
FIRST_COMMANDS = {"list": (), "show": (), "validate": (), "run": ("--duration",), "inspect": (),
                  "analyze": (), "check": ("--quick",), "schema": ()}


class Command(NamedTuple):
    line: int
    """Line of the README where the command starts (1-based)."""
    text: str
    """The command as bash reads it (continuation lines joined)."""
    runnable: bool


def readme_commands(text: str) -> list[Command]:
    """Every command of every ```bash fence of ``text``, in order, marked runnable or not."""
    out: list[Command] = []
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        if lines[i].strip() != "```bash":
            i += 1
            continue
        j = i - 1
        while j >= 0 and not lines[j].strip():
            j -= 1
        runnable = j >= 0 and lines[j].strip() == MARKER
        i += 1
        pending, start = "", 0
        while i < len(lines) and lines[i].strip() != "```":
            raw = lines[i]
            if not pending:
                start = i + 1
            if raw.rstrip().endswith("\\"):
                pending += raw.rstrip()[:-1] + " "
            else:
                cmd = (pending + raw).strip()
                pending = ""
                if cmd and not cmd.startswith("#"):
                    out.append(Command(start, cmd, runnable))
            i += 1
        assert i < len(lines), f"README.md:{start}: a ```bash fence is never closed"
        assert not pending, f"README.md:{start}: a command ends in a backslash at the end of its fence"
        i += 1
    return out


def _laneless_calls(cmd: str) -> list[list[str]]:
    """The ``laneless`` invocations of one command line (split at ``&&``, ``;`` and ``|``)."""
    words = shlex.split(cmd, comments=True)
    calls, cur = [], []
    for w in words + [";"]:
        if w in ("&&", "||", ";", "|"):
            if cur and Path(cur[0]).name == "laneless":
                calls.append(cur[1:])
            cur = []
        else:
            cur.append(w)
    return calls


@pytest.fixture(scope="module")
def commands() -> list[Command]:
    return readme_commands(README.read_text(encoding="utf-8"))


def test_the_marker_is_documented_and_used(commands):
    text = README.read_text(encoding="utf-8")
    head = text[: text.index("# laneless-sandbox")]
    assert "tests/test_readme.py" in head and "runnable" in head, \
        "the README's opening comment must say how commands are marked runnable"
    lines = text.splitlines()
    for n, ln in enumerate(lines, 1):
        if ln.strip() == MARKER:
            nxt = next((x for x in lines[n:] if x.strip()), "")
            assert nxt.strip() == "```bash", f"README.md:{n}: {MARKER} is not followed by a ```bash fence"
    assert any(c.runnable for c in commands)


def test_set_up_commands_are_not_runnable(commands):
    for c in commands:
        if c.runnable:
            words = shlex.split(c.text, comments=True)
            assert "pip" not in {Path(w).name for w in words} and "venv" not in words, \
                f"README.md:{c.line}: a set-up command is marked runnable: {c.text}"


def test_the_first_commands_are_runnable(commands):
    """list, show, validate, run (short), inspect, analyze, check --quick and schema are all run."""
    seen: dict[str, set[str]] = {}
    for c in commands:
        if c.runnable:
            for call in _laneless_calls(c.text):
                seen.setdefault(call[0], set()).update(w.split("=")[0] for w in call[1:] if w.startswith("--"))
    for sub, flags in FIRST_COMMANDS.items():
        assert sub in seen, f"no runnable `laneless {sub}` in the README"
        assert set(flags) <= seen[sub], f"no runnable `laneless {sub} {' '.join(flags)}` in the README"


def _subparsers() -> dict:
    import argparse

    from sandbox.cli import _parser

    parser, _ = _parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


def test_every_laneless_command_parses(commands):
    """Runnable or not: the subcommand exists and each --option is one it has (a renamed or
    removed option fails here, in the README's own words)."""
    subs = _subparsers()
    n = 0
    for c in commands:
        for call in _laneless_calls(c.text):
            n += 1
            assert call and call[0] in subs, f"README.md:{c.line}: no laneless command {call[:1]}: {c.text}"
            known = set(subs[call[0]]._option_string_actions)
            for w in call[1:]:
                if w.startswith("--"):
                    assert w.split("=")[0] in known, (f"README.md:{c.line}: laneless {call[0]} has no option "
                                                      f"{w.split('=')[0]} (it has {sorted(known)}): {c.text}")
    assert n >= 20, f"only {n} laneless commands found in the README's fences"


def test_scenario_files_in_the_commands_exist(commands):
    for c in commands:
        for path in re.findall(r"scenarios/[\w.*-]+\.yaml", c.text):
            assert list(ROOT.glob(path)), f"README.md:{c.line}: {path} is not in the repository: {c.text}"


def test_runnable_commands_run(commands, tmp_path):
    bin_dir = Path(sys.executable).parent
    if shutil.which("laneless", path=str(bin_dir)) is None:
        pytest.skip(f"no laneless beside {sys.executable}: install the project into this interpreter's venv")
    work = tmp_path / "clone"
    work.mkdir()
    shutil.copytree(ROOT / "scenarios", work / "scenarios")
    env = {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}", "VIRTUAL_ENV": str(bin_dir.parent)}
    env.pop("PYTHONPATH", None)  # the installed laneless, as a user has it
    runnable = [c for c in commands if c.runnable]
    assert runnable, "no runnable command in the README"
    t0 = time.monotonic()
    for c in runnable:
        try:
            proc = subprocess.run(["bash", "-c", c.text], cwd=work, env=env, capture_output=True, text=True,
                                  timeout=TIMEOUT_S, stdin=subprocess.DEVNULL)
        except subprocess.TimeoutExpired:
            pytest.fail(f"README.md:{c.line}: `{c.text}` took more than {TIMEOUT_S:g} s")
        assert proc.returncode == 0, (f"README.md:{c.line}: `{c.text}` exited {proc.returncode}\n"
                                      f"stdout:\n{proc.stdout[-3000:]}\nstderr:\n{proc.stderr[-3000:]}")
    elapsed = time.monotonic() - t0
    # What the commands left behind is what the README says they write.
    subs = _subparsers()
    for c in runnable:
        for call in _laneless_calls(c.text):
            args = subs[call[0]].parse_args(call[1:])
            if call[0] == "run" and not args.no_record:
                out = work / (args.out or f"recordings/{Path(args.scenario).name.removesuffix('.yaml')}.rrd")
                assert out.is_file() and out.stat().st_size > 0, f"README.md:{c.line}: `{c.text}` wrote no {out}"
            if call[0] == "figures":
                assert list((work / args.out).glob("*.png")), f"README.md:{c.line}: `{c.text}` wrote no PNG"
    print(f"{len(runnable)} README commands in {elapsed:.1f} s")
