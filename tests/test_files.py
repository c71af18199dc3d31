"""Outputs (_files.py): every output command writes through one atomic helper, with the umask's
mode, and on failure leaves neither a temporary file nor a half-written output
(docs/architecture.md)."""

from __future__ import annotations

import errno
import os
import re
import stat
import subprocess
import sys
from pathlib import Path

import pytest

import torsionlab._files as files
from torsionlab.errors import RunFileError

from support.cli import assert_one_line_error, run_cli, without_progress

UMASK = 0o027  # not the usual 0o022: the modes below come from it, not from a default


@pytest.fixture
def umask():
    old = os.umask(UMASK)
    yield
    os.umask(old)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory, synthetic_run):
    """A results file of the synthetic run and a short simulated sweep, written once."""
    from torsionlab.cli import main

    folder = tmp_path_factory.mktemp("inputs")
    measured, simulated = folder / "measured.h5", folder / "simulated.h5"
    assert main(["process", str(synthetic_run), "-o", str(measured)]) == 0
    assert main(["simulate", "-o", str(simulated), "--rpm", "1000:2000:250"]) == 0
    return synthetic_run, measured, simulated


def _commands(inputs, out: Path) -> dict[str, tuple[list[str], list[Path]]]:
    """Each output command: its arguments and the files it writes into ``out``."""
    run, measured, simulated = (str(p) for p in inputs)
    return {
        "process": (["process", run, "-o", str(out / "r.h5")], [out / "r.h5"]),
        "simulate": (
            ["simulate", "-o", str(out / "s.h5"), "--rpm", "1000:1500:250"],
            [out / "s.h5"],
        ),
        "compare": (
            ["compare", measured, simulated, "-o", str(out / "cmp")],
            [out / "cmp" / "compare.json"],
        ),
        "report": (
            ["report", measured, simulated, "-o", str(out / "rep.html")],
            [out / "rep.html", out / "rep_figures"],
        ),
        "report-page": (
            ["report", measured, simulated, "-o", str(out / "rep.html"), "--no-static"],
            [out / "rep.html"],
        ),
    }


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.mark.parametrize("command", ["process", "simulate", "compare", "report"])
def test_outputs_get_the_umasks_mode(tmp_path, capsys, inputs, umask, command):
    args, written = _commands(inputs, tmp_path)[command]
    code, _, err = run_cli(capsys, *args)
    assert code == 0, err
    for path in written:
        assert path.exists(), path
        for item in [path, *path.rglob("*")]:
            expected = (0o777 if item.is_dir() else 0o666) & ~UMASK
            assert _mode(item) == expected, (item, oct(_mode(item)))
    leftovers = [p for p in tmp_path.rglob(".*") if p.name.endswith(".tmp") or ".tmp." in p.name]
    assert leftovers == []


def test_run_files_get_the_umasks_mode_too(tmp_path, umask):
    from torsionlab.acquisition.synthetic import SyntheticRunUp, write_synthetic_run

    path = write_synthetic_run(tmp_path / "run.h5", params=SyntheticRunUp(duration=1.0))
    assert _mode(path) == 0o666 & ~UMASK


class _DiskFull:
    """``os`` as the atomic helper sees it, with a rename that fails as on a full disk."""

    def __getattr__(self, name: str):
        return getattr(os, name)

    @staticmethod
    def replace(source, target):
        raise OSError(errno.ENOSPC, "No space left on device")


@pytest.mark.parametrize("command", ["process", "simulate", "compare", "report"])
def test_a_failed_output_leaves_nothing_behind(tmp_path, capsys, inputs, monkeypatch, command):
    args, written = _commands(inputs, tmp_path)[command]
    monkeypatch.setattr(files, "os", _DiskFull())
    code, _, err = run_cli(capsys, *args)
    assert_one_line_error(code, err, "No space left on device")
    assert any(str(p) in err for p in written), err  # names the output
    assert [p for p in tmp_path.rglob("*") if p.is_file()] == []


