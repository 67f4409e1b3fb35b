"""How many time steps the live viewer takes per displayed frame, and how fast it really goes.

The viewer asks for ``scale`` seconds of simulated time per second of wall time (1: real time,
1/100: slow motion). Each displayed frame it takes the steps that bring the simulation to where
that rate says it should be, but never more than fit in a stepping budget (so the window stays
responsive); a machine too slow for the rate falls behind, and the shortfall is dropped, not
carried, so it never races to catch up. Measured over the last second: steps per second of
stepping time and the real-time factor (simulated seconds per wall second).
"""

from __future__ import annotations

import collections
import math

#: Time scales the + and - keys step through.
SCALES = (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0)
#: Longest wall time (s) a displayed frame may spend stepping.
STEP_BUDGET = 0.06
#: Longest wall gap (s) between two frames that counts as running (a stall, a dragged window, is not caught up).
MAX_GAP = 0.25


def scale_text(scale: float) -> str:
    """"1/20", "1", "2" ..."""
    if scale >= 1:
        return f"{scale:g}"
    return f"1/{round(1 / scale):g}"


class Pacer:
    """Steps per displayed frame for a time scale, and the rates achieved."""

    def __init__(self, dt: float, scale: float = 1.0):
        self.dt = float(dt)
        self.scale = min(SCALES, key=lambda s: abs(math.log(s / scale))) if scale > 0 else 1.0
        self._owed = 0.0  # steps the rate asks for and not yet taken
        self._rate = None  # steps per second of stepping time, smoothed
        self._window = collections.deque()  # (wall time, steps, stepping seconds) of recent frames
        self.behind = False

    def faster(self) -> float:
        k = SCALES.index(self.scale)
        self.scale = SCALES[min(k + 1, len(SCALES) - 1)]
        return self.scale

    def slower(self) -> float:
        k = SCALES.index(self.scale)
        self.scale = SCALES[max(k - 1, 0)]
        return self.scale

    def reset(self) -> None:
        """Forget what is owed (after a pause, a restart, a single frame)."""
        self._owed = 0.0

    def steps_for(self, wall_gap: float) -> int:
        """Steps to take now, ``wall_gap`` s of wall time after the previous frame."""
        gap = min(max(float(wall_gap), 0.0), MAX_GAP)
        self._owed += gap * self.scale / self.dt
        want = int(self._owed)
        cap = want if self._rate is None else max(1, int(self._rate * STEP_BUDGET))
        n = min(want, cap)
        self.behind = n < want
        self._owed = 0.0 if self.behind else self._owed - n
        return n

    def record(self, now: float, steps: int, seconds: float) -> None:
        """``steps`` were taken in ``seconds`` of stepping, for the frame shown at wall time ``now``."""
        if steps > 0 and seconds > 0:
            r = steps / seconds
            self._rate = r if self._rate is None else 0.7 * self._rate + 0.3 * r
        self._window.append((now, steps, seconds))
        while len(self._window) > 2 and now - self._window[0][0] > 1.0:
            self._window.popleft()

    def rates(self) -> tuple[float | None, float | None]:
        """(steps per second of stepping, real-time factor) over the last second; None before known."""
        w = self._window
        if len(w) < 2:
            return None, None
        busy = sum(b for _, _, b in w)
        if busy > 0:
            self._last_sps = sum(s for _, s, _ in w) / busy
        steps = sum(s for _, s, _ in list(w)[1:])  # taken since the first frame of the window
        span = w[-1][0] - w[0][0]
        rtf = steps * self.dt / span if span > 0 else None
        return getattr(self, "_last_sps", None), rtf
