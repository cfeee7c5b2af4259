"""Collision resolvers: plain objects chosen by ``collisions.model``, each carrying a compiled kernel.

Kernel protocol (the same for built-in and user kernels)::

    @numba.njit
    def kernel(i, j, n, vel, spin, mass, radius, params) -> float

- ``i, j``: the two particles, touching; ``n``: unit normal from ``i`` to ``j`` (length ``d``);
- ``vel``: ``(N, d)`` velocities, updated in place; ``spin``: ``(N, 3)`` angular velocities, or a
  ``(0, 3)`` array when the model needs no spin (so smooth scenes allocate none);
- ``mass, radius``: ``(N,)`` arrays; ``params``: the model's ``float64`` parameter vector;
- returns the kinetic energy dissipated (``≥ 0`` for physical models).

A kernel must conserve linear momentum and total angular momentum; the engines supply everything
else (advancing to contact, counters, the virial). Velocity-dependent restitution fits by reading
``u·n`` inside the kernel; spin by using ``spin``; sticking gets its own engine hook later.
"""
import importlib

import numpy as np
from numba import njit

# Built-in kernel ids, frozen into the compiled loop as constants.
RESTITUTION = 0
USER = 1


@njit(cache=True, inline="always")
def restitution_kernel(i, j, n, vel, spin, mass, radius, params):
    """Smooth spheres with normal restitution ``e = params[0]`` (REFERENCE.md §2, review Eq. 3).

    Impulse ``J = (1 + e) μ u_n`` with ``u_n = (v_j − v_i)·n`` and ``μ = m_i m_j/(m_i + m_j)``:
    ``v_i += (J/m_i) n``, ``v_j −= (J/m_j) n``. Energy lost: ``(μ/2)(1 − e²) u_n²``.
    """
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


class Resolver:
    """A collision model: a name, a compiled kernel and its parameter vector.

    ``resolve`` applies the kernel to one contact; the reference engine calls it directly and the
    fast engine compiles ``kernel`` into its loop (built-ins by ``kernel_id``, user kernels by
    closure).
    """

    name = "resolver"
    kernel_id = USER
    needs_spin = False

    def __init__(self, kernel, params):
        self.kernel = kernel
        self.params = np.ascontiguousarray(params, dtype=np.float64)

    def resolve(self, i, j, n, vel, spin, mass, radius):
        """Resolve the contact of ``i`` and ``j`` with unit normal ``n``; returns energy lost."""
        return self.kernel(i, j, n, vel, spin, mass, radius, self.params)

    @property
    def restitution(self):
        """Normal restitution used for walls by default (1 if the model has no ``e``)."""
        return 1.0

    def describe(self):
        """One line for ``hsim check``."""
        return self.name


class Elastic(Resolver):
    """Elastic smooth spheres: restitution with ``e = 1`` (no energy lost)."""

    name = "elastic"
    kernel_id = RESTITUTION

    def __init__(self):
        super().__init__(restitution_kernel, [1.0])


class Restitution(Resolver):
    """Smooth spheres with a constant normal coefficient of restitution ``e`` in ``[0, 1]``."""

    name = "restitution"
    kernel_id = RESTITUTION

    def __init__(self, e):
        super().__init__(restitution_kernel, [e])

    @property
    def restitution(self):
        return float(self.params[0])

    def describe(self):
        return f"restitution e={self.params[0]:g}"


class UserKernel(Resolver):
    """A user-supplied ``@numba.njit`` kernel following the protocol in this module's docstring.

    Chosen in a scene by ``{model: user, kernel: "package.module:function", params: [...]}`` or
    in Python by passing the dispatcher itself. It is compiled into the fast loop per process
    (numba cannot cache a loop closed over a foreign dispatcher).
    """

    name = "user"
    kernel_id = USER

    def __init__(self, kernel, params=(), restitution=1.0):
        if isinstance(kernel, str):
            kernel = _import_kernel(kernel)
        super().__init__(kernel, np.asarray(params, dtype=np.float64).reshape(-1))
        self._wall_e = float(restitution)

    @property
    def restitution(self):
        return self._wall_e

    def describe(self):
        return f"user kernel {getattr(self.kernel, '__name__', self.kernel)!s}"


def _import_kernel(spec):
    module, _, attr = spec.partition(":")
    if not attr:
        raise ValueError(f"collisions.kernel: got {spec!r}; expected 'package.module:function'")
    fn = getattr(importlib.import_module(module), attr)
    if not hasattr(fn, "py_func"):
        raise ValueError(f"collisions.kernel: {spec!r} is not a numba.njit function")
    return fn


def make_resolver(cfg):
    """Build the resolver named by a ``collisions`` config mapping (``{'model': ..., ...}``)."""
    cfg = dict(cfg)
    model = cfg.pop("model")
    if model == "elastic":
        return Elastic()
    if model == "restitution":
        return Restitution(cfg["e"])
    if model == "user":
        return UserKernel(cfg["kernel"], cfg.get("params", ()), cfg.get("e", 1.0))
    raise ValueError(f"collisions.model: got {model!r}; expected elastic, restitution or user")
