"""Live mode: steer while the timeline plays on an unbaked cache, the camera maybe moved by hand.

The same controller as the dodge's pass; it reads the camera where it is now and never
looks at its future keys. With camera cuts (timeline markers) it protects the camera the
markers make active at each frame. Motors are made up front (constraints cannot be added while the
world simulates) for every fragment the blast can send into the camera's reach sphere.
"""

import bpy
import numpy as np

from .. import session, tags
from ..blender import compat, fields, motors, world
from ..blender.bodies import chosen_objects, moving_at_cache_start_warning, shot_fragments
from ..blender.shot import Shot
from ..core.danger import live_axes
from ..core.prospect import collision_prospect
from ..core.step_settings import sliding
from ..settings import DodgeOptions
from .controller import Controller


def start_live(scene=None, *, camera=None, objects=None, **settings):
    """Steer live while the timeline plays on an unbaked cache (the camera may be moved).

    Motors are made up front (constraints cannot be added mid-simulation) for every fragment
    the blast sends into the camera's reach sphere (``launch_danger``): with a top camera
    speed, that is every fragment the camera could possibly meet. Returns the controller;
    its ``warnings`` name bodies keyed to move over the cache's first step (each playback
    of such a shot can differ: ``blender.bodies.moving_at_cache_start``).
    """
    scene = scene or bpy.context.scene
    options = DodgeOptions.from_group(scene.camdodge.dodge, **settings)
    objects = chosen_objects(scene, objects, options.selected_only)
    shot = Shot.open(scene, camera, options.frame_start, options.frame_end, objects=objects)
    was_baked = scene.rigidbody_world.point_cache.is_baked
    stop_live(scene)
    try:
        motors.remove_actuators(scene)
        world.free_bake(scene)
        camera_speed = options.resolve_camera_speed(shot.measured_camera_speed(), live=True)
        # Live mode has no rerun to offer fragments without motors: it reads, predicts and
        # steers the ones it has motors for alone (a third of them at 4,096 fragments).
        shot = shot.subset(launch_danger(shot, options, camera_speed))
        axes = live_axes(shot.track.matrices[0])
        bank = fields.bank_class(options.actuator).create(scene, shot.fragments, axes)
        controller = Controller(
            shot, bank, options, camera_speed=camera_speed, live=True,
            pool=reading_pool(scene, shot.fragments),
        )  # fmt: skip
    except BaseException:
        back_to_plain(scene, was_baked)
        raise
    unsteady_start = moving_at_cache_start_warning(scene)
    if unsteady_start:
        controller.warnings.insert(0, unsteady_start)
    session.attach(scene, controller)
    scene.camdodge.dodge.live = True
    world.ready_to_play(scene)  # Play from the blast frame steers from its first step
    return controller


def back_to_plain(scene, was_baked):
    """Never a half-built dodge or live mode (an error or Esc half-way): no controller, no
    reading collection, no motors, and the plain shot (re-simulated when it was baked)."""
    session.detach(scene)
    remove_reading_pool(scene)
    motors.remove_actuators(scene)
    if was_baked:
        world.bake(scene, progress=False)
    else:
        world.free_bake(scene)


def launch_velocities(scene, fragments):
    """Positions and velocities right after the blast, from the hand-off keys; None if absent.

    The explosion keys each fragment at the blast frame S (rest) and S+1 (rest + v/fps), so
    the launch state is known before anything is simulated. None for bodies CamDodge did
    not launch (an adopted shot has no such keys).
    """
    if any(obj.camdodge.role != "FRAGMENT" for obj in fragments):
        return None
    blast = scene.camdodge.explosion.start_frame
    fps = world.simulation_fps(scene)
    positions = np.empty((len(fragments), 3))
    velocities = np.empty((len(fragments), 3))
    for i, obj in enumerate(fragments):
        for axis in range(3):
            fcurve = compat.find_fcurve(obj, "location", axis)
            if fcurve is None:
                return None
            before, after = fcurve.evaluate(blast), fcurve.evaluate(blast + 1)
            positions[i, axis] = after
            velocities[i, axis] = (after - before) * fps
    return positions, velocities


