"""The fracture step by step (the modal Fracture button): progress, Esc, the same fragments.

Background mode sends no events, so the modal operator is driven through its step runner
and its modal/cancel methods on a stand-in self, as Blender would call them.
"""

import types

import bpy
import numpy as np
import pytest

from camdodge_addon import api
from camdodge_addon.stages.fracture import fracture_steps, fragments_of
from camdodge_addon.ui.operators.common import StepRunner
from tests.test_fracture import is_closed_manifold, mesh_arrays


def ico_sphere(subdivisions=3):
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=subdivisions, radius=1.0)
    return bpy.context.active_object


def torus():
    bpy.ops.mesh.primitive_torus_add(major_segments=24, minor_segments=8)
    return bpy.context.active_object


def mesh_data(mesh):
    co, lv, sizes = (np.empty(len(c) * k, t) for c, k, t in (
        (mesh.vertices, 3, np.float32), (mesh.loops, 1, np.int32), (mesh.polygons, 1, np.int32)
    ))  # fmt: skip
    mesh.vertices.foreach_get("co", co)
    mesh.loops.foreach_get("vertex_index", lv)
    mesh.polygons.foreach_get("loop_total", sizes)
    return co.tobytes(), lv.tobytes(), sizes.tobytes()


def data_state():
    """Every object, mesh (with its geometry), material and collection, and each object's
    visibility, role, transform and modifiers: equal states mean the scene is as it was."""
    return {
        "objects": sorted(
            (
                o.name,
                o.data.name if o.data else None,
                o.hide_get(),
                o.hide_viewport,
                o.hide_render,
                o.camdodge.role,
                o.camdodge.source.name if o.camdodge.source else "",
                tuple(map(tuple, o.matrix_world)),
                tuple(m.name for m in o.modifiers),
                tuple(c.name for c in o.users_collection),
            )
            for o in bpy.data.objects
        ),  # fmt: skip
        "meshes": sorted((m.name, m.users, mesh_data(m)) for m in bpy.data.meshes),
        "materials": sorted(m.name for m in bpy.data.materials),
        "collections": sorted(
            (c.name, tuple(sorted(o.name for o in c.objects)), tuple(sorted(c.children.keys())))
            for c in bpy.data.collections
        ),
        "selected": sorted(o.name for o in bpy.context.selected_objects),
    }


def fragments_state(fragments):
    return [
        (o.name, o.data.name, tuple(np.round(o.matrix_world.translation, 12)),
         mesh_data(o.data), o.camdodge.volume, o["camdodge_mass"], o.users_collection[0].name)
        for o in fragments
    ]  # fmt: skip


def run_to_end(runner):
    labels = [runner.start()]
    fractions = [runner.fraction]
    while True:
        finished, value = runner.step()
        if finished:
            return value, labels, fractions
        labels.append(value)
        fractions.append(runner.fraction)


@pytest.mark.parametrize("make, count", [(ico_sphere, 64), (torus, 12)])
def test_the_steps_make_the_fragments_fracture_makes(scene, make, count):
    source = make()
    expected = fragments_state(api.fracture(source, count=count, seed=3, progress=False))
    bpy.ops.wm.read_homefile(use_empty=True)
    source = make()
    runner = StepRunner(fracture_steps(source, count=count, seed=3), 100)
    fragments, labels, fractions = run_to_end(runner)
    assert fragments_state(fragments) == expected
    assert all(is_closed_manifold(o) for o in fragments)
    assert fractions == sorted(fractions) and fractions[0] == 0
    assert labels[0] == "Cells" and labels[-1] == "Replacing the earlier fracture"
    assert any(label.startswith("Voronoi cells") for label in labels)
    if make is torus:  # non-convex: each cell cut by a Boolean, progress between batches
        assert sum(label.startswith("Boolean cuts") for label in labels) >= 2
    assert len(labels) > 10 and runner.done == 100
    assert source.camdodge.role == "SOURCE" and source.hide_viewport


def cancel_after(source, steps_done, **settings):
    runner = StepRunner(fracture_steps(source, **settings), 100)
    label = runner.start()
    for _ in range(steps_done):
        finished, label = runner.step()
        assert not finished
    runner.cancel()
    return label


@pytest.mark.parametrize("make, count", [(ico_sphere, 64), (torus, 12)])
def test_cancelled_at_any_step_the_scene_is_as_it_was(scene, make, count):
    source = make()
    before = data_state()
    labels = run_to_end(StepRunner(fracture_steps(source, count=count, seed=3), 100))[1]
    bpy.ops.wm.read_homefile(use_empty=True)
    source = make()
    assert data_state() == before
    seen = set()
    for steps_done in range(len(labels)):
        seen.add(cancel_after(source, steps_done, count=count, seed=3).split()[0])
        assert data_state() == before, labels[steps_done]
        assert source.camdodge.role == "NONE" and not source.hide_get()
        assert not source.hide_viewport and not source.hide_render
    assert {"Voronoi", "Fragment", "Replacing"} <= seen
    if make is torus:
        assert "Boolean" in seen


