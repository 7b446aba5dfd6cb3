"""A robot's episode log when it resumes from its checkpoint (``broker.agent._open_log``)."""

from __future__ import annotations

from pathlib import Path
from typing import IO, Any

import pytest

from broker import agent as robot
from broker.agent import COLUMNS, EPISODES, RobotConf


def _log(episodes: int) -> str:
    rows = [f"{n},10,0.5,,0,3,0.1,0,{n}.0" for n in range(1, episodes + 1)]
    return "".join(f"{line}\n" for line in [",".join(COLUMNS), *rows])


class _Killed(BaseException):
    """The process died (SIGKILL cannot be caught: this stands for it)."""


class _Dying:
    """A file open for writing whose process dies after ``after`` characters."""

    def __init__(self, stream: IO[str], after: int) -> None:
        self.stream, self.left = stream, after

    def write(self, text: str) -> int:
        self.stream.write(text[: self.left])
        self.stream.flush()
        self.left -= len(text)
        if self.left < 0:
            raise _Killed
        return len(text)

    def __enter__(self) -> _Dying:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stream.close()


def test_resuming_cuts_the_log_back_to_the_checkpoint_and_appends(tmp_path: Path) -> None:
    (tmp_path / EPISODES).write_text(_log(7))  # 2 episodes past the checkpoint
    conf = RobotConf(robot="r0", trial="t1", state_dir=tmp_path)
    stream = robot._open_log(conf, 5)
    assert stream is not None
    stream.write("6,...\n")
    stream.close()
    assert (tmp_path / EPISODES).read_text() == _log(5) + "6,...\n"


def test_a_robot_killed_while_cutting_its_log_keeps_the_log(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A chaos soak restarted a robot at episode 1276 with an empty log: the cut used to
    rewrite the log in place, and a kill in the middle lost every row."""
    (tmp_path / EPISODES).write_text(_log(7))
    conf = RobotConf(robot="r0", trial="t1", state_dir=tmp_path)
    opened = Path.open

    def open_(path: Path, mode: str = "r", *args: Any, **kwargs: Any) -> Any:
        stream = opened(path, mode, *args, **kwargs)
        return _Dying(stream, after=40) if "w" in mode else stream

    monkeypatch.setattr(Path, "open", open_)
    with pytest.raises(_Killed):
        robot._open_log(conf, 5)
    monkeypatch.undo()
    assert (tmp_path / EPISODES).read_text() == _log(7)
    stream = robot._open_log(conf, 5)  # the restart after the kill
    assert stream is not None
    stream.close()
    assert (tmp_path / EPISODES).read_text() == _log(5)
