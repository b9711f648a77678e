"""Round trips an artist makes, each checked against a true re-simulation of the scene.

The reference is Blender's own way to re-simulate: a no-op edit (which marks the cache
outdated), Blender's Free Bake and Bake. Positions are compared at every frame to 0.1 mm,
hits and clip intrusions to the dodge's own figures.

Blender plays cached frames back, instead of simulating, when a bake follows a Free Bake
alone (BLENDER_NOTES.md). So each test also watches every bake it runs with ``BakeWatch``,
which sees whether the bake started from an emptied, outdated cache: a played-back bake
fails the test even where its positions would happen to match.
"""

import contextlib

import numpy as np
import pytest
from helpers_scene import build_paper_shot, context_window, divergence, keyed_forces

FRAMES = 48
TOLERANCE_M = 1e-4
PAPER_DODGE = {"mode": "CONE", "k": 3.0, "camera_speed": 1.0, "safety_radius": 0.35}
OTHER_DODGE = {"mode": "SPHERE", "k": 5.0, "camera_speed": 1.5, "safety_radius": 0.4}


class BakeWatch:
    """Records, for each bake, whether it re-simulated (test-side, independent of the add-on).

    At the first frame of a true simulation, the cache start, the cache is still outdated
    and empty; a playback finds it valid and full. Only a visit of the cache's first frame
    that the next frame follows counts (a bake or a play stepping from there, not a look at
    the camera there). Reading a baked shot frame by frame from there looks the same as a
    bake that played back (a frame handler cannot tell them apart), so each bake expected
    must have found the cache outdated: one that played back leaves one outdated start too
    few.
    """

    def __init__(self, scene):
        self.scene = scene
        self.starts = []  # is_outdated at each visit of the cache's first frame, stepped on
        self._at_start = None  # is_outdated at the last visit of the cache's first frame

    def __call__(self, scene, *_args):
        cache = scene.rigidbody_world.point_cache if scene.rigidbody_world else None
        if cache is None:
            return
        frame, at_start = scene.frame_current, self._at_start
        self._at_start = cache.is_outdated if frame == cache.frame_start else None
        if at_start is not None and frame == cache.frame_start + 1:
            self.starts.append(at_start)

    @contextlib.contextmanager
    def watching(self):
        import bpy

        bpy.app.handlers.frame_change_post.append(self)
        try:
            yield self
        finally:
            bpy.app.handlers.frame_change_post.remove(self)

    def assert_resimulated(self, bakes):
        assert len(self.starts) >= bakes, f"expected {bakes} bake(s), saw {len(self.starts)}"
        assert sum(self.starts) >= bakes, f"a bake played cached frames back: {self.starts}"


def _positions(scene, fragments):
    from camdodge_addon.blender import world

    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    return world.read_transforms(fragments, frames, scene=scene)[0]


def true_resimulation(scene, fragments):
    """Positions after Blender's own re-simulation: a no-op edit, Free Bake, Bake."""
    import bpy

    cache = scene.rigidbody_world.point_cache
    fragments[0].location.x += 0.0
    with bpy.context.temp_override(scene=scene, point_cache=cache):
        bpy.ops.ptcache.free_bake()
    assert cache.is_outdated, "the no-op edit must mark the cache outdated"
    with bpy.context.temp_override(scene=scene, point_cache=cache):
        bpy.ops.ptcache.bake(bake=True)
    return _positions(scene, fragments)


def test_the_bake_watch_fires_on_a_played_back_cache(scene):
    """The watch the bake tests lean on: Blender's Free Bake alone leaves the frames cached,
    so the bake after it plays them back, and the watch says so; after a no-op edit the bake
    simulates, and it says that too."""
    import bpy

    scene, fragments = build_paper_shot(count=27, frame_end=12)
    cache = scene.rigidbody_world.point_cache
    with BakeWatch(scene).watching() as watch:
        with bpy.context.temp_override(scene=scene, point_cache=cache):
            bpy.ops.ptcache.free_bake()
            bpy.ops.ptcache.bake(bake=True)
    assert watch.starts == [False]
    with pytest.raises(AssertionError, match="played cached frames back"):
        watch.assert_resimulated(1)
    with BakeWatch(scene).watching() as watch:
        true_resimulation(scene, fragments)  # a bake, then a read of it frame by frame
    assert watch.starts == [True]  # (a read of a baked shot never steps from its first frame)
    watch.assert_resimulated(1)


