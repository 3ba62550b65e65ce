"""sim-bridge CLI argument handling: clear errors, exit status 2, no traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

from sim_bridge.cli import build_parser, config_from_args, main
from sim_bridge.failures import parse_fail


def _config(*argv: str):  # type: ignore[no-untyped-def]
    return config_from_args(build_parser().parse_args(list(argv)))


def test_defaults_are_px4s() -> None:
    config = _config("--count", "4")
    assert config.origin == (47.397742, 8.545594, 488.0)
    assert config.spawn_enu_m == ((0, 0, 0), (3, 0, 0), (0, 3, 0), (3, 3, 0))
    assert config.ports.api_port(3) == 14583 and config.ports.remote_port(12) == 14549
    assert config.signing_key is None and config.speed == 1.0 and config.fdm == "rigid"


def test_all_options() -> None:
    config = _config(
        "--count",
        "3",
        "--speed",
        "10",
        "--fdm",
        "jsbsim",
        "--origin",
        "45.5,-73.6,30",
        "--spawn",
        "grid:5",
        "--gcs-mirror",
        "--signing-key",
        "ab" * 32,
        "--seed",
        "9",
        "--fail",
        "3:kill@21s",
        "--fail",
        "2:link-loss=30%@10s",
    )
    assert config.speed == 10 and config.fdm == "jsbsim" and config.gcs_mirror
    assert config.origin == (45.5, -73.6, 30.0) and config.seed == 9
    assert config.spawn_enu_m[2] == (0.0, 5.0, 0.0)
    assert config.signing_key is not None and config.signing_key.secret == b"\xab" * 32
    assert config.failures == (parse_fail("3:kill@21s"), parse_fail("2:link-loss=30%@10s"))


def test_spawn_files(tmp_path: Path) -> None:
    flat = tmp_path / "flat.yaml"
    flat.write_text("- [0, 0, 0]\n- [10, -2.5, 0]\n")
    nested = tmp_path / "nested.yaml"
    nested.write_text("vehicles:\n  - [1, 2, 0]\n  - [3, 4, 0]\n")
    assert _config("--count", "2", "--spawn", str(flat)).spawn_enu_m[1] == (10.0, -2.5, 0.0)
    assert _config("--count", "2", "--spawn", str(nested)).spawn_enu_m[0] == (1.0, 2.0, 0.0)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--count", "0"], "--count must be 1..254"),
        (["--count", "2", "--speed", "-1"], "--speed must be a positive"),
        (["--count", "2", "--origin", "47,8"], "expected LAT,LON,ALT"),
        (["--count", "2", "--origin", "147,8,0"], "out of range"),
        (["--count", "2", "--signing-key", "abcd"], "64 hex digits"),
        (["--count", "2", "--fail", "9:kill@1s"], "system id 9"),
        (["--count", "2", "--fail", "2:boom@1s"], "unknown kind"),
        (["--count", "2", "--spawn", "grid:-1"], "grid spacing"),
        (["--count", "2", "--spawn", "/nonexistent/spawn.yaml"], "cannot read file"),
    ],
)
def test_bad_arguments_exit_2_with_a_message(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("- [0, 0, 0]\n", "1 spawn points but --count 2"),
        ("- [0, 0]\n- [1, 1, 0]\n", "[0]: expected [x, y, z]"),
        ("vehicles:\n  - [0, 0, 0]\n  - [a, 0, 0]\n", "vehicles[1]: not numbers"),
        ("cars: []\n", "mapping with 'vehicles'"),
        ("[unclosed\n", "not valid YAML"),
    ],
)
def test_bad_spawn_files_name_the_file_and_entry(
    tmp_path: Path, text: str, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "spawn.yaml"
    path.write_text(text)
    assert main(["--count", "2", "--spawn", str(path)]) == 2
    err = capsys.readouterr().err
    assert message in err and str(path) in err and "Traceback" not in err
