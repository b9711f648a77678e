"""The artist's force fields in the prediction (core.effectors, blender.effectors): the model
of Blender's push measured against true bakes, the push still to come folded into the
predicted state, and the fields it cannot follow named."""

import numpy as np
import pytest
from helpers_adopt import add_keyed_field, make_active, setup_scene
from test_round_trips import BakeWatch

FPS = 24


def _integrate(position, velocity, accelerations, gravity, substeps, dt):
    """Bullet's semi-implicit substeps: (F+1, 3) positions, one frame's acceleration a step."""
    path = [np.array(position, dtype=float)]
    p, v = np.array(position, dtype=float), np.array(velocity, dtype=float)
    for a in accelerations:
        for _ in range(substeps):
            v = v + (a + gravity) * dt / substeps
            p = p + v * dt / substeps
        path.append(p.copy())
    return np.array(path)


def test_the_push_still_to_come_is_folded_so_the_ballistic_path_is_the_true_one_after_it():
    """A field keyed on for three frames, seen one frame into its push: from the folded
    state, the ballistic path (gravity alone) is the body's path once the push is over."""
    from camdodge_addon.core import effectors

    dt, substeps, gravity = 1.0 / FPS, 10, np.array([0.0, 0.0, -9.81])
    field = effectors.FieldTrack(
        kind="FORCE", origin=np.array([0.0, -1.0, 1.0]), axis=np.array([0.0, 0.0, 1.0]),
        first_frame=1, strengths=np.array([0.0, 0.0, 500.0, 500.0, 500.0] + [0.0] * 20),
    )  # fmt: skip
    mass = np.array([2.0])
    start, velocity = np.array([[0.0, 0.0, 1.0]]), np.array([[0.0, 1.5, 0.0]])
    # the state of frame 3 (the step into it pushed); the steps into 4 and 5 still to come
    pushes = [effectors.accelerations([field], f, start, velocity, mass, FPS)[0] for f in (4, 5)]
    true = _integrate(start[0], velocity[0], pushes + [np.zeros(3)] * 10, gravity, substeps, dt)
    folded_p, folded_v = effectors.pending([field], 4, start, velocity, mass, FPS, dt, substeps)
    times = np.arange(len(true)) * dt
    ballistic = folded_p[0] + folded_v[0] * times[:, None] + 0.5 * gravity * times[:, None] ** 2
    # Exact from the end of the push on (each push over its own step is Bullet's
    # (n + 1) / (2n) dt^2), but for the substeps' own gravity term, g t dt / (2n).
    substep_term = 0.5 * gravity * times[:, None] * dt / substeps
    np.testing.assert_allclose(ballistic[2:] + substep_term[2:], true[2:], atol=1e-12)
    assert np.abs(ballistic[1] + substep_term[1] - true[1]).max() > 1e-4  # (not during it)
    assert np.linalg.norm(folded_v - velocity) == pytest.approx(2 * 500.0 / (2.0 * FPS) * dt)
    # no field ahead: the state as it was, the same arrays
    quiet = effectors.pending([field], 12, start, velocity, mass, FPS, dt, substeps)
    assert quiet[0] is start and quiet[1] is velocity


def _boxes(locations, masses):
    import bpy

    boxes = []
    for location in locations:
        bpy.ops.mesh.primitive_cube_add(size=0.2, location=location)
        boxes.append(bpy.context.object)
    make_active(boxes)
    for box, mass in zip(boxes, masses, strict=True):
        box.rigid_body.mass = mass
    return boxes


def _baked_paths(scene, boxes, frames):
    """(F,N,3) the boxes' paths at ``frames`` after a true simulation (watched)."""
    from camdodge_addon.blender import world

    watch = BakeWatch(scene)
    with watch.watching():
        world.bake(scene, progress=False)
    assert watch.starts[:1] == [True], "the bake must re-simulate, not play the cache back"
    paths = []
    for frame in frames:
        scene.frame_set(frame)
        paths.append([np.array(box.matrix_world.translation) for box in boxes])
    return np.array(paths)


def _model_paths(tracks, start, masses, frames, substeps, gravity):
    """(F,N,3) the model's paths from rest at ``frames[0]``: each frame's push from the
    state at its start (core.effectors.accelerations), Bullet's substeps."""
    from camdodge_addon.core import effectors

    p, v = np.array(start, dtype=float), np.zeros((len(start), 3))
    paths = [p.copy()]
    for frame in frames[1:]:
        a = effectors.accelerations(tracks, frame, p, v, masses, FPS)
        for _ in range(substeps):
            v = v + (a + gravity) / (FPS * substeps)
            p = p + v / (FPS * substeps)
        paths.append(p.copy())
    return np.array(paths)


