"""Console transcripts in Markdown, run and compared: the machinery behind ``tests/docs/test_examples.py``.

Sybil (a maintained documentation-testing library) finds the fenced blocks of
README.md and docs/*.md; this module runs them.

A ```console block is a transcript: each line that starts with ``$ `` is a
command, and the lines after it, up to the next command, are what it prints
(stdout and stderr, interleaved as written). The commands of one document run
in order, in one scratch copy of the repository per document (so a later
example may read what an earlier one wrote, and nothing is written into the
checkout), with ``rmms`` and ``python`` of the environment that runs the tests.

Normalisation (the only differences tolerated between the document and a run):

* trailing spaces at the end of a line are ignored;
* a line that is exactly ``...`` in the document stands for any number of lines
  (also none), as in doctest's ELLIPSIS;
* decimal numbers may differ in their last printed digit (one unit; integers are
  compared exactly); numbers printed with
  10 or more significant digits (Python's full ``repr``, as in JSON) may differ by
  1e-9 relative or 1e-9 absolute: rounding, CPUs and BLAS builds differ between
  machines, and tiny residuals (a position error of 3e-8 m) feel it most;
* durations (a number followed by ``s``, ``ms``, ``µs`` or ``min``) and rates
  (``/s``, ``rows/s``) are not compared;
* a leading ``pip install ... &&`` is not run: the tests run in the environment
  that is already installed;
* before the first example, ``rmms ik --warm-up`` and ``rmms track --warm-up``
  compile the numba kernels (when numba is installed), as a CI job or an image build does: the pages show a
  warmed installation, without the one-time compile notice.

A block is not run when the line before its fence is the HTML comment
``<!-- doc-test: not run (REASON) -->``; the reason is required (for example a
Ctrl-C in the middle, a cluster, or a long benchmark) and is shown in the test
report. ```python blocks are executed (in the scratch copy) and must not raise.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from sybil import Document, Example, Region, Sybil
from sybil.parsers.markdown import CodeBlockParser
from sybil.parsers.markdown.lexers import DirectiveInHTMLCommentLexer

REPO = Path(__file__).resolve().parents[2]
#: Seconds one command of a transcript may take.
COMMAND_TIMEOUT = 600
_IGNORE = shutil.ignore_patterns(".git", ".venv*", "__pycache__", ".hypothesis", ".pytest_cache", "*.egg-info", "build", "*.nbi", "*.nbc")
_NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")
_DURATION = re.compile(r"(?<![\w.])[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?(?:\s?(?:s|ms|µs|us|min)\b|\s?(?:[A-Za-z]+)?/s\b)")
_PIP = re.compile(r"^pip install [^&]*&&\s*")


@dataclass
class Transcript:
    """One command of a console block and the output the document shows for it."""

    command: str
    expected: list[str]
    line: int


def parse_console(text: str, first_line: int = 0) -> list[Transcript]:
    """The commands of a console block, each with the lines the document shows after it."""
    out: list[Transcript] = []
    for k, line in enumerate(text.splitlines()):
        if line.startswith("$ "):
            out.append(Transcript(line[2:], [], first_line + k))
        elif out:
            out[-1].expected.append(line)
        elif line.strip():
            raise ValueError(f"line {first_line + k}: output before the first '$ ' command: {line!r}")
    return out


def _numbers_match(a: str, b: str) -> bool:
    if a == b:
        return True
    if not re.search(r"[.eE]", a):
        return False  # integers (counts, indices, exit statuses) are compared exactly
    x, y = float(a), float(b)
    digits = len(re.sub(r"[^0-9]", "", a.lower().split("e")[0]).lstrip("0"))
    if digits >= 10 and math.isclose(x, y, rel_tol=1e-9, abs_tol=1e-9):
        return True
    mantissa = a.split("e")[0].split("E")[0]
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    exponent = int(a.lower().split("e")[1]) if "e" in a.lower() else 0
    unit = 10.0 ** (exponent - decimals)
    return abs(x - y) <= 1.01 * unit


def _normalise(line: str) -> str:
    return _DURATION.sub("<duration>", line.rstrip())


def lines_match(expected: str, actual: str) -> bool:
    """One line of the document against one line of output, with the normalisation of the module docstring."""
    e, a = _normalise(expected), _normalise(actual)
    if e == a:
        return True
    e_parts, a_parts = _NUMBER.split(e), _NUMBER.split(a)
    e_nums, a_nums = _NUMBER.findall(e), _NUMBER.findall(a)
    if e_parts != a_parts or len(e_nums) != len(a_nums):
        return False
    return all(_numbers_match(x, y) for x, y in zip(e_nums, a_nums))


def output_matches(expected: list[str], actual: list[str]) -> bool:
    """The lines of the document (with ``...`` lines) against the lines of a run."""
    while expected and not expected[-1].strip():
        expected = expected[:-1]
    while actual and not actual[-1].strip():
        actual = actual[:-1]

    def match(i: int, j: int) -> bool:
        if i == len(expected):
            return j == len(actual)
        if expected[i].strip() == "...":
            return any(match(i + 1, k) for k in range(j, len(actual) + 1))
        return j < len(actual) and lines_match(expected[i], actual[j]) and match(i + 1, j + 1)

    return match(0, 0)


_WARMED: list[bool] = []


def _warm_up(cwd: Path) -> None:
    """Compile the numba kernels once per test session (``rmms ik --warm-up``, ``rmms track --warm-up``); nothing is
    compared."""
    if not _WARMED:
        for command in ("ik", "track"):
            subprocess.run(["rmms", command, "--warm-up"], cwd=cwd, env=_environment(), stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, timeout=COMMAND_TIMEOUT, check=False)
        _WARMED.append(True)


def scratch_copy(namespace: dict) -> Path:
    """The document's scratch copy of the repository (made on first use)."""
    if "_scratch" not in namespace:
        tmp = Path(tempfile.mkdtemp(prefix="rmms-docs-"))
        shutil.copytree(REPO, tmp / "repo", ignore=_IGNORE)
        namespace["_scratch"] = tmp / "repo"
        _warm_up(namespace["_scratch"])
    return namespace["_scratch"]