def _max_deviation(a, b):
    return float(np.abs(a - b).max())


@pytest.fixture
def shot(scene):
    scene, fragments = build_paper_shot(count=125, frame_end=FRAMES)
    return scene, fragments, _positions(scene, fragments)


def _assert_dodge_figures(scene, result, settings):
    from camdodge_addon import api

    measured = api.evaluate(scene, **settings)
    assert (measured["hits"], measured["clip_intrusions"]) == (
        result.hits_after,
        result.clip_after,
    )


def test_plain_bake_is_a_true_resimulation(shot):
    from camdodge_addon import api

    scene, fragments, plain = shot
    assert _max_deviation(true_resimulation(scene, fragments), plain) < TOLERANCE_M
    scene.frame_set(30)  # the artist stands anywhere on the timeline
    with BakeWatch(scene).watching() as watch:
        api.bake(scene, progress=False)
    watch.assert_resimulated(1)
    assert _max_deviation(_positions(scene, fragments), plain) < TOLERANCE_M


def test_dodge_equals_a_true_resimulation_of_its_keys(shot):
    from camdodge_addon import api

    scene, fragments, plain = shot
    with BakeWatch(scene).watching() as watch:
        result = api.dodge(scene, progress=False, verify=True, **PAPER_DODGE)
    watch.assert_resimulated(2)  # the steered pass and the verify (the plain bake is reused)
    assert result.hits_before > 0 and result.hits_after == 0
    assert result.rebake_max_deviation_m < TOLERANCE_M
    assert result.verify_seconds > 0
    dodged = _positions(scene, fragments)
    assert _max_deviation(dodged, plain) > 0.05  # the dodge changed the shot
    assert _max_deviation(true_resimulation(scene, fragments), dodged) < TOLERANCE_M
    _assert_dodge_figures(scene, result, PAPER_DODGE)


def test_verify_catches_keys_that_the_pass_did_not_simulate(shot, monkeypatch):
    """A key changed behind the pass (at a frame already simulated) shows in the verify.

    Only a true re-simulation sees it: a verify that played the pass back reads 0."""
    from camdodge_addon import api
    from camdodge_addon.stages.controller import Controller

    scene, fragments, _ = shot
    original = Controller.control

    def control_then_tamper(self, frame, positions, velocities):
        accel = original(self, frame, positions, velocities)
        if frame == 20:
            for curves, value in ((self.bank._impulse_curves, 500.0),
                                  (self.bank._enabled_curves, 1.0)):  # fmt: skip
                curves[0].keyframe_points.insert(10, value, options={"FAST"})
        return accel

    monkeypatch.setattr(Controller, "control", control_then_tamper)
    result = api.dodge(scene, progress=False, verify=True, **PAPER_DODGE)
    assert result.rebake_max_deviation_m > 1e-3


@pytest.mark.parametrize("frame", [1, 30])
def test_dodge_then_clear_gives_back_the_plain_shot(shot, frame):
    from camdodge_addon import api

    scene, fragments, plain = shot
    api.dodge(scene, progress=False, verify=False, **PAPER_DODGE)
    assert _max_deviation(_positions(scene, fragments), plain) > 0.05
    scene.frame_set(frame)
    with BakeWatch(scene).watching() as watch:
        assert api.clear_dodge(scene, progress=False)
    watch.assert_resimulated(1)
    assert _max_deviation(_positions(scene, fragments), plain) < TOLERANCE_M
    assert scene.frame_current == frame


