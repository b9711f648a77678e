"""Play after Explode: an unbaked shot plays its explosion, from the scene's first frame, from
the blast frame and on every loop of the timeline, and Live Dodge steers through each loop.

Play is stepped as Blender's timeline steps it: one frame after the other from the current
frame to the scene's last, then from the scene's first frame again. Blender builds the
Bullet world only when it evaluates the cache's first frame and then the next one, so a
cache starting before the scene used to show a frozen shot (the fragments back at rest).
Each play here happens before anything was baked, so it is Bullet stepping, not a cache
played back; the bake it is held against is checked to be a true simulation by ``bake``.
"""

import bpy
import numpy as np
import pytest

from camdodge_addon import api
from camdodge_addon.blender import recordings
from tests.helpers_scene import build_paper_shot, make_grid_fragments, scene_signature

END = 20


def play(scene, fragments, first):
    """Positions (F, N, 3) of frames first..frame_end, stepped one frame at a time."""
    frames = range(first, scene.frame_end + 1)
    positions = []
    for frame in frames:
        scene.frame_set(frame)
        positions.append([tuple(o.matrix_world.translation) for o in fragments])
    return dict(zip(frames, np.array(positions), strict=True))


def exploded_cube(scene, method):
    """8 fragments blasted at the scene's first frame (Explode's default), not baked
    (none at the centre, where a force field has no direction to push)."""
    scene.frame_start, scene.frame_end = 1, END
    scene.frame_set(1)
    fragments = make_grid_fragments(n=2, size=0.6, center=(0.0, 0.0, 1.5))
    result = api.explode(fragments, speed=4.0, method=method)
    return fragments, result


@pytest.mark.parametrize("method", ["HANDOFF", "FIELD"])
def test_an_exploded_shot_plays_as_its_bake_from_either_first_frame_and_on_every_loop(
    scene, method
):
    fragments, result = exploded_cube(scene, method)
    # The cache starts a frame before the blast, and the scene with it, so Play's loop
    # goes through the frame where Bullet builds the world.
    assert result.start_frame == 1 and result.frame_start == 0
    assert scene.frame_start == scene.rigidbody_world.point_cache.frame_start == 0
    assert result.scene_start_was == 1
    assert scene.frame_current == 1  # Explode leaves the artist on the blast frame

    from_blast = play(scene, fragments, scene.frame_current)  # Play pressed right away
    first_loop = play(scene, fragments, scene.frame_start)
    second_loop = play(scene, fragments, scene.frame_start)
    api.bake(scene, progress=False)
    assert recordings.last_bake(scene).resimulated
    baked = play(scene, fragments, scene.frame_start)

    rest = baked[1]
    assert np.linalg.norm(baked[END] - rest, axis=1).min() > 0.3  # every fragment flew
    for played in (from_blast, first_loop, second_loop):
        for frame, positions in played.items():
            np.testing.assert_allclose(positions, baked[frame], atol=1e-4, err_msg=str(frame))


def test_explode_reports_the_moved_scene_start(scene):
    from camdodge_addon.ui.operators.explosion import explode_report

    _, result = exploded_cube(scene, "HANDOFF")
    assert explode_report(result) == (
        "Exploded 8 fragments at frame 1; the scene now starts at frame 0 (was 1), the cache's "
        "first frame, where Bullet builds the simulation: Play from there or from the blast, "
        "or put the blast a frame later to keep your range"
    )
    result.scene_start_was = None
    assert explode_report(result) == "Exploded 8 fragments at frame 1"


def test_explode_again_keeps_the_blast_and_the_scene_start(scene):
    fragments, _ = exploded_cube(scene, "HANDOFF")
    again = api.explode(fragments, speed=2.0)  # the default blast frame: the same one
    assert again.start_frame == 1 and scene.frame_start == 0
    assert again.scene_start_was is None
    later = api.explode(fragments, speed=2.0, start_frame=5)  # a later blast: range kept
    assert later.frame_start == 0 and scene.frame_start == 0


def test_a_blast_after_the_first_frame_leaves_the_scene_range_alone(scene):
    scene.frame_start, scene.frame_end = 1, END
    fragments = make_grid_fragments(n=2, size=0.5, center=(0.0, 0.0, 1.5))
    result = api.explode(fragments, speed=3.0, start_frame=4)
    assert (scene.frame_start, result.frame_start) == (1, 1)
    assert result.scene_start_was is None


