"""One malformed mission per validation rule (tests/mission/bad/*.yaml).

Each fixture states its expected error on the first line, ``# expect: key.path: message``
(or ``# expect-start:`` when the tail comes from a third-party library, e.g. shapely's reason),
and marks the offending line with a trailing ``# <-``; files without a marker expect no line.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path

import pytest

from gcs_swarm.errors import MissionError
from gcs_swarm.mission.loader import load_mission

BAD_DIR = Path(__file__).parent / "bad"
REPO = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Expectation:
    path: str
    text: str  # the full expected str(MissionError), or its start
    exact: bool


def _expectation(file: Path) -> Expectation:
    rel = str(file.relative_to(REPO))
    lines = file.read_text(encoding="utf-8").splitlines()
    head = lines[0]
    exact = head.startswith("# expect: ")
    tail = head.removeprefix("# expect: ").removeprefix("# expect-start: ")
    assert tail != head, f"{file.name}: first line must be '# expect: ...'"
    marked = [n for n, line in enumerate(lines, start=1) if line.rstrip().endswith("# <-")]
    assert len(marked) <= 1, f"{file.name}: more than one '# <-' marker"
    where = f"{rel}:{marked[0]}" if marked else rel
    return Expectation(rel, f"{where}: {tail}", exact)


BAD_FILES = sorted(BAD_DIR.glob("*.yaml"))
EXPECTATIONS = [_expectation(f) for f in BAD_FILES]
IDS = [f.stem for f in BAD_FILES]


def _matches(message: str, expected: Expectation) -> bool:
    return message == expected.text if expected.exact else message.startswith(expected.text)


def test_there_is_a_fixture_per_rule() -> None:
    assert len(BAD_FILES) >= 60


@pytest.mark.parametrize("expected", EXPECTATIONS, ids=IDS)
def test_bad_mission_message(expected: Expectation, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(REPO)  # messages name the file as given: a repo-relative path
    with pytest.raises(MissionError) as info:
        load_mission(expected.path)
    assert _matches(str(info.value), expected), f"\n got: {info.value}\nwant: {expected.text}"


def _one_line(text: str) -> str:
    # Terminal-width wrapping may split the message; compare the words.
    return " ".join(text.split())


@pytest.mark.parametrize("expected", EXPECTATIONS, ids=IDS)
def test_check_command_reports_and_exits_2(
    expected: Expectation, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    cli = pytest.importorskip("gcs_swarm.cli", reason="cli not yet available")
    monkeypatch.chdir(REPO)
    rc = cli.main(["check", expected.path])
    captured = capsys.readouterr()
    assert rc == 2
    assert "Traceback" not in captured.out + captured.err
    assert _one_line(expected.text) in _one_line(captured.err), (
        f"\nstderr: {captured.err}\n  want: {expected.text}"
    )


# A process per file costs ~1.7 s here (the app imports matplotlib and scipy), so the real
# subprocess runs on one fixture of each kind of failure; the in-process test covers them all.
SUBPROCESS_SAMPLE = [
    "yaml-syntax-error",
    "duplicate-key",
    "unknown-key-typo",
    "sweep-speed-condition-26",
    "polygon-self-intersecting",
    "empty-file",
    "survey-lat-lon-swapped",
]


@pytest.mark.parametrize("stem", SUBPROCESS_SAMPLE)
def test_check_subprocess_exit_2_no_traceback(stem: str) -> None:
    pytest.importorskip("gcs_swarm.cli", reason="cli not yet available")
    expected = EXPECTATIONS[IDS.index(stem)]
    proc = subprocess.run(
        [sys.executable, "-m", "gcs_swarm.cli", "check", expected.path],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stdout + proc.stderr
    assert _one_line(expected.text) in _one_line(proc.stderr)


def test_missing_file(tmp_path: Path) -> None:
    missing = tmp_path / "nope.yaml"
    with pytest.raises(MissionError) as info:
        load_mission(missing)
    assert str(info.value) == f"{missing}: file not found"


def test_directory_is_not_a_mission(tmp_path: Path) -> None:
    with pytest.raises(MissionError) as info:
        load_mission(tmp_path)
    assert str(info.value) == f"{tmp_path}: is a directory, not a mission file"


def test_binary_file_is_not_utf8(tmp_path: Path) -> None:
    binary = tmp_path / "image.yaml"
    binary.write_bytes(b"name: x\n\xff\xfe\x00junk")
    with pytest.raises(MissionError) as info:
        load_mission(binary)
    assert str(info.value) == f"{binary}:2: not UTF-8 text"


def test_a_named_pipe_is_refused_not_read(tmp_path: Path) -> None:
    """Reading a FIFO nobody writes to would hang `check` for ever (pytest-timeout's bound)."""
    fifo = tmp_path / "mission.yaml"
    os.mkfifo(fifo)
    with pytest.raises(MissionError) as info:
        load_mission(fifo)
    assert str(info.value) == (f"{fifo}: is a named pipe (FIFO), not a regular file: give the "
                               "mission file itself")


def _survey_with_boundary_file(tmp_path: Path, boundary: str) -> Path:
    """A copy of a valid survey fixture whose field comes from ``boundary`` (beside it)."""
    text = (BAD_DIR / "survey-exclusion-one-vertex.yaml").read_text().split("\n", 1)[1]
    head, _, tail = text.partition("    field:\n")
    tail = tail.split("    exclusions:\n", 1)[1].split("\n", 1)[1]  # field and zone out
    mission = tmp_path / "m.yaml"
    mission.write_text(f"{head}    field: {{file: {boundary}}}\n{tail}")
    return mission


def test_a_kmz_zip_bomb_stops_at_the_size_limit(tmp_path: Path) -> None:
    """60 MB of KML compressed to ~60 kB: decompression stops at the 50 MB limit, with a
    message, instead of taking the memory."""
    with zipfile.ZipFile(tmp_path / "field.kmz", "w", zipfile.ZIP_DEFLATED) as kmz:
        kmz.writestr("doc.kml", b"<kml>" + b" " * 60_000_000 + b"</kml>")
    assert (tmp_path / "field.kmz").stat().st_size < 1_000_000
    with pytest.raises(MissionError) as info:
        load_mission(_survey_with_boundary_file(tmp_path, "field.kmz"))
    assert str(info.value).endswith(
        "field.kmz: the KML inside the KMZ is too large for a field boundary (> 50 MB)")


def test_deeply_nested_geojson_is_refused(tmp_path: Path) -> None:
    (tmp_path / "field.geojson").write_text('{"a": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(MissionError) as info:
        load_mission(_survey_with_boundary_file(tmp_path, "field.geojson"))
    assert str(info.value).endswith("field.geojson: JSON nested too deeply for a boundary file")


def test_check_subprocess_missing_file(tmp_path: Path) -> None:
    pytest.importorskip("gcs_swarm.cli", reason="cli not yet available")
    exe = shutil.which("gcs-swarm")
    command = [exe] if exe else [sys.executable, "-m", "gcs_swarm.cli"]
    missing = tmp_path / "nope.yaml"
    proc = subprocess.run(
        [*command, "check", str(missing)], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stdout + proc.stderr
    assert f"{missing}: file not found" in _one_line(proc.stderr)
