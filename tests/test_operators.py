"""Every operator through bpy.ops with the panel's poll rules, and the panel itself.

Background mode sends no events, so the modal Make Camera-Safe is tested through its step
runner and its cancel method; the panels are drawn into a recording stand-in for a layout.
"""

import ast
import types
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from helpers_scene import scene_signature  # noqa: E402

from camdodge_addon import api  # noqa: E402

UI_PY = Path(__file__).resolve().parent.parent / "camdodge_addon" / "ui" / "panels.py"
FRAMES = 24


def paper_cube(scene):
    import sys

    scenes = str(Path(__file__).resolve().parent.parent / "scenes")
    if scenes not in sys.path:
        sys.path.insert(0, scenes)
    import paper_cube as shot

    source = shot.build(bpy.context)
    scene.frame_end = FRAMES
    settings = scene.camdodge
    settings.fracture.method, settings.fracture.count = "GRID", 27
    for key, value in shot.SHOT["explosion"].items():
        if key == "center":
            scene.cursor.location = value
            settings.explosion.use_cursor_center = True
        else:
            setattr(settings.explosion, key, value)
    for key, value in shot.SHOT["dodge"].items():
        setattr(settings.dodge, key, value)
    scene.frame_set(scene.frame_start)  # animated values as the frame shows them
    return source


def select_only(obj):
    bpy.ops.object.select_all(action="DESELECT")
    if obj is not None:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = obj


def refused(idname, message):
    """The operator's poll is False and calling it raises with the poll message."""
    operator = getattr(bpy.ops.camdodge, idname)
    assert not operator.poll(), idname
    with pytest.raises(RuntimeError, match=message):
        operator()


# --- poll rules -------------------------------------------------------------------------------


def test_empty_scene_every_step_explains_why_it_cannot_run(scene):
    refused("make_camera_safe", "Select the mesh object to destroy")
    refused("fracture", "Select a mesh object to fracture")
    refused("restore_source", "Make a fragment")
    refused("explode", "No fragments in the scene")
    refused("bake", "No rigid body world")
    refused("free_bake", "Nothing is baked")
    refused("dodge", "No rigid body world")
    refused("live", "No rigid body world")
    assert bpy.ops.camdodge.clear_dodge() == {"FINISHED"}  # nothing to clear is fine


def test_make_camera_safe_poll_rules(scene):
    source = paper_cube(scene)
    select_only(None)
    refused("make_camera_safe", "Select the mesh object to destroy")
    select_only(scene.camera)
    refused("make_camera_safe", "Select the mesh object to destroy")
    refused("fracture", "is not a mesh")
    select_only(source)
    bpy.ops.object.mode_set(mode="EDIT")
    refused("make_camera_safe", "Switch to Object Mode first")
    refused("fracture", "Switch to Object Mode first")
    bpy.ops.object.mode_set(mode="OBJECT")
    camera, scene.camera = scene.camera, None
    refused("make_camera_safe", "needs an active camera")
    scene.camera = camera
    assert bpy.ops.camdodge.make_camera_safe.poll()


def test_dodge_poll_rules(scene):
    source = paper_cube(scene)
    select_only(source)
    assert bpy.ops.camdodge.fracture() == {"FINISHED"}
    assert bpy.ops.camdodge.explode() == {"FINISHED"}
    refused("free_bake", "Nothing is baked")
    camera, scene.camera = scene.camera, None
    refused("dodge", "no active camera")
    refused("live", "no active camera")
    scene.camera = camera
    scene.rigidbody_world.enabled = False
    refused("bake", "disabled")
    scene.rigidbody_world.enabled = True
    assert bpy.ops.camdodge.dodge.poll() and bpy.ops.camdodge.bake.poll()


# --- each step runs -----------------------------------------------------------------------------


def test_the_steps_one_button_at_a_time(scene):
    source = paper_cube(scene)
    select_only(source)
    assert bpy.ops.camdodge.fracture() == {"FINISHED"}
    fragments = [o for o in scene.objects if o.camdodge.role == "FRAGMENT"]
    assert len(fragments) == 27 and bpy.context.active_object in fragments
    assert bpy.ops.camdodge.explode() == {"FINISHED"}
    assert bpy.ops.camdodge.bake() == {"FINISHED"}
    assert scene.rigidbody_world.point_cache.is_baked
    scene.camdodge.dodge.verify = True  # the panel's checkbox: re-simulate and compare
    assert bpy.ops.camdodge.dodge() == {"FINISHED"}
    results = scene.camdodge.results
    assert results.valid and results.fragments == 27
    assert results.hits_before > 0 and results.hits_after == 0
    assert results.rebake_max_deviation_m == 0.0
    assert bpy.ops.camdodge.clear_dodge() == {"FINISHED"}
    assert not results.valid and scene.rigidbody_world.point_cache.is_baked
    assert bpy.ops.camdodge.live() == {"FINISHED"}
    assert scene.camdodge.dodge.live
    assert bpy.ops.camdodge.live() == {"FINISHED"}
    assert not scene.camdodge.dodge.live
    assert bpy.ops.camdodge.bake() == {"FINISHED"}
    assert bpy.ops.camdodge.free_bake() == {"FINISHED"}
    assert not scene.rigidbody_world.point_cache.is_baked
    select_only(fragments[0])
    assert bpy.ops.camdodge.restore_source() == {"FINISHED"}
    assert bpy.context.active_object == source and source.camdodge.role == "NONE"
    assert not [o for o in scene.objects if o.camdodge.role == "FRAGMENT"]


