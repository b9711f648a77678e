"""Random shots for the reliability test and its benchmark: draw, build, dodge, judge.

A shot draws camera pose, fps, gravity, object size (5 cm to 50 m), fragment count and
camera speed at random (``draw``), scaled as an artist would for the object's size, and the
blast is aimed to throw debris at the dollying camera, gravity's drop included. It must
threaten the camera: ``make`` builds and bakes draws of the seed until the plain bake sends
at least ``MIN_THREATENED`` fragments the dodge could steer clear into the protected sphere
(each try draws anew; the tries are recorded), so a shot always gives the dodge work.

Steerable (docs/RELIABILITY.md): take a fragment's unsteered (plain-bake) flight and the
first frame at which its bounding sphere enters the camera's protected sphere, at time tau
after the first steered step (the blast frame + 2; before it the fragments are still in the
kinematic hand-off). The most the dodge may do is push at its cap a_max for that whole time,
which moves the fragment sideways by 0.5 * a_max * tau^2. It is steerable when that reaches
the protected radius plus its own and it was not inside the sphere already when steering
began. ``judge`` names every exempted fragment with its reason.

Used by tests/test_random_shots.py (5 shots) and scripts/bench_random_shots.py (20 or more).
"""

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
for _path in (ROOT, ROOT / "scenes"):
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

MIN_THREATENED = 3
MAX_TRIES = 16
FIRST_STEERED_INDEX = 2  # blast at frame 1: the first steered step ends at frame 3

from random_scenes import build, draw  # noqa: E402


def dodge_settings(shot):
    size = shot["size"]
    return {
        "mode": "CONE",
        "camera_speed": max(shot["camera_speed"], 0.05 * size),
        "safety_radius": 0.15 * size,
        "margin": 0.05 * size,
        "k": 3.0 * size,
        "cap": 60.0 * size,
        "cap_mode": "ACCELERATION",
    }


def _trajectories(scene):
    from camdodge_addon import api
    from camdodge_addon.blender.bodies import shot_fragments
    from camdodge_addon.blender.camera import camera_track
    from camdodge_addon.blender.geometry import bounding_radii

    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    fragments = shot_fragments(scene)
    positions = api.read_transforms(fragments, frames, scene=scene)[0]
    cameras = np.array([camera_track(scene, scene.camera, [f])[0][0] for f in frames])
    return fragments, positions, cameras, bounding_radii(fragments)


def threat(shot, plain, cameras, radii):
    """Which fragments the plain bake sends into the sphere, and the exemptions' reasons."""
    from camdodge_addon.core import intrusions

    settings = dodge_settings(shot)
    r_safe, first_index = settings["safety_radius"], FIRST_STEERED_INDEX
    hit, first = intrusions.camera_hits(plain, radii, cameras, r_safe)
    offsets = plain[first_index] - cameras[first_index]
    steerable, exempt = exemptions(
        hit, first, offsets, radii, r_safe, settings["cap"], shot["fps"], first_index
    )
    return hit, steerable, exempt


def exemptions(hit, first, offsets, radii, r_safe, cap, fps, first_index):
    """(steerable (N,) bool, {index: reason}) of the ``hit`` (N,) fragments of a plain
    flight, first in the protected sphere ``r_safe`` (m) at frame index ``first`` (N,): a hit
    is exempted when its ``offsets`` (N,3) from the lens at frame index ``first_index``
    (steering's first state) put it inside the sphere already, or when pushing at the cap
    (m/s^2) from then to its impact moves it less than r_safe plus its radius."""
    tau = np.maximum(first - first_index, 0) / fps
    inside = np.linalg.norm(offsets, axis=1) < r_safe + radii
    reach = 0.5 * cap * tau**2
    exempt = {}
    for i in np.flatnonzero(hit):
        if inside[i]:
            exempt[int(i)] = "inside the protected sphere when steering began"
        elif reach[i] < r_safe + radii[i]:
            exempt[int(i)] = (
                f"out of reach: at the cap it moves {reach[i]:.3g} m in the {tau[i]:.3g} s "
                f"before impact, it needs {r_safe + radii[i]:.3g} m"
            )
    steerable = np.ones(len(radii), dtype=bool)
    steerable[list(exempt)] = False
    return steerable, exempt


def make(seed):
    """Build the seed's first draw that threatens the camera enough; returns (shot, scene,
    tries). Raises RuntimeError when none of ``MAX_TRIES`` draws does."""
    tries = []
    for attempt in range(MAX_TRIES):
        shot = draw(seed, attempt)
        scene, _ = build(shot)
        _, plain, cameras, radii = _trajectories(scene)
        hit, steerable, _ = threat(shot, plain, cameras, radii)
        threatened = int((hit & steerable).sum())
        tries.append(threatened)
        if threatened >= MIN_THREATENED:
            return shot, scene, tries
    raise RuntimeError(
        f"seed {seed}: no draw threatens {MIN_THREATENED} steerable fragments ({tries})"
    )


def run(seed):
    """Make the seed's shot, dodge it, judge it; returns a JSON-ready dict."""
    from camdodge_addon import api
    from camdodge_addon.core import intrusions

    shot, scene, tries = make(seed)
    fragments, plain, cameras, radii = _trajectories(scene)
    settings = dodge_settings(shot)
    result = api.dodge(scene, progress=False, verify=False, **settings)
    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    steered = api.read_transforms(fragments, frames, scene=scene)[0]
    hit_before, steerable, exempt = threat(shot, plain, cameras, radii)
    hit, _ = intrusions.camera_hits(steered, radii, cameras, settings["safety_radius"])
    return {
        "shot": shot,
        "tries": tries,
        "fragments": len(fragments),
        "dodged_fragments": result.fragments,
        "hits_before": int(hit_before.sum()),
        "threatened_steerable": int((hit_before & steerable).sum()),
        "hits_after": int(hit.sum()),
        "unsteered_hits": [int(i) for i in np.flatnonzero(hit & steerable)],
        "exempted": {fragments[i].name: reason for i, reason in exempt.items()},
        "exempted_hits_after": int((hit & ~steerable).sum()),
        "clearance_m": intrusions.clearance(steered, radii, cameras),
        "safety_radius": settings["safety_radius"],
    }
