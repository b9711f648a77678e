"""Reliability: bad input is refused cleanly, undo, save and reopen, handler bookkeeping.

Each bad-input case either raises CamDodgeError with a message for people and leaves the
scene exactly as it was, or (where that is the sensible behaviour) works. The table of
cases and messages is docs/RELIABILITY.md.
"""

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers_scene import build_paper_shot, context_window, scene_signature

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scenes"))

FRAMES = 24
PAPER_DODGE = {"mode": "CONE", "k": 3.0, "camera_speed": 1.0, "safety_radius": 0.35}


def _signature(scene):
    """scene_signature plus what the dodge and fracture steps own (motors, keys, meshes)."""
    import bpy

    from camdodge_addon.blender import compat, motors

    signature = scene_signature(scene)
    signature["meshes"] = sorted((m.name, len(m.vertices)) for m in bpy.data.meshes)
    signature["roles"] = sorted((o.name, o.camdodge.role) for o in bpy.data.objects)
    signature["hidden"] = sorted((o.name, o.hide_viewport, o.hide_render) for o in bpy.data.objects)
    keys = []
    for obj in motors.actuator_objects(scene):
        curve = compat.find_fcurve(obj, motors.IMPULSE_PATH)
        keys.append((obj.name, len(curve.keyframe_points) if curve else 0))
    signature["motor_keys"] = sorted(keys)
    signature["constraints"] = sorted(
        o.name for o in bpy.data.objects if o.rigid_body_constraint is not None
    )
    signature["results_valid"] = scene.camdodge.results.valid
    signature["live"] = scene.camdodge.dodge.live
    return signature


def _refused(function, scene, /, *args, match=None, **kwargs):
    """Assert ``function`` raises CamDodgeError with a readable message and changes nothing."""
    from camdodge_addon.errors import CamDodgeError

    before = _signature(scene)
    with pytest.raises(CamDodgeError) as error:
        function(*args, **kwargs)
    message = str(error.value)
    assert len(message) > 15 and "Traceback" not in message
    if match is not None:
        assert match.lower() in message.lower(), message
    assert _signature(scene) == before
    return message


def _trajectories(scene, fragments, frames=None):
    from camdodge_addon.blender import world

    if frames is None:
        frames = np.arange(scene.frame_start, scene.frame_end + 1)
    return world.read_transforms(fragments, frames, scene=scene)[0]


@pytest.fixture
def shot(scene):
    return build_paper_shot(count=27, frame_end=FRAMES)


@pytest.fixture
def paper(scene):
    """The paper's scene, not fractured: (scene, cube)."""
    import bpy
    import paper_cube

    cube = paper_cube.build(bpy.context)
    bpy.context.scene.frame_end = FRAMES
    return bpy.context.scene, cube


# --- 1. bad input: fracture ----------------------------------------------------------------


@pytest.mark.parametrize(
    "case, match",
    [
        ("nothing", "select a mesh"),
        ("camera", "not a mesh"),
        ("count_zero", "fragment count"),
        ("count_negative", "fragment count"),
        ("count_huge", "fragment count"),
        ("grid_huge", "grid size"),
        ("density_zero", "density"),
        ("seed_negative", "seed"),
        ("edit_mode", "edit mode"),
        ("no_faces", "no faces"),
        ("open_mesh", "is flat"),
        ("fragment", "already a camdodge fragment"),
    ],
)
def test_fracture_refuses_bad_input(paper, case, match):
    import bpy

    from camdodge_addon import api

    scene, cube = paper
    target, options = cube, {"count": 27, "progress": False}
    if case == "nothing":
        target = None
    elif case == "camera":
        target = scene.camera
    elif case == "count_zero":
        options["count"] = 0
    elif case == "count_negative":
        options["count"] = -8
    elif case == "count_huge":
        options["count"] = 10**9
    elif case == "grid_huge":
        options.update(method="GRID", grid=1000)
    elif case == "density_zero":
        options["density"] = 0.0
    elif case == "seed_negative":
        options["seed"] = -1
    elif case == "edit_mode":
        bpy.context.view_layer.objects.active = cube
        bpy.ops.object.mode_set(mode="EDIT")
    elif case in ("no_faces", "open_mesh"):
        mesh = bpy.data.meshes.new("Bad")
        if case == "no_faces":
            mesh.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1), (1, 2)], [])
        else:
            mesh.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
        target = bpy.data.objects.new("Bad", mesh)
        scene.collection.objects.link(target)
    elif case == "fragment":
        target = api.fracture(cube, count=8, method="GRID", progress=False)[0]
    try:
        _refused(api.fracture, scene, target, match=match, **options)
    finally:
        if bpy.context.object is not None and bpy.context.object.mode == "EDIT":
            bpy.ops.object.mode_set(mode="OBJECT")


