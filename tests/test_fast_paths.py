"""The dodge's fast paths give the results of the slow ones.

- The danger set from the launch state: no plain bake first, the same shot whether or not a
  plain bake is in the cache, and a second pass only for fragments knocked into danger.
- The bake's own recording instead of reading the cache back frame by frame: the same
  numbers, and never a stale recording (an edit after the bake is read anew).
"""

import functools

import numpy as np
import pytest
from helpers_scene import build_paper_shot, divergence, keyed_forces
from test_round_trips import BakeWatch

FRAMES = 48
PAPER_DODGE = {"mode": "CONE", "k": 3.0, "camera_speed": 1.0, "safety_radius": 0.35}
FROM_LAUNCH = {**PAPER_DODGE, "danger_from": "LAUNCH"}


def _positions(scene, fragments):
    from camdodge_addon.blender import world

    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    return world.read_transforms(fragments, frames, scene=scene)[0]


def _steered(scene, fragments):
    """(positions (F,N,3), motor forces keyed (F,M,3)) of a dodged shot."""
    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    return _positions(scene, fragments), keyed_forces(scene, frames)


def _assert_same_shot(scene, fragments, again, first, redo):
    """Two dodges gave the same shot to the bit; if not, say where the keys and the
    trajectories parted (keys alike but trajectories not: Bullet's side), and which of the
    two a third dodge (``redo``, run only then) repeats: which one was the odd one out."""
    where = divergence(again[0], first[0], scene.frame_start)
    if not where:
        return
    keys = divergence(again[1], first[1], scene.frame_start) or "are the same"
    from camdodge_addon import api

    api.clear_dodge(scene, progress=False)
    redo()
    third = _positions(scene, fragments)
    repeats = [n for n, shot in (("first", first[0]), ("second", again[0])) if
               np.array_equal(third, shot)] or ["neither"]  # fmt: skip
    raise AssertionError(
        f"the second dodge's shot differs {where}; its keys {keys}; a third dodge repeats "
        f"{repeats[0]}"
    )


def test_dodge_without_a_plain_bake_is_one_bake_and_the_same_shot(scene):
    from camdodge_addon import api

    scene, fragments = build_paper_shot(count=125, frame_end=FRAMES, bake=False)
    with BakeWatch(scene).watching() as watch:
        first = api.dodge(scene, progress=False, **FROM_LAUNCH)
    watch.assert_resimulated(1 + first.reruns)  # the steered pass(es), no plain bake
    assert len(watch.starts) == 1 + first.reruns
    assert first.hits_before is None and first.plain_bake_seconds == 0.0
    assert first.hits_after == 0 and first.clip_after == 0
    dodged = _steered(scene, fragments)
    # From a baked plain shot the danger set is the same (the launch's): so is the shot,
    # and now the "before" is measured from the cache.
    api.clear_dodge(scene, progress=False)
    second = api.dodge(scene, progress=False, **FROM_LAUNCH)
    assert second.hits_before > 0
    assert second.actuated == first.actuated
    redo = functools.partial(api.dodge, scene, progress=False, **FROM_LAUNCH)
    _assert_same_shot(scene, fragments, _steered(scene, fragments), dodged, redo)


def test_a_fragment_knocked_into_danger_gets_motors_and_a_second_pass(scene, monkeypatch):
    from camdodge_addon import api
    from camdodge_addon.stages import dodge

    scene, _ = build_paper_shot(count=125, frame_end=FRAMES, bake=False)
    # A launch prediction that misses every fragment: all the pass's candidates lack motors.
    monkeypatch.setattr(
        dodge, "launch_danger_set", lambda positions, *a, **k: np.zeros(len(positions), bool)
    )
    result = api.dodge(scene, progress=False, **FROM_LAUNCH)
    assert result.reruns >= 1
    assert result.actuated > 0 and result.hits_after == 0
    assert not any("without a motor" in w for w in result.warnings)


def test_by_default_an_unbaked_explode_shot_is_not_baked_plain_first(scene):
    """AUTO, the default: one steered pass from the launch state, no plain bake."""
    from camdodge_addon import api

    scene, fragments = build_paper_shot(count=125, frame_end=FRAMES, bake=False)
    with BakeWatch(scene).watching() as watch:
        result = api.dodge(scene, progress=False, **PAPER_DODGE)
    watch.assert_resimulated(1 + result.reruns)
    assert len(watch.starts) == 1 + result.reruns
    assert result.plain_bake_seconds == 0.0 and result.hits_before is None
    assert result.hits_after == 0 and result.clip_after == 0
    launched = _steered(scene, fragments)
    api.clear_dodge(scene, progress=False)
    forced = api.dodge(scene, progress=False, **FROM_LAUNCH)
    assert forced.actuated == result.actuated
    redo = functools.partial(api.dodge, scene, progress=False, **FROM_LAUNCH)
    _assert_same_shot(scene, fragments, _steered(scene, fragments), launched, redo)