def test_an_existing_output_is_kept_when_a_forced_rewrite_fails(
    tmp_path, capsys, inputs, monkeypatch
):
    args, (target,) = _commands(inputs, tmp_path)["process"]
    target.write_bytes(b"the earlier results")
    monkeypatch.setattr(files, "os", _DiskFull())
    code, _, err = run_cli(capsys, *args, "--force")
    assert code == 2, err
    assert target.read_bytes() == b"the earlier results"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.h5"]


def test_a_device_is_never_replaced(capsys, inputs):
    args = ["process", str(inputs[0]), "-o", "/dev/null", "--force"]
    code, _, err = run_cli(capsys, *args)
    assert_one_line_error(code, err, "/dev/null")
    assert Path("/dev/null").exists() and not Path("/dev/null").is_file()


def test_a_folder_given_as_the_output_is_filled_not_replaced(tmp_path, capsys, inputs):
    """``process RUN -o FOLDER`` is a campaign of one run: its results go into the folder,
    what the folder held stays."""
    (tmp_path / "kept.txt").write_text("the user's")
    code, _, err = run_cli(capsys, "process", str(inputs[0]), "-o", str(tmp_path), "--workers", "1")
    assert code == 0, err
    assert (tmp_path / "kept.txt").read_text() == "the user's"
    assert (tmp_path / f"{inputs[0].stem}.h5").is_file()


def test_a_folder_appears_whole_or_not_at_all(tmp_path):
    target = tmp_path / "figures"
    with pytest.raises(RuntimeError), files.atomic_folder(target) as folder:
        (folder / "a.png").write_bytes(b"half")
        raise RuntimeError("killed while drawing")
    assert list(tmp_path.iterdir()) == []
    with files.atomic_folder(target) as folder:
        (folder / "a.png").write_bytes(b"whole")
    assert [p.name for p in target.iterdir()] == ["a.png"]


def test_a_users_folder_is_replaced_only_with_force(tmp_path):
    target = tmp_path / "figures"
    target.mkdir()
    (target / "mine.png").write_bytes(b"the user's")
    with pytest.raises(RunFileError, match="use --force"), files.atomic_folder(target):
        pass
    assert (target / "mine.png").read_bytes() == b"the user's"
    with files.atomic_folder(target, force=True) as folder:
        (folder / "new.png").write_bytes(b"ours")
    assert [p.name for p in target.iterdir()] == ["new.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figures"]


def test_a_failed_forced_folder_keeps_the_earlier_one(tmp_path):
    target = tmp_path / "figures"
    target.mkdir()
    (target / "old.png").write_bytes(b"earlier")
    with pytest.raises(RuntimeError), files.atomic_folder(target, force=True) as folder:
        (folder / "new.png").write_bytes(b"half")
        raise RuntimeError("disk full")
    assert [p.name for p in target.iterdir()] == ["old.png"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figures"]


def test_the_umask_is_read_without_changing_it():
    old = os.umask(0o077)
    try:
        assert files.umask() == 0o077
        assert files.umask() == 0o077
    finally:
        os.umask(old)


_HOLD = """
import sys, time
from torsionlab._files import output_lock
with output_lock(sys.argv[1]):
    print("held", flush=True)
    time.sleep(30)
"""


def test_an_output_another_process_is_making_is_refused_at_once(tmp_path, capsys, inputs):
    target = tmp_path / "r.h5"
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLD, str(target)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "held"
        refused = pytest.raises(RunFileError, match="another process is writing this output")
        with refused, files.output_lock(target):
            pass
        code, _, err = run_cli(capsys, "process", str(inputs[0]), "-o", str(target))
        assert_one_line_error(code, err, "another process is writing this output", str(target))
        assert not target.exists()
    finally:
        holder.kill()
        holder.wait(timeout=10)
    with files.output_lock(target):  # free again once its holder is gone
        pass
    assert list(tmp_path.iterdir()) == []


def test_two_commands_on_one_output_do_not_both_succeed(tmp_path, inputs):
    target = tmp_path / "r.h5"
    command = [sys.executable, "-m", "torsionlab.cli", "process", str(inputs[0]), "-o"]
    runs = [
        subprocess.Popen([*command, str(target)], stderr=subprocess.PIPE, text=True)
        for _ in range(2)
    ]
    results = sorted((r.wait(timeout=120), r.stderr.read()) for r in runs)
    (ok, _), (refused, message) = results
    assert (ok, refused) == (0, 2), results
    assert message.startswith("error: ") and str(target) in message
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.h5"]


def test_the_lock_is_reentrant_within_a_process(tmp_path):
    target = tmp_path / "r.h5"
    with files.output_lock(target), files.atomic_output(target) as temporary:
        temporary.write_bytes(b"x")
    assert target.read_bytes() == b"x" and sorted(p.name for p in tmp_path.iterdir()) == ["r.h5"]


def _limited(size: int):
    """A child's file-size limit (``ulimit -f``): writes beyond it fail with EFBIG."""
    import resource

    return lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))


