"""Orthographic cameras (issue 14, item 5): the near-clip slab is protected for both
projections, and what a dodge cannot avoid is counted with its reason.

The shots are an artist's own, made with Blender's operators only (helpers_adopt); every
bake is a true simulation (SimulationWatch in ``_dodge_and_check``). CamDodge's settings
are its defaults, except the cap in the test of what the cap makes impossible.
"""

import numpy as np
from helpers_adopt import build_user_shot
from test_adopt import SimulationWatch, _dodge_and_check, _positions

from camdodge_addon.core.escape import RESCUE_CEILING_MPS2

ORTHO_CLOSE_UP = {"ortho_scale": 2.0, "clip_start": 0.1}  # a 2 m wide frame
FAR_CLIP = {"clip_start": 1.0}  # perspective, the near clip well past the protected sphere


def _check_nothing_unavoided(scene, result):
    from camdodge_addon import api

    assert result.unavoided == 0 and result.unavoided_reasons == {}
    assert scene.camdodge.results.unavoided == 0 and scene.camdodge.results.unavoided_why == ""
    measured = api.evaluate(scene)
    assert measured["unavoided"] == 0 and measured["unavoided_why"] == ""


def test_an_orthographic_close_up_is_dodged_clear_of_its_near_clip_slab(scene):
    # A gentler blast than the default shot's (1500, not 2500): the debris still flies
    # through the lens plane, but a push within the default cap can keep it out.
    scene, debris = build_user_shot("field", camera=ORTHO_CLOSE_UP, strength=1500.0)
    plain, result = _dodge_and_check(scene, debris)
    # Measured: hits 6, clip intrusions 36 in the plain bake; before the near-clip box was
    # predicted the dodge left 34 of them.
    assert plain["clip_intrusions"] > plain["hits"] > 0
    print(f"ortho: hits {result.hits_before} -> {result.hits_after}, clip "
          f"{result.clip_before} -> {result.clip_after}, pushed {result.touched}")  # fmt: skip
    assert result.unavoided == 0 and result.unavoided_reasons == {}


def test_a_perspective_near_clip_beyond_the_protected_sphere_is_dodged(scene):
    scene, debris = build_user_shot("field", camera=FAR_CLIP, strength=1500.0)
    plain, result = _dodge_and_check(scene, debris)
    # Measured: hits 6, clip intrusions 26; the sphere alone left 20 of them.
    assert plain["clip_intrusions"] > plain["hits"] > 0
    assert result.unavoided == 0
    print(f"far clip: hits {result.hits_before} -> {result.hits_after}, clip "
          f"{result.clip_before} -> {result.clip_after}, pushed {result.touched}")  # fmt: skip