def test_dodge_clear_dodge_with_other_settings(shot):
    from camdodge_addon import api

    scene, fragments, plain = shot
    first = api.dodge(scene, progress=False, verify=False, **PAPER_DODGE)
    api.clear_dodge(scene, progress=False)
    with BakeWatch(scene).watching() as watch:
        second = api.dodge(scene, progress=False, verify=True, **OTHER_DODGE)
    watch.assert_resimulated(2)
    # The other settings took effect: the same plain shot in a larger protected sphere hits
    # at least as often, the reach sphere admits more candidates than the cone, and the
    # stronger k pushes differently.
    assert second.hits_before >= first.hits_before > 0
    assert (first.camera_speed, second.camera_speed) == (1.0, 1.5)
    assert max(second.candidates_per_frame) > max(first.candidates_per_frame)
    assert second.effort_dv != pytest.approx(first.effort_dv, rel=1e-3)
    assert second.rebake_max_deviation_m < TOLERANCE_M
    dodged = _positions(scene, fragments)
    assert _max_deviation(dodged, plain) > 0.05
    assert _max_deviation(true_resimulation(scene, fragments), dodged) < TOLERANCE_M
    _assert_dodge_figures(scene, second, OTHER_DODGE)
    api.clear_dodge(scene, progress=False)
    assert _max_deviation(_positions(scene, fragments), plain) < TOLERANCE_M