def _environment() -> dict[str, str]:
    env = dict(os.environ)
    bindir = str(Path(sys.executable).parent)
    env["PATH"] = bindir + os.pathsep + env.get("PATH", "")
    env["PYTHONUNBUFFERED"] = "1"
    env.pop("COLUMNS", None)
    env.pop("PYTHONWARNINGS", None)
    return env


def run_commands(commands: list[Transcript], cwd: Path) -> list[list[str]]:
    """Run the commands in one bash session (``$?`` carries over); the output lines of each."""
    marker = "@@rmms-doc-test-{}@@"
    script = ["__status=0"]
    for k, c in enumerate(commands):
        command = _PIP.sub("", c.command)
        script.append(f"echo '{marker.format(k)}'; (exit $__status); {command}\n__status=$?")
    proc = subprocess.run(
        ["bash", "-c", "\n".join(script) + "\n"],
        cwd=cwd,
        env=_environment(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        timeout=COMMAND_TIMEOUT * max(1, len(commands)),
    )
    outputs: list[list[str]] = [[] for _ in commands]
    current = -1
    for line in proc.stdout.splitlines():
        m = re.fullmatch(r"@@rmms-doc-test-(\d+)@@", line)
        if m:
            current = int(m.group(1))
        elif current >= 0:
            outputs[current].append(line)
    return outputs


def evaluate_console(example: Example) -> str | None:
    """Sybil evaluator of a console block: a message when the run differs from the document."""
    skip = example.namespace.pop("_not_run", None)
    if skip is not None:
        return None
    commands = parse_console(example.parsed, example.line + 1)
    outputs = run_commands(commands, scratch_copy(example.namespace))
    problems = []
    for c, actual in zip(commands, outputs):
        if not output_matches(c.expected, actual):
            problems.append(
                f"{example.path}:{c.line}: $ {c.command}\n--- the document shows\n"
                + "\n".join(c.expected) + "\n--- the command printed\n" + "\n".join(actual)
            )
    return "\n\n".join(problems) or None


def evaluate_python(example: Example) -> None:
    """Sybil evaluator of a python block: run it in the scratch copy (it must not raise)."""
    if example.namespace.pop("_not_run", None) is not None:
        return
    cwd = os.getcwd()
    os.chdir(scratch_copy(example.namespace))
    try:
        exec(compile(example.parsed, f"{example.path}:{example.line}", "exec"), {"__name__": "__doc_example__"})
    finally:
        os.chdir(cwd)


class NotRunParser:
    """``<!-- doc-test: not run (REASON) -->`` before a block: that block is shown, not run."""

    def __init__(self) -> None:
        self.lexer = DirectiveInHTMLCommentLexer("doc-test", arguments=r"not run \(.+\)")

    def __call__(self, document: Document):
        for lexed in self.lexer(document):
            reason = lexed.lexemes["arguments"][len("not run (") : -1]
            yield Region(lexed.start, lexed.end, reason, self._evaluate)

    @staticmethod
    def _evaluate(example: Example) -> None:
        example.namespace["_not_run"] = example.parsed


SYBIL = Sybil(
    parsers=[NotRunParser(), CodeBlockParser("console", evaluate_console), CodeBlockParser("python", evaluate_python)],
    name="docs",
)


def documents() -> list[Path]:
    """README.md, CONTRIBUTING.md and every page of docs/."""
    return [REPO / "README.md", REPO / "CONTRIBUTING.md", *sorted((REPO / "docs").glob("*.md"))]