def test_fracture_refuses_a_library_linked_object(paper, tmp_path):
    import bpy

    from camdodge_addon import api

    scene, cube = paper
    library = tmp_path / "props.blend"
    bpy.data.libraries.write(str(library), {cube})
    with bpy.data.libraries.load(str(library), link=True) as (source, target):
        target.objects = ["Cube"]
    linked = target.objects[0]
    scene.collection.objects.link(linked)
    assert linked.library is not None
    _refused(api.fracture, scene, linked, count=8, match="linked from a library")


def test_fracture_of_a_shared_mesh_leaves_the_other_user_alone(paper):
    """Linked duplicates (Alt+D) share a mesh: fracturing one must not touch the other."""
    from camdodge_addon import api

    scene, cube = paper
    twin = cube.copy()  # same mesh datablock
    twin.location.x += 3.0
    scene.collection.objects.link(twin)
    vertices = len(cube.data.vertices)
    fragments = api.fracture(cube, method="GRID", count=8, progress=False)
    assert len(fragments) == 8
    assert twin.data == cube.data and len(twin.data.vertices) == vertices
    assert twin.camdodge.role == "NONE" and not twin.hide_render


def test_restore_source_refuses_what_was_not_fractured(paper):
    from camdodge_addon import api

    scene, cube = paper
    _refused(api.restore_source, scene, None, match="nothing selected")
    _refused(api.restore_source, scene, cube, match="has not been fractured")


# --- 1. bad input: explode and bake ----------------------------------------------------------


@pytest.mark.parametrize(
    "case, match",
    [
        ("empty", "no fragments"),
        ("camera", "not meshes"),
        ("twice", "listed twice"),
        ("speed_negative", "speed"),
        ("speed_nan", "speed"),
        ("substeps_zero", "substeps"),
        ("short_range", "frame range"),
        ("bad_center", "center"),
        ("bad_method", "launch method"),
    ],
)
def test_explode_refuses_bad_input(paper, case, match):
    from camdodge_addon import api

    scene, cube = paper
    fragments = list(api.fracture(cube, method="GRID", count=8, progress=False))
    options = {}
    if case == "empty":
        fragments = []
    elif case == "camera":
        fragments = [*fragments, scene.camera]
    elif case == "twice":
        fragments = [*fragments, fragments[0]]
    elif case == "speed_negative":
        options["speed"] = -1.0
    elif case == "speed_nan":
        options["speed"] = math.nan
    elif case == "substeps_zero":
        options["substeps"] = 0
    elif case == "short_range":
        options.update(start_frame=10, frame_end=11)
    elif case == "bad_center":
        options["center"] = (0.0, 1.0)
    elif case == "bad_method":
        options["method"] = "DYNAMITE"
    _refused(api.explode, scene, fragments, scene=scene, match=match, **options)


def test_bake_refuses_a_scene_without_a_world_and_an_inverted_range(paper, shot):
    import bpy

    from camdodge_addon import api

    scene, _ = shot
    _refused(api.bake, scene, scene, frame_start=30, frame_end=10, match="frame range")
    bpy.ops.wm.read_homefile(use_empty=True)
    empty = bpy.context.scene
    _refused(api.bake, empty, empty, match="no rigid body world")
    api.free_bake(empty)  # no world: a no-op, not an error


def test_zero_and_sideways_gravity_explode_and_bake(paper):
    """Space debris and a wind-tunnel shot are legitimate: they must simulate as asked."""
    from camdodge_addon import api

    scene, cube = paper
    fragments = api.fracture(cube, method="GRID", count=8, progress=False)
    scene.gravity = (0.0, 0.0, 0.0)
    result = api.explode(fragments, scene=scene, speed=2.0, randomness=0.0, spin=0.0)
    api.bake(scene, progress=False)
    positions = _trajectories(scene, fragments, [8, 16])
    # No gravity, no ground contact: straight lines at the launch velocity.
    fps = scene.render.fps
    np.testing.assert_allclose(
        (positions[1] - positions[0]) * fps / 8, result.velocities, atol=0.02 * 2.0
    )


# --- 1. bad input: dodge, evaluate, live -----------------------------------------------------


