"""Camera cuts (issue 14 item 2): timeline markers bound to cameras switch the active camera;
the dodge protects the camera active at each frame and predicts against the camera that will
be active when a fragment would arrive; hits and near-clip intrusions count against it.

The shot is built with Blender's own operators (helpers_adopt.build_cut_shot): two cameras
with other lenses and clips, a cut between them, a group of cubes thrown at each.
"""

import numpy as np
import pytest
from helpers_adopt import CUT_FRAME, add_camera, add_camera_cut, build_cut_shot
from test_adopt import _dodge_and_check, _positions


def test_the_active_camera_is_the_one_blender_switches_to(scene):
    """core.cuts' rule against Blender's own switch (scene.camera after frame_set): before
    the first marker, markers out of order, two on one frame, a camera hidden from render."""
    import bpy

    from camdodge_addon.blender.camera import shot_cameras

    scene.frame_start, scene.frame_end = 1, 14
    a, b, c, hidden = (add_camera((i, 0.0, 1.0), name=n) for i, n in enumerate("ABCH"))
    hidden.hide_render = True
    add_camera_cut(scene, 9, c)
    add_camera_cut(scene, 4, a)
    add_camera_cut(scene, 7, b)
    add_camera_cut(scene, 9, a)  # second on frame 9: C, listed first, wins
    add_camera_cut(scene, 12, hidden)  # Blender skips it
    seen_in_pre = {}

    def pre(scene_, *_):
        seen_in_pre[scene_.frame_current] = scene_.camera.name

    frames = np.arange(1, 15)
    blender = []
    bpy.app.handlers.frame_change_pre.append(pre)
    try:
        for frame in frames:
            scene.frame_set(int(frame))
            blender.append(scene.camera.name)
    finally:
        bpy.app.handlers.frame_change_pre.remove(pre)
    cameras, active = shot_cameras(scene, frames)
    assert [cameras[i].name for i in active] == blender
    assert blender == list("AAAAAABBCCCCCC")
    # In frame_change_pre Blender still shows the camera of the frame before (measured): the
    # controller takes the active camera from the markers, never from scene.camera there.
    assert [seen_in_pre[f] for f in range(8, 11)] == ["B", "B", "C"]
    # camera= given: that camera alone, the markers not followed.
    cameras, active = shot_cameras(scene, frames, camera=b)
    assert cameras == [b] and not active.any()


def _hits_by_camera(scene, debris):
    """Hits of each group of cubes against the camera active at each frame."""
    from camdodge_addon.blender.shot import Shot

    shot = Shot.open(scene)
    hit, _ = shot.track.hits(_positions(scene, debris), shot.radii, 0.35)
    half = len(debris) // 2
    return int(hit[:half].sum()), int(hit[half:].sum())


def _first_pushes(scene, debris):
    """(N,) the first frame each cube's actuators push it (a large number: never)."""
    from camdodge_addon.stages.evaluate import keyed_delta_v

    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    pushed = np.linalg.norm(keyed_delta_v(scene, debris, frames), axis=-1) > 0  # (F,N)
    return np.where(pushed.any(0), frames[np.argmax(pushed, axis=0)], 10**6)


def test_a_shot_with_camera_cuts_is_dodged_and_cleared_exactly(scene):
    from camdodge_addon import api

    scene, debris, (camera_a, camera_b) = build_cut_shot()
    api.bake(scene, progress=False)
    plain_a, plain_b = _hits_by_camera(scene, debris)
    assert plain_a > 0 and plain_b > 0  # each group hits the camera active when it arrives
    first_pushes = []
    plain, result = _dodge_and_check(
        scene,
        debris,
        after_dodge=lambda s, _: first_pushes.append(
            (_first_pushes(s, debris), s.camdodge.results.cameras, s.camdodge.results.cuts)
        ),
    )
    assert (plain["cameras"], plain["cuts"]) == (2, 1)
    assert (result.cameras, result.cuts) == (2, 1)
    # Camera A dollies at 0.5 m/s, B stands 2.6 m away: the jump at the cut is no speed.
    assert plain["camera_max_speed_mps"] == pytest.approx(0.5, abs=1e-4)
    assert result.camera_speed == pytest.approx(0.5, abs=1e-4)
    assert plain["hits"] == plain_a + plain_b
    # The markers are known: the second group is steered from its launch (frame 16), while
    # camera A is still active, toward camera B's edges, before the cut to B.
    first, panel_cameras, panel_cuts = first_pushes[0]
    assert first[27:].min() < CUT_FRAME, first
    assert (panel_cameras, panel_cuts) == (2, 1)  # the Results panel shows them
    assert scene.camera == camera_a  # the frame the artist was on, its camera
    print(f"cuts: hits {result.hits_before} -> {result.hits_after} (A {plain_a}, B "
          f"{plain_b}), clip {result.clip_before} -> {result.clip_after}, pushed "
          f"{result.touched}")  # fmt: skip


def test_an_explicit_camera_is_protected_alone(scene):
    """camera= keeps the single-camera behaviour: the camera cut to later is not protected,
    which shows the cut-following dodge is what saves it."""
    from camdodge_addon import api

    scene, debris, (camera_a, camera_b) = build_cut_shot()
    api.bake(scene, progress=False)
    result = api.dodge(scene, camera=camera_a, progress=False)
    assert (result.cameras, result.cuts) == (1, 0)
    assert result.hits_before > 0 and result.hits_after == 0  # against camera A alone
    followed = api.evaluate(scene)
    assert followed["hits"] > 0 and _hits_by_camera(scene, debris)[1] > 0  # B is hit
    assert api.evaluate(scene, camera=camera_a)["hits"] == 0
    api.clear_dodge(scene, progress=False)


def test_live_mode_protects_the_camera_active_now(scene):
    """Live mode knows no future: it protects the camera the markers make active at each
    frame, so the second group is steered only once the cut to camera B has come."""
    from test_adopt import SimulationWatch

    from camdodge_addon import api

    scene, debris, _ = build_cut_shot()
    controller = api.start_live(scene)
    cache = scene.rigidbody_world.point_cache
    with SimulationWatch(scene).watching() as watch:
        for frame in range(cache.frame_start, cache.frame_end + 1):
            scene.frame_set(frame)
    watch.assert_resimulated(1)  # playing the timeline simulated
    pushed = {f: np.linalg.norm(a, axis=1) > 0 for f, a in controller.pushes.items()}
    group_b = np.isin([f.name for f in controller.fragments], [f.name for f in debris[27:]])
    first_b = min(f for f, rows in pushed.items() if rows[group_b].any())
    # A push keyed at f acts on the step into f, decided from the state of f - 1.
    assert first_b - 1 >= CUT_FRAME
    assert min(f for f, rows in pushed.items() if rows[~group_b].any()) < CUT_FRAME
    api.bake(scene, progress=False)  # a true simulation from the live keys
    assert _hits_by_camera(scene, debris) == (0, 0)
    api.stop_live(scene)


def test_a_panoramic_camera_on_a_marker_is_refused_before_anything_runs(scene):
    import bpy
    from test_adopt import _user_data

    from camdodge_addon import api
    from camdodge_addon.errors import CamDodgeError

    scene, debris, (_, camera_b) = build_cut_shot()
    camera_b.data.type = "PANO"
    before = _user_data(scene)
    with pytest.raises(CamDodgeError, match="'CameraB' of a timeline marker is PANO"):
        api.dodge(scene, progress=False)
    assert _user_data(scene) == before
    assert not [o for o in bpy.data.objects if o.get("camdodge_actuator")]
    assert not scene.rigidbody_world.point_cache.is_baked
