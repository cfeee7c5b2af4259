"""What a scene switches on, in words: the text of ``hsim check``.

:func:`active_components` maps each part of the engine (boundary, walls, collisions, collapse,
gravity, spin, run, output) to one line saying whether it is on and with which parameters;
the particle groups, their offsets, bulk velocities, spins and bodies are named.
:func:`short_yaml` is the scene with its per-particle lists shortened.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from .collisions import (AggregateBounce, Elastic, Merge, Outcome, PowerLaw, Restitution, Rough,
                         Stick, UserCollision, Viscoelastic)

if TYPE_CHECKING:
    from .schema import Box, Collapse, Gravity, Particles, Run, Scene


def active_components(scene: Scene) -> dict[str, str]:
    """Which parts of the engine the scene switches on, for ``hsim check``.

    Example:
        >>> scene = load_scene("configs/three_ball_collapse.yaml")  # doctest: +SKIP
        >>> active_components(scene)["boundary"]  # doctest: +SKIP
        'open (no wall events, no images)'
    """
    box, out = scene.box, scene.output
    return {
        "dimension": str(scene.dimension),
        "engine": scene.engine,
        "particles": _describe_groups(scene),
        "boundary": _describe_boundary(box),
        "walls": f"on (e={box.e:g})" if box.kind == "walls" else "off",
        "collisions": _describe_collisions(scene.collisions) + _on_bodies_text(scene),
        "collapse": _describe_collapse(scene.collapse),
        "gravity": _describe_gravity(scene.gravity),
        "spin": _describe_spin(scene),
        "run": _describe_run(scene.run),
        "output": "off (no trajectory file)" if out is None else
                  f"{out.path} (frame every {out.every:g}, checkpoint every "
                  f"{out.checkpoint_every:g})",
        **_describe_detection(scene),
    }


def _describe_detection(scene: Scene) -> dict[str, str]:
    """A ``detection`` line for hindsight scenes only (foresight is the engine itself)."""
    d = scene.detection
    if d is None or d.method != "hindsight":
        return {}
    step = (f"Aarseth eta={d.aarseth:g}, capped by the kick step" if d.aarseth is not None
            else f"dt={d.dt:g}" if d.dt is not None else "the kick step")
    return {"detection": f"hindsight (steps: {step}; overlaps found after each drift and "
                         "pushed apart; collapse detection does not apply"
                         + ("; missed collisions audited" if d.count_missed else "") + ")"}


def short_yaml(scene: Scene) -> str:
    """The resolved scene as YAML, each group's per-particle lists (``position``,
    ``velocity``, ``radius``, ``mass``, ``spin``) shortened to ``<N rows>``: the header of
    ``hsim check`` for scenes too large to print in full."""
    import yaml

    data = scene.to_dict()
    groups = data["particles"] if isinstance(data["particles"], list) else [data["particles"]]
    for group in groups:
        for key in ("position", "velocity", "radius", "mass", "spin"):
            value = group.get(key)
            if isinstance(value, list) and not (key == "spin" and _one_spin(value, scene)):
                group[key] = f"<{len(value)} rows>"
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None).rstrip()


def _one_spin(spin: list, scene: Scene) -> bool:
    """A 3D spin of three numbers is one angular velocity, not three per-particle spins."""
    return scene.dimension == 3 and not isinstance(spin[0], list) if spin else False


def _describe_groups(scene: Scene) -> str:
    groups = scene.groups
    if not isinstance(scene.particles, list):
        return _describe_particles(groups[0], scene.dimension)
    parts = "; ".join(f"[{k}] {_describe_particles(g, scene.dimension)}"
                      for k, g in enumerate(groups))
    return f"{len(groups)} groups: {parts}"


def _describe_particles(particles: Particles, d: int) -> str:
    if particles.generate is not None and particles.generate.kind == "ring_patch":
        g = particles.generate
        density = (f"surface_density={g.surface_density:g}" if g.surface_density is not None
                   else f"particle_density={g.particle_density:g}")
        text = (f"ring_patch optical_depth={g.optical_depth:g} {density} "
                f"dispersion={g.dispersion:g} ({g.dispersion_units}) seed={g.seed}")
    elif particles.generate is not None and particles.generate.kind == "planetesimal_disk":
        g = particles.generate
        text = (f"planetesimal_disk n={g.n} a=[{g.a_min:g}, {g.a_max:g}] slope={g.slope:g} "
                f"total_mass={g.total_mass:g} e_rms={g.e_rms:g} i_rms={g.i_rms:g} "
                f"bulk_density={g.bulk_density:g} radii enlarged by f={g.radius_factor:g} "
                f"seed={g.seed}")
    elif particles.generate is not None and particles.generate.kind == "rubble_pile":
        g = particles.generate
        text = (f"rubble_pile n={g.n} shape={g.shape}"
                + (f" axes={_vector(g.axes)}" if g.axes is not None else "")
                + f" bulk_density={g.bulk_density:g}"
                + (f" spin_period={g.spin_period:g} about {_vector(g.spin_axis)}"
                   if g.spin_period is not None else "") + f" seed={g.seed}")
    elif particles.generate is not None:
        g = particles.generate
        text = (f"{g.kind} n={g.n} packing_fraction={g.packing_fraction:g} "
                f"temperature={g.temperature:g} seed={g.seed}")
    elif particles.from_ is not None:
        text = f"from {particles.from_} (last frame)"
    else:
        text = f"{len(particles.position)} explicit"
    if particles.offset is not None:
        text += f", offset {_vector(particles.offset)}"
    if particles.bulk_velocity is not None:
        text += f", bulk velocity {_vector(particles.bulk_velocity)}"
    if particles.spin is not None:
        spin = particles.spin
        per_particle = isinstance(spin, list) and (d == 2 or bool(spin)
                                                   and isinstance(spin[0], list))
        text += (", spin per particle" if per_particle
                 else f", spin {spin:g}" if isinstance(spin, float) else f", spin {_vector(spin)}")
    if particles.body is not None:
        text += f", body {particles.body}"
    return text


def _vector(values: list[float]) -> str:
    return "[" + ", ".join(f"{v:g}" for v in values) + "]"


def _describe_boundary(box: Box) -> str:
    if box.kind == "open":
        return "open (no wall events, no images)"
    size = "x".join(f"{length:g}" for length in box.size)
    if box.kind == "shearing_sheet":
        z = "" if box.z == "open" else f", periodic z {box.z[0]:g}"
        return (f"shearing sheet {size}, Omega={box.omega:g} (shear-periodic images, Hill kicks "
                f"{box.steps_per_orbit} per orbit{z})")
    if box.kind == "periodic":
        return f"periodic {size} (minimum image, no wall events)"
    return f"walls {size} (wall events, no images)"


def _describe_e(e: float | PowerLaw | Viscoelastic) -> str:
    if isinstance(e, PowerLaw):
        return f"power(v_c={e.v_c:g}, exponent={e.exponent:g})"
    if isinstance(e, Viscoelastic):
        return f"viscoelastic(v_star={e.v_star:g})"
    return f"{e:g}"


def _describe_collisions(collisions: Elastic | Restitution | Rough | UserCollision) -> str:
    if isinstance(collisions, Restitution):
        return f"restitution e={_describe_e(collisions.e)}"
    if isinstance(collisions, Rough):
        if collisions.beta is not None:
            tangential = f"beta={collisions.beta:g} (Walton)"
        elif collisions.e_t is not None:
            tangential = f"e_t={collisions.e_t:g} (pkdgrav; Walton beta={-collisions.e_t:g})"
        else:
            tangential = f"mu={collisions.mu:g} beta0={collisions.beta0:g} (Coulomb-limited Walton)"
        return f"rough e={_describe_e(collisions.e)} {tangential}"
    if isinstance(collisions, UserCollision):
        return f"user {collisions.kernel} params={collisions.params}"
    if isinstance(collisions, Merge):
        when = "at every contact" if collisions.merge == "always" else "below the escape speed"
        return f"merge {when}, else restitution e={_describe_e(collisions.e)}"
    if isinstance(collisions, Outcome):
        return (f"outcome law {collisions.law}: merge, bounce or fragment by impact energy "
                f"(fragments >= {collisions.min_fragment_mass:g}, lighter pieces are debris)")
    if isinstance(collisions, Stick):
        if collisions.stick_below is None:
            return "stick at first contact into rigid aggregates (body engine)"
        return (f"stick below {collisions.stick_below:g}, else bounce with e={collisions.e:g} "
                "(rigid aggregates, body engine)")
    if isinstance(collisions, AggregateBounce):
        rough = "" if collisions.e_t is None else f" e_t={collisions.e_t:g}"
        return f"aggregate_bounce e={collisions.e:g}{rough} (rigid bodies, body engine)"
    return "elastic"


def _on_bodies_text(scene: Scene) -> str:
    """The outcome model on rigid bodies says so (:func:`hsim.scene.resolve.on_bodies`)."""
    from .resolve import on_bodies
    if isinstance(scene.collisions, Outcome) and on_bodies(scene):
        return " (rigid bodies, body engine: merging bodies stick into aggregates)"
    return ""


def _describe_spin(scene: Scene) -> str:
    collisions = scene.collisions
    given = any(g.spin is not None for g in scene.groups)
    bodies = sum(g.body is not None for g in scene.groups)
    if isinstance(collisions, (Rough, Merge, Outcome)) and not _on_bodies_text(scene):
        initial = ", initial spins from particles.spin" if given else ""
        return (f"on (N x 3 angular velocities, I = {collisions.inertia_factor:g} m R²"
                f"{initial})")
    if isinstance(collisions, (Stick, AggregateBounce, Outcome)):
        named = f"{bodies} initial {'body' if bodies == 1 else 'bodies'} from particles.body"
        initial = f", {named}" if bodies else ""
        initial += ", initial spins from particles.spin" if given else ""
        return f"on (per body: orientation, angular momentum, inertia tensor{initial})"
    if isinstance(collisions, UserCollision) and given:
        return "on (N x 3 angular velocities from particles.spin, passed to the user kernel)"
    return "off (no spin arrays)"


def _describe_gravity(g: Gravity | None) -> str:
    if g is None:
        return "off (not compiled)"
    dt = f"dt={g.dt:g}" if isinstance(g.dt, float) else f"dt=eta {g.dt.eta:g} of 1/sqrt(G rho_max)"
    how = f"tree theta={g.theta:g}" if g.method == "tree" else "direct sum"
    return f"kick-drift-kick, G={g.G:g}, {how}, {dt}"


def _describe_collapse(c: Collapse) -> str:
    rules = []
    if c.tc is not None:
        rules.append(f"TC tc={c.tc:g}")
    if c.min_travel is not None:
        rules.append(f"TC min_travel={c.min_travel:g} radii")
    if not c.detect and not rules:
        return "off (not compiled)"
    detect = f"detect (burst {c.burst}, then {c.action})" if c.detect else "no detection"
    return ", ".join([detect] + rules)


def _describe_run(run: Run) -> str:
    ends = []
    if run.until is not None:
        ends.append(f"t = {run.until:g}")
    if run.max_events is not None:
        ends.append(f"{run.max_events} events")
    return "until " + " or ".join(ends) + f" (seed {run.seed})"