@pytest.mark.parametrize(
    "case, match",
    [
        ("no_camera", "no camera"),
        ("camera_is_mesh", "not a camera"),
        ("k_negative", "k must be"),
        ("radius_zero", "safety radius"),
        ("cap_negative", "cap must be"),
        ("speed_inf", "camera_speed"),
        ("weights_zero", "edge weight"),
        ("range_outside_cache", "outside the simulation cache"),
        ("range_too_short", "too short"),
        ("unknown_setting", "unknown dodge setting"),
        ("panoramic", "panoramic"),
    ],
)
def test_dodge_refuses_bad_input(shot, case, match):
    from camdodge_addon import api

    scene, fragments = shot
    options = {"progress": False}
    if case == "no_camera":
        scene.camera = None
    elif case == "camera_is_mesh":
        options["camera"] = fragments[0]
    elif case == "k_negative":
        options["k"] = -3.0
    elif case == "radius_zero":
        options["safety_radius"] = 0.0
    elif case == "cap_negative":
        options["cap"] = -1.0
    elif case == "speed_inf":
        options["camera_speed"] = math.inf
    elif case == "weights_zero":
        options["edge_weights"] = (0.0, 0.0, 0.0, 0.0)
    elif case == "range_outside_cache":
        options.update(frame_start=1, frame_end=FRAMES + 50)
    elif case == "range_too_short":
        options.update(frame_start=5, frame_end=6)
    elif case == "unknown_setting":
        options["strength"] = 3.0
    elif case == "panoramic":
        scene.camera.data.type = "PANO"
        match = "perspective and orthographic"
    _refused(api.dodge, scene, scene, match=match, **options)


def test_dodge_evaluate_and_live_refuse_a_scene_without_a_shot(paper):
    from camdodge_addon import api

    scene, _ = paper
    _refused(api.dodge, scene, scene, progress=False, match="no rigid body world")
    _refused(api.evaluate, scene, scene, match="no camdodge fragments")
    _refused(api.start_live, scene, scene, match="no rigid body world")
    assert api.stop_live(scene) is False  # nothing to stop: not an error
    assert api.clear_dodge(scene, progress=False) is False


def test_evaluate_refuses_a_frame_range_outside_the_cache(shot):
    from camdodge_addon import api

    scene, _ = shot
    scene.frame_end = FRAMES + 30
    _refused(api.evaluate, scene, scene, match="outside the simulation cache")


def test_orthographic_camera_dodges(shot):
    from camdodge_addon import api

    scene, _ = shot
    camera = scene.camera.data
    camera.type = "ORTHO"
    camera.ortho_scale = 2.0
    result = api.dodge(scene, progress=False, **PAPER_DODGE)
    assert result.hits_before > 0
    assert result.hits_after == 0
    # The near-clip slab of an orthographic camera is as wide as its frame (2 m here), far
    # beyond the protected sphere: the prediction protects it as a box of its own.
    assert result.clip_after <= result.clip_before
    assert result.clip_after == 0 and result.unavoided == 0
    assert api.evaluate(scene, **PAPER_DODGE)["hits"] == 0


def test_zero_gravity_dodges(paper):
    from camdodge_addon import api

    scene, cube = paper
    scene.gravity = (0.0, 0.0, 0.0)
    fragments = api.fracture(cube, method="GRID", count=27, progress=False)
    import paper_cube

    api.explode(fragments, scene=scene, frame_end=FRAMES, **paper_cube.SHOT["explosion"])
    api.bake(scene, progress=False)
    result = api.dodge(scene, progress=False, **PAPER_DODGE)
    assert result.hits_before > 0
    assert result.hits_after == 0


def test_zero_strength_dodges_and_changes_nothing(shot):
    """k = 0 is a legal setting (the push is off): the shot stays the plain one."""
    from camdodge_addon import api

    scene, fragments = shot
    plain = _trajectories(scene, fragments)
    result = api.dodge(scene, progress=False, **{**PAPER_DODGE, "k": 0.0})
    assert result.touched == 0 and result.effort_dv == 0.0
    assert result.hits_after == result.hits_before > 0
    # Idle motors still join Bullet's solver, which changes the order contacts are solved
    # in: fragments that touch others drift by centimetres (measured 2.3 cm), free ones
    # not at all. The evaluation reports this as untouched_drift_max_m.
    drift = np.abs(_trajectories(scene, fragments) - plain).max(axis=(0, 2))
    assert drift.max() < 0.05
    assert (drift < 1e-5).sum() >= len(fragments) // 5


