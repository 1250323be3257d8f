"""File-system faults while writing (issue 19 items 9 and 10): one plain line, nothing left.

Every fault is made for real where the machine allows it: a full disk and a
read-only one are tmpfs mounts in a private mount namespace (``unshare -m``),
a file-size limit is ``ulimit -f``, a folder the user may not write to is
written by an unprivileged user (``setpriv``) when the tests run as root. The
rest are injected at the system call the atomic writer makes. Each case checks
the exit code (2), a single ``Error:`` line naming the target the user gave
(never the ``.part`` file) and the fix, and that nothing was left behind.
"""

from __future__ import annotations

import errno
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from orbitsr.cli import main
from orbitsr.io import write_run
from tests.conftest import known_run

GEARBOX = """[gearbox]
ring_teeth = 99
planet_teeth = 39
sun_teeth = 21
n_planets = 3
pressure_angle_deg = 20.0
"""


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """A run file, a rig CSV and its map, in a folder of their own."""
    folder = tmp_path_factory.mktemp("inputs")
    os.chmod(folder, 0o755)  # readable by the unprivileged user of the permission test
    run = write_run(known_run(seconds=20.0), folder / "run.h5")
    n = 4000
    t = np.arange(n) / 100.0
    source = folder / "rig.csv"
    pd.DataFrame(
        {
            "Time_s": t,
            "SunY_um": 50 * np.sin(t),
            "SunZ_um": 50 * np.cos(t),
            "LSS_rpm": np.full(n, 22.1),
            "Torque_kNm": np.full(n, 325.0),
        }
    ).to_csv(source, index=False)
    map_path = folder / "rig.map.toml"
    map_path.write_text(
        '[run]\ntime = "Time_s"\n'
        + GEARBOX
        + "[channels]\n"
        + '"/sun/y" = { column = "SunY_um", units = "um" }\n'
        + '"/sun/z" = { column = "SunZ_um", units = "um" }\n'
        + '"/speed/main_shaft" = { column = "LSS_rpm", units = "rpm" }\n'
        + '"/loads/torque" = { column = "Torque_kNm", units = "kN·m" }\n'
    )
    for p in folder.iterdir():
        os.chmod(p, 0o644)
    return {"run": run, "source": source, "map": map_path}


def digests(paths) -> dict[Path, str]:
    return {p: hashlib.sha256(p.read_bytes()).hexdigest() for p in paths}


def commands(inputs, target: Path) -> dict[str, list[str]]:
    """Every kind of write a command makes, each to ``target``."""
    return {
        "json": ["inspect", str(inputs["run"]), "--json", str(target.with_suffix(".json"))],
        "synth": ["synth", "grc-rated", "-o", str(target), "--seconds", "60"],
        "convert": [
            "convert",
            str(inputs["source"]),
            "--map",
            str(inputs["map"]),
            "-o",
            str(target),
        ],
    }


def target_of(args: list[str]) -> str:
    flag = "--json" if "--json" in args else "-o"
    return args[args.index(flag) + 1]


def assert_one_error(stderr: str, target: str, *words: str) -> str:
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    line = lines[0]
    assert line.startswith("Error: "), line
    assert target in line, (target, line)
    assert ".part" not in line and "unexpected" not in line and "Traceback" not in stderr
    for word in words:
        assert word in line, (word, line)
    return line


def cli(*args: str, prefix: tuple[str, ...] = (), **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*prefix, sys.executable, "-m", "orbitsr.cli", *args],
        capture_output=True,
        text=True,
        timeout=300,
        **kwargs,
    )


# -- injected at the system call ------------------------------------------------------------

FAULTS = {
    errno.EACCES: "permission denied",
    errno.EROFS: "read-only file system",
    errno.ENOSPC: "no space left",
    errno.EDQUOT: "quota",
    errno.EFBIG: "ulimit -f",
    errno.EIO: "input/output error",
}


@pytest.mark.parametrize("stage", ["create", "rename"])
@pytest.mark.parametrize("code", sorted(FAULTS), ids=lambda c: errno.errorcode[c])
@pytest.mark.parametrize("kind", ["json", "synth", "convert"])
def test_an_injected_fault_is_one_line_naming_the_target(
    inputs, tmp_path, monkeypatch, kind, code, stage
):
    real_open, real_replace = os.open, os.replace

    def failing_open(path, flags, *args, **kw):
        if str(path).endswith(".part"):
            raise OSError(code, os.strerror(code), str(path))
        return real_open(path, flags, *args, **kw)

    def failing_replace(src, dst, *args, **kw):
        if str(src).endswith(".part"):
            raise OSError(code, os.strerror(code), str(src), str(dst))
        return real_replace(src, dst, *args, **kw)

    out = tmp_path / "out"
    out.mkdir()
    args = commands(inputs, out / "x.h5")[kind]
    before = digests(inputs.values())
    if stage == "create":
        monkeypatch.setattr(os, "open", failing_open)
    else:  # the last step: a rename, or a link where no file may be replaced
        monkeypatch.setattr(os, "replace", failing_replace)
        monkeypatch.setattr(os, "link", failing_replace)
    result = CliRunner().invoke(main, args)
    monkeypatch.undo()
    assert result.exit_code == 2, result.output
    assert_one_error(result.stderr, target_of(args), FAULTS[code])
    assert list(out.iterdir()) == []
    assert digests(inputs.values()) == before