def test_dodge_save_reopen_edit_rebake(shot, tmp_path):
    import bpy

    from camdodge_addon import api
    from camdodge_addon.blender import compat
    from camdodge_addon.blender.bodies import shot_fragments

    scene, fragments, _ = shot
    result = api.dodge(scene, progress=False, verify=False, **PAPER_DODGE)
    dodged = _positions(scene, fragments)
    names = [f.name for f in fragments]
    path = str(tmp_path / "dodged.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)

    scene = bpy.context.scene
    fragments = [bpy.data.objects[name] for name in names]
    assert _max_deviation(_positions(scene, fragments), dodged) == 0.0  # the file's bake
    with BakeWatch(scene).watching() as watch:
        api.bake(scene, progress=False)  # re-simulates from the saved keys and motors
    watch.assert_resimulated(1)
    assert _max_deviation(_positions(scene, fragments), dodged) < TOLERANCE_M
    _assert_dodge_figures(scene, result, PAPER_DODGE)

    # An artist's edit: one fragment's launch is keyed 5 cm further along X.
    edited = next(f for f in shot_fragments(scene) if f.name == names[3])
    key = compat.find_fcurve(edited, "location", 0).keyframe_points[-1]
    key.co.y += 0.05
    key.handle_left.y += 0.05
    key.handle_right.y += 0.05
    with BakeWatch(scene).watching() as watch:
        api.bake(scene, progress=False)
    watch.assert_resimulated(1)
    rebaked = _positions(scene, fragments)
    assert _max_deviation(rebaked[:, 3], dodged[:, 3]) > 1e-3  # the edit is in the shot
    assert _max_deviation(true_resimulation(scene, fragments), rebaked) < TOLERANCE_M


def _play_through(scene):
    """Play the cache's frames in order, watching that they simulated; returns the cache."""
    cache = scene.rigidbody_world.point_cache
    with BakeWatch(scene).watching() as watch:
        for frame in range(cache.frame_start, cache.frame_end + 1):
            scene.frame_set(frame)
    watch.assert_resimulated(1)
    return cache


def test_dodge_undo_redo(shot):
    import bpy

    from camdodge_addon import api

    scene, fragments, plain = shot
    names = [f.name for f in fragments]
    bpy.ops.ed.undo_push(message="plain shot")
    assert bpy.ops.camdodge.dodge("EXEC_DEFAULT", True) == {"FINISHED"}
    scene = bpy.context.scene
    dodged = _positions(scene, [bpy.data.objects[n] for n in names])
    assert _max_deviation(dodged, plain) > 0.05
    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    keys = keyed_forces(scene, frames)

    with bpy.context.temp_override(**context_window()):
        assert bpy.ops.ed.undo() == {"FINISHED"}
    scene = bpy.context.scene
    fragments = [bpy.data.objects[n] for n in names]
    assert _max_deviation(_positions(scene, fragments), plain) < TOLERANCE_M
    with bpy.context.temp_override(**context_window()):
        assert bpy.ops.ed.redo() == {"FINISHED"}
    scene = bpy.context.scene
    fragments = [bpy.data.objects[n] for n in names]
    assert _max_deviation(_positions(scene, fragments), dodged) < TOLERANCE_M
    with BakeWatch(scene).watching() as watch:
        api.bake(scene, progress=False)  # the redone dodge re-simulates to itself
    watch.assert_resimulated(1)
    rebaked = _positions(scene, fragments)
    off = np.abs(rebaked - dodged).max(axis=2) >= TOLERANCE_M  # (frames, fragments)
    first = int(np.argmax(off.any(axis=1))) + scene.frame_start
    keys_then = divergence(keyed_forces(scene, frames), keys, scene.frame_start)
    assert not off.any(), (
        f"the redone dodge re-simulated {_max_deviation(rebaked, dodged):.3g} m away from "
        f"itself, from frame {first} on (fragments {np.flatnonzero(off.any(axis=0))[:8]}); "
        f"its keys {keys_then or 'are the same'}"
    )
    assert _max_deviation(true_resimulation(scene, fragments), dodged) < TOLERANCE_M


def test_live_mode_undo_redo(shot):
    """Undoing Start Live gives the plain shot back and leaves no controller holding the
    freed motors and reading collection (it read freed memory each frame); redo resumes live
    mode, which steers again through a new controller, and its keys bake to no hits."""
    import bpy

    from camdodge_addon import api, session

    scene, fragments, plain = shot
    names = [f.name for f in fragments]
    for name, value in PAPER_DODGE.items():  # the button steers with the panel's settings
        setattr(scene.camdodge.dodge, name, value)
    bpy.ops.ed.undo_push(message="plain shot")
    assert bpy.ops.camdodge.live("EXEC_DEFAULT", True) == {"FINISHED"}
    started = session.controller_of(bpy.context.scene)
    assert started is not None

    with bpy.context.temp_override(**context_window()):
        assert bpy.ops.ed.undo() == {"FINISHED"}
    scene = bpy.context.scene
    assert not scene.camdodge.dodge.live and session.controller_of(scene) is None
    _play_through(scene)
    assert session.controller_of(scene) is None
    fragments = [bpy.data.objects[n] for n in names]
    played = np.array([[tuple(f.matrix_world.translation) for f in fragments]])
    assert _max_deviation(played, plain[-1:]) < TOLERANCE_M  # the plain shot played

    with bpy.context.temp_override(**context_window()):
        assert bpy.ops.ed.redo() == {"FINISHED"}
    scene = bpy.context.scene
    assert scene.camdodge.dodge.live
    cache = _play_through(scene)  # the first frame's handler resumes live mode
    resumed = session.controller_of(scene)
    assert resumed is not None and resumed is not started
    assert resumed.last_frame == cache.frame_end  # it followed every frame, no error
    assert any(np.abs(push).sum() > 0 for push in resumed.pushes.values())
    with BakeWatch(scene).watching() as watch:
        api.bake(scene, progress=False)
    watch.assert_resimulated(1)
    assert api.evaluate(scene, **PAPER_DODGE)["hits"] == 0
    api.stop_live(scene)


def test_live_mode_then_bake_keeps_what_played(shot):
    from camdodge_addon import api

    scene, fragments, plain = shot
    cache = scene.rigidbody_world.point_cache
    assert scene.frame_current == cache.frame_start + 1  # the blast frame, as Explode left it
    with BakeWatch(scene).watching() as watch:
        api.start_live(scene, **PAPER_DODGE)  # builds the world where Play will start
        played = [[tuple(f.matrix_world.translation) for f in fragments]]
        for frame in range(scene.frame_current + 1, cache.frame_end + 1):
            scene.frame_set(frame)  # Play, pressed on the blast frame
            played.append([tuple(f.matrix_world.translation) for f in fragments])
    watch.assert_resimulated(1)  # playing the timeline in live mode simulated
    played = np.array(played)  # frames 1..48 (the plain shot's and the bake's from index 1)
    assert _max_deviation(played, plain[1:]) > 0.05  # live mode steered
    with BakeWatch(scene).watching() as watch:
        api.bake(scene, progress=False)
    watch.assert_resimulated(1)
    baked = _positions(scene, fragments)
    assert _max_deviation(baked[1:], played) < TOLERANCE_M
    assert _max_deviation(true_resimulation(scene, fragments), baked) < TOLERANCE_M
    assert api.evaluate(scene, **PAPER_DODGE)["hits"] == 0
    api.stop_live(scene)


def test_live_mode_steers_its_motors_fragments_alone_and_resumes_after_reopening(
    shot, tmp_path, monkeypatch
):  # fmt: skip
    """Live mode reads, predicts and pushes only the fragments it made motors for, through a
    collection of them alone that is never saved; a file saved with live mode on resumes
    steering the same fragments, reading them through such a collection again (and no
    camera track over the whole shot: that happens in a frame handler), and its keys bake
    to a shot without hits."""
    import bpy

    from camdodge_addon import api, session, tags
    from camdodge_addon.blender import motors

    def reading_pools():
        return [c for c in bpy.data.collections if c.get(tags.READING_POOL) is not None]

    scene, fragments, _ = shot
    assert api.evaluate(scene, **PAPER_DODGE)["hits"] > 0  # the plain shot
    controller = api.start_live(scene, **PAPER_DODGE)
    steered = sorted(f.name for f in controller.bank.fragments)
    assert 0 < len(steered) < len(fragments)  # the blast sends some toward the camera
    assert sorted(f.name for f in controller.fragments) == steered
    (pool,) = reading_pools()
    assert sorted(o.name for o in pool.objects) == steered
    assert len(controller.reader.reader.pool) == len(steered)
    assert controller.reader.reader.private  # no membership check a frame
    path = str(tmp_path / "live.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
    with bpy.data.libraries.load(path) as (in_file, _):
        saved_collections = list(in_file.collections)
    assert pool.name not in saved_collections

    bpy.ops.wm.open_mainfile(filepath=path)
    scene = bpy.context.scene
    assert scene.camdodge.dodge.live and session.controller_of(scene) is None
    from camdodge_addon.blender import shot as shot_module

    tracks_read = []
    read_camera_track = shot_module.read_camera_track
    monkeypatch.setattr(shot_module, "read_camera_track", lambda *args: tracks_read.append(args)
                        or read_camera_track(*args))  # fmt: skip
    _play_through(scene)  # the first frame's handler resumes live mode
    assert tracks_read == []  # no camera track read (frames stepped) in the frame handler
    monkeypatch.undo()
    resumed = session.controller_of(scene)
    assert sorted(f.name for f in resumed.fragments) == steered
    # through a reading collection of them alone, made when the file loaded
    assert resumed.reader.reader.private and len(resumed.reader.reader.pool) == len(steered)
    assert any(np.abs(push).sum() > 0 for push in resumed.pushes.values())
    with BakeWatch(scene).watching() as watch:
        api.bake(scene, progress=False)
    watch.assert_resimulated(1)
    assert api.evaluate(scene, **PAPER_DODGE)["hits"] == 0
    assert api.stop_live(scene)
    assert motors.actuator_objects(scene) == [] and reading_pools() == []


def test_esc_during_the_dodge_puts_the_plain_shot_back(shot):
    from camdodge_addon.stages import dodge

    scene, fragments, plain = shot
    scene.frame_set(30)
    steps = dodge.dodge_steps(scene, progress=False, verify=True, **PAPER_DODGE)
    for _ in range(len(dodge.DODGE_STEPS)):  # up to the verify: the steered pass has run
        next(steps)
    assert _max_deviation(_positions(scene, fragments), plain) > 0.05
    with BakeWatch(scene).watching() as watch:
        steps.close()
    watch.assert_resimulated(1)
    assert _max_deviation(_positions(scene, fragments), plain) < TOLERANCE_M


def test_an_error_half_way_puts_the_plain_shot_back(shot, monkeypatch):
    from camdodge_addon import api
    from camdodge_addon.stages.controller import Controller

    scene, fragments, plain = shot

    def broken(self):
        raise RuntimeError("boom")

    monkeypatch.setattr(Controller, "effort", broken)  # after the steered pass
    with BakeWatch(scene).watching() as watch, pytest.raises(RuntimeError, match="boom"):
        api.dodge(scene, progress=False, verify=False, **PAPER_DODGE)
    watch.assert_resimulated(2)  # the steered pass and the restore
    assert _max_deviation(_positions(scene, fragments), plain) < TOLERANCE_M