def test_camera_inside_the_object_works_and_warns(paper):
    """A camera inside the blast cannot be protected from what starts on it: no crash, a
    warning naming the fragments that start inside, and the rest kept clear."""
    import bpy
    import paper_cube

    from camdodge_addon import api

    scene, cube = paper
    camera = scene.camera
    camera.animation_data_clear()
    camera.location = cube.location
    fragments = api.fracture(cube, method="GRID", count=27, progress=False)
    api.explode(fragments, scene=scene, frame_end=FRAMES, **paper_cube.SHOT["explosion"])
    api.bake(scene, progress=False)
    frames = range(scene.frame_start, scene.frame_end + 1)
    plain = api.read_transforms(fragments, frames, scene=scene)[0]
    result = api.dodge(scene, progress=False, **PAPER_DODGE)
    assert any("inside" in w for w in result.warnings), result.warnings
    # The rest kept clear: every fragment that hits after the dodge started inside.
    from camdodge_addon.blender.camera import camera_track
    from camdodge_addon.blender.geometry import bounding_radii
    from camdodge_addon.core import intrusions

    eye = np.array([camera_track(scene, camera, [f])[0][0] for f in frames])
    radii = bounding_radii(fragments)
    radius = PAPER_DODGE.get("safety_radius", 0.35)
    started_inside = np.linalg.norm(plain[0] - eye[0], axis=1) < radius + radii
    steered = api.read_transforms(fragments, frames, scene=scene)[0]
    hit, _ = intrusions.camera_hits(steered, radii, eye, radius)
    assert started_inside.any() and result.hits_after == int(hit.sum())
    assert not (hit & ~started_inside).any(), np.flatnonzero(hit & ~started_inside)
    bpy.context.view_layer.update()


def test_fragments_deleted_by_hand_after_a_bake(shot):
    """Deleting debris by hand is an edit, not an error: the dodge works on what is left."""
    import bpy

    from camdodge_addon import api
    from camdodge_addon.blender.bodies import shot_fragments

    scene, fragments = shot
    doomed = fragments[:3]
    names = {o.name for o in doomed}
    bpy.ops.object.select_all(action="DESELECT")
    for obj in doomed:
        obj.select_set(True)
    bpy.ops.object.delete()
    left = shot_fragments(scene)
    assert len(left) == len(fragments) - 3 and not names & {o.name for o in left}
    result = api.dodge(scene, progress=False, **PAPER_DODGE)
    assert result.fragments == len(left)
    assert result.hits_after == 0
    assert api.evaluate(scene, **PAPER_DODGE)["hits"] == 0


def _dodged(shot):
    from camdodge_addon import api

    scene, fragments = shot
    api.dodge(scene, progress=False, verify=False, **PAPER_DODGE)
    return scene, fragments


def _motor_hosts(scene):
    from camdodge_addon.blender import motors

    return [o for o in motors.actuator_objects(scene) if o["camdodge_actuator"] == "motor"]


def test_renamed_motor_keeps_its_axis_and_evaluates_the_same(shot):
    from camdodge_addon import api
    from camdodge_addon.stages import evaluate as evaluation

    scene, fragments = _dodged(shot)
    frames = np.arange(scene.frame_start, scene.frame_end + 1)
    keyed = evaluation.keyed_delta_v(scene, fragments, frames)
    assert np.abs(keyed).max() > 0
    before = api.evaluate(scene, **PAPER_DODGE)
    # An artist tidies the outliner: the X motor of a pushed fragment gets a new name that
    # sorts after Y and Z.
    pushed = {h["camdodge_fragment"] for h in _motor_hosts(scene)}
    for host in _motor_hosts(scene):
        if host.name.endswith(" X"):
            host.name = "zz " + host.name
    np.testing.assert_array_equal(evaluation.keyed_delta_v(scene, fragments, frames), keyed)
    after = api.evaluate(scene, **PAPER_DODGE)
    assert pushed and after["effort_dv"] == pytest.approx(before["effort_dv"])
    assert after["hits"] == before["hits"] == 0
    assert after["candidates_per_frame"] == before["candidates_per_frame"]
    # Dodging again still replaces (not stacks) the motors, renamed ones included.
    api.dodge(scene, progress=False, verify=False, **PAPER_DODGE)
    assert not [h for h in _motor_hosts(scene) if h.name.startswith("zz ")]


def test_renamed_fragment_keeps_its_motors(shot):
    from camdodge_addon import api
    from camdodge_addon.blender import motors

    scene, fragments = _dodged(shot)
    before = api.evaluate(scene, **PAPER_DODGE)
    bank = motors.MotorBank.find(scene)
    fragment = bank.fragments[0]
    fragment.name = "Renamed Rock"
    again = motors.MotorBank.find(scene)
    assert "Renamed Rock" in [f.name for f in again.fragments]
    assert api.evaluate(scene, **PAPER_DODGE)["effort_dv"] == pytest.approx(before["effort_dv"])