@pytest.mark.parametrize("kind", ["FORCE", "WIND"])
def test_the_model_of_a_field_s_push_follows_blender_s_bake(scene, kind):
    """Boxes of 1-4 kg, apart, pushed by the artist's field keyed on for three frames: a
    FORCE field with falloff power 1.5, a minimum and a maximum distance (one box beyond
    it) and the world's weights at 0.8 x 0.5; or a plane WIND field with flow, its
    drag all along. The model's paths stay within 3% of how far each box went."""
    from camdodge_addon.blender.effectors import field_tracks

    setup_scene()
    locations = [(x, y, 5.0 + 0.3 * y) for x in (-1.5, -0.5, 0.5, 1.5) for y in (0.0, 1.0)]
    masses = [1.0, 2.0, 3.0, 4.0, 1.5, 2.5, 3.5, 1.0]
    if kind == "FORCE":
        locations[-1] = (0.0, 3.5, 5.0)  # beyond the maximum distance: never pushed
    boxes = _boxes(locations, masses)
    field = add_keyed_field((0.0, -1.0, 5.0), 1000.0, frames=(3, 5))
    weights = scene.rigidbody_world.effector_weights
    if kind == "FORCE":
        field.field.falloff_power = 1.5
        field.field.use_min_distance, field.field.distance_min = True, 0.9
        field.field.use_max_distance, field.field.distance_max = True, 4.0
        weights.all, weights.force = 0.8, 0.5
    else:
        field.field.type = "WIND"  # (the keys stay: strength on for frames 3-5)
        field.field.shape = "PLANE"
        field.field.flow = 1.0
        field.rotation_euler = (-1.2, 0.0, 0.3)  # blowing mostly along +Y
    weights.gravity = 0.0  # the field alone moves them (the test's own rule)
    setup_scene()
    frames = np.arange(2, 13)
    baked = _baked_paths(scene, boxes, frames)
    tracks, unpredicted = field_tracks(scene, 1, 13)
    assert unpredicted == [] and [t.kind for t in tracks] == [kind]
    substeps = scene.rigidbody_world.substeps_per_frame
    model = _model_paths(tracks, baked[0], np.array(masses), frames, substeps, np.zeros(3))
    travel = np.linalg.norm(baked[-1] - baked[0], axis=1)
    error = np.linalg.norm(model - baked, axis=2).max(axis=0)
    if kind == "FORCE":
        assert travel[-1] < 1e-6 and error[-1] < 1e-6  # beyond the maximum distance
        travel, error = travel[:-1], error[:-1]
    assert travel.min() > 0.05, travel
    assert (error < 0.03 * travel).all(), (error / travel).round(4)


def test_fields_the_prediction_cannot_follow_are_named_and_camdodge_s_own_are_left_out(scene):
    """A vortex field is named (with why) for the dodge's warning; a field that never pushes
    in the shot, one outside the world's effector collection and CamDodge's own pushes are
    not counted; a plain force field is a track."""
    import bpy

    from camdodge_addon import tags
    from camdodge_addon.blender.effectors import field_tracks, unpredicted_warning

    setup_scene()
    _boxes([(0.0, 0.0, 1.0)], [1.0])
    add_keyed_field((0.0, -1.0, 1.0), 800.0, frames=(3, 4)).name = "Blast"
    bpy.ops.object.effector_add(type="VORTEX", location=(1.0, 0.0, 0.0))
    bpy.context.object.name, bpy.context.object.field.strength = "Swirl", 5.0
    bpy.ops.object.effector_add(type="FORCE", location=(2.0, 0.0, 0.0))
    bpy.context.object.name, bpy.context.object.field.strength = "Idle", 0.0
    bpy.ops.object.effector_add(type="FORCE", location=(3.0, 0.0, 0.0))
    ours = bpy.context.object
    ours.name, ours.field.strength, ours[tags.ACTUATOR] = "Ours", 50.0, tags.FIELD
    tracks, unpredicted = field_tracks(scene, 1, 24)
    assert [t.strengths.max() for t in tracks] == [800.0]
    assert unpredicted == [("Swirl", "a vortex field")]
    assert "'Swirl' (a vortex field)" in unpredicted_warning(unpredicted)
    # A collection excluded from the view layer does not act.
    hidden = bpy.data.collections.new("Switched off")
    scene.collection.children.link(hidden)
    bpy.ops.object.effector_add(type="FORCE", location=(4.0, 0.0, 0.0))
    off = bpy.context.object
    off.field.strength = 300.0
    for owner in off.users_collection:
        owner.objects.unlink(off)
    hidden.objects.link(off)
    layer = bpy.context.view_layer.layer_collection.children[hidden.name]
    assert sorted(t.strengths.max() for t in field_tracks(scene, 1, 24)[0]) == [300.0, 800.0]
    layer.exclude = True
    bpy.context.view_layer.update()
    assert [t.strengths.max() for t in field_tracks(scene, 1, 24)[0]] == [800.0]
    # With an effector collection, only its fields act on the world (Blender's rule).
    collection = bpy.data.collections.new("Wind only")
    scene.collection.children.link(collection)
    scene.rigidbody_world.effector_weights.collection = collection
    assert field_tracks(scene, 1, 24) == ([], [])


