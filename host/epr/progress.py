"""Progress of the long phases of a run: one small mechanism every module can call.

A *phase* is a stretch of work a user may wait on (loading a scene, building levels of detail,
building kernels, rendering frames). The command line turns reporting on; the library alone is
silent (nothing is configured, every call is a no-op), so `epr.Renderer` in someone's program
prints nothing.

    with progress.phase("levels of detail", total=12, unit="mesh", kind="lod") as ph:
        for mesh in meshes:
            ...
            ph.advance()

    progress.step("kernels", "points.cl")   # a one-line call from deep inside (device.py):
                                            # advances the open phase of that kind, if any

What shows, and when: nothing for a phase that ends within `delay` seconds (1 s by default), so
a quick run stays quiet. Past that, on a terminal a tqdm bar (count, rate, elapsed time; a
phase with no steps still shows its elapsed time, refreshed by a background ticker); anywhere
else plain lines on stderr — one when the phase has run `delay` seconds, then at most one every
`interval` seconds while it advances, and one when it ends with its count and duration.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time

DELAY = 1.0      # seconds a phase runs before anything about it is shown
INTERVAL = 10.0  # plain lines: at most one progress line per phase this often
REFRESH = 0.5    # terminal: how often a bar's elapsed time is redrawn

_lock = threading.RLock()
_reporter = None   # None: silent (the library default)
_stack: list = []  # the open phases, innermost last


class _Reporter:
    def __init__(self, stream, tty, delay, interval):
        self.stream, self.tty, self.delay, self.interval = stream, tty, delay, interval

    def line(self, text):
        try:
            self.stream.write(f"epr: {text}\n")
            self.stream.flush()
        except (OSError, ValueError):  # a closed or broken stream: progress is not worth an error
            pass


def configure(enabled: bool = True, stream=None, tty: bool | None = None, delay: float | None = None,
              interval: float | None = None) -> None:
    """Turn progress reporting on (to `stream`, stderr by default; a tqdm bar when it is a
    terminal, plain lines otherwise) or off. The command line calls this; `--quiet` turns it off.
    `delay`/`interval` default to the module's DELAY/INTERVAL at the time of the call."""
    global _reporter
    with _lock:
        if not enabled:
            _reporter = None
            return
        stream = stream if stream is not None else sys.stderr
        if tty is None:
            try:
                tty = bool(stream.isatty())
            except (AttributeError, ValueError):
                tty = False
        _reporter = _Reporter(stream, tty, float(DELAY if delay is None else delay),
                              float(INTERVAL if interval is None else interval))


def enabled() -> bool:
    return _reporter is not None


def _plural(unit: str, n: int) -> str:
    if n == 1:
        return unit
    return unit + ("es" if unit.endswith(("s", "sh", "ch", "x")) else "s")


def _fmt_seconds(s: float) -> str:
    return f"{s:.1f} s" if s < 120 else f"{int(s // 60)} min {int(s % 60)} s"


class Phase:
    """One open phase (see `phase`); `advance` counts its steps."""

    def __init__(self, rep, name, total, unit, kind):
        self.rep, self.name, self.total, self.unit, self.kind = rep, name, total, unit, kind
        self.n = 0
        self.detail = ""
        self.t0 = time.monotonic()
        self.shown = False      # plain: the first line is out / tty: the bar exists
        self.last_line = 0.0
        self.bar = None
        self._done = threading.Event()
        self._ticker = None
        if rep is not None:
            self._ticker = threading.Thread(target=self._tick, name=f"epr-progress-{name}", daemon=True)
            self._ticker.start()

    # ---- what is shown ----
    def _count(self) -> str:
        if self.total is not None:
            return f"{self.n}/{self.total} {_plural(self.unit, self.total)}"
        return f"{self.n} {_plural(self.unit, self.n)}" if self.n else ""

    def _show(self, now):
        """Under the lock: show the phase for the first time (its delay has passed)."""
        rep = self.rep
        self.shown = True
        self.last_line = now
        if rep.tty:
            from tqdm import tqdm
            self.bar = tqdm(total=self.total, desc=self.name, unit=self.unit, file=rep.stream, leave=False,
                            dynamic_ncols=True, initial=self.n, mininterval=REFRESH)
            if self.detail:
                self.bar.set_postfix_str(self.detail, refresh=False)
            self.bar.refresh()
        else:
            count = self._count()
            rep.line(f"{self.name}{': ' + count if count else ''} ...")

    def _tick(self):
        rep = self.rep
        if self._done.wait(rep.delay):
            return
        with _lock:
            if self._done.is_set():
                return
            if not self.shown:
                self._show(time.monotonic())
        if not rep.tty:
            return  # plain lines come from advance (and the end), not from a clock
        while not self._done.wait(REFRESH):
            with _lock:
                if self.bar is not None and not self._done.is_set():
                    self.bar.refresh()

    # ---- the calls ----
    def advance(self, n: int = 1, detail: str | None = None) -> None:
        rep = self.rep
        if rep is None:
            return
        with _lock:
            self.n += n
            if detail is not None:
                self.detail = str(detail)
            now = time.monotonic()
            if not self.shown:
                if now - self.t0 >= rep.delay:
                    self._show(now)
                return
            if self.bar is not None:
                if detail is not None:
                    self.bar.set_postfix_str(self.detail, refresh=False)
                self.bar.update(n)
            elif now - self.last_line >= rep.interval:
                self.last_line = now
                rep.line(f"{self.name}: {self._count()} ({_fmt_seconds(now - self.t0)})")

    def note(self, detail: str) -> None:
        """Say what the phase is doing now (a tqdm postfix; plain lines leave it out)."""
        if self.rep is None:
            return
        with _lock:
            self.detail = str(detail)
            if self.bar is not None:
                self.bar.set_postfix_str(self.detail)

    def close(self, ok: bool = True) -> None:
        rep = self.rep
        self._done.set()
        if rep is None:
            return
        with _lock:
            if self.bar is not None:
                self.bar.close()
                self.bar = None
            elif self.shown and ok:
                count = self._count()
                rep.line(f"{self.name}: done{', ' + count if count else ''} in "
                         f"{_fmt_seconds(time.monotonic() - self.t0)}")
        if self._ticker is not None and self._ticker is not threading.current_thread():
            self._ticker.join(timeout=1.0)


@contextlib.contextmanager
def phase(name: str, total: int | None = None, unit: str = "step", kind: str | None = None):
    """A phase of work named `name` (what a user reads: "loading scene.toml", "rendering");
    `total` steps of `unit` if known; `kind` is what `step` calls from inside name it by."""
    with _lock:
        rep = _reporter
        ph = Phase(rep, name, total, unit, kind or name)
        _stack.append(ph)
    ok = False
    try:
        yield ph
        ok = True
    finally:
        with _lock:
            if ph in _stack:
                _stack.remove(ph)
        ph.close(ok)


def step(kind: str, detail: str | None = None) -> None:
    """One step of the innermost open phase of `kind` (a no-op when none is open or reporting
    is off); with no such phase, `detail` becomes the innermost phase's note."""
    if _reporter is None:
        return
    with _lock:
        for ph in reversed(_stack):
            if ph.kind == kind:
                ph.advance(1, detail)
                return
        if _stack and detail is not None:
            _stack[-1].note(f"{kind}: {detail}")