def test_make_camera_safe_button(scene):
    source = paper_cube(scene)
    select_only(source)
    assert bpy.ops.camdodge.make_camera_safe() == {"FINISHED"}
    results = scene.camdodge.results
    assert results.valid and results.fragments == 27 and results.hits_after == 0


# --- bad input: an error report, CANCELLED, the scene as it was ----------------------------------


def test_make_camera_safe_on_an_open_mesh_cancels_and_changes_nothing(scene):
    paper_cube(scene)
    mesh = bpy.data.meshes.new("Sheet")
    mesh.from_pydata([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [], [(0, 1, 2, 3)])
    sheet = bpy.data.objects.new("Sheet", mesh)
    scene.collection.objects.link(sheet)
    select_only(sheet)
    before = scene_signature(scene)
    # In background mode an operator's ERROR report surfaces as a RuntimeError.
    with pytest.raises(RuntimeError, match="Error: .*is flat"):
        bpy.ops.camdodge.make_camera_safe()
    assert scene_signature(scene) == before


def test_dodge_with_too_short_a_shot_cancels_and_changes_nothing(scene):
    source = paper_cube(scene)
    select_only(source)
    bpy.ops.camdodge.fracture()
    bpy.ops.camdodge.explode()
    bpy.ops.camdodge.bake()
    scene.frame_start, scene.frame_end = 10, 11
    before = scene_signature(scene)
    with pytest.raises(RuntimeError, match="too short"):
        bpy.ops.camdodge.dodge()
    assert scene_signature(scene) == before and not scene.camdodge.results.valid


def test_explode_in_a_disabled_world_cancels(scene):
    source = paper_cube(scene)
    select_only(source)
    bpy.ops.camdodge.fracture()
    bpy.ops.camdodge.explode()
    scene.rigidbody_world.enabled = False
    before = scene_signature(scene)
    with pytest.raises(RuntimeError, match="disabled"):
        bpy.ops.camdodge.explode()
    assert scene_signature(scene) == before


# --- the modal button's steps and its Esc path -------------------------------------------------


def _runner(scene, source):
    from camdodge_addon.stages.pipeline import camera_safe_steps
    from camdodge_addon.ui.operators.common import StepRunner

    return StepRunner(camera_safe_steps(source, scene, progress=False), 100)


def test_step_runner_goes_through_the_steps_to_the_same_report(scene):
    source = paper_cube(scene)
    runner = _runner(scene, source)
    labels, progress = [runner.start()], [runner.fraction]
    while True:
        finished, value = runner.step()
        if finished:
            break
        labels.append(value)
        progress.append(runner.fraction)
    stages = list(dict.fromkeys(label.split(":")[0] for label in labels))
    assert stages == ["Fracturing", "Exploding", "Baking", "Dodging"]
    # the fracture in its own batches (Esc stops it within one), the progress only rising
    assert any(label.startswith("Fracturing: ") for label in labels)
    assert progress == sorted(progress) and 0 <= progress[0] < progress[-1] < 1
    assert len(value.fragments) == 27 and value.dodge.hits_after == 0
    assert scene.camdodge.results.valid


@pytest.mark.parametrize(
    "stage", ["Fracturing", "Fracturing: Fragment objects", "Exploding", "Baking", "Dodging"]
)
def test_escape_at_any_step_leaves_the_scene_as_it_was(scene, stage):
    """Esc before the run, half-way through the fracture, and before each later stage."""
    source = paper_cube(scene)
    select_only(source)
    before = scene_signature(scene)
    runner = _runner(scene, source)
    label = runner.start()
    while not label.startswith(stage):
        finished, label = runner.step()
        assert finished is False
    # What Blender calls on Esc (or when it ends the operator): the operator's cancel().
    fake_operator = types.SimpleNamespace(_runner=runner, _timer=None)
    fake_operator._cleanup = types.MethodType(
        bpy.types.CAMDODGE_OT_make_camera_safe._cleanup, fake_operator
    )
    bpy.types.CAMDODGE_OT_make_camera_safe.cancel(fake_operator, bpy.context)
    assert fake_operator._runner is None
    assert scene_signature(scene) == before
    assert scene.rigidbody_world is None
    assert source.camdodge.role == "NONE" and not source.hide_get()


def test_step_runner_reports_bad_input_at_start(scene):
    from camdodge_addon.errors import CamDodgeError

    paper_cube(scene)
    with pytest.raises(CamDodgeError, match="Select the mesh"):
        _runner(scene, scene.camera).start()


# --- the panel ---------------------------------------------------------------------------------


def _panel_operator_idnames():
    """Every idname in a layout.operator("...") call of ui/panels.py."""
    names = set()
    for node in ast.walk(ast.parse(UI_PY.read_text())):
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr == "operator"
            and node.args
            and isinstance(node.args[0], ast.Constant)
        ):
            names.add(node.args[0].value)
    return names


