#!/usr/bin/env python3
"""Writes office.pgm (P5, ROS map_server convention): a 10 m x 6 m floor at 5 cm
per pixel with outer walls, a partition wall with a doorway, a square column in
the left room and a patch of unknown space (value 205) in the right room.
Rows are written top (max y) first. Standard library only."""
W, H = 200, 120
FREE, OCC, UNKNOWN = 254, 0, 205


def pixel(col, row):  # row 0 = bottom
    x, y = (col + 0.5) * 0.05, (row + 0.5) * 0.05
    if col < 3 or col >= W - 3 or row < 3 or row >= H - 3:
        return OCC  # outer walls
    if 6.5 <= x <= 6.65 and not (2.2 <= y <= 3.4):
        return OCC  # partition wall with a doorway
    if 2.5 <= x <= 3.5 and 2.5 <= y <= 3.5:
        return OCC  # column
    if 8.0 <= x <= 8.6 and 4.4 <= y <= 5.2:
        return UNKNOWN  # unmapped: counts as obstacle
    return FREE


with open("office.pgm", "wb") as f:
    f.write(b"P5\n# topocert example office\n%d %d\n255\n" % (W, H))
    f.write(bytes(pixel(c, r) for r in reversed(range(H)) for c in range(W)))