# -- real faults ------------------------------------------------------------------------------


def test_a_parent_that_is_a_file(inputs, tmp_path):
    blocker = tmp_path / "notes.txt"
    blocker.write_text("keep me\n")
    for args in commands(inputs, blocker / "deeper" / "x.h5").values():
        result = CliRunner().invoke(main, args)
        assert result.exit_code == 2, result.output
        line = assert_one_error(result.stderr, target_of(args))
        assert f"{blocker} is a file, not a folder" in line
    assert blocker.read_text() == "keep me\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_report_into_a_file(inputs, tmp_path):
    blocker = tmp_path / "rep"
    blocker.write_text("not a folder\n")
    result = CliRunner().invoke(main, ["report", str(inputs["run"]), "-o", str(blocker)])
    assert result.exit_code == 2, result.output
    line = assert_one_error(result.stderr, str(blocker))
    assert f"{blocker} is a file, not a folder" in line
    assert blocker.read_text() == "not a folder\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def _named(folder: Path, size: int, suffix: str) -> Path:
    """``folder/ééé…x{suffix}``, a name of ``size`` bytes in UTF-8."""
    room = size - len(suffix.encode())
    name = "é" * (room // 2) + "x" * (room % 2) + suffix
    assert len(name.encode()) == size
    return folder / name


@pytest.mark.parametrize("kind", ["json", "synth", "convert"])
def test_a_name_near_the_255_byte_limit(inputs, tmp_path, kind):
    """255 bytes is written (the .part name is shortened to fit); 256 is refused at once."""
    suffix = ".json" if kind == "json" else ".h5"
    # synth writes NAME.truth.json beside NAME.h5: that name must fit too
    size = 255 - len(".truth.json") + len(".h5") if kind == "synth" else 255
    args = commands(inputs, _named(tmp_path, size, suffix).with_suffix(".h5"))[kind]
    if kind == "json":
        args[-1] = str(_named(tmp_path, size, suffix))
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, result.output
    assert Path(target_of(args)).exists()
    assert not list(tmp_path.glob(".*.part"))
    for p in tmp_path.iterdir():
        p.unlink()

    too_long = _named(tmp_path, 256, suffix)
    args = commands(inputs, too_long.with_suffix(".h5"))[kind]
    if kind == "json":
        args[-1] = str(too_long)
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 2
    assert_one_error(result.stderr, target_of(args), "at most 255", "shorter name")
    assert list(tmp_path.iterdir()) == []


def test_synth_leaves_nothing_when_the_truth_file_cannot_be_written(tmp_path):
    run = _named(tmp_path, 250, ".h5")  # fits; its NAME.truth.json (258 bytes) does not
    result = CliRunner().invoke(main, ["synth", "grc-rated", "-o", str(run), "--seconds", "5"])
    assert result.exit_code == 2
    assert list(tmp_path.iterdir()) == []


def test_a_folder_name_over_255_bytes(inputs, tmp_path):
    folder = tmp_path / ("d" * 256)
    for args in commands(inputs, folder / "x.h5").values():
        result = CliRunner().invoke(main, args)
        assert result.exit_code == 2
        assert_one_error(result.stderr, target_of(args), "the folder name", "at most 255")
    assert list(tmp_path.iterdir()) == []


def test_an_output_that_is_a_folder(inputs, tmp_path):
    folder = tmp_path / "x.json"
    folder.mkdir()
    result = CliRunner().invoke(
        main, ["compare", str(inputs["run"]), str(inputs["run"]), "--csv", str(folder)]
    )
    assert result.exit_code == 2
    assert "Error: " in result.stderr and ".part" not in result.stderr
    assert list(folder.iterdir()) == []


@pytest.mark.skipif(not hasattr(os, "geteuid"), reason="POSIX permissions")
def test_a_folder_the_user_may_not_write(inputs):
    prefix: tuple[str, ...] = ()
    if os.geteuid() == 0:  # root writes anywhere: be somebody else
        if shutil.which("setpriv") is None:
            pytest.skip("needs setpriv to drop root")
        prefix = ("setpriv", "--reuid=65534", "--regid=65534", "--clear-groups")
    # pytest's folders are private to their owner: this test's must be readable by all
    base = Path(tempfile.mkdtemp(prefix="orbitsr-faults-"))
    try:
        os.chmod(base, 0o755)
        mine = {k: Path(shutil.copy(v, base / v.name)) for k, v in inputs.items()}
        for p in mine.values():
            os.chmod(p, 0o644)
        ro = base / "ro"
        ro.mkdir()
        os.chmod(ro, 0o555)
        env = {**os.environ, "HOME": str(base)}
        for args in commands(mine, ro / "x.h5").values():
            out = cli(*args, prefix=prefix, env=env, cwd=base)
            assert out.returncode == 2, out.stderr
            assert_one_error(out.stderr, target_of(args), "permission denied", str(ro))
        assert list(ro.iterdir()) == []
    finally:
        shutil.rmtree(base)


def _can_mount() -> bool:
    if shutil.which("unshare") is None:
        return False
    probe = subprocess.run(
        ["unshare", "-m", "bash", "-c", "mount -t tmpfs -o size=16k none /mnt"],
        capture_output=True,
    )
    return probe.returncode == 0


needs_mount = pytest.mark.skipif(not _can_mount(), reason="needs unshare -m and mount (root)")

MOUNTED = """set -u
d="$1"; opts="$2"; shift 2
mount -t tmpfs -o "$opts" none "$d" || exit 99
if [ -n "${FILL:-}" ]; then cat /dev/zero > "$d/$FILL" 2>/dev/null; fi
"$@"; rc=$?
echo "LEFT:$(ls -A "$d" | tr '\\n' ' ')"
exit $rc
"""


def in_tmpfs(folder: Path, opts: str, *args: str, fill: str = "") -> subprocess.CompletedProcess:
    """Run orbitsr with ``folder`` a fresh tmpfs (mounted with ``opts``), seen by it alone.

    ``fill``: the name of a file that fills the disk before orbitsr runs.
    """
    return cli(
        *args,
        prefix=("unshare", "-m", "bash", "-c", MOUNTED, "sh", str(folder), opts),
        env={**os.environ, "FILL": fill},
    )


@needs_mount
@pytest.mark.parametrize("kind", ["json", "synth", "convert"])
def test_a_full_disk(inputs, tmp_path, kind):
    disk = tmp_path / "disk"
    disk.mkdir()
    args = commands(inputs, disk / "x.h5")[kind]
    before = digests(inputs.values())
    for opts, fill, left in (("size=8k", "", "LEFT:"), ("size=64k", "full", "LEFT:full")):
        # 8 KiB holds no run file; a disk filled to the last byte holds nothing
        if kind == "json" and not fill:
            continue  # inspect's JSON fits in 8 KiB
        out = in_tmpfs(disk, opts, *args, fill=fill)
        assert out.returncode == 2, (out.stdout, out.stderr)
        assert_one_error(out.stderr, target_of(args), "no space left")
        assert out.stdout.strip().endswith(left), out.stdout
    assert digests(inputs.values()) == before


@needs_mount
@pytest.mark.parametrize("kind", ["json", "synth", "convert"])
def test_a_read_only_disk(inputs, tmp_path, kind):
    disk = tmp_path / "disk"
    disk.mkdir()
    args = commands(inputs, disk / "x.h5")[kind]
    out = in_tmpfs(disk, "ro", *args)
    assert out.returncode == 2, (out.stdout, out.stderr)
    assert_one_error(out.stderr, target_of(args), "read-only file system")
    assert out.stdout.strip().endswith("LEFT:"), out.stdout


# -- a file-size limit (issue 19 item 9) -----------------------------------------------------


@pytest.mark.parametrize("kind", ["synth", "convert"])
def test_a_file_size_limit_during_an_hdf5_write(inputs, tmp_path, kind):
    """ulimit -f: SIGXFSZ is ignored, the write fails with EFBIG: one line, no crash, no file."""
    target = tmp_path / "x.h5"
    args = commands(inputs, target)[kind]
    if kind == "synth":
        args = ["synth", "grc-rated", "-o", str(target), "--seconds", "600"]
    before = digests(inputs.values())
    # 20 blocks of 1 KiB: less than either run file
    script = 'ulimit -f 20; trap "" XFSZ; exec "$@"'
    plain = 'ulimit -f 20; trap - XFSZ; exec "$@"'  # SIGXFSZ at its default: kills unless ignored
    for shell in (script, plain):
        out = cli(*args, prefix=("bash", "-c", shell, "sh"))
        assert out.returncode == 2, (out.returncode, out.stderr[-2000:])
        assert_one_error(out.stderr, str(target), "ulimit -f")
        assert list(tmp_path.iterdir()) == []
    assert digests(inputs.values()) == before


def test_an_output_that_appears_while_writing_is_left_alone(tmp_path):
    from orbitsr.io.atomic import TargetExistsError, atomic_path

    target = tmp_path / "out.json"
    with (
        pytest.raises(TargetExistsError, match="appeared while"),
        atomic_path(target, exclusive=True) as tmp,
    ):
        tmp.write_text("mine")
        target.write_text("theirs")  # another command, meanwhile
    assert target.read_text() == "theirs"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]


def test_two_synths_to_one_path_at_once_one_wins(tmp_path):
    import subprocess
    import sys

    out = tmp_path / "x.h5"
    cmd = [sys.executable, "-m", "orbitsr.cli", "synth", "grc-rated", "-o", str(out)]
    procs = [
        subprocess.Popen([*cmd, "--seconds", "60"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        for _ in range(2)
    ]
    errors = [p.communicate(timeout=120)[1].decode() for p in procs]
    codes = sorted(p.returncode for p in procs)
    assert codes == [0, 2], errors
    assert any("exists" in e or "appeared while" in e for e in errors)
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["x.h5", "x.truth.json"]
