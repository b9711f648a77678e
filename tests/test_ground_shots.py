"""The ground is the shot's colliders (issue 14, item 4), on artists' shots made with
Blender's operators: stairs, a ledge, a low wall (tests/helpers_adopt.build_ground_shot).

Each: hits in the plain bake, none after the dodge, a true re-simulation, the user's data
unchanged, Clear Dodge exact (test_adopt._dodge_and_check). And the point of it: with the
plane of one height the stairs and the ledge shots are not protected (the debris looks
landed at the platform's height), and on the wall shot the fragments the wall stops are
pushed for nothing.
"""

import numpy as np
import pytest
from helpers_adopt import (
    add_box,
    add_cubes,
    add_floor,
    build_ground_shot,
    build_user_shot,
    make_active,
    setup_scene,
)
from test_adopt import _dodge_and_check


def _plane_dodge(scene, monkeypatch):
    """The dodge as it was with one ground height (colliders.plane_ground), and without the
    carry of neighbours in contact (core.carry.CARRY_SHARE_OF_CAP), which pushes debris
    the plane's prediction missed when it sits ahead of debris it did not miss; with the
    escape and the cap of then (the nearest edge, a strict cap: the least push and the
    push past the cap clear the stairs and the ledge even on the plane)."""
    from camdodge_addon import api
    from camdodge_addon.blender import colliders
    from camdodge_addon.core import carry

    with monkeypatch.context() as patch:
        patch.setattr(colliders, "shot_ground", colliders.plane_ground)
        patch.setattr(carry, "CARRY_SHARE_OF_CAP", np.inf)
        result = api.dodge(scene, progress=False, escape="NEAREST_EDGE", cap_policy="STRICT")
    api.clear_dodge(scene, progress=False)
    return result


@pytest.mark.parametrize("kind", ["stairs", "ledge", "wall"])
def test_a_shot_on_its_colliders_is_dodged_and_cleared_exactly(scene, kind, monkeypatch):
    from camdodge_addon.blender.shot import Shot
    from camdodge_addon.core.ground import HeightField

    scene, debris = build_ground_shot(kind)
    assert isinstance(Shot.open(scene).ground_z, HeightField)
    plain, result = _dodge_and_check(scene, debris)
    print(f"{kind}: hits {result.hits_before} -> {result.hits_after}, clip "
          f"{result.clip_before} -> {result.clip_after}, pushed {result.touched}")  # fmt: skip
    before = _plane_dodge(scene, monkeypatch)
    print(f"{kind} on one plane: hits after {before.hits_after}, clip after "
          f"{before.clip_after}, pushed {before.touched}")  # fmt: skip
    if kind in ("stairs", "ledge"):
        # The platform's height for ground: the debris looked landed as it left it.
        assert before.hits_after > 0
    else:
        # The wall stops the low fragments: the plane had them pushed too.
        assert before.hits_after == 0 and before.touched > result.touched


def test_the_colliders_field_reads_the_steps_and_the_platform(scene):
    from camdodge_addon.blender.colliders import plane_ground
    from camdodge_addon.blender.shot import Shot

    scene, debris = build_ground_shot("stairs")
    shot = Shot.open(scene)
    field = shot.ground_z
    # Steps of 0.4 m every 0.4 m from y = 1.2, the landing at 1.6 m from y = 2.4, the floor.
    y = np.array([0.5, 1.4, 1.8, 2.2, 3.0, 3.9])
    points = np.stack([np.zeros_like(y), y, np.full_like(y, 5.0)], axis=1)
    heights = field.support_height(points, points[:, 2])
    assert heights == pytest.approx([0.0, 0.4, 0.8, 1.2, 1.6, 1.6], abs=1e-6)
    # The plane of one height: the platform under the debris.
    assert plane_ground(scene, debris) == pytest.approx(1.6, abs=1e-6)