def _operator_exists(idname):
    category, name = idname.split(".")
    try:
        getattr(getattr(bpy.ops, category), name).get_rna_type()
    except KeyError:
        return False
    return True


def test_every_operator_the_panel_shows_exists(addon):
    names = _panel_operator_idnames()
    assert {"camdodge.make_camera_safe", "camdodge.dodge", "camdodge.bake"} <= names
    missing = sorted(n for n in names if not _operator_exists(n))
    assert not missing
    assert not _operator_exists("camdodge.no_such_operator")


class RecordingLayout:
    """Stands in for bpy.types.UILayout: checks every prop and operator it is given."""

    def __init__(self, log):
        self.log = log
        self.use_property_split = self.use_property_decorate = False
        self.scale_y = 1.0

    def _sub(self, *_args, **_kwargs):
        return RecordingLayout(self.log)

    row = column = grid_flow = box = split = _sub

    def prop(self, data, name, **_kwargs):
        assert name in data.bl_rna.properties, f"no property {name} on {data}"
        self.log.append(("prop", name))

    def operator(self, idname, **_kwargs):
        assert _operator_exists(idname), idname
        self.log.append(("operator", idname))
        return types.SimpleNamespace()  # the operator's properties, set by the panel

    def label(self, text="", **_kwargs):
        self.log.append(("label", text))


def draw(panel_name):
    log = []
    panel = types.SimpleNamespace(layout=RecordingLayout(log))
    getattr(bpy.types, panel_name).draw(panel, bpy.context)
    return log


def test_panels_register_in_workflow_order_and_draw(scene):
    from camdodge_addon.ui import panels as ui

    names = [cls.__name__ for cls in ui.classes]
    assert names == [
        "CAMDODGE_PT_main",
        "CAMDODGE_PT_fracture",
        "CAMDODGE_PT_fracture_advanced",
        "CAMDODGE_PT_explosion",
        "CAMDODGE_PT_explosion_advanced",
        "CAMDODGE_PT_dodge",
        "CAMDODGE_PT_dodge_advanced",
        "CAMDODGE_PT_results",
    ]
    for cls in ui.classes:
        registered = getattr(bpy.types, cls.__name__)
        assert registered.bl_category == "CamDodge" and registered.bl_region_type == "UI"
        parent = getattr(registered, "bl_parent_id", "CAMDODGE_PT_main")
        if cls.__name__.endswith("_advanced"):  # under its stage, closed until opened
            assert parent == cls.__name__.removesuffix("_advanced")
            assert registered.bl_label == "Advanced" and "DEFAULT_CLOSED" in cls.bl_options
        else:
            assert parent == "CAMDODGE_PT_main"
    labels = [cls.bl_label for cls in ui.classes[1:] if not cls.__name__.endswith("_advanced")]
    assert labels == ["Fracture", "Explosion", "Camera Dodge", "Results"]

    assert ("label", "Select a mesh to destroy") in draw("CAMDODGE_PT_main")
    assert ("operator", "camdodge.make_camera_safe") in draw("CAMDODGE_PT_main")
    scene.camdodge.fracture.method = "GRID"
    assert ("prop", "cluster") not in draw("CAMDODGE_PT_fracture_advanced")
    scene.camdodge.fracture.method = "VORONOI"
    assert ("prop", "cluster") in draw("CAMDODGE_PT_fracture_advanced")
    assert ("operator", "camdodge.bake") in draw("CAMDODGE_PT_explosion")
    assert ("operator", "camdodge.live") in draw("CAMDODGE_PT_dodge")
    assert draw("CAMDODGE_PT_results") == [("label", "Dodge the shot to see results")]