def launch_danger(shot, options, camera_speed):
    """Fragments the blast sends into the camera's reach sphere (the paper's t = 0 test).

    With a top camera speed, the sphere holds every place the camera can get to before a
    fragment lands, so these are all the fragments it could meet, wherever it is driven;
    the margin is doubled for fragments knocked off course by others. All fragments when
    the launch is not known (a force-field launch, or a simulation made elsewhere).
    """
    launch = launch_velocities(shot.scene, shot.fragments)
    if launch is None:
        return np.ones(len(shot.fragments), dtype=bool)
    positions, velocities = launch
    start, end = world.cache_range(shot.scene)
    danger = np.zeros(len(shot.fragments), dtype=bool)
    step_settings = shot.step_settings(options, camera_speed)
    for camera in shot.track.stacked_positions()[:, 0]:  # each camera a marker cuts to
        candidate, _ = collision_prospect(
            positions,
            velocities,
            camera,
            camera_speed=camera_speed * 1.5,
            gravity=shot.gravity,
            ground_z=shot.ground_z,
            safety_radius=2 * (options.safety_radius + options.margin),
            fragment_radius=shot.radii,
            mode="SPHERE",
            horizon=max((end - start) / shot.fps, 1e-3),
            slide_deceleration=sliding(step_settings, camera),
        )
        danger |= candidate
    return danger


def resume_live(scene):
    """Resume live mode in a file saved with it on (its motors are already there)."""
    bank = fields.find_bank(scene)
    if bank is None or scene.camera is None or not shot_fragments(scene):
        return None
    options = DodgeOptions.from_group(scene.camdodge.dodge)
    # The markers' cuts too; no camera track (no frame may be stepped in a frame handler).
    shot = Shot.open(scene, None, *world.cache_range(scene), with_track=False)
    steered = {f.as_pointer() for f in bank.fragments}
    shot = shot.subset([f.as_pointer() in steered for f in shot.fragments])
    # The camera's future is the user's: a measured speed would read it from its keys.
    camera_speed = options.resolve_camera_speed(0.0, live=True)
    # Called from the frame handler, where no datablock may be made (mid-playback): the
    # reading collection made when the file was loaded (``prepare_resume``), else the
    # fragments' own collection, slower (4,096 read to steer 1,442: 2-3 ms a frame).
    pool = _reading_pool_of(scene, shot.fragments)
    controller = Controller(shot, bank, options, camera_speed=camera_speed, live=True, pool=pool)
    return session.attach(scene, controller)


def prepare_resume(scene):
    """After a file loads (``load_post``, outside playback): the reading collection for a
    scene saved in live mode, so that the frame handler resuming it reads its steered
    fragments alone. Returns the collection's objects, or None (not in live mode)."""
    if not scene.camdodge.dodge.live or scene.rigidbody_world is None:
        return None
    bank = fields.find_bank(scene)
    if bank is None or not bank.fragments:
        return None
    return reading_pool(scene, bank.fragments)


def _reading_pool_of(scene, fragments):
    """The objects of the scene's reading collection when it holds exactly ``fragments``."""
    wanted = {f.as_pointer() for f in fragments}
    for collection in _reading_collections(scene):
        if {o.as_pointer() for o in collection.objects} == wanted:
            return collection.objects
    return None


def reading_pool(scene, fragments):
    """The objects of a collection holding ``fragments`` alone, for one bulk read a frame.

    Their own collection holds every fragment of the shot (4,096 read to steer 1,442 at the
    full-size shot: about 3 ms a frame from cold caches, against under 1). This one is
    linked to no scene, so nothing evaluates or renders it, and it has no users, so it is
    not saved; Stop Live removes it.
    """
    remove_reading_pool(scene)
    pool = bpy.data.collections.new("CamDodge Live Reading")
    pool[tags.READING_POOL] = scene.session_uid
    for fragment in fragments:
        pool.objects.link(fragment)
    return pool.objects


def remove_reading_pool(scene):
    for collection in _reading_collections(scene):
        bpy.data.collections.remove(collection)


def _reading_collections(scene):
    """The reading collections made for ``scene`` (tagged with its session id)."""
    return [c for c in bpy.data.collections if c.get(tags.READING_POOL) == scene.session_uid]


def stop_live(scene=None, *, remove=True):
    """Switch live mode off and (``remove``) delete its motors and keys."""
    scene = scene or bpy.context.scene
    was_live = scene.camdodge.dodge.live
    controller = session.detach(scene)
    remove_reading_pool(scene)
    if was_live:
        scene.camdodge.dodge.live = False
        if remove:
            motors.remove_actuators(scene)
            if scene.rigidbody_world is not None:
                world.free_bake(scene)
    return controller is not None or was_live
