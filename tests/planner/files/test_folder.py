"""The plan folder's one reader and writer (planner/files/folder.py): what it reads it reads once, what it
writes it writes as one batch, and no other module of the product opens a file itself."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import pytest

from planner.files.folder import PlanFolder, PlanFolderError

ROOT = Path(__file__).resolve().parents[3]
PACKAGES = ("planner", "mission", "flightsim", "cmpio", "executors")

# What opens, reads, writes or hashes a file: the primitives only planner/files/folder.py may call for a run
# folder. Functions (called by their name, as the code imports them) and methods of a path or of `os`.
FILE_FUNCTIONS = {
    "open",
    "read_regular_bytes",
    "write_bytes_atomic",
    "write_text_atomic",
    "write_json_atomic",
    "write_many_atomic",
    "record_step",
    "read_manifest",
    "step_outputs",
    "file_sha256",
}
FILE_METHODS = {"open", "read_bytes", "read_text", "write_bytes", "write_text", "fdopen"}
NOT_FILES = {"Journal"}  # Journal.open: the Monte Carlo journal's constructor (it reads through the folder)

# (module, call) -> why it may: the folder's own machinery, or a file that is not one of a run folder's.
ALLOWED = {
    ("planner/files/folder.py", "*"): "the plan folder's one reader and writer",
    ("planner/files/safe_read.py", "*"): "the reading rules (regular files, size limits) the folder applies",
    ("planner/files/atomic.py", "*"): "the atomic writes the folder makes",
    ("planner/files/run_manifest.py", "*"): "manifest.json's format, called only by the folder",
    ("planner/world/scenario.py", "read_regular_bytes"): "a scenario file anywhere (`cmpio plan SCENARIO`)",
    ("planner/world/dem.py", "read_regular_bytes"): "a DEM raster and the scenario that names it, anywhere",
    ("planner/world/dem.py", "open"): "rasterio.open of a DEM raster, anywhere",
    ("planner/world/geoid.py", "open"): "the geoid grid (EGM96), installed data",
    ("planner/files/disk_cache.py", "read_text"): "the user's cache folder ($CMPIO_CACHE_DIR), not a run folder",
    ("planner/files/disk_cache.py", "fdopen"): "the user's cache folder ($CMPIO_CACHE_DIR), not a run folder",
    ("planner/world/scenario_keys.py", "read_text"): "the documentation page it regenerates (docs/)",
    ("planner/world/scenario_keys.py", "write_text"): "the documentation page it regenerates (docs/)",
    ("flightsim/jsbsim_model.py", "open"): "os.devnull, to silence JSBSim",
    ("flightsim/groundstation/link.py", "open"): "a live tlog, appended packet by packet while vehicles fly",
    ("flightsim/groundstation/onboard.py", "read_text"): "the Lua template, a package resource",
    ("flightsim/groundstation/execute.py", "read_text"): "the user's --links file",
    ("flightsim/ardupilot/worker.py", "write_text"): "SITL's own instance folder (its parameter overrides)",
    ("flightsim/ardupilot/worker.py", "open"): "SITL's own instance folder (its stdout)",
    ("cmpio/cli.py", "read_text"): "/proc/self/stat, the process's start time",
}


def _calls(tree: ast.AST):
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        if isinstance(f, ast.Name) and f.id in FILE_FUNCTIONS:
            yield f.id, node.lineno
        elif (
            isinstance(f, ast.Attribute)
            and f.attr in FILE_METHODS
            and not (isinstance(f.value, ast.Name) and f.value.id in NOT_FILES)
        ):
            yield f.attr, node.lineno


def test_no_module_but_the_plan_folder_opens_files_itself():
    offenders = []
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            for name, line in _calls(ast.parse(path.read_text(encoding="utf-8"))):
                if (rel, "*") not in ALLOWED and (rel, name) not in ALLOWED:
                    offenders.append(f"{rel}:{line}: {name}()")
    assert not offenders, "read and write run folders through planner/files/folder.py PlanFolder:\n" + "\n".join(
        offenders
    )


def test_the_rule_can_fail(tmp_path):
    """The scan above sees a direct read (so an empty offender list means something)."""
    tree = ast.parse("from pathlib import Path\nPath('x/plan.json').read_bytes()\nopen('y')\n")
    assert [n for n, _ in _calls(tree)] == ["read_bytes", "open"]


def test_the_manifest_module_is_called_by_the_folder_only():
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            if rel in ("planner/files/folder.py", "planner/files/run_manifest.py"):
                continue
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.ImportFrom) and node.module == "planner.files.run_manifest":
                    names = {a.name for a in node.names}
                    assert names <= {"MANIFEST_NAME", "ManifestError"}, f"{rel}: imports {sorted(names)}"


def test_a_file_is_read_once_and_forgotten_when_written(tmp_path):
    (tmp_path / "a.json").write_text('{"x": 1}')
    folder = PlanFolder(tmp_path)
    assert folder.json("a.json") == {"x": 1}
    (tmp_path / "a.json").write_text('{"x": 2}')  # changed behind its back: the bytes read are kept
    assert folder.json("a.json") == {"x": 1}
    folder.write([("a.json", b'{"x": 3}')])
    assert folder.json("a.json") == {"x": 3}


def test_errors_are_one_line_of_the_callers_class(tmp_path):
    class MyError(Exception):
        pass

    folder = PlanFolder(tmp_path, MyError)
    with pytest.raises(MyError, match=r"plan.json: no such file; run `cmpio plan` first"):
        folder.plan()
    (tmp_path / "plan.json").write_text(json.dumps({"format": "x"}))
    with pytest.raises(MyError, match=r"plan.json: format: expected 'cmpio-plan'"):
        folder.plan()
    with pytest.raises(PlanFolderError, match="no such mission file"):
        PlanFolder(tmp_path).read("UAV1.waypoints", "mission")


def test_a_sub_folder_is_replaced_in_one_rename_the_old_one_removed_after(tmp_path):
    folder = PlanFolder(tmp_path)
    (tmp_path / "ardupilot").mkdir()
    (tmp_path / "ardupilot" / "old.tlog").write_bytes(b"old")
    staged = tmp_path / ".ardupilot-new-1"
    staged.mkdir()
    (staged / "flight.json").write_text("{}")
    assert folder.replace_folder("ardupilot", staged) == tmp_path / "ardupilot"
    assert sorted(p.name for p in (tmp_path / "ardupilot").iterdir()) == ["flight.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ardupilot"]  # nothing staged or old left


def test_a_failed_replacement_puts_the_last_folder_back(tmp_path):
    folder = PlanFolder(tmp_path)
    (tmp_path / "ardupilot").mkdir()
    (tmp_path / "ardupilot" / "flight.json").write_text("last")
    with pytest.raises(OSError):
        folder.replace_folder("ardupilot", tmp_path / ".ardupilot-new-missing")
    assert (tmp_path / "ardupilot" / "flight.json").read_text() == "last"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ardupilot"]


# ------------------------------------------------------------ what a kill -9 mid-swap leaves, cleaned under the lock


@pytest.fixture
def locked():
    """`PlanFolder.lock` as a command takes it, the locks let go after the test (the process lives on)."""
    import os

    from planner.files.folder import LOCKED

    def lock(path: Path) -> None:
        PlanFolder(path).lock()

    yield lock
    for fd in LOCKED.values():
        os.close(fd)
    LOCKED.clear()


def _result(path: Path, tag: str) -> Path:
    path.mkdir()
    (path / "flight.json").write_text(tag)
    (path / "UAV1.tlog").write_text(tag)
    return path


def _tree(d: Path) -> dict[str, str]:
    return {
        str(p.relative_to(d)): p.read_text() for p in sorted(d.rglob("*")) if p.is_file() and p.name != ".cmpio.lock"
    }


DEAD = 2**22 + 1  # above Linux's pid_max: the pid of no live process


def test_a_new_folder_never_put_in_place_is_removed_and_the_last_one_kept(tmp_path, locked):
    _result(tmp_path / "ardupilot", "last")
    _result(tmp_path / f".ardupilot-new-{DEAD}-k2j4_x9q", "new, half")
    _result(tmp_path / ".ardupilot-new-abcd1234", "an earlier cmpio's, without a pid")
    locked(tmp_path)
    assert _tree(tmp_path) == {"ardupilot/UAV1.tlog": "last", "ardupilot/flight.json": "last"}


def test_the_last_folder_moved_aside_before_the_new_one_was_in_place_is_put_back(tmp_path, locked):
    """The kill between the two renames: DIR/ardupilot/ missing, the last one whole under its -old- name.
    It is restored, not removed; the new one (never recorded) goes."""
    _result(tmp_path / f".ardupilot-old-{DEAD}", "last")
    _result(tmp_path / f".ardupilot-new-{DEAD}-k2j4_x9q", "new")
    assert PlanFolder(tmp_path).clean_staging() == [
        f".ardupilot-new-{DEAD}-k2j4_x9q",
        f".ardupilot-old-{DEAD} -> ardupilot",
    ]
    assert _tree(tmp_path) == {"ardupilot/UAV1.tlog": "last", "ardupilot/flight.json": "last"}


def test_the_last_folder_left_after_the_new_one_was_in_place_is_removed(tmp_path, locked):
    _result(tmp_path / "ardupilot", "new")
    _result(tmp_path / f".ardupilot-old-{DEAD}", "last")
    (_result(tmp_path / f".ardupilot-del-{DEAD}", "older") / "flight.json").unlink()  # its removal cut short
    locked(tmp_path)
    assert _tree(tmp_path) == {"ardupilot/UAV1.tlog": "new", "ardupilot/flight.json": "new"}


def test_staging_is_cleaned_only_under_the_lock_and_never_a_live_swap_or_a_look_alike(tmp_path, locked):
    import os

    ours = _result(tmp_path / f".ardupilot-new-{os.getpid()}-k2j4_x9q", "ours, being filled")
    _result(tmp_path / f".ardupilot-old-{DEAD}", "last")
    (tmp_path / ".notes-old-x").mkdir()  # not a staging name
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / f".elsewhere-new-{DEAD}-k2j4_x9q").symlink_to(tmp_path / "elsewhere")  # a link: not followed
    other = _result(tmp_path / "other", "another folder's")
    (tmp_path / "held").mkdir()
    _result(tmp_path / "held" / f".ardupilot-old-{DEAD}", "last")
    PlanFolder(tmp_path / "held").lock()  # another command holds `held`
    before = _tree(tmp_path / "held")
    import subprocess
    import sys

    code = "import sys; from planner.files.folder import PlanFolder; PlanFolder(sys.argv[1]).lock()"
    run = subprocess.run([sys.executable, "-c", code, str(tmp_path / "held")], capture_output=True, text=True, cwd=ROOT)
    assert run.returncode != 0 and "in use by" in run.stderr
    assert _tree(tmp_path / "held") == before  # refused the lock: nothing touched
    locked(tmp_path)
    assert ours.is_dir() and other.is_dir() and (tmp_path / ".notes-old-x").is_dir()
    assert (tmp_path / f".elsewhere-new-{DEAD}-k2j4_x9q").is_symlink() and (tmp_path / "elsewhere").is_dir()
    assert (tmp_path / "ardupilot" / "flight.json").read_text() == "last"


KILLER = """
import os, shutil, signal, sys
from pathlib import Path
from planner.files.folder import PlanFolder