def test_by_default_a_plain_shot_in_the_cache_gives_the_danger_set_and_the_before(scene):
    from camdodge_addon import api

    scene, fragments = build_paper_shot(count=125, frame_end=FRAMES, bake=True)
    with BakeWatch(scene).watching() as watch:
        result = api.dodge(scene, progress=False, **PAPER_DODGE)
    watch.assert_resimulated(1 + result.reruns)  # the steered pass only: the plain one reused
    assert result.plain_bake_seconds == 0.0 and result.hits_before > 0
    assert result.hits_after == 0
    dodged = _steered(scene, fragments)
    api.clear_dodge(scene, progress=False)
    forced = api.dodge(scene, progress=False, danger_from="PLAIN", **PAPER_DODGE)
    assert (forced.hits_before, forced.actuated) == (result.hits_before, result.actuated)
    redo = functools.partial(api.dodge, scene, progress=False, danger_from="PLAIN", **PAPER_DODGE)
    _assert_same_shot(scene, fragments, _steered(scene, fragments), dodged, redo)


def test_plain_bakes_the_plain_shot_first_when_none_is_cached(scene):
    from camdodge_addon import api

    scene, _ = build_paper_shot(count=125, frame_end=FRAMES, bake=False)
    with BakeWatch(scene).watching() as watch:
        result = api.dodge(scene, progress=False, danger_from="PLAIN", **PAPER_DODGE)
    watch.assert_resimulated(2)
    assert result.plain_bake_seconds > 0 and result.hits_before > 0 and result.hits_after == 0


def test_by_default_a_shot_launched_otherwise_is_baked_plain_first(scene):
    """No launch keys to predict from (an artist's hand-off): the plain bake comes first."""
    from helpers_adopt import build_user_shot
    from test_adopt import SimulationWatch

    from camdodge_addon import api

    scene, _ = build_user_shot("handoff")
    with SimulationWatch(scene).watching() as watch:
        result = api.dodge(scene, progress=False)
    watch.assert_resimulated(2)
    assert result.plain_bake_seconds > 0 and result.hits_before > 0 and result.hits_after == 0


@pytest.fixture
def baked(scene):
    return build_paper_shot(count=27, frame_end=24)


def test_evaluate_from_the_recording_equals_reading_the_cache(baked, monkeypatch):
    from camdodge_addon import api
    from camdodge_addon.blender import recordings
    from camdodge_addon.blender import states as shot_module

    scene, _ = baked
    assert recordings.last_bake(scene) is not None
    reads = []
    read_matrices = shot_module.read_matrices

    def counted(*args, **kwargs):
        reads.append(args[1])
        return read_matrices(*args, **kwargs)

    monkeypatch.setattr(shot_module, "read_matrices", counted)
    recorded = api.evaluate(scene, **PAPER_DODGE)
    assert reads == []  # from the recording: no frame read back
    monkeypatch.setattr(recordings, "last_bake", lambda scene: None)
    read_back = api.evaluate(scene, **PAPER_DODGE)
    assert len(reads) == 1 and len(reads[0]) == scene.frame_end - scene.frame_start + 1
    assert recorded.keys() == read_back.keys()
    for key in recorded:
        np.testing.assert_equal(recorded[key], read_back[key], err_msg=key)


def test_a_recording_is_not_used_once_the_shot_or_camera_changed(baked):
    from camdodge_addon import api
    from camdodge_addon.blender import recordings

    scene, _ = baked
    assert recordings.last_bake(scene) is not None
    before = api.evaluate(scene, **PAPER_DODGE)
    camera = scene.camera
    camera.delta_location = (0.0, 0.0, 3.0)  # 3 m up, keys kept: the debris misses it
    assert recordings.last_bake(scene) is None
    after = api.evaluate(scene, **PAPER_DODGE)
    assert before["hits"] > 0 and after["hits"] == 0
    camera.delta_location = (0.0, 0.0, 0.0)
    assert recordings.last_bake(scene) is not None  # the same shot and camera again
    api.free_bake(scene)
    assert recordings.last_bake(scene) is None


def test_the_bulk_reader_follows_its_pool_when_objects_come_and_go(scene):
    """The matrix reader skips the per-read length check: a pool that changed size is
    re-indexed (ours read right), and one of ours gone is a clear error."""
    import bpy

    from camdodge_addon.blender.recordings import MatrixReader
    from camdodge_addon.errors import CamDodgeError

    objects = []
    for i in range(4):
        bpy.ops.mesh.primitive_cube_add(size=0.2, location=(i, 2.0 * i, 0.5 * i))
        objects.append(bpy.context.object)
    ours = objects[1:3]
    reader = MatrixReader(scene.collection.objects, ours)
    expected = np.array([[1.0, 2.0, 0.5], [2.0, 4.0, 1.0]])
    np.testing.assert_allclose(reader.positions(), expected)
    bpy.ops.mesh.primitive_cube_add(size=0.2, location=(9.0, 9.0, 9.0))  # the pool grows
    bpy.data.objects.remove(objects[0])  # and shrinks in front of ours
    np.testing.assert_allclose(reader.positions(), expected)
    bpy.data.objects.remove(objects[3])
    np.testing.assert_allclose(reader.positions(), expected)
    bpy.data.objects.remove(ours[0])
    with pytest.raises(CamDodgeError, match="not in the shot any more"):
        reader.positions()


