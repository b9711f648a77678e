"""Pieces of a cut cell that do not touch each other become fragments of their own.

A convex cell cut to a non-convex solid can hold two or more pieces (a cell across a
torus's hole, a notch, Suzanne's ear and cheek): as one rigid body they would fly as one,
joined by nothing. Pieces are the edge-connected parts of a cell's welded mesh.
"""

import numpy as np

from . import solid
from .cells import Cells


def split_islands(cells, welded):
    """Renumber ``cells`` so that each piece is a cell. Returns (Cells, the cell each piece
    comes from, the polygons' order, the corners' order): per polygon and per corner arrays
    of ``cells`` follow with ``[order]``.

    ``welded``: ``cells.weld`` of ``cells`` (grouped by cell, as ``cells`` are).
    """
    corner_cell = cells.corner_cell
    loops = welded["loop_vertices"] + welded["vertex_offsets"][corner_cell]
    piece = solid.shell_labels(loops, cells.polygon_sizes)
    span = int(piece.max(initial=0)) + 1
    unique, new_cell = np.unique(cells.polygon_cell * span + piece, return_inverse=True)
    new_cell = new_cell.ravel()
    order = np.argsort(new_cell, kind="stable")
    corner = cells.corners_of(order)
    out = Cells(cells.corners[corner], cells.polygon_sizes[order], new_cell[order],
                cells.polygon_tag[order])  # fmt: skip
    return out, unique // span, order, corner
