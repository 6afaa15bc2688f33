#!/usr/bin/env python3
"""Falsify an analytic continuous controller.

The controller steers proportionally to a lane beside the pillar of
specs/pillar-point.toml: to y* = +1.5 m when it starts above the centre line,
to -1.5 m below it, blended smoothly (tanh) in between, so it is continuous in
the state. The verifier certifies that every continuous policy violates a
constraint or misses the goal from some start of X_init; the falsifier finds
that start.

    pip install ./python            # once
    python examples/analytic.py     # prints the failing start; --png draws it

Exit code 0 when a failing start was found (as the certificate says it must
be), 1 when none was.
"""

from __future__ import annotations

import argparse
import sys
import zlib
from pathlib import Path

import numpy as np

import topocert

ROOT = Path(__file__).resolve().parents[1]


def lane_controller(width: float = 0.2, lane: float = 1.5):
    """A batched policy for a point mass with `[dynamics]` on
    specs/pillar-point.toml: obs[:, 1] is y over the box's half height (5 m),
    obs[:, 3] the y velocity over the speed limit; action[0] is the y
    acceleration over the bound, action[1] is unused."""

    def policy(obs: np.ndarray) -> np.ndarray:
        y = 5.0 * obs[:, 1]
        vy = obs[:, 3]
        target = lane * np.tanh(y / width)
        ay = np.clip(2.0 * (target - y) - 3.0 * vy, -1.0, 1.0)
        return np.stack([ay, np.zeros_like(ay)], axis=1)

    return policy


def write_png(path: Path, rgb: np.ndarray) -> None:
    """An h x w x 3 uint8 array as a PNG (zlib and the PNG chunk layout)."""
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[r].tobytes() for r in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return len(data).to_bytes(4, "big") + body + zlib.crc32(body).to_bytes(4, "big")

    head = w.to_bytes(4, "big") + h.to_bytes(4, "big") + bytes([8, 2, 0, 0, 0])
    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", head) + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    path.write_bytes(png)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spec", default=str(ROOT / "specs" / "pillar-point.toml"))
    ap.add_argument("--starts", type=int, default=1001, help="starts swept along X_init")
    ap.add_argument("--width", type=float, default=0.2, help="blend width of the lane choice (m)")
    ap.add_argument("--png", type=Path, help="draw the failing trajectory into this PNG")
    a = ap.parse_args(argv)

    r = topocert.falsify(a.spec, lane_controller(a.width), starts=a.starts)
    print(f"verdict: {r['verdict']}")
    found = []
    for i, piece in enumerate(r["policy"]["pieces"]):
        fails = piece["falsified"]["failures"]
        print(f"piece {i}: {piece['ok']} of {piece['starts']} swept starts safe and at the goal; {len(fails)} failing start(s) found")
        found += fails
    for f in found:
        what = "violates the constraint" if not f["safe"] else "misses the goal"
        print(f"  from {f['start']}: {what} (worst h {f['worst_h']:+.4f}), found by {f['found_by']}")
    if a.png and found:
        env = topocert.make_env(a.spec, render_mode="rgb_array", reward_mode="eval")
        policy = lane_controller(a.width)
        obs, _ = env.reset(options={"start": found[0]["start"]})
        done = False
        while not done:
            obs, _, term, trunc, _ = env.step(policy(obs[None, :])[0])
            done = term or trunc
        write_png(a.png, env.render())
        print(f"wrote {a.png}")
    return 0 if found else 1


if __name__ == "__main__":
    sys.exit(main())
