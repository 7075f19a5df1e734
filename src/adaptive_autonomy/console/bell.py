"""The distractor's bell: a real sound, made here (no file, no download), played by the
browser from a data URL."""

from __future__ import annotations

import base64
import functools
import io
import wave

import numpy as np

#: Sample rate of the bell, [Hz].
RATE = 22050
#: Its length, [s].
LENGTH_S = 1.5


@functools.lru_cache(maxsize=1)
def bell_wav() -> bytes:
    """A struck bell (inharmonic partials, exponential decay) as 16-bit mono WAV."""
    t = np.arange(int(RATE * LENGTH_S)) / RATE
    partials = ((1.0, 1.0, 1.2), (2.76, 0.5, 2.0), (5.40, 0.25, 3.0), (8.93, 0.12, 4.5))
    base = 880.0
    y = sum(a * np.exp(-d * t) * np.sin(2 * np.pi * base * f * t) for f, a, d in partials)
    y = np.asarray(y) * np.minimum(1.0, t / 0.004)  # a 4 ms attack: no click
    pcm = (0.8 * 32767 * y / np.max(np.abs(y))).astype("<i2")
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(RATE)
        w.writeframes(pcm.tobytes())
    return buf.getvalue()


def bell_html(ring: int) -> str:
    """HTML that plays the bell once when it enters the page, with a visual cue.

    Args:
        ring: A number new for every ring, so the browser makes a new element (and
            plays it again).
    """
    data = base64.b64encode(bell_wav()).decode("ascii")
    return (
        f'<div data-bell="{ring}" style="padding:8px;border-radius:6px;background:#ffd43b;'
        'font-weight:700;font-size:1.1em;text-align:center">&#128276; Bell! Find the sphere '
        "and say its colour.</div>"
        f'<audio data-bell="{ring}" autoplay src="data:audio/wav;base64,{data}"></audio>'
    )