@pytest.mark.parametrize(
    ("command", "limit"),
    [
        ("process", 4096),
        ("simulate", 4096),
        ("compare", 16),
        ("report-page", 4096),
        ("report", 4096),
    ],
)
def test_a_full_disk_gives_one_line_and_leaves_nothing(tmp_path, inputs, command, limit):
    args, written = _commands(inputs, tmp_path)[command]
    done = subprocess.run(
        [sys.executable, "-m", "torsionlab.cli", *args],
        capture_output=True, text=True, timeout=300, preexec_fn=_limited(limit),
    )  # fmt: skip
    assert done.returncode == 2, (done.returncode, done.stderr[-2000:])
    lines = without_progress(done.stderr).strip().splitlines()
    # the static figures' browser may be the first to fail (it cannot start under the limit)
    reason = "File too large|the browser could not render the static figures"
    assert len(lines) == 1 and lines[0].startswith("error: ") and re.search(reason, lines[0])
    assert any(str(p) in lines[0] for p in written), lines
    assert [p for p in tmp_path.rglob("*") if p.is_file()] == []


def test_a_killed_commands_temporary_is_cleaned_by_the_rerun(tmp_path, capsys, inputs):
    stale = tmp_path / ".r.h5.k3j2h1g0.tmp.h5"  # what a SIGKILL between write and rename leaves
    stale.write_bytes(b"half a results file")
    (tmp_path / ".r.h5.lock").write_bytes(b"")  # and its lock file, no longer held
    other = tmp_path / ".r.h5.x.k3j2h1g0.tmp"  # another output's: kept
    other.write_bytes(b"not ours")
    code, _, err = run_cli(capsys, "process", str(inputs[0]), "-o", str(tmp_path / "r.h5"))
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == [other.name, "r.h5"]


_SLOW_WRITER = """
import sys, time
from contextlib import contextmanager
import torsionlab.processing.results.writer as writer

made = writer.atomic_output


@contextmanager
def slow(*args, **kwargs):
    with made(*args, **kwargs) as temporary:
        temporary.write_bytes(b"half")
        print("writing", flush=True)
        time.sleep(60)
        yield temporary


writer.atomic_output = slow
from torsionlab.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_sigterm_unwinds_a_command_and_leaves_nothing(tmp_path, inputs):
    import signal

    target = tmp_path / "r.h5"
    child = subprocess.Popen(
        [sys.executable, "-c", _SLOW_WRITER, "process", str(inputs[0]), "-o", str(target)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert child.stdout.readline().strip() == "writing"  # the temporary file exists now
        assert any(p.name.endswith(".tmp.h5") for p in tmp_path.iterdir())
        child.send_signal(signal.SIGTERM)
        assert child.wait(timeout=120) == 143
    finally:
        child.kill()
    assert without_progress(child.stderr.read()).strip() == "error: terminated"
    assert list(tmp_path.iterdir()) == []
