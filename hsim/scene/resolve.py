"""The scene resolved once, before a simulation is built: nothing downstream writes into it.

:func:`resolve` fills in the values a scene leaves to the initial state, so that the scene a
run carries (and writes into its checkpoints, as YAML) is the whole of its input:

- ``collapse.window``: by default ``1e-9 σ_min / v_rms`` of the initial velocities
  (:func:`hsim.collapse.default_window`), set when the collapse rule is on. A resumed run reads
  it back from the checkpoint's scene, so it keeps the window of the run it continues.

:func:`collisions_config` is the collision model's configuration as the resolver takes it: the
``merge`` model also needs the gravitational constant of the scene's ``gravity`` section (the
escape criterion), which lives there and is not copied into ``collisions``.
"""

BODY_MODELS = ("stick", "aggregate_bounce")  # collision models run on rigid bodies


def on_bodies(scene):
    """Whether ``scene`` runs on the rigid-body engine: the aggregate models, and the
    ``outcome`` model with rigid bodies (``particles[*].body``) or ``collisions.rigid``."""
    c = scene.collisions
    if c.model in BODY_MODELS:
        return True
    return c.model == "outcome" and (bool(getattr(c, "rigid", False))
                                     or any(g.body is not None for g in scene.groups))


def collapse_on(scene):
    """Whether the scene's collapse handling switches anything on (detection or the TC rule)."""
    cfg = scene.collapse
    min_speed = getattr(scene.collisions, "min_speed", None)
    return bool(cfg.detect or cfg.tc is not None or cfg.min_travel is not None
                or min_speed is not None)


def resolve(scene, particles):
    """``scene`` with every default that depends on the initial ``particles`` filled in.

    ``particles`` is the :class:`~hsim.scene.ParticleData` the run starts from. Returns a new
    :class:`~hsim.scene.Scene` (or ``scene`` itself when nothing was left open).
    """
    cfg = scene.collapse
    if on_bodies(scene) or cfg.window is not None or not collapse_on(scene):
        return scene
    from ..collapse import default_window  # the engine's kernels load only when needed
    window = default_window(particles.velocity, particles.radius)
    return scene.model_copy(update={"collapse": cfg.model_copy(update={"window": window})})


def collisions_config(scene):
    """The ``collisions`` mapping for :func:`hsim.resolvers.make_resolver` (``G`` added for
    ``merge`` with gravity)."""
    cfg = scene.collisions.model_dump()
    if cfg["model"] == "merge" and scene.gravity is not None:
        cfg["G"] = scene.gravity.G
    return cfg