def test_a_failed_explode_puts_the_scene_start_back(scene, monkeypatch):
    from camdodge_addon.stages import launch

    scene.frame_start, scene.frame_end = 1, END
    fragments = make_grid_fragments(n=2, size=0.5, center=(0.0, 0.0, 1.5))
    before = scene_signature(scene)

    def broken(*_args, **_kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(launch, "write_handoff_keys", broken)
    with pytest.raises(RuntimeError, match="boom"):
        api.explode(fragments, speed=3.0)
    assert scene_signature(scene) == before


def test_live_dodge_steers_from_the_blast_frame_and_through_each_loop(scene):
    """A camera walked by hand at up to 1.5 m/s, a new walk on every loop: the plain shot
    hits it on each, Live Dodge on none (the controller starts again with the simulation)."""
    from camdodge_addon.blender.geometry import bounding_radii
    from camdodge_addon.core import intrusions

    scene, fragments = build_paper_shot(count=125, frame_end=36, bake=False)
    import paper_cube  # (scenes/ is on the path from here)

    camera = scene.camera
    assert scene.frame_start == 0 and scene.frame_current == 1
    scene.frame_set(1)
    home = np.array(camera.matrix_world.translation)
    camera.animation_data_clear()  # the artist's hand: no keys to peek at
    radii = bounding_radii(fragments)
    rng = np.random.default_rng(3)

    def hand_held(scene_, depsgraph=None):
        if scene_.frame_current <= 1:
            camera.location = home
            return
        step = np.array([rng.uniform(-0.6, 0.6), 1.0, rng.uniform(-0.4, 0.4)])
        step *= min(1.0, 1.5 / np.linalg.norm(step))
        camera.location = np.array(camera.location) + step / 24

    def hits_of(first):
        positions, cameras = [], []
        for frame in range(first, scene.frame_end + 1):
            scene.frame_set(frame)
            positions.append([tuple(f.matrix_world.translation) for f in fragments])
            cameras.append(tuple(camera.matrix_world.translation))
        hits, _ = intrusions.camera_hits(np.array(positions), radii, np.array(cameras), 0.35)
        return int(hits.sum()), np.array(positions)

    bpy.app.handlers.frame_change_pre.insert(0, hand_held)
    try:
        plain = [hits_of(scene.frame_current)[0], hits_of(scene.frame_start)[0]]
        settings = {k: v for k, v in paper_cube.SHOT["dodge"].items() if k != "camera_speed"}
        scene.frame_set(1)
        controller = api.start_live(scene, camera_speed=1.5, **settings)
        runs = [hits_of(scene.frame_current), hits_of(scene.frame_start)]
        runs.append(hits_of(scene.frame_start))
    finally:
        bpy.app.handlers.frame_change_pre.remove(hand_held)
        api.stop_live(scene)
    assert min(plain) > 0, "the walks must meet the plain debris, or this proves nothing"
    assert [hits for hits, _ in runs] == [0, 0, 0]
    assert controller.failure is None and controller.pushes
    # Each loop is simulated anew for its own walk, not the last loop's cache played back.
    assert np.abs(runs[1][1] - runs[2][1]).max() > 0.01


def test_an_artists_cache_before_the_scene_keeps_its_ranges(scene):
    """A shot CamDodge did not build: Live Dodge leaves its cache and scene ranges, and the
    panel still tells where to play from."""
    from camdodge_addon.ui.panels import play_from_frame

    scene.frame_start, scene.frame_end = 1, END
    bpy.ops.mesh.primitive_cube_add(size=0.4, location=(0.0, 0.0, 2.0))
    bpy.ops.rigidbody.object_add()
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.location = (0.0, -6.0, 2.0)
    cam.rotation_euler = (np.pi / 2, 0.0, 0.0)
    scene.rigidbody_world.point_cache.frame_start = 0
    scene.rigidbody_world.point_cache.frame_end = END
    assert play_from_frame(scene) is None  # not in live mode
    api.start_live(scene, camera_speed=1.0, safety_radius=0.35)
    try:
        assert (scene.frame_start, scene.rigidbody_world.point_cache.frame_start) == (1, 0)
        assert play_from_frame(scene) == 0
    finally:
        api.stop_live(scene)
    assert (scene.frame_start, scene.rigidbody_world.point_cache.frame_start) == (1, 0)


def test_a_baked_shot_is_never_read_from_its_first_frame_straight_into_the_next(scene):
    """Stepping a baked cache from its first frame to the next rebuilds Bullet's world when a
    body was deleted since the bake, which crashed 4.2 with a motor that lost its anchor
    (tests/test_reliability.py): reads take the second frame first; an unbaked cache keeps
    its order, which is what simulates it."""
    from camdodge_addon.blender.world import baked_read_order

    fragments, _ = exploded_cube(scene, "HANDOFF")
    frames = list(range(0, 6))
    assert baked_read_order(scene, frames) == frames
    api.bake(scene, progress=False)
    assert baked_read_order(scene, frames) == [1, 0, 2, 3, 4, 5]
    assert baked_read_order(scene, [3, 0, 1, 2]) == [0, 2, 1, 3]  # frames 3, 1, 0, 2
    seen = []
    bpy.app.handlers.frame_change_post.append(lambda s, *_: seen.append(s.frame_current))
    try:
        positions, _ = api.read_transforms(fragments, frames, scene=scene)
    finally:
        bpy.app.handlers.frame_change_post.pop()
    assert seen[:6] == [1, 0, 2, 3, 4, 5]
    np.testing.assert_allclose(positions, np.array(list(play(scene, fragments, 0).values()))[:6])
