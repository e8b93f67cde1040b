"""Which options each ``loomlab replay`` mode takes, checked before any file is read.

``_check_options`` is called on the parsed command line directly (no replay runs), so each
rule of docs/cli.md ("Outputs": options a mode does not take are refused, not ignored) and of
the option help is pinned quickly: the three modes (a recording PATH, ``--video``, ``--bag``),
the options each takes, the inputs given twice, the ranges, and what ``--out`` may be. The
exit status of ``--check`` is pinned on a 1 s synthetic recording.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest
import recording_stream as rs

from trials.cli import replay
from trials.cli.main import build_parser, main


def parse(*argv: str) -> argparse.Namespace:
    parser, commands = build_parser()
    replay.register(commands["replay"])
    return parser.parse_args(["replay", *argv])


def refused(*argv: str) -> str:
    with pytest.raises(ValueError) as info:
        replay._check_options(parse(*argv))
    return str(info.value)


def test_the_mode_follows_the_input(tmp_path: Path) -> None:
    """Pins: PATH is the recording mode, --video the footage mode, --bag the bag mode."""
    assert replay._check_options(parse("r.mcap")) == "recording"
    assert replay._check_options(parse("--video", "v.mp4")) == "video"
    out = str(tmp_path / "p.csv")
    assert replay._check_options(parse("--bag", "b.bag", "--out", out)) == "bag"


@pytest.mark.parametrize(("argv", "words"), [
    (("r.mcap", "--video", "v.mp4"), "give one of --video, a recording PATH, not several"),
    (("--bag", "b.bag", "--video", "v.mp4"), "give one of --bag, --video, not several"),
])
def test_two_inputs_are_refused(argv: tuple[str, ...], words: str) -> None:
    """Pins: exactly one input; two are named in one line."""
    assert refused(*argv) == words


@pytest.mark.parametrize(("argv", "words"), [
    (("--video", "v.mp4", "--tolerance", "0.1"), "--tolerance applies to a recording PATH only"),
    (("--video", "v.mp4", "--check"), "--check applies to a recording PATH only"),
    (("--video", "v.mp4", "--json"), "--json applies to a recording PATH only"),
    (("--video", "v.mp4", "--vehicle", "a"), "--vehicle applies to a recording PATH only"),
    (("--video", "v.mp4", "--start", "1"), "--start applies to --bag only"),
    (("--video", "v.mp4", "--image-latency", "0.1"), "--image-latency applies to --bag only"),
    (("r.mcap", "--downscale", "2"), "--downscale applies to --video and --bag only"),
    (("r.mcap", "--no-frames"), "--no-frames applies to --video and --bag only"),
    (("r.mcap", "--camera", "c.yaml"), "--camera applies to --video and --bag only"),
    (("r.mcap", "--landmarks", "l.csv"), "--landmarks applies to --video and --bag only"),
    (("r.mcap", "--fps", "30"), "--fps applies to --video only"),
    (("r.mcap", "--duration", "2"), "--duration applies to --bag only"),
])
def test_an_option_of_another_mode_is_refused(argv: tuple[str, ...], words: str) -> None:
    """Pins: each option given to a mode that does not take it is named, with the modes that
    do (the option help and docs/cli.md)."""
    assert refused(*argv) == words


def test_options_at_their_defaults_are_not_refused() -> None:
    """Pins: an option given with its default value is as good as not given."""
    assert replay._check_options(parse("r.mcap", "--downscale", "1", "--start", "0")) == \
        "recording"
    assert replay._check_options(parse("--video", "v.mp4", "--tolerance", "1e-9")) == "video"


def test_world_and_landmarks_or_camera_and_its_topic_are_refused(tmp_path: Path) -> None:
    """Pins: the landmarks come from --world or --landmarks, the camera from --camera or
    --camera-info-topic, never both."""
    out = str(tmp_path / "p.csv")
    assert refused("--video", "v.mp4", "--world", "w", "--landmarks", "l.csv") == \
        "give either --world or --landmarks, not both"
    assert refused("--bag", "b.bag", "--out", out, "--camera", "c.yaml",
                   "--camera-info-topic", "/info") == \
        "give either --camera or --camera-info-topic, not both"


@pytest.mark.parametrize("value", ["0", "-1", "99"])
def test_a_downscale_out_of_range_is_refused(value: str) -> None:
    """Pins: --downscale starts at 1 (no averaging); 0, negative and huge are refused."""
    assert refused("--video", "v.mp4", "--downscale", value).startswith(
        f"--downscale must be from 1 to {replay.MAX_DOWNSCALE}, got {value}")


def test_downscale_range_bounds_are_taken() -> None:
    """Pins: 1 and the maximum are both allowed (the range is inclusive)."""
    for value in (1, replay.MAX_DOWNSCALE):
        assert replay._check_options(parse("--video", "v.mp4", "--downscale", str(value))) \
            == "video"


def test_a_tolerance_of_zero_asks_for_an_exact_replay() -> None:
    """Pins: --tolerance 0 is allowed ("absolute tolerance of 'identical'": exact)."""
    assert replay._check_options(parse("r.mcap", "--tolerance", "0")) == "recording"


def test_a_bag_replay_needs_out() -> None:
    """Pins: --bag writes percepts: without --out it is refused naming the two endings."""
    assert refused("--bag", "b.bag") == "--bag needs --out PERCEPTS.csv or PERCEPTS.mcap"


def test_a_recording_replays_to_mcap_only(tmp_path: Path) -> None:
    """Pins: a recording's replay --out is a recording (.mcap); percepts as .csv are for
    --video and --bag."""
    assert refused("r.mcap", "--out", str(tmp_path / "p.csv")).endswith("must end in .mcap")
    out = str(tmp_path / "p.csv")
    assert replay._check_options(parse("--video", "v.mp4", "--out", out)) == "video"


@pytest.mark.parametrize("extra", [("--frames", "png"), ("--no-frames",)])
def test_frame_options_need_an_mcap_out(tmp_path: Path, extra: tuple[str, ...]) -> None:
    """Pins: --frames and --no-frames apply to an .mcap --out, not to percepts in a CSV."""
    name = extra[0].lstrip("-")
    assert refused("--video", "v.mp4", "--out", str(tmp_path / "p.csv"), *extra) == \
        f"--{name} applies to an .mcap --out only"


def test_a_bag_given_by_its_storage_file_protects_its_folder(tmp_path: Path) -> None:
    """Pins: --out inside the folder of a ROS 2 bag given as its .mcap storage file (the folder
    holds metadata.yaml) is refused as lying inside the bag's folder."""
    folder = tmp_path / "bag"
    folder.mkdir()
    (folder / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    (folder / "bag_0.mcap").write_bytes(b"")
    msg = refused("--bag", str(folder / "bag_0.mcap"), "--out", str(folder / "p.csv"))
    assert "lies inside the input --bag's folder" in msg


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("replay") / "run.mcap"
    rs.record(path, 0.5)
    return path


def test_check_sets_the_exit_status_only_when_given(recording: Path, capsys) -> None:
    """Pins: a replay that differs from the recording exits 3 with --check and 0 without it.
    The synthetic stream's percepts are not the estimator's (recording_stream perturbs them),
    so its replay differs; the report says so, and which settings were changed."""
    assert main(["replay", str(recording), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["identical"] is False and report["path"] == str(recording)
    assert [r["identical"] for r in report["reports"].values()] == [False]
    assert main(["replay", str(recording), "--check"]) == 3
    assert "settings unchanged" in capsys.readouterr().out
    change = ["--set", "vision.tracker.detector.threshold=40"]
    assert main(["replay", str(recording), *change]) == 0
    assert "changed: vision.tracker.detector.threshold=40" in capsys.readouterr().out