def _delete_by_hand(victim):
    import bpy

    bpy.ops.object.select_all(action="DESELECT")
    victim.hide_set(False)
    victim.select_set(True)
    with bpy.context.temp_override(selected_objects=[victim], active_object=victim):
        assert bpy.ops.object.delete() == {"FINISHED"}


def test_deleted_motor_then_dodge_again_and_clear(shot):
    """One motor host deleted by hand: the rest still read, dodge and clear cleanly."""
    from camdodge_addon import api
    from camdodge_addon.blender import motors

    scene, fragments = _dodged(shot)
    _delete_by_hand(_motor_hosts(scene)[0])
    api.evaluate(scene, **PAPER_DODGE)
    assert api.dodge(scene, progress=False, **PAPER_DODGE).hits_after == 0
    assert api.clear_dodge(scene, progress=False)
    assert motors.actuator_objects(scene) == []
    assert scene.rigidbody_world.point_cache.is_baked


def _undo():
    """ed.undo from a background session: needs a window, screen and area in the context."""
    import bpy

    window = bpy.context.window_manager.windows[0]
    with bpy.context.temp_override(
        window=window, screen=window.screen, area=window.screen.areas[0]
    ):
        return bpy.ops.ed.undo()


def _redo():
    import bpy

    window = bpy.context.window_manager.windows[0]
    with bpy.context.temp_override(
        window=window, screen=window.screen, area=window.screen.areas[0]
    ):
        return bpy.ops.ed.redo()


_BROKEN_SESSION = """
import os, sys
sys.path[:0] = [{root!r}, {root!r} + "/tests", {root!r} + "/scenes"]
import bpy
import camdodge_addon
camdodge_addon.register()
from helpers_scene import build_paper_shot
from camdodge_addon import api
from camdodge_addon.blender import motors
from test_reliability import PAPER_DODGE, _delete_by_hand, _motor_hosts, _signature
scene, _ = build_paper_shot(count=27, frame_end=24)
api.dodge(scene, progress=False, verify=False, **PAPER_DODGE)
if {which!r} == "anchor":
    victim = bpy.data.objects[motors.ANCHOR_NAME]
else:
    victim = _motor_hosts(scene)[0].rigid_body_constraint.object2
_delete_by_hand(victim)
api.evaluate(scene, **PAPER_DODGE)
for step in (api.dodge, api.clear_dodge):
    before = _signature(scene)
    try:
        step(scene, progress=False)
        print("NOT REFUSED")
    except api.CamDodgeError as error:
        print("REFUSED:", error)
    print("UNCHANGED" if _signature(scene) == before else "CHANGED")
bpy.ops.wm.save_as_mainfile(filepath={path!r})
sys.stdout.flush()
os._exit(0)  # freeing this session's Bullet world is what can crash
"""

_FRESH_SESSION = """
import sys
sys.path[:0] = [{root!r}, {root!r} + "/tests", {root!r} + "/scenes"]
import bpy
import camdodge_addon
camdodge_addon.register()
from camdodge_addon import api
from camdodge_addon.blender import motors
from test_reliability import PAPER_DODGE
bpy.ops.wm.open_mainfile(filepath={path!r})
scene = bpy.context.scene
assert api.clear_dodge(scene, progress=False)
assert motors.actuator_objects(scene) == []
print("HITS AFTER", api.dodge(scene, progress=False, **PAPER_DODGE).hits_after)
import os
sys.stdout.flush()
os._exit(0)  # bpy 4.2 segfaults at interpreter exit with an add-on still registered
"""


def _python(code):
    import subprocess

    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    return run.stdout


@pytest.mark.parametrize("which", ["anchor", "steered_fragment"])
def test_deleted_anchor_or_steered_fragment_is_refused_then_cleared_after_restart(tmp_path, which):
    """Bullet keeps the motors of a deleted body, and changing them (or undo, or loading
    another file) can then crash Blender: CamDodge refuses with a way out, and in a fresh
    session Clear Dodge works. Run in subprocesses so that a crash cannot take the suite."""
    root = str(Path(__file__).resolve().parent.parent)
    path = str(tmp_path / "broken.blend")
    out = _python(_BROKEN_SESSION.format(root=root, which=which, path=path))
    assert out.count("REFUSED: A CamDodge motor lost") == 2, out
    assert out.count("UNCHANGED") == 2 and "NOT REFUSED" not in out, out
    assert "HITS AFTER 0" in _python(_FRESH_SESSION.format(root=root, path=path))


