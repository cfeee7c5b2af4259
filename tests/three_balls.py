"""The three-ball scene of ``configs/three_ball_collapse.yaml`` and its exact history in rationals
(docs/theory.md §3): the ground truth the engine, collapse and sweep tests compare with."""
import math
from fractions import Fraction

THREE_X = [0.0, 2.0, 4.3]
THREE_V = [0.9, -0.1, -0.8]


def exact_1d(x, v, e, until=math.inf, max_collisions=10**4, radius=Fraction(1, 2)):
    """Exact event-driven dynamics of equal spheres on a line, in rationals.

    The inputs are taken as the exact binary values of the floats the engine sees. Returns the
    collisions ``(i, i + 1, t)`` in order, and the final positions and velocities (at ``until``
    if it is finite, else at the last collision).
    """
    x = [Fraction(a) for a in x]
    v = [Fraction(a) for a in v]
    e = Fraction(e)
    t, log = Fraction(0), []
    while len(log) < max_collisions:
        best = None
        for k in range(len(x) - 1):
            closing = v[k] - v[k + 1]
            if closing > 0:
                dt = (x[k + 1] - x[k] - 2 * radius) / closing
                if best is None or dt < best[0]:
                    best = (dt, k)
        if best is None or t + best[0] >= until:
            break
        dt, k = best
        x = [a + b * dt for a, b in zip(x, v)]
        t += dt
        impulse = (1 + e) * (v[k + 1] - v[k]) / 2  # J/m with μ = m/2
        v[k] += impulse
        v[k + 1] -= impulse
        log.append((k, k + 1, t))
    if until < math.inf:
        x = [a + b * (Fraction(until) - t) for a, b in zip(x, v)]
    return log, x, v