def test_what_the_cap_makes_impossible_is_counted_with_its_reason(scene):
    """27 cubes handed off at 6.2 m/s at an orthographic close-up: with the default cap
    (60 m/s^2) all are kept clear; with a strict cap of 5 m/s^2 those that needed more
    still hit or cross the slab, and the dodge, evaluate and the Results panel say how many
    and why. By default (cap_policy NEVER_HIT) the same 5 m/s^2 cap is passed where nothing
    within it clears: no hit, no intrusion, and the fragments pushed past it are reported
    with their peak, their frames and where they were in the frame."""
    from camdodge_addon import api
    from camdodge_addon.core import intrusions

    scene, debris = build_user_shot("handoff", camera=ORTHO_CLOSE_UP, n=3)
    api.bake(scene, progress=False)
    plain = api.evaluate(scene)
    assert plain["hits"] > 0 and plain["clip_intrusions"] > 0
    assert plain["unavoided"] is None  # nothing was dodged: nothing failed to be avoided
    with SimulationWatch(scene).watching() as watch:
        result = api.dodge(scene, progress=False, cap=5.0, cap_policy="STRICT")
    watch.assert_resimulated(1)  # the steered pass
    positions = _positions(scene, debris)
    from camdodge_addon.blender.shot import Shot

    shot = Shot.open(scene)
    track = shot.track
    hits, _ = intrusions.camera_hits(positions, shot.radii, track.positions, 0.35)
    clip, _ = intrusions.clip_intrusions(positions, shot.radii, track.matrices, track.geometry)
    failed = int((hits | clip).sum())
    assert failed > 0 and (result.hits_after, result.clip_after) == (hits.sum(), clip.sum())
    # Every fragment the cap could not save is counted, and each needed more than the cap.
    assert result.unavoided == failed
    assert result.unavoided_reasons == {"above_cap": failed}
    assert result.unavoided_needed_max_mps2 > result.unavoided_cap_mps2 == 5.0
    why = f"{failed} fragment(s) could not be avoided: {failed} needed up to"
    assert any(w.startswith(why) and "above the cap of 5 m/s^2" in w for w in result.warnings)
    # Evaluate replays the prediction on the dodged shot and finds the same.
    assert result.rescued == []  # the strict cap holds
    measured = api.evaluate(scene, cap=5.0, cap_policy="STRICT")
    assert measured["unavoided"] == failed
    assert measured["unavoided_reasons"] == {"above_cap": failed}
    assert measured["unavoided_why"].startswith(why)
    panel = scene.camdodge.results
    assert panel.unavoided == failed and panel.unavoided_why.startswith(why)
    from test_operators import draw

    shown = [text for kind, text in draw("CAMDODGE_PT_results") if kind == "label"]
    assert shown[shown.index("Could not avoid") + 1] == str(failed)
    assert f"{failed} fragment(s) could not be avoided" in shown  # then one line per reason
    reasons = [text for text in shown if text.startswith(f"{failed} needed up to")]
    assert len(reasons) == 1 and reasons[0].endswith("of 5 m/s^2")  # (the warnings follow)
    print(f"cap 5: hits {result.hits_before} -> {result.hits_after}, clip "
          f"{result.clip_before} -> {result.clip_after}; {result.warnings[-1]}")  # fmt: skip
    # The cap was the reason: with the default cap the same shot is kept clear.
    result = api.dodge(scene, progress=False)
    assert (result.hits_after, result.clip_after) == (0, 0)
    _check_nothing_unavoided(scene, result)
    assert result.rescued == []  # within 60 m/s^2 all along
    # Never hit: past the 5 m/s^2 cap, as far as each needs (under the 50 g ceiling).
    result = api.dodge(scene, progress=False, cap=5.0)
    assert (result.hits_after, result.clip_after) == (0, 0)
    assert result.unavoided == 0 and result.rescued
    peaks = [r["peak_mps2"] for r in result.rescued]
    assert peaks == sorted(peaks, reverse=True) and 5.0 < peaks[0] <= RESCUE_CEILING_MPS2
    names = {o.name for o in debris}
    for rescue in result.rescued:
        first, last = rescue["frames"]
        assert rescue["name"] in names and scene.frame_start < first <= last
        assert all(-3.0 < v < 3.0 for v in rescue["frame_xy"])
    assert any(w.startswith(f"{len(result.rescued)} fragment(s) pushed past the cap of 5")
               for w in result.warnings)  # fmt: skip
    print(f"cap 5, never hit: {len(result.rescued)} pushed past it, up to {peaks[0]:.3g} m/s^2")
    api.clear_dodge(scene, progress=False)


def test_an_orthographic_slab_down_to_the_floor_is_left_sideways_or_up(scene):
    """An orthographic frame 4 m wide on a lens 98 cm up reaches below the floor: 27 cubes
    thrown at it, the lowest layer's nearest way out is the bottom edge, and debris pushed
    down lands and slides across the floor into the slab (scripts/artist_shots.py, seed 10,
    64 cubes: 16 intrusions left). It is left sideways or up instead: no intrusion, and no
    push points down."""
    from helpers_adopt import add_camera, add_cubes, add_floor, hand_off, make_active, setup_scene
    from helpers_scene import keyed_forces

    setup_scene()
    add_floor()
    debris = add_cubes(n=3, size=0.17, center=(0.4, 4.2, 0.91))
    make_active(debris)
    add_camera((0.0, 0.0, 0.98), ortho_scale=4.0, clip_start=0.16)
    hand_off(debris, (-0.73, -7.64, 2.84))
    setup_scene()

    def no_push_down(scene, result):
        frames = range(scene.frame_start, scene.frame_end + 1)
        forces = keyed_forces(scene, frames)
        assert np.abs(forces).max() > 0.0
        assert forces[..., 2].min() >= -1e-9 * np.abs(forces).max()

    plain, result = _dodge_and_check(scene, debris, after_dodge=no_push_down)
    assert plain["clip_intrusions"] > 0
    assert result.unavoided == 0
    print(
        f"ortho to the floor: clip {result.clip_before} -> {result.clip_after}, "
        f"pushed {result.touched}"
    )