def test_a_fragment_bound_for_a_riser_is_no_candidate_one_over_the_steps_is(scene):
    """The prediction on Blender's own colliders (the stairs shot's): the same states on
    the plane of one height and on the field."""
    from camdodge_addon.blender.colliders import plane_ground
    from camdodge_addon.blender.shot import Shot
    from camdodge_addon.core.prospect import collision_prospect

    scene, debris = build_ground_shot("stairs")
    shot = Shot.open(scene)
    kwargs = dict(camera_speed=0.0, gravity=shot.gravity, safety_radius=0.3, mode="CONE")
    # Thrown up the stairs from the floor at a camera 0.3 m over the landing: it clears
    # the three steps (0.88, 1.09, 1.28 m up at their risers) and meets the landing's riser
    # (y = 2.4, 1.6 m high) at 1.46 m, t = 0.158 s; on the floor's plane it flies on into
    # the camera's sphere (at about t = 0.22 s).
    camera = np.array([0.0, 3.5, 1.9])
    state, velocity = np.array([[0.0, 0.5, 0.5]]), np.array([[0.0, 12.0, 6.83]])
    on_floor, tau = collision_prospect(state, velocity, camera, ground_z=0.0, **kwargs)
    # (|P(t) - C| = 0.3 with P(t) = (0, 0.5 + 12t, 0.5 + 6.83t - 4.905t^2): t = 0.22656 s)
    assert on_floor[0] and tau[0] == pytest.approx(0.22656, abs=1e-5)
    on_field, _ = collision_prospect(state, velocity, camera, ground_z=shot.ground_z, **kwargs)
    assert not on_field[0]
    # Thrown off the landing down the stairs at a camera below it: on the platform's plane
    # (1.6 m, the one height the shot had) it has landed at t = 0.3 s, 1.5 m short of the
    # camera; over the steps (1.80, 1.75, 1.65, 1.48 m up at their edges) it is predicted.
    ledge = plane_ground(scene, debris)
    camera = np.array([0.0, 0.5, 1.0])
    state, velocity = np.array([[0.0, 3.0, 1.75]]), np.array([[0.0, -5.0, 1.0]])
    on_ledge, _ = collision_prospect(state, velocity, camera, ground_z=ledge, **kwargs)
    assert not on_ledge[0]
    on_field, tau = collision_prospect(state, velocity, camera, ground_z=shot.ground_z, **kwargs)
    # (|P(t) - C| = 0.3 with P(t) = (0, 3 - 5t, 1.75 + t - 4.905t^2): t = 0.45404 s, by when
    # it has passed the steps: y = 0.73 m, over the floor, 1.19 m up)
    assert on_field[0] and tau[0] == pytest.approx(0.45404, abs=1e-5)


def test_a_floor_alone_keeps_one_height(scene):
    """Flat shots are as before: a plane at the floor's height, no field."""
    from camdodge_addon.blender.shot import Shot

    scene, debris = build_user_shot("handoff")
    assert Shot.open(scene).ground_z == 0.0


def test_a_level_floor_is_known_without_building_its_field(scene):
    """A floor of level pieces (a plane, an upright box turned about Z) is found flat from
    the pieces alone, as its field finds it; a tilted piece builds the field."""
    import bpy

    from camdodge_addon.blender import colliders
    from camdodge_addon.blender.colliders import shot_ground
    from camdodge_addon.core.ground import HeightField

    scene = setup_scene()
    add_floor()
    slab = add_box((-2.0, -2.0, -1.0), (2.0, 2.0, 0.0), name="Slab")
    slab.rigid_body.collision_shape = "BOX"
    slab.rotation_euler = (0.0, 0.0, 0.5)
    cubes = add_cubes(n=3, center=(0.0, 0.0, 2.0))
    make_active(cubes)
    bpy.context.view_layer.update()
    solids = colliders.passive_colliders(scene, cubes)
    assert len(solids) == 2 and colliders.level_height(solids) == pytest.approx(0.0, abs=1e-6)
    field = colliders.ground_field(scene, cubes, ((-1.0, -1.0), (1.0, 1.0)), solids)
    assert field.flat_height() == pytest.approx(0.0, abs=1e-6)
    assert shot_ground(scene, cubes) == 0.0
    slab.rotation_euler = (0.3, 0.0, 0.5)
    bpy.context.view_layer.update()
    assert colliders.level_height(solids) is None
    assert isinstance(shot_ground(scene, cubes), HeightField)