def test_results_section_shows_what_the_last_dodge_did(scene):
    source = paper_cube(scene)
    select_only(source)
    scene.camdodge.dodge.verify = True
    result = api.make_camera_safe(source, scene, progress=False).dodge
    shown = [text for kind, text in draw("CAMDODGE_PT_results") if kind == "label"]
    pairs = dict(zip(shown[::2], shown[1::2], strict=True))
    assert pairs["Fragments"] == "27"
    history = [c for c in result.candidates_per_frame if c]
    assert pairs["Candidates start/end"] == f"{history[0]} / {result.candidates_per_frame[-1]}"
    assert pairs["Camera hits"] == f"{result.hits_before} -> 0"
    assert pairs["Clip intrusions"] == f"{result.clip_before} -> {result.clip_after}"
    assert pairs["Re-simulation deviation"] == "0.000 mm"
    exits = [int(n) for n in pairs["Exits right/left/top/bottom"].split(" / ")]
    measured = api.evaluate(scene)["steered_exits"]  # the same rule as Evaluate's
    assert exits == [measured[e] for e in ("right", "left", "top", "bottom")]
    assert result.exits == measured and sum(exits) <= result.touched
    warnings = scene.camdodge.results.warnings.splitlines()
    assert warnings == result.warnings
    shown_text = " ".join(text for _, text in draw("CAMDODGE_PT_results"))
    assert all(w.split()[0] in shown_text for w in warnings)


def _fake_modal_operator(scene, source):
    """The modal operator's methods on a stand-in self (Blender makes none without a window)."""
    cls = bpy.types.CAMDODGE_OT_make_camera_safe
    reports = []
    fake = types.SimpleNamespace(
        _runner=_runner(scene, source), _timer=None, _cancel_message=cls._cancel_message
    )
    fake.report = lambda kind, text: reports.append((set(kind), text))
    for name in ("_cleanup", "_show", "_report_done", "cancel"):
        setattr(fake, name, types.MethodType(getattr(cls, name), fake))
    fake._runner.start()
    return fake, reports, types.MethodType(cls.modal, fake)


def test_modal_steps_on_timer_ticks_to_the_finished_shot(scene):
    source = paper_cube(scene)
    fake, reports, modal = _fake_modal_operator(scene, source)
    tick = types.SimpleNamespace(type="TIMER", window_timer=None)
    mouse = types.SimpleNamespace(type="MOUSEMOVE", window_timer=None)
    assert modal(bpy.context, mouse) == {"RUNNING_MODAL"}
    assert fake._runner.done == 0  # only the timer advances the steps
    states = [modal(bpy.context, tick)]
    while states[-1] == {"RUNNING_MODAL"} and len(states) < 100:
        states.append(modal(bpy.context, tick))
    # the fracture's batches, then explode, bake and dodge: at least a tick each
    assert states[-1] == {"FINISHED"} and len(states) >= 4
    assert fake._runner is None and scene.camdodge.results.valid
    assert reports[-1][0] == {"INFO"} and "camera hits" in reports[-1][1]


def test_modal_escape_cancels_and_restores(scene):
    source = paper_cube(scene)
    before = scene_signature(scene)
    fake, reports, modal = _fake_modal_operator(scene, source)
    tick = types.SimpleNamespace(type="TIMER", window_timer=None)
    assert modal(bpy.context, tick) == {"RUNNING_MODAL"}
    assert modal(bpy.context, tick) == {"RUNNING_MODAL"}  # the fracture's batches on
    assert modal(bpy.context, types.SimpleNamespace(type="ESC")) == {"CANCELLED"}
    assert scene_signature(scene) == before
    assert reports == [({"WARNING"}, "Make Camera-Safe cancelled: the scene is as it was")]


def test_dodge_steps_cancelled_midway_put_the_plain_shot_back(scene):
    """Esc on the modal Dodge: closing its step generator leaves the plain bake, no motors."""
    from helpers_scene import build_paper_shot

    from camdodge_addon.blender import motors, world
    from camdodge_addon.stages.dodge import DODGE_STEPS, dodge_steps
    from camdodge_addon.ui.operators.common import StepRunner

    scene, fragments = build_paper_shot(count=27, frame_end=24)
    frames = list(range(scene.frame_start, scene.frame_end + 1))
    plain = world.read_transforms(fragments, frames, scene=scene)[0]
    runner = StepRunner(dodge_steps(scene, progress=False), len(DODGE_STEPS))
    assert runner.start() == DODGE_STEPS[0]
    for label in DODGE_STEPS[1:3]:
        assert runner.step() == (False, label)
    # The motors exist and the steered bake is next: Esc now.
    assert motors.actuator_objects(scene)
    runner.cancel()
    assert motors.actuator_objects(scene) == []
    assert scene.rigidbody_world.point_cache.is_baked
    np.testing.assert_array_equal(world.read_transforms(fragments, frames, scene=scene)[0], plain)
