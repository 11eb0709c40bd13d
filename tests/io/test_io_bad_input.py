"""Every bad input of issue 2: a one-line CrowdscanError naming file/topic/index/value,
and the same line from ``crowdscan info`` with exit code 2 and no traceback."""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from io_helpers import write_raw_ros2

from crowdscan.cli import main
from crowdscan.errors import ConfigError, CrowdscanError, InputError
from crowdscan.io import rosbag
from crowdscan.io.rosbag import open_recording

S = 10**9


Msgs = list[tuple[str, int, dict[str, object]]]


def scans(topic: str, stamps: list[int], **over: object) -> Msgs:
    return [(topic, t, dict(over)) for t in stamps]


def toml(tmp: Path, text: str) -> Path:
    p = tmp / "scanners.toml"
    p.write_text(text)
    return p


# each case builds (recording path, extra CLI args / open_recording kwargs) in tmp_path
Case = Callable[[Path, Path], tuple[Path, list[str], dict[str, object]]]


def _missing(tmp: Path, demo: Path) -> tuple[Path, list[str], dict[str, object]]:
    return tmp / "nope.bag", [], {}


def _not_a_bag(tmp: Path, demo: Path) -> tuple[Path, list[str], dict[str, object]]:
    p = tmp / "notes.bag"
    p.write_text("just some text\n")
    return p, [], {}


def _folder_no_metadata(tmp: Path, demo: Path) -> tuple[Path, list[str], dict[str, object]]:
    p = tmp / "folder"
    p.mkdir()
    return p, [], {}


