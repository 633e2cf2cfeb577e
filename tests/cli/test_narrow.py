"""Issue 21: every table the CLI prints keeps its numbers whole in a narrow terminal (COLUMNS=80 and 60, TERM=dumb).

Each command runs on a pseudo-terminal of the given width with ``TERM=dumb`` and ``COLUMNS`` set
(rich took a dumb terminal to be 80 columns wide whatever COLUMNS said), and every number it
prints at full width (into a pipe: 120 columns) must appear whole in the narrow output, as
often; no line may be wider than the terminal.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from collections import Counter

import pytest
from rich.table import Table

from rmms_cli.cli import common
from tests.conftest import CONFIGS, REPO

C6 = str(CONFIGS / "rmms_6dof.yaml")
C7 = str(CONFIGS / "rmms_7dof.yaml")

COMMANDS = {
    "dh 6dof": ["dh", C6],
    "dh 7dof modified": ["dh", C7, "--convention", "modified"],
    "dh hebi": ["dh", str(CONFIGS / "hebi" / "t_series_7dof.hrdf")],
    "ik": ["ik", C6, "--target", "0.5 0.1 0.4 180 0 0", "--method", "sr"],
    "ik closed form": ["ik", C6, "--target", "0.5 0.1 0.4 180 0 0"],
    "ik --all": ["ik", C6, "--target", "0.5 0.1 0.4 180 0 0", "--all"],
    "ik --all --fix": ["ik", C7, "--target", "0.5 0.1 0.4 180 0 0", "--all", "--fix", "3=10"],
    "ik --trace": ["ik", C6, "--target", "0.5 0.1 0.4 180 0 0", "--method", "sr", "--trace", "--restarts", "0"],
    "fk --frames": ["fk", C7, "--q", "10 20 30 40 50 60 70", "--frames"],
    "search": ["search", str(CONFIGS / "search_tiny.yaml"), "--workers", "1", "--top", "4"],
}
#: A number as printed: not the end of a word (``q2``, ``i+1``).
_NUMBER = re.compile(r"(?<![\w.+-])[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def _env(columns: int | None) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES", "NO_COLOR", "TERM", "FORCE_COLOR")}
    env["RMMS_IK_BACKEND"] = "numpy"  # the same numbers, and no compiling
    if columns is not None:
        env["COLUMNS"] = str(columns)
        env["TERM"] = "dumb"
    return env


def _in_a_pipe(args: list[str]) -> str:
    proc = subprocess.run([sys.executable, "-m", "rmms_cli", *args], capture_output=True, env=_env(None), cwd=REPO, timeout=300, check=False)
    assert proc.returncode in (0, 3), proc.stderr
    return proc.stdout.decode()


def _in_a_terminal(args: list[str], columns: int) -> str:
    """stdout of ``rmms ARGS`` on a pseudo-terminal ``columns`` wide (TERM=dumb, COLUMNS set); stderr (one-line
    notes, not tables) goes to a pipe."""
    import fcntl
    import pty
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, columns, 0, 0))
    proc = subprocess.Popen([sys.executable, "-m", "rmms_cli", *args], stdout=slave, stderr=subprocess.PIPE, stdin=slave,
                            env=_env(columns), cwd=REPO)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 65536)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(timeout=300)
    os.close(master)
    assert proc.returncode in (0, 3), (b"".join(chunks), proc.stderr.read())
    return re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", b"".join(chunks).decode("utf-8").replace("\r\n", "\n"))


@pytest.fixture(scope="module")
def wide() -> dict[str, str]:
    return {}


@pytest.mark.parametrize("columns", [80, 60])
@pytest.mark.parametrize("name", list(COMMANDS))
def test_numbers_stay_whole_in_a_narrow_terminal(name: str, columns: int, wide: dict[str, str]) -> None:
    args = COMMANDS[name]
    if name not in wide:
        wide[name] = _in_a_pipe(args)
    numbers = Counter(_NUMBER.findall(wide[name]))
    assert numbers, wide[name]
    text = _in_a_terminal(args, columns)
    missing = numbers - Counter(_NUMBER.findall(text))
    assert not missing, f"cut or lost at {columns} columns: {sorted(missing)}\n{text}"
    assert max(len(line) for line in text.splitlines()) <= columns, text
    assert "…" not in text


def test_the_full_width_output_is_unchanged_when_it_fits() -> None:
    """A table that fits is printed by rich as it always was (README and docs examples are compared byte for byte)."""
    from rich.console import Console

    def table() -> Table:
        t = common.new_table("t", ["a", "b"])
        t.add_row("1.000000", "-2.500000")
        return t

    plain, ours = Console(width=120, record=True), Console(width=120, record=True)
    with plain.capture() as a:
        plain.print(table())
    with ours.capture() as b:
        common.print_table(ours, table())
    assert a.get() == b.get()


@pytest.mark.parametrize("width", [30, 40, 50, 60, 80])
def test_print_table_never_cuts_a_number(width: int) -> None:
    """A table of long numbers on consoles narrower than it: each number is printed whole, in whatever layout."""
    from rich.console import Console

    numbers = [f"{(-1) ** k * (k + 1) * 1234.56789:.6f}" for k in range(12)]
    t = common.new_table("wide numbers", [f"value {k} (m)" for k in range(6)])
    t.add_row(*numbers[:6])
    t.add_row(*numbers[6:])
    out = Console(width=width, record=True)
    with out.capture() as cap:
        common.print_table(out, t)
    text = cap.get()
    assert Counter(_NUMBER.findall(text)) >= Counter(numbers), text
    assert max(len(line) for line in text.splitlines()) <= width, text
