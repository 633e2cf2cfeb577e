"""rmms_cli.process.files on its own: inputs, the files of a run, whole files, locked outputs (issue 20)."""

from __future__ import annotations

import os
import signal

import pytest

from rmms_cli.errors import RmmsInputError
from rmms_cli.process.files import (
    OutputError,
    RunFiles,
    atomic_output,
    open_input,
    read_input,
    write_file,
)
from rmms_cli.process.locked import LockedOutput


@pytest.fixture
def alarm():
    """A test that would block fails after 10 s instead."""
    def timeout(signum, frame):
        raise TimeoutError("blocked")

    previous = signal.signal(signal.SIGALRM, timeout)
    signal.alarm(10)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, previous)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs a FIFO")
def test_a_fifo_without_a_writer_is_refused_at_once(tmp_path, alarm) -> None:
    fifo = tmp_path / "a.yaml"
    os.mkfifo(fifo)
    with pytest.raises(RmmsInputError, match=r"is a FIFO \(named pipe\), expected a YAML file \(a regular file\)"):
        open_input(fifo, "a YAML file")


def test_read_input_bounds_the_size(tmp_path) -> None:
    f = tmp_path / "big.yaml"
    f.write_bytes(b"x" * 101)
    assert read_input(f, "a YAML file", 101) == b"x" * 101
    with pytest.raises(RmmsInputError, match="more than the limit of 100 bytes"):
        read_input(f, "a YAML file", 100)


def test_the_run_records_inputs_and_refuses_an_output_that_is_one(tmp_path) -> None:
    cfg = tmp_path / "arm.yaml"
    cfg.write_text("name: x\n")
    os.link(cfg, tmp_path / "alias.txt")
    (tmp_path / "sub").mkdir()
    with RunFiles() as run:
        read_input(cfg, "a YAML file", 1000)
        for name in (cfg, tmp_path / "alias.txt", tmp_path / "sub" / ".." / "arm.yaml"):
            with pytest.raises(RmmsInputError, match="input"):
                run.output(name, "-o")
        assert run.output(tmp_path / "out.urdf", "-o") == str(tmp_path / "out.urdf")
        assert run.output(tmp_path / "out.urdf", "-o") == str(tmp_path / "out.urdf")  # the same option checked again
        with pytest.raises(RmmsInputError, match=r"named twice \(-o and --plot\)"):
            run.output(tmp_path / "out.urdf", "--plot")
    assert RunFiles.current() is None


def test_a_whole_file_that_fails_leaves_the_earlier_one(tmp_path) -> None:
    out = tmp_path / "arm.urdf"
    out.write_text("earlier\n")
    with pytest.raises(RuntimeError), atomic_output(str(out)) as fh:
        fh.write(b"half a fi")
        raise RuntimeError("stop")
    assert out.read_text() == "earlier\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arm.urdf"]
    write_file(str(out), "new\n")
    assert out.read_text() == "new\n"


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root may write any file")
def test_a_read_only_file_is_not_replaced(tmp_path) -> None:
    out = tmp_path / "arm.urdf"
    out.write_text("keep\n")
    out.chmod(0o444)
    with pytest.raises(OutputError, match="Permission denied"):
        write_file(str(out), "new\n")
    assert out.read_text() == "keep\n"


def test_a_locked_output_is_refused_to_a_second_opener_and_keeps_whole_lines(tmp_path) -> None:
    path = str(tmp_path / "rows.jsonl")
    first = LockedOutput.open(path)
    try:
        with pytest.raises(RmmsInputError, match="locked"):
            LockedOutput.open(path)
        first.begin(0)
        first.write('{"row": 1}\n')
        os.close(first._fd)  # the next write fails (EBADF): nothing of it stays
        first._fd = os.open(path, os.O_RDONLY)
        with pytest.raises(OSError):
            first.write('{"row": 2}\n')
    finally:
        first.close()
    with open(path) as fh:
        assert fh.read() == '{"row": 1}\n'