def test_a_cancelled_refracture_keeps_the_earlier_fracture(scene):
    source = ico_sphere()
    earlier = api.fracture(source, count=20, seed=1, progress=False)
    kept = fragments_state(earlier)
    before = data_state()
    labels = []
    runner = StepRunner(fracture_steps(source, count=64, seed=2), 100)
    labels.append(runner.start())
    while not labels[-1].startswith("Replacing"):  # everything built, nothing replaced yet
        labels.append(runner.step()[1])
    assert len(bpy.data.objects) > 1 + 20 + 64 - 1
    runner.cancel()
    assert data_state() == before
    assert fragments_state(fragments_of(source)) == kept
    assert source.camdodge.role == "SOURCE" and source.hide_viewport
    # Run to the end, the new fracture replaces the earlier one under the same names.
    fragments = run_to_end(StepRunner(fracture_steps(source, count=64, seed=2), 100))[0]
    assert len(fragments) == 64 and fragments[0].name == f"{source.name}_frag_0000"
    assert [c.name for c in bpy.data.collections] == [f"{source.name} fragments"]
    assert len(bpy.data.objects) == 65


def modal_operator(source):
    """CAMDODGE_OT_fracture's modal methods on a stand-in self, its runner started."""
    cls = bpy.types.CAMDODGE_OT_fracture
    reports = []
    for other in bpy.context.view_layer.objects:
        other.select_set(False)
    source.select_set(True)
    bpy.context.view_layer.objects.active = source
    fake = types.SimpleNamespace(_timer=None, _cancel_message=cls._cancel_message)
    fake.report = lambda kind, text: reports.append((set(kind), text))
    for name in ("_cleanup", "_show", "_report_done", "cancel", "_steps", "_arguments"):
        setattr(fake, name, types.MethodType(getattr(cls, name), fake))
    steps, total = fake._steps(bpy.context)
    fake._runner = StepRunner(steps, total, budget_s=cls._step_budget_s)
    fake._runner.start()
    return fake, reports, types.MethodType(cls.modal, fake)


def test_modal_fracture_escape_mid_boolean_leaves_the_scene_as_it_was(scene):
    source = torus()
    scene.camdodge.fracture.count = 12
    before = data_state()
    fake, reports, modal = modal_operator(source)
    fake._runner.budget_s = 0.0  # one small step a tick, so that Esc comes mid-way
    tick = types.SimpleNamespace(type="TIMER", window_timer=None)
    label = fake._runner.label
    while not (label.startswith("Boolean cuts") and not label.startswith("Boolean cuts 0/")):
        assert modal(bpy.context, tick) == {"RUNNING_MODAL"}
        label = fake._runner.label
    done, classes = map(int, label.split()[-1].split("/"))
    assert 0 < done < classes  # some classes of cells cut, not all
    assert any(o.name.startswith("CamDodge Operand") for o in bpy.data.objects)
    assert modal(bpy.context, types.SimpleNamespace(type="ESC")) == {"CANCELLED"}
    assert fake._runner is None
    assert reports == [({"WARNING"}, "Fracture cancelled: the scene is as it was")]
    assert data_state() == before


def test_modal_fracture_ticks_to_the_fragments_selected(scene):
    source = ico_sphere()
    scene.camdodge.fracture.count = 64
    fake, reports, modal = modal_operator(source)
    tick = types.SimpleNamespace(type="TIMER", window_timer=None)
    states = [modal(bpy.context, tick)]
    while states[-1] == {"RUNNING_MODAL"}:
        states.append(modal(bpy.context, tick))
    assert states[-1] == {"FINISHED"} and fake._runner is None
    fragments = fragments_of(source)
    assert len(fragments) == 64 and reports[-1] == ({"INFO"}, "64 fragments")
    assert set(bpy.context.selected_objects) == set(fragments)


def test_bad_input_fails_at_the_first_step_and_changes_nothing(scene):
    from camdodge_addon.errors import CamDodgeError

    source = ico_sphere()
    before = data_state()
    with pytest.raises(CamDodgeError, match="count"):
        StepRunner(fracture_steps(source, count=1), 100).start()
    assert data_state() == before


def test_fracture_prints_a_progress_line_in_the_background(scene, capfd):
    source = torus()
    api.fracture(source, count=8, seed=1)
    err = capfd.readouterr().err
    assert "CamDodge: Fracturing (" in err and "%)" in err


def test_background_operator_runs_to_the_end_in_one_call(scene):
    source = ico_sphere()
    scene.camdodge.fracture.count = 27
    assert bpy.ops.camdodge.fracture() == {"FINISHED"}
    assert len(fragments_of(source)) == 27
    co = np.vstack([mesh_arrays(o)[0] for o in fragments_of(source)])
    assert np.abs(co).max() <= 1.0 + 1e-6
