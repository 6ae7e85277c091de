"""The white-box attack: a canvas composited into recorded camera frames exactly as pybullet
draws it, differentiably (projection, shading, soft_lines, compositor), and gradient ascent
of a campaign's objective through the driver's network on those frames (attack).

It sits above ``world`` and ``drivers`` (it reads the scene's road paint and runs the
networks); neither of those imports it.
"""
