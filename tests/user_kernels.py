"""User collision kernels for the tests, following the protocol of :mod:`hsim.resolvers`.

``kernel(i, j, n, vel, spin, mass, radius, params) -> energy dissipated``; importable by a scene as
``{model: user, kernel: "user_kernels:counting_restitution", params: [e, 0.0]}`` when ``tests/``
is on ``sys.path`` (pytest puts it there).
"""
import numba


@numba.njit
def counting_restitution(i, j, n, vel, spin, mass, radius, params):
    """Normal restitution ``e = params[0]`` that also counts its calls in ``params[1]``.

    The arithmetic is the built-in kernel's, operation for operation, so that a run with it must
    reproduce a run with the built-in model bit for bit; the counter proves it was called.
    """
    params[1] += 1.0
    e = params[0]
    dim = n.shape[0]
    un = 0.0
    for k in range(dim):
        un += (vel[j, k] - vel[i, k]) * n[k]
    if un >= 0.0:
        return 0.0
    mi = mass[i]
    mj = mass[j]
    mu = mi * mj / (mi + mj)
    J = (1.0 + e) * mu * un
    for k in range(dim):
        vel[i, k] += (J / mi) * n[k]
        vel[j, k] -= (J / mj) * n[k]
    return 0.5 * mu * (1.0 - e * e) * un * un