_LIVE_DELETION = """
import os, sys
sys.path[:0] = [{root!r}, {root!r} + "/tests", {root!r} + "/scenes"]
import bpy
import camdodge_addon
camdodge_addon.register()
from helpers_scene import build_paper_shot
from camdodge_addon import api, session
from camdodge_addon.ui import panels
from test_reliability import PAPER_DODGE, _delete_by_hand
scene, _ = build_paper_shot(count=27, frame_end=24, bake=False)
controller = api.start_live(scene, **PAPER_DODGE)
for frame in range(0, 4):
    scene.frame_set(frame)
print("STEERING", session.controller_of(scene) is controller, flush=True)
victim = controller.fragments[0]
if {how!r} == "operator":
    _delete_by_hand(victim)  # Delete in the viewport: our reading collection keeps it
else:
    bpy.data.objects.remove(victim)  # gone at once, as a script may
for frame in range(4, 12):
    scene.frame_set(frame)
sys.stderr.flush()
print("CONTROLLER", session.controller_of(scene), flush=True)
print("REASON", session.stopped_reason(scene), flush=True)
lines = []
class Layout:  # what the panel draws, as text
    use_property_split = use_property_decorate = False
    def __getattr__(self, name):
        return lambda *args, **kwargs: lines.append(kwargs.get("text", "")) or self
class Panel:
    layout = Layout()
panels.CAMDODGE_PT_dodge.draw(Panel(), bpy.context)
print("PANEL", " ".join(line for line in lines if line), flush=True)
try:
    api.stop_live(scene)
    print("STOPPED")
except api.CamDodgeError as error:
    print("STOP REFUSED:", error)
sys.stdout.flush()
os._exit(0)  # freeing this session's Bullet world is what can crash
"""


