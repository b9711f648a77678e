"""One undo journal: what a step made, taken back in reverse when the step does not finish.

Every stage that changes the scene notes what it made (``created`` for new data-blocks,
``add`` for anything else, e.g. "unlink this object", "remove the world") in the journal
it is given, and the pipeline owns the journal of a whole run: a failure or Esc half-way
rolls back every step done so far, so the artist's scene is as it was.

    with Journal() as journal:          # rolls back on any exception, then re-raises
        collection = bpy.data.collections.new("x")
        journal.created(collection)
"""

import bpy


class Journal:
    def __init__(self):
        self._entries = []  # callables or ("remove", ID): undone last first

    def __len__(self):
        return len(self._entries)

    def add(self, undo):
        """Note an undo action (a callable without arguments)."""
        self._entries.append(undo)
        return undo

    def created(self, *ids):
        """Note new data-blocks (objects with their data, meshes, collections...) to remove."""
        for idblock in ids:
            self._entries.append(("remove", idblock))
        return ids[0] if len(ids) == 1 else ids

    def forget(self, idblock):
        """Drop a noted data-block that is already gone (removed on purpose)."""
        pointer = idblock.as_pointer()
        self._entries = [
            e for e in self._entries if not (isinstance(e, tuple) and _pointer(e[1]) == pointer)
        ]

    def rollback(self):
        """Undo everything noted, last first; consecutive removals go in one batch."""
        batch = []
        while self._entries:
            entry = self._entries.pop()
            if isinstance(entry, tuple):
                batch.extend(_with_data(entry[1]))
                continue
            _remove(batch)
            batch = []
            entry()
        _remove(batch)

    def commit(self):
        """The step finished: keep what it made."""
        self._entries.clear()

    def __enter__(self):
        return self

    def __exit__(self, kind, value, traceback):
        if kind is not None:
            self.rollback()
        return False


def _pointer(idblock):
    try:
        return idblock.as_pointer()
    except ReferenceError:
        return None


def _with_data(idblock):
    """The data-block, and an object's own data, unless already removed."""
    try:
        found = [idblock]
        if isinstance(idblock, bpy.types.Object) and idblock.data is not None:
            found.append(idblock.data)
        return found
    except ReferenceError:
        return []


def _remove(ids):
    unique = {}
    for idblock in ids:
        pointer = _pointer(idblock)
        if pointer is not None:
            unique[pointer] = idblock
    if unique:
        bpy.data.batch_remove(list(unique.values()))
