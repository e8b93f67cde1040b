"""Command-line checks shared by the tests of bad input."""

from __future__ import annotations

import contextlib
import re
import resource
import signal
from collections.abc import Iterator

import pytest

from trials.cli.main import main


def fail(capsys: pytest.CaptureFixture, argv: list[str], *words: str) -> str:
    """Run the command; it must exit 1 with exactly one line on stderr naming ``words``."""
    capsys.readouterr()
    with pytest.raises(SystemExit) as info:
        main(argv)
    err = capsys.readouterr().err
    assert info.value.code == 1, err
    lines = [ln for ln in err.splitlines()  # warnings and progress lines are not the error
             if not ln.startswith("WARNING") and not re.match(r"loomlab \w+: \d+% ", ln)
             and not re.match(r"loomlab \w+ \[[#-]+\] \d+/\d+ ", ln)]
    assert len(lines) == 1, err
    assert "Traceback" not in err and "internal error" not in err, err
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


def damage_images_at(monkeypatch: pytest.MonkeyPatch, module: object, frame: int) -> list[int]:
    """Make ``module.decode_image`` raise ``RecordingError`` at its ``frame``-th call (a
    recording damaged part-way); returns the list the calls are counted in."""
    from trials.recording.reader import RecordingError

    decode, calls = module.decode_image, []  # type: ignore[attr-defined]

    def damaged(data: object, where: str) -> object:
        calls.append(1)
        if len(calls) == frame:
            raise RecordingError(f"{where}: damaged image")
        return decode(data, where)

    monkeypatch.setattr(module, "decode_image", damaged)
    return calls


@contextlib.contextmanager
def file_size_limit(nbytes: int) -> Iterator[None]:
    """No file this process writes may grow beyond ``nbytes`` (``RLIMIT_FSIZE``): a write past
    it fails with ``EFBIG``, "File too large", as on a disk that fills up half-way through a
    file. ``SIGXFSZ``, which would end the process, is ignored meanwhile."""
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    handler = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, handler)