@pytest.mark.parametrize("how", ["operator", "data"])
def test_live_mode_stops_with_one_line_when_a_steered_fragment_is_deleted(how):
    """A steered fragment deleted by hand while the timeline plays: live mode stops steering
    with one line on the console (no traceback, not one a frame), the panel shows why and
    what to do, nothing resumes it, and Stop Live refuses with the way out (Bullet still
    holds its motors). In a subprocess: a crash cannot take the suite."""
    import subprocess

    root = str(Path(__file__).resolve().parent.parent)
    run = subprocess.run(
        [sys.executable, "-c", _LIVE_DELETION.format(root=root, how=how)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-2000:]
    out, err = run.stdout, run.stderr
    assert "STEERING True" in out and "CONTROLLER None" in out, out
    assert "REASON A CamDodge motor lost its anchor or its fragment" in out, out
    assert err.count("CamDodge: Live Dodge stopped steering") == 1, err
    assert "Traceback" not in err, err
    assert "Live Dodge stopped steering:" in out and "restart Blender" in out, out
    assert "STOP REFUSED: A CamDodge motor lost" in out, out


def test_fragment_in_edit_mode_still_dodges(shot):
    """Bullet simulates the object's mesh, not the edit copy: a fragment left in Edit Mode
    is harmless, so the dodge works and leaves it in Edit Mode."""
    import bpy

    from camdodge_addon import api

    scene, fragments = shot
    bpy.context.view_layer.objects.active = fragments[0]
    fragments[0].select_set(True)
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        assert api.dodge(scene, progress=False, **PAPER_DODGE).hits_after == 0
        assert fragments[0].mode == "EDIT"
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")


# --- 1. bad input: the one-click pipeline, baselines, render ----------------------------------


def test_make_camera_safe_refuses_bad_input(paper):
    import bpy

    from camdodge_addon import api

    scene, cube = paper
    _refused(api.make_camera_safe, scene, None, scene, match="select the mesh")
    _refused(api.make_camera_safe, scene, scene.camera, scene, match="select the mesh")
    _refused(
        api.make_camera_safe,
        scene,
        cube,
        scene,
        fracture_options={"count": 10**7},
        progress=False,
        match="fragment count",
    )
    _refused(
        api.make_camera_safe,
        scene,
        cube,
        scene,
        fracture_options={"count": 8, "method": "GRID"},
        explosion_options={"speed": -2.0},
        progress=False,
        match="speed",
    )
    camera = scene.camera
    scene.camera = None
    _refused(api.make_camera_safe, scene, cube, scene, match="no active camera")
    scene.camera = camera
    bpy.context.view_layer.objects.active = cube
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        _refused(api.make_camera_safe, scene, cube, scene, progress=False, match="edit mode")
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")


def test_make_camera_safe_with_bad_dodge_settings_changes_nothing(paper):
    from camdodge_addon import api

    scene, cube = paper
    _refused(
        api.make_camera_safe,
        scene,
        cube,
        scene,
        fracture_options={"count": 8, "method": "GRID"},
        dodge_options={"k": -1.0},
        progress=False,
        match="k must be",
    )


def test_baselines_and_render_refuse_bad_input(paper, shot, tmp_path):
    from camdodge_addon import api

    scene, _ = shot
    _refused(api.render, scene, scene, None, match="output folder")
    _refused(api.render, scene, scene, tmp_path, frames=[FRAMES + 5], match="outside")
    _refused(api.render, scene, scene, tmp_path, samples=0, match="samples")
    _refused(api.add_wall, scene, scene, size=(-1.0, 1.0), match="wall size")
    _refused(api.add_repel_field, scene, scene, distance_max=0.0, match="distance_max")
    camera = scene.camera
    scene.camera = None
    _refused(api.add_wall, scene, scene, match="no camera")
    _refused(api.add_repel_field, scene, scene, match="no camera")
    scene.camera = camera


def test_read_transforms_refuses_a_deleted_object(shot):
    import bpy

    from camdodge_addon import api

    scene, fragments = shot
    fragments = list(fragments)
    kept = fragments[1]
    bpy.data.objects.remove(fragments[0])
    with pytest.raises((ReferenceError, api.CamDodgeError)):
        api.read_transforms([fragments[0], kept], [1, 2], scene=scene)


# --- 1. bad input: operators ------------------------------------------------------------------


def test_operators_refuse_bad_context_through_poll(paper):
    import bpy

    scene, cube = paper
    bpy.ops.object.select_all(action="DESELECT")
    bpy.context.view_layer.objects.active = None
    assert not bpy.ops.camdodge.fracture.poll()  # nothing selected
    assert not bpy.ops.camdodge.make_camera_safe.poll()
    assert not bpy.ops.camdodge.explode.poll()  # nothing fractured
    assert not bpy.ops.camdodge.bake.poll()  # no world
    assert not bpy.ops.camdodge.free_bake.poll()
    assert not bpy.ops.camdodge.dodge.poll()
    assert not bpy.ops.camdodge.live.poll()
    assert not bpy.ops.camdodge.restore_source.poll()
    bpy.context.view_layer.objects.active = scene.camera
    scene.camera.select_set(True)
    assert not bpy.ops.camdodge.fracture.poll()  # a camera is not a mesh
    assert not bpy.ops.camdodge.make_camera_safe.poll()
    bpy.context.view_layer.objects.active = cube
    cube.select_set(True)
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        assert not bpy.ops.camdodge.fracture.poll()
        assert not bpy.ops.camdodge.make_camera_safe.poll()
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    with pytest.raises(RuntimeError, match="poll"):  # Blender's own refusal, no side effect
        bpy.ops.camdodge.dodge()


def test_operators_report_errors_and_cancel_without_changes(shot):
    import bpy

    scene, fragments = shot
    scene.camdodge.dodge.safety_radius = 0.0  # the panel allows 0; the dodge refuses it
    before = _signature(scene)
    with pytest.raises(RuntimeError, match="Safety radius"):  # reported as an ERROR
        bpy.ops.camdodge.dodge()
    assert _signature(scene) == before
    scene.camdodge.dodge.safety_radius = 0.35
    scene.frame_end = FRAMES + 40  # beyond the cache
    before = _signature(scene)
    with pytest.raises(RuntimeError, match="outside the simulation cache"):
        bpy.ops.camdodge.dodge()
    assert _signature(scene) == before


# --- 2. undo ------------------------------------------------------------------------------------


def _ed(operator):
    """ed.undo / ed.redo in a background session: they need a window, screen and area."""
    import bpy

    with bpy.context.temp_override(**context_window()):
        return operator()


def test_each_operator_is_one_undo_step(paper):
    """Undo after each operator returns exactly the state before it; redo brings it back.

    Called as a button press is (``undo=True``: Python calls push no undo step otherwise)."""
    import bpy

    scene, cube = paper
    bpy.ops.ed.undo_push(message="start")  # background sessions start without an undo stack
    scene.camdodge.fracture.method = "GRID"
    scene.camdodge.fracture.count = 27
    bpy.context.view_layer.objects.active = cube
    cube.select_set(True)
    steps = [
        ("fracture", lambda: bpy.ops.camdodge.fracture("EXEC_DEFAULT", True)),
        ("explode", lambda: bpy.ops.camdodge.explode("EXEC_DEFAULT", True)),
        ("bake", lambda: bpy.ops.camdodge.bake("EXEC_DEFAULT", True)),
        ("dodge", lambda: bpy.ops.camdodge.dodge("EXEC_DEFAULT", True)),
        ("clear_dodge", lambda: bpy.ops.camdodge.clear_dodge("EXEC_DEFAULT", True)),
    ]
    for name, run in steps:
        before = _signature(bpy.context.scene)
        assert run() == {"FINISHED"}, name
        after = _signature(bpy.context.scene)
        assert after != before, f"{name} changed nothing"
        assert _ed(bpy.ops.ed.undo) == {"FINISHED"}
        assert _signature(bpy.context.scene) == before, f"undo of {name}"
        assert _ed(bpy.ops.ed.redo) == {"FINISHED"}
        assert _signature(bpy.context.scene) == after, f"redo of {name}"


def test_undo_of_make_camera_safe_restores_the_cube(paper):
    import bpy

    scene, cube = paper
    bpy.ops.ed.undo_push(message="start")
    scene.camdodge.fracture.method = "GRID"
    scene.camdodge.fracture.count = 27
    scene.camdodge.dodge.camera_speed = 1.0
    bpy.context.view_layer.objects.active = cube
    cube.select_set(True)
    before = _signature(scene)
    assert bpy.ops.camdodge.make_camera_safe("EXEC_DEFAULT", True) == {"FINISHED"}
    assert _signature(bpy.context.scene) != before
    assert _ed(bpy.ops.ed.undo) == {"FINISHED"}
    assert _signature(bpy.context.scene) == before


# --- 3. save and reopen; handlers -----------------------------------------------------------


def test_dodged_shot_reopens_with_its_animation_motors_and_settings(shot, tmp_path):
    import bpy

    from camdodge_addon import api
    from camdodge_addon.blender import motors
    from camdodge_addon.blender.bodies import shot_fragments

    scene, fragments = shot
    scene.camdodge.dodge.k = 4.5
    scene.camdodge.dodge.edge_weights = (1.0, 0.5, 2.0, 1.0)
    scene.camdodge.fracture.seed = 7
    scene.camdodge.explosion.speed = 5.5
    api.dodge(scene, progress=False, verify=False, **PAPER_DODGE)
    names = [f.name for f in shot_fragments(scene)]
    frames = [1, 6, 12, 18, FRAMES]
    positions = _trajectories(scene, shot_fragments(scene), frames)
    motor_names = sorted(o.name for o in motors.actuator_objects(scene))
    keyed = motors.MotorBank.find(scene).keyed_forces(8)
    results = scene.camdodge.results.hits_after, scene.camdodge.results.touched
    path = str(tmp_path / "dodged.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.open_mainfile(filepath=path)

    scene = bpy.context.scene
    reopened = shot_fragments(scene)
    assert [f.name for f in reopened] == names
    assert scene.rigidbody_world.point_cache.is_baked
    np.testing.assert_array_equal(_trajectories(scene, reopened, frames), positions)
    assert sorted(o.name for o in motors.actuator_objects(scene)) == motor_names
    np.testing.assert_array_equal(motors.MotorBank.find(scene).keyed_forces(8), keyed)
    assert scene.camdodge.dodge.k == pytest.approx(4.5)
    assert tuple(scene.camdodge.dodge.edge_weights) == pytest.approx((1.0, 0.5, 2.0, 1.0))
    assert scene.camdodge.fracture.seed == 7
    assert scene.camdodge.explosion.speed == pytest.approx(5.5)
    assert (scene.camdodge.results.hits_after, scene.camdodge.results.touched) == results
    assert api.evaluate(scene, **PAPER_DODGE)["hits"] == 0


def _ours(handler_list):
    from camdodge_addon.ui import handlers

    return [
        h
        for h in handler_list
        if getattr(h, "__module__", "") == handlers.__name__
        and h.__name__ in ("frame_change_pre", "on_load_post")
    ]


def test_handlers_registered_once_through_loads_and_register_cycles(addon, scene, tmp_path):
    import bpy

    handlers = bpy.app.handlers
    path = str(tmp_path / "empty.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    try:
        for _ in range(3):
            bpy.ops.wm.open_mainfile(filepath=path)
            bpy.ops.wm.read_homefile(use_empty=True)
            addon.unregister()
            assert _ours(handlers.frame_change_pre) == [] and _ours(handlers.load_post) == []
            addon.register()
            addon.register.__globals__  # noqa: B018  (registered again below on purpose)
        # A stray second register (add-on reloaded without unregister) must not double up.
        from camdodge_addon.ui import handlers as handler_module

        handler_module.register()
        assert len(_ours(handlers.frame_change_pre)) == 1
        assert len(_ours(handlers.load_post)) == 1
    finally:
        if not _ours(handlers.frame_change_pre):
            addon.register()
