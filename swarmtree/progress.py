"""Progress of long loops: a live bar on a terminal, plain lines in a log.

``Progress.update`` is cheap enough to call on every episode: it looks at the
clock and redraws at most every ``interval`` seconds (the bar moves at least
once a second whatever the loop's pace), and, when the stream is not a
terminal, writes one plain line every ``log_interval`` seconds instead of
carriage-return redraws that would litter a log file.
"""

from __future__ import annotations

import sys
import time
from types import TracebackType
from typing import IO, Any

from tqdm import tqdm


class Progress:
    """Progress toward ``total`` units of work.

    Examples
    --------
    >>> import io
    >>> out = io.StringIO()
    >>> with Progress(10, "demo", "ep", stream=out, log_interval=0.0) as p:
    ...     p.update(10, actions="12.0")
    >>> out.getvalue().splitlines()[-1]
    'demo: 10/10 ep (100%), actions 12.0, ...'
    """

    def __init__(
        self,
        total: int,
        label: str,
        unit: str,
        *,
        enabled: bool = True,
        stream: IO[str] | None = None,
        interval: float = 0.5,
        log_interval: float = 10.0,
        initial: int = 0,
    ) -> None:
        self.total, self.label, self.unit = total, label, unit
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self.interval = interval
        self.log_interval = log_interval
        self.done = initial
        self.initial = initial
        self.postfix: dict[str, Any] = {}
        self.started = time.monotonic()
        self._next = 0.0
        isatty = getattr(self.stream, "isatty", None)
        self.live = bool(enabled and isatty is not None and isatty())
        self.bar: tqdm[Any] | None = None
        if self.live:
            self.bar = tqdm(
                total=total,
                initial=initial,
                desc=label,
                unit=unit,
                file=self.stream,
                dynamic_ncols=True,
                mininterval=interval,
            )

    def __enter__(self) -> Progress:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        error: BaseException | None,
        trace: TracebackType | None,
    ) -> None:
        self.close()

    def update(self, done: int, **postfix: Any) -> None:
        """``done`` units finished so far; ``postfix`` figures shown beside the count
        (they replace the earlier ones; a figure given as None is left out)."""
        self.done = done
        if postfix:
            self.postfix = {k: v for k, v in postfix.items() if v is not None}
        if not self.enabled:
            return
        now = time.monotonic()
        if now < self._next:
            return
        self._draw(now)

    def _draw(self, now: float) -> None:
        if self.bar is not None:
            self.bar.n = self.done
            if self.postfix:
                self.bar.set_postfix(self.postfix, refresh=False)
            self.bar.refresh()
            self._next = now + self.interval
            return
        self._next = now + self.log_interval
        self.stream.write(self.line(now) + "\n")
        self.stream.flush()

    def line(self, now: float | None = None) -> str:
        """The plain progress line."""
        elapsed = (now if now is not None else time.monotonic()) - self.started
        share = f" ({100 * self.done / self.total:.0f}%)" if self.total else ""
        extra = "".join(f", {k} {v}" for k, v in self.postfix.items())
        left = ""
        if self.initial < self.done < self.total and elapsed > 0:
            # at the pace of this run so far (units done before it started took no time)
            rate = (self.done - self.initial) / elapsed
            left = f", about {_duration((self.total - self.done) / rate)} left"
        return (
            f"{self.label}: {self.done:,}/{self.total:,} {self.unit}{share}{extra}, "
            f"{elapsed:.0f} s{left}"
        )

    def close(self) -> None:
        """Draw the final state and release the bar."""
        if self.bar is not None:
            self.bar.n = self.done
            if self.postfix:
                self.bar.set_postfix(self.postfix, refresh=False)
            self.bar.close()
            self.bar = None
        elif self.enabled and self._next != -1.0:
            self.stream.write(self.line() + "\n")
            self.stream.flush()
        self._next = -1.0


def _duration(seconds: float) -> str:
    """A time left, rounded as a reader wants it.

    Examples
    --------
    >>> _duration(42.4), _duration(605.0), _duration(7300.0)
    ('42 s', '10 min', '2.0 h')
    """
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"
