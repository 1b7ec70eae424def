"""Progress of the Monte Carlo runs: a bar on a terminal, a line every half minute elsewhere (a CI log, a
`nohup` file, a pipe), so a long `cmpio fly --runs N` never runs silent.

Lines go to stderr: `Monte Carlo: 57/199 runs (2 failed), 12.0 min, about 30 min left`. The estimate is
the time per run of this command so far times the runs left (runs taken from the journal are not timed).
"""

from __future__ import annotations

import sys
import time

LINE_EVERY_S = 30.0


class RunMeter:
    def __init__(self, total: int, already: int, enabled: bool = True, stream=None) -> None:
        self.total, self.done, self.failed = total, already, 0
        self.flown = 0
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.t0 = self.last = time.monotonic()
        self.bar = None
        if enabled and _is_tty(self.stream):
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=already, unit="run", desc="Monte Carlo", leave=False, file=self.stream)
        if enabled and already:
            self.say(f"Monte Carlo: {already} of {total} runs taken from the journal of an earlier command")

    def say(self, text: str) -> None:
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def tick(self, passed: bool) -> None:
        self.done += 1
        self.flown += 1
        self.failed += not passed
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.update(1)
            return
        now = time.monotonic()
        if now - self.last >= LINE_EVERY_S or self.done == self.total:
            self.last = now
            self.say(self.line(now))

    def line(self, now: float) -> str:
        elapsed = now - self.t0
        left = (self.total - self.done) * elapsed / max(self.flown, 1)
        return f"Monte Carlo: {self.done}/{self.total} runs ({self.failed} failed), {elapsed / 60:.1f} min" + (
            f", about {left / 60:.0f} min left" if self.done < self.total else ""
        )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _is_tty(stream) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False