def _truncated(tmp: Path, demo: Path) -> tuple[Path, list[str], dict[str, object]]:
    data = demo.read_bytes()
    p = tmp / "half.bag"
    p.write_bytes(data[: len(data) // 2])
    return p, [], {}


def _truncated_mcap(tmp: Path, demo: Path) -> tuple[Path, list[str], dict[str, object]]:
    folder = write_raw_ros2(tmp / "bag", scans("/scan_0", [S + i * S // 10 for i in range(50)]))
    (mcap,) = folder.glob("*.mcap")
    data = mcap.read_bytes()
    p = tmp / "half.mcap"
    p.write_bytes(data[: len(data) // 2])
    return p, [], {}


def _no_laserscan(tmp: Path, demo: Path) -> tuple[Path, list[str], dict[str, object]]:
    return write_raw_ros2(tmp / "bag", [], other_topics=True), [], {}


def _topic_missing(tmp: Path, demo: Path) -> tuple[Path, list[str], dict[str, object]]:
    return demo, ["--topic", "/front_scan"], {"topics": ["/front_scan"]}


def _topic_not_laserscan(tmp: Path, demo: Path) -> tuple[Path, list[str], dict[str, object]]:
    p = write_raw_ros2(tmp / "bag", scans("/scan_0", [S]), other_topics=True)
    return p, ["--topic", "/chatter"], {"topics": ["/chatter"]}


def _beam_count(tmp: Path, demo: Path) -> tuple[Path, list[str], dict[str, object]]:
    msgs = scans("/scan_0", [S, 2 * S]) + scans("/scan_0", [3 * S], ranges=np.ones(11))
    return write_raw_ros2(tmp / "bag", msgs), [], {}


def _increment_zero_first(tmp: Path, demo: Path) -> tuple[Path, list[str], dict[str, object]]:
    return write_raw_ros2(tmp / "bag", scans("/scan_0", [S], angle_increment=0.0)), [], {}


def _increment_zero_later(tmp: Path, demo: Path) -> tuple[Path, list[str], dict[str, object]]:
    msgs = scans("/scan_0", [S]) + scans("/scan_0", [2 * S], angle_increment=0.0)
    return write_raw_ros2(tmp / "bag", msgs), [], {}


def _nan_angle_first(tmp: Path, demo: Path) -> tuple[Path, list[str], dict[str, object]]:
    return write_raw_ros2(tmp / "bag", scans("/scan_0", [S], angle_min=float("nan"))), [], {}


def _inf_angle_later(tmp: Path, demo: Path) -> tuple[Path, list[str], dict[str, object]]:
    msgs = scans("/scan_0", [S, 2 * S]) + scans("/scan_0", [3 * S], angle_max=float("inf"))
    return write_raw_ros2(tmp / "bag", msgs), [], {}


def _stamp_backwards(tmp: Path, demo: Path) -> tuple[Path, list[str], dict[str, object]]:
    # scan 3 is 1.9 s before scan 2: far beyond the 0.5 s reorder window
    stamps = [10 * S, 11 * S, 12 * S, 10 * S + S // 10, 13 * S]
    return write_raw_ros2(tmp / "bag", scans("/scan_0", stamps)), [], {}


def _two_scanners_no_pose(tmp: Path, demo: Path) -> tuple[Path, list[str], dict[str, object]]:
    msgs = scans("/scan_0", [S, 2 * S]) + scans("/scan_1", [S + 5, 2 * S + 5])
    return write_raw_ros2(tmp / "bag", msgs), [], {}


def _later(**over: object) -> Case:
    """Two good scans, then one with ``over``: the error of the reader's later scans."""
    def case(tmp: Path, demo: Path) -> tuple[Path, list[str], dict[str, object]]:
        msgs = scans("/scan_0", [S, 2 * S]) + scans("/scan_0", [3 * S], **over)
        return write_raw_ros2(tmp / "bag", msgs), [], {}
    return case


def _first(**over: object) -> Case:
    def case(tmp: Path, demo: Path) -> tuple[Path, list[str], dict[str, object]]:
        return write_raw_ros2(tmp / "bag", scans("/scan_0", [S, 2 * S], **over)), [], {}
    return case


def _two(tmp: Path) -> Path:
    msgs = scans("/scan_0", [S, 2 * S]) + scans("/scan_1", [S + 5, 2 * S + 5])
    return write_raw_ros2(tmp / "bag", msgs)


def _toml_case(text: str) -> Case:
    def case(tmp: Path, demo: Path) -> tuple[Path, list[str], dict[str, object]]:
        t = toml(tmp, text)
        return _two(tmp), ["--scanners", str(t)], {"scanners_toml": t}
    return case


GOOD0 = '[[scanner]]\ntopic = "/scan_0"\nx = 0.0\ny = 0.0\nyaw = 0.0\n'
GOOD1 = '[[scanner]]\ntopic = "/scan_1"\nx = 1.0\ny = 2.0\nyaw = 0.5\n'

CASES: list[tuple[str, Case, type[CrowdscanError], str]] = [
    ("missing file", _missing, InputError, r"nope\.bag: no such file"),
    ("not a bag", _not_a_bag, InputError, r"notes\.bag: not a ROS bag"),
    ("folder without metadata", _folder_no_metadata, InputError,
     r"folder: not a ROS bag: folder without metadata\.yaml"),
    ("truncated bag", _truncated, InputError, r"half\.bag: cannot read recording \(truncated"),
    ("truncated mcap", _truncated_mcap, InputError, r"half\.mcap: cannot read recording"),
    ("no LaserScan topic", _no_laserscan, InputError,
     r"bag: no sensor_msgs/LaserScan topic \(topics: /chatter\)"),
    ("asked-for topic missing", _topic_missing, InputError,
     r"demo_stationary_simple_environment\.bag: topic /front_scan: not in the recording "
     r"\(LaserScan topics: /scan\)"),
    ("asked-for topic not a LaserScan", _topic_not_laserscan, InputError,
     r"topic /chatter: is std_msgs/msg/String, not sensor_msgs/LaserScan"),
    ("beam count changes", _beam_count, InputError,
     r"bag: topic /scan_0: scan 2: beam count changed from 10 to 11"),
    ("angle_increment 0 first", _increment_zero_first, InputError,
     r"topic /scan_0: scan 0: angle_increment is 0"),
    ("angle_increment 0 later", _increment_zero_later, InputError,
     r"topic /scan_0: scan 1: angle_increment is 0"),
    ("NaN angle first", _nan_angle_first, InputError, r"topic /scan_0: scan 0: angle_min is nan"),
    ("Inf angle later", _inf_angle_later, InputError,
     r"topic /scan_0: scan 2: non-finite angle: .*angle_max=inf"),
    ("malformed first message", _first(raw=bytes(12)), InputError,
     r"bag: topic /scan_0: scan 0: malformed LaserScan message"),
    ("malformed later message", _later(raw=bytes(12)), InputError,
     r"bag: topic /scan_0: scan 2: malformed LaserScan message \(12 bytes\)"),
    ("no ranges", _first(ranges=np.zeros(0)), InputError,
     r"topic /scan_0: scan 0: no ranges \(len\(ranges\) is 0\)"),
    ("angle_min shifted later", _later(angle_min=-0.4), InputError,
     r"topic /scan_0: scan 2: beam angles changed from angle_min=-0\.5, angle_increment=0\.1"
     r"\d* to angle_min=-0\.4"),
    ("angle_increment changed later", _later(angle_increment=0.09), InputError,
     r"topic /scan_0: scan 2: beam angles changed .* angle_increment=0\.09"),
    ("frame_id changed later", _later(frame_id="other_link"), InputError,
     r"topic /scan_0: scan 2: header\.frame_id changed from 'scan_0_link' to 'other_link'"),
    ("stamp backwards", _stamp_backwards, InputError,
     r"topic /scan_0: scan 3: stamp 10\.100000 s goes back 1\.900000 s"),
    ("scanner pose missing (no poses)", _two_scanners_no_pose, InputError,
     r"bag: topic /scan_0: no pose for frame 'scan_0_link': 2 scanners"),
    ("toml misses a scanner", _toml_case(GOOD0), ConfigError,
     r"scanners\.toml: no \[\[scanner\]\] with topic '/scan_1'.*pose is missing"),
    ("toml unknown top key", _toml_case('fixed = "world"\n' + GOOD0 + GOOD1), ConfigError,
     r"scanners\.toml: unknown key 'fixed'"),
    ("toml unknown scanner key", _toml_case(GOOD0 + GOOD1 + "z = 1.0\n"), ConfigError,
     r"scanners\.toml: \[\[scanner\]\] 1: unknown key 'z'"),
    ("toml wrong type", _toml_case(GOOD0 + GOOD1.replace("x = 1.0", 'x = "1.0"')), ConfigError,
     r"scanners\.toml: \[\[scanner\]\] 1 \(/scan_1\): x = '1\.0': expected a number"),
    ("toml bool is not a number", _toml_case(GOOD0.replace("yaw = 0.0", "yaw = true") + GOOD1),
     ConfigError, r"\[\[scanner\]\] 0 \(/scan_0\): yaw = True: expected a number"),
    ("toml missing key", _toml_case(GOOD0.replace("y = 0.0\n", "") + GOOD1), ConfigError,
     r"\[\[scanner\]\] 0: missing key 'y'"),
    ("toml topic not in recording",
     _toml_case(GOOD0 + GOOD1 + GOOD1.replace("/scan_1", "/scan_9")), ConfigError,
     r"scanners\.toml: topic '/scan_9' is not a LaserScan topic of .*bag"),
    ("toml duplicate topic", _toml_case(GOOD0 + GOOD0), ConfigError,
     r"\[\[scanner\]\] 1: topic '/scan_0' appears twice"),
    ("toml fixed_frame wrong type", _toml_case("fixed_frame = 3\n" + GOOD0 + GOOD1), ConfigError,
     r"scanners\.toml: fixed_frame = 3: expected a non-empty string"),
    ("toml no scanners", _toml_case('fixed_frame = "map"\n'), ConfigError,
     r"scanners\.toml: expected one or more \[\[scanner\]\] tables"),
    ("toml bad syntax", _toml_case("[[scanner]\n"), ConfigError, r"scanners\.toml: not valid TOML"),
    ("toml missing", lambda tmp, demo: (_two(tmp), ["--scanners", str(tmp / "no.toml")],
                                        {"scanners_toml": tmp / "no.toml"}),
     InputError, r"no\.toml: no such file"),
]


#: the cases that read the real demo bag (../shared); the others make their own input
NEEDS_DEMO = {_truncated, _topic_missing}


def _demo_for(case: Case, request: pytest.FixtureRequest) -> Path:
    """The demo bag for the cases that read it (skips without ../shared); else a path never read."""
    if case in NEEDS_DEMO:
        return request.getfixturevalue("demo_bag")  # type: ignore[no-any-return]
    return Path("/nonexistent/demo.bag")


@pytest.mark.parametrize(("case", "kind", "match"), [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_bad_input_library(case: Case, kind: type[CrowdscanError], match: str, tmp_path: Path,
                           request: pytest.FixtureRequest) -> None:
    path, _, kwargs = case(tmp_path, _demo_for(case, request))
    with pytest.raises(kind, match=match) as info, \
            open_recording(path, **kwargs) as rec:  # type: ignore[arg-type]
        for _ in rec.scans():
            pass
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(("case", "kind", "match"), [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_bad_input_cli(case: Case, kind: type[CrowdscanError], match: str, tmp_path: Path,
                       request: pytest.FixtureRequest) -> None:
    path, args, _ = case(tmp_path, _demo_for(case, request))
    result = CliRunner().invoke(main, ["info", str(path), *args])
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("crowdscan: error: ")
    assert re.search(match, lines[0]), lines[0]
    assert "Traceback" not in result.output and result.stdout == ""


def test_unreadable_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A file this user may not read: one line naming it.  Root may read any file, so for
    root the permission check is made to answer as it does for anyone else."""
    p = tmp_path / "locked.bag"
    p.write_bytes(b"#ROSBAG V2.0\n" + bytes(100))
    p.chmod(0)
    if os.geteuid() == 0:
        real = os.access
        monkeypatch.setattr(rosbag.os, "access", lambda f, mode: (
            not mode & os.R_OK and real(f, mode)) if Path(f) == p else real(f, mode))
    with pytest.raises(InputError, match=r"locked\.bag: cannot read: permission denied"):
        open_recording(p)
    result = CliRunner().invoke(main, ["info", str(p)])   # click's own check says it first
    assert result.exit_code == 2 and result.stderr.count("\n") == 1
    assert re.search(r"locked\.bag'? (is not readable|: cannot read)", result.stderr)


def test_read_error_after_the_check(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The file passes the access check but the read fails (an I/O error, revoked access):
    the OSError is translated at the reader's boundary, naming the file."""
    p = tmp_path / "flaky.bag"
    p.write_bytes(b"#ROSBAG V2.0\n" + bytes(100))
    real_open = Path.open

    def failing_open(self: Path, *args: object, **kwargs: object) -> object:
        if self == p:
            raise OSError(5, "Input/output error")
        return real_open(self, *args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(Path, "open", failing_open)
    with pytest.raises(InputError, match=r"flaky\.bag: cannot read: Input/output error$"):
        open_recording(p)
    result = CliRunner().invoke(main, ["info", str(p)])
    assert result.exit_code == 2 and result.stderr.count("\n") == 1
    assert "flaky.bag: cannot read: Input/output error" in result.stderr


def test_reorder_within_window_and_duplicates(tmp_path: Path) -> None:
    # 0.1 s back (within the 0.5 s window) → reordered; exact repeat → dropped
    stamps = [10 * S, 11 * S, 11 * S - S // 10, 12 * S, 12 * S, 13 * S]
    path = write_raw_ros2(tmp_path / "bag", scans("/scan_0", stamps))
    with open_recording(path) as rec:
        got = [(s.stamp_ns, s.index) for s in rec.scans()]
        assert rec.reordered == {"/scan_0": 1}
        assert rec.duplicates == {"/scan_0": 1}
    assert got == [(10 * S, 0), (11 * S - S // 10, 2), (11 * S, 1), (12 * S, 3), (13 * S, 5)]
    # a zero window turns the same recording into an error
    with pytest.raises(InputError, match=r"scan 2: stamp 10\.900000 s goes back"), \
            open_recording(path, reorder_window_s=0.0) as rec:
        list(rec.scans())
    with pytest.raises(InputError, match="reorder_window_s"):
        open_recording(path, reorder_window_s=-1.0)


@pytest.mark.parametrize("seed", range(12))
def test_damaged_bag_gives_crowdscan_errors_only(seed: int, tmp_path: Path,
                                                 demo_bag: Path) -> None:
    """Bytes overwritten inside the chunks: either still readable or a one-line InputError."""
    rng = np.random.default_rng(seed)
    data = bytearray(demo_bag.read_bytes())
    start = int(rng.integers(5000, len(data) - 200_000))
    for k in range(int(rng.choice([1, 8, 200]))):
        data[start + k * 97 % 100_000] = int(rng.integers(256))
    path = tmp_path / "damaged.bag"
    path.write_bytes(bytes(data))
    try:
        with open_recording(path) as rec:
            for scan in rec.scans():
                assert scan.ranges.shape == (512,)
    except InputError as err:
        assert str(err).startswith(f"{path}: ") and "\n" not in str(err)