def test_a_private_pool_is_read_once_a_frame_and_still_notices_a_deleted_object(scene):
    """Live mode's reading collection (linked to no scene, only CamDodge links into it) is
    read without the membership check, one bulk read a frame; an object of ours deleted
    shrinks it, which is still a clear error. The fragments' own collection is checked."""
    import bpy

    from camdodge_addon import tags
    from camdodge_addon.blender.recordings import MatrixReader
    from camdodge_addon.blender.states import is_reading_pool
    from camdodge_addon.errors import CamDodgeError

    objects = []
    for i in range(3):
        bpy.ops.mesh.primitive_cube_add(size=0.2, location=(i, 2.0 * i, 0.5 * i))
        objects.append(bpy.context.object)
    private = bpy.data.collections.new("reading")
    private[tags.READING_POOL] = scene.session_uid
    for obj in objects:
        private.objects.link(obj)
    assert is_reading_pool(private.objects) and not is_reading_pool(scene.collection.objects)
    assert not is_reading_pool(bpy.data.objects)
    reader = MatrixReader(private.objects, objects, private=True)
    reads = []
    original_read = reader._pool_unchanged

    def counted():
        reads.append(1)
        return original_read()

    reader._pool_unchanged = counted
    expected = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 0.5], [2.0, 4.0, 1.0]])
    np.testing.assert_allclose(reader.positions(), expected)
    before = reader._uids.copy()
    objects[0].location.x = 5.0
    bpy.context.view_layer.update()
    np.testing.assert_allclose(reader.positions()[0], [5.0, 0.0, 0.0])
    np.testing.assert_array_equal(reader._uids, before)  # the ids were not read again
    assert len(reads) == 2
    bpy.data.objects.remove(objects[1])
    with pytest.raises(CamDodgeError, match="not in the shot any more"):
        reader.positions()


def test_the_state_reader_walks_the_fragments_own_collection(baked):
    """Not the rigid body world's, which also holds every motor's helper body."""
    from camdodge_addon import api
    from camdodge_addon.blender.shot import Shot
    from camdodge_addon.blender.states import StateReader

    scene, fragments = baked
    api.dodge(scene, progress=False, **PAPER_DODGE)
    world_objects = scene.rigidbody_world.collection.objects
    shot = Shot.open(scene)
    reader = StateReader(shot)
    assert len(reader.reader.pool) == len(fragments) < len(world_objects)
    positions, _ = reader.state()
    expected = np.array([f.matrix_world.translation for f in shot.fragments])
    np.testing.assert_allclose(positions, expected + 0.0, atol=1e-6)
    # One fragment moved to a collection of its own: no collection holds them all but the
    # world's.
    import bpy

    moved = shot.fragments[0]
    elsewhere = bpy.data.collections.new("Elsewhere")
    scene.collection.children.link(elsewhere)
    for collection in moved.users_collection:
        if collection != scene.rigidbody_world.collection:
            collection.objects.unlink(moved)
    elsewhere.objects.link(moved)
    assert StateReader(shot).reader.pool == world_objects
    np.testing.assert_allclose(StateReader(shot).state()[0], expected + 0.0, atol=1e-6)


@pytest.mark.parametrize(
    "keys, interpolation, extrapolation, cycles",
    [
        ([(10, 1.0), (11, 0.0)], "CONSTANT", "CONSTANT", False),  # Explode's hand-off
        ([(10, 0.0), (20, 1.0)], "CONSTANT", "CONSTANT", False),  # on from 20 to the end
        ([(2, 1.0), (3, 0.0)], "CONSTANT", "CONSTANT", False),  # off before the range
        ([(70, 1.0), (80, 0.0)], "CONSTANT", "CONSTANT", False),  # keys past the range
        ([(10, 0.0), (11, 0.2)], "LINEAR", "LINEAR", False),  # rises on past its keys
        ([(10, 1.0), (12, 0.0)], "CONSTANT", "CONSTANT", True),  # repeats (Cycles)
        ([(10.5, 1.0), (10.7, 0.0)], "BEZIER", "CONSTANT", False),  # subframe keys
        ([(10, 1.0), (14, 0.0)], "BEZIER", "CONSTANT", False),
    ],
)
def test_the_last_animated_frame_read_from_the_keys_equals_reading_every_frame(
    scene, keys, interpolation, extrapolation, cycles
):  # fmt: skip
    import bpy

    from camdodge_addon.blender import compat
    from camdodge_addon.blender.bodies import _last_animated_frame

    obj = bpy.data.objects.new("Switch", None)
    scene.collection.objects.link(obj)
    fcurve = compat.ensure_fcurve(obj, "location", 0)
    frames, values = zip(*keys, strict=True)
    compat.set_keys(fcurve, list(frames), list(values), interpolation)
    fcurve.extrapolation = extrapolation
    if cycles:
        fcurve.modifiers.new("CYCLES")
    start, end = 5, 60
    every = [f for f in range(start, end + 1) if fcurve.evaluate(f) >= 0.5]
    assert _last_animated_frame(fcurve, start, end) == (every[-1] if every else None)