d, kill_at = Path(sys.argv[1]), int(sys.argv[2])
calls = [0]

def counted(f, mid=None):
    def call(*args, **kw):
        calls[0] += 1
        if calls[0] == kill_at:
            if mid is not None:
                mid(*args)
            os.kill(os.getpid(), signal.SIGKILL)
        return f(*args, **kw)
    return call

Path.rename = counted(Path.rename)
shutil.rmtree = counted(shutil.rmtree, mid=lambda p, *a: next(Path(p).iterdir()).unlink())  # cut short
folder = PlanFolder(d)
staged = folder.stage_folder("ardupilot")
for name in ("flight.json", "UAV1.tlog"):
    (staged / name).write_text("new")
folder.replace_folder("ardupilot", staged)
"""


@pytest.mark.parametrize("kill_at", [1, 2, 3, 4, 0])
def test_kill_9_at_each_step_of_a_swap_then_the_next_locked_command_leaves_one_whole_result(tmp_path, locked, kill_at):
    """A real kill -9 before each rename of `replace_folder` (last aside, new in place, last to -del-) and
    inside the last one's removal (0: not killed). The next command that takes the lock finds the last
    result or the new one, whole, and no staging folder."""
    import subprocess
    import sys

    _result(tmp_path / "ardupilot", "last")
    run = subprocess.run([sys.executable, "-c", KILLER, str(tmp_path), str(kill_at)], cwd=ROOT, capture_output=True)
    assert run.returncode == (-9 if kill_at else 0), run.stderr
    left = sorted(p.name.split("-")[1] if p.name.startswith(".") else p.name for p in tmp_path.iterdir())
    assert left == {1: ["ardupilot", "new"], 2: ["new", "old"], 3: ["ardupilot", "old"], 4: ["ardupilot", "del"]}.get(
        kill_at, ["ardupilot"]
    )  # what the kill left, before the next command
    locked(tmp_path)
    expected = "last" if kill_at in (1, 2) else "new"
    assert _tree(tmp_path) == {"ardupilot/UAV1.tlog": expected, "ardupilot/flight.json": expected}


def test_temporary_files_of_a_killed_replay_of_a_sub_flight_are_removed_and_links_not_followed(tmp_path, locked):
    """`cmpio replay --flight ardupilot|executions/<time>` writes into that folder under DIR's lock: a
    kill there leaves its `.NAME.*.tmp` files beside the flight's. A planted figures link is not followed."""
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / ".keep.abc12345.tmp").write_text("not the folder's")
    d = tmp_path / "run"
    flights = [d / "ardupilot", d / "executions" / "20300501T063000Z"]
    for f in flights:
        (f / "figures").mkdir(parents=True)
        (f / "flight.json").write_text("{}")
        (f / ".replay.rrd.abc12345.tmp").write_text("half")
        (f / "figures" / ".map.png.abc12345.tmp").write_text("half")
    (d / "figures").symlink_to(outside)
    locked(d)
    assert _tree(d) == {"ardupilot/flight.json": "{}", "executions/20300501T063000Z/flight.json": "{}"}
    assert (outside / ".keep.abc12345.tmp").exists()


@pytest.mark.parametrize("kill_at", [1, 0])
def test_kill_9_of_a_first_swap_leaves_no_folder_or_the_new_one_and_nothing_staged(tmp_path, locked, kill_at):
    """Without a last DIR/ardupilot/ the swap is one rename: killed before it, the next command finds no
    folder (none was ever complete) and no staging; else the new one."""
    import subprocess
    import sys

    run = subprocess.run([sys.executable, "-c", KILLER, str(tmp_path), str(kill_at)], cwd=ROOT, capture_output=True)
    assert run.returncode == (-9 if kill_at else 0), run.stderr
    assert any(p.name.startswith(".ardupilot-new-") for p in tmp_path.iterdir()) == bool(kill_at)
    locked(tmp_path)
    expected = {} if kill_at else {"ardupilot/UAV1.tlog": "new", "ardupilot/flight.json": "new"}
    assert _tree(tmp_path) == expected
    assert sorted(p.name for p in tmp_path.iterdir()) == [".cmpio.lock", *(["ardupilot"] if not kill_at else [])]
