"""Carry what is in contact ahead of a push near its cap (``carry_contacts``): a cube pushed
into the one above it lifts both and gains half its push alone. Only numpy is imported."""

import numpy as np

from .shortfall import cap_acceleration

# A push above this share of its cap leaves no room for the neighbours in contact ahead that
# take part of it: that neighbour (and the chain ahead of it) gets the same push. One
# neighbour halves what the pusher gains, two or more in a clump leave it a third or less,
# which the next steps make up only under a third of the cap. Over 200 artists' shots
# (docs/METHOD.md, section 2) 0.5 left 2 steerable hits, 0.4 one, 0.3 and below none; 0.3
# touches the fewest more fragments of those.
CARRY_SHARE_OF_CAP = 0.3
CARRY_AHEAD_COS = 0.8  # ahead: within about 37 degrees of the push
CARRY_TOGETHER_MPS = 1.0  # moving with it
CARRY_DEPTH = 4


def carry_contacts(settings, positions, velocities, accel):
    """``accel`` (N,3) with the neighbours in contact ahead of a push above
    CARRY_SHARE_OF_CAP of its cap pushed the same, and the chain ahead of them: a cube pushed
    into the one above it lifts both and gains half its push alone, which a push near its
    cap cannot make up (artists' shots thrown from under 2 m). A neighbour is in contact
    when the two bounding spheres overlap, ahead within CARRY_AHEAD_COS of the push, moving
    with it (CARRY_TOGETHER_MPS), and not pushed itself. ``velocities`` None: as it is."""
    if velocities is None or settings.cap is None:
        return accel
    magnitude = np.linalg.norm(accel, axis=1)
    limit = np.broadcast_to(
        cap_acceleration(settings.cap, settings.cap_mode, settings.masses), magnitude.shape
    )
    front = np.flatnonzero(magnitude > CARRY_SHARE_OF_CAP * limit)
    radii = np.broadcast_to(np.asarray(settings.radii, dtype=float), magnitude.shape)
    for _ in range(CARRY_DEPTH):
        pairs = [
            _contacts_ahead(positions, velocities, accel, magnitude, radii, front[i : i + 128])
            for i in range(0, front.size, 128)  # (128,N,3) at most: 12 MB at 4,096
        ]
        if not pairs:
            break
        pusher = np.concatenate([p for p, _ in pairs])
        neighbour = np.concatenate([n for _, n in pairs])
        if not neighbour.size:
            break
        # the same acceleration, within the neighbour's own cap (FORCE caps differ by mass)
        share = np.minimum(1.0, limit[neighbour] / magnitude[pusher])
        accel[neighbour] = accel[pusher] * share[:, None]
        magnitude[neighbour] = magnitude[pusher] * share
        front = np.unique(neighbour)
    return accel


def _contacts_ahead(positions, velocities, accel, magnitude, radii, front):
    """(pusher, neighbour) index pairs of ``carry_contacts``'s rule for the pushes ``front``."""
    # Only fragments without a push inside the pushers' bounding box, grown by the longest
    # contact distance, can be in contact: the pair test runs on those alone (a few pushers
    # in a clump of a 4,096-piece shot took 1-2 ms against all of them).
    reach = radii[front].max() + radii.max()
    low = positions[front].min(axis=0) - reach
    high = positions[front].max(axis=0) + reach
    inside = ((positions >= low) & (positions <= high)).all(axis=1)
    pool = np.flatnonzero(inside & (magnitude == 0))
    offsets = positions[None, pool, :] - positions[front, None, :]  # (T,M,3)
    distance = np.linalg.norm(offsets, axis=2)
    heading = accel[front] / magnitude[front, None]
    ahead = np.einsum("tnk,tk->tn", offsets, heading) > CARRY_AHEAD_COS * distance
    near = distance < radii[front, None] + radii[None, pool]
    apart = np.linalg.norm(velocities[None, pool] - velocities[front, None], axis=2)
    rows, columns = np.nonzero(near & ahead & (apart < CARRY_TOGETHER_MPS))
    return front[rows], pool[columns]