def test_the_dodge_names_a_field_it_does_not_predict(scene):
    """A vortex field blowing on an artist's shot: the dodge runs and says which field it
    could not follow (the panel's report and Results show the warning)."""
    import bpy

    artist_shots = _artist_shots()
    from camdodge_addon import api

    built, _, _ = artist_shots.build(artist_shots.draw(263, 0))
    bpy.ops.object.effector_add(type="VORTEX", location=(0.0, 1.0, 0.0))
    bpy.context.object.name, bpy.context.object.field.strength = "Swirl", 2.0
    warnings = api.dodge(built, progress=False).warnings
    assert any("'Swirl' (a vortex field) is not predicted" in w for w in warnings), warnings


def _artist_shots():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))
    import artist_shots

    return artist_shots


def test_evaluate_replays_the_controller_s_candidates_with_the_artist_s_field(scene, monkeypatch):
    """An artist's shot thrown by a keyed field (scripts/artist_shots.py, seed 263): the
    candidates Evaluate replays from the bake are the ones the steered pass saw, frame for
    frame (from the replay's first frame on); taken for ballistic they are not."""
    artist_shots = _artist_shots()
    from camdodge_addon import api
    from camdodge_addon.stages import evaluate

    built, _, _ = artist_shots.build(artist_shots.draw(263, 0))
    steered = np.array(api.dodge(built, progress=False).candidates_per_frame)
    replayed = np.array(api.evaluate(built)["candidates_per_frame"])
    first = int(np.flatnonzero(replayed)[0])
    assert first <= 2 and steered[first:].max() > 10
    np.testing.assert_array_equal(replayed[first:], steered[first:])
    monkeypatch.setattr(evaluate, "field_tracks", lambda *_: ([], []))
    ballistic = np.array(api.evaluate(built)["candidates_per_frame"])
    assert (ballistic[first:] != steered[first:]).any()


def test_a_steady_wind_toward_the_lens_is_followed_only_a_short_way_ahead(scene, monkeypatch):
    """Artists' seed 1 (cubes handed off at the lens) with a wind blowing them on at 4 m/s^2
    for the whole shot. Folded in far ahead (0.5 s), the push made the prediction late for
    what the wind keeps bringing in, and 2 cubes the dodge could steer clear hit; 0.2 s
    ahead (core.effectors.LOOKAHEAD_S) none does."""
    import math

    import bpy

    artist_shots = _artist_shots()
    from camdodge_addon import api

    build = artist_shots.build

    def windy(shot):
        built, debris, first = build(shot)
        bpy.ops.object.effector_add(type="WIND", location=(0.0, 10.0, 1.0))
        wind = bpy.context.object
        wind.rotation_euler = (math.radians(90.0), 0.0, 0.0)  # its Z along -Y, at the lens
        mass = float(np.mean([d.rigid_body.mass for d in debris]))
        wind.field.strength = 4.0 * mass * built.render.fps
        wind.field.flow = 0.0
        api.bake(built, progress=False)
        return built, debris, first

    monkeypatch.setattr(artist_shots, "build", windy)
    report = artist_shots.run(1)
    assert report["threatened_steerable"] >= artist_shots.MIN_THREATENED
    assert report["steerable_hits_after"] == [], report["steerable_hits_after"]
