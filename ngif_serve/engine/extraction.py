"""Coarse-to-fine narrow-band sampling of the SDF on a ``GridPlan``.

Level 0 evaluates every node at the coarse stride. A cell is refined when its corners change
sign or any corner lies within the band ``|sdf| < L·diag/2`` (``L`` the assumed bound on the
gradient norm: for ``|∇f| ≤ L`` a cell that holds surface always passes). Before its nodes are
evaluated, a child cell is culled when some parent corner is farther from the surface than ``L``
times its farthest distance to the child allows. The coarse active set is dilated by one cell.
Level 0 refines and culls with a bound ``TOP_BAND_FACTOR`` times ``L``: a speck steeper than
``L`` escapes a coarse cell more easily than a fine one. Where the field's slope is at most
``(TOP_BAND_FACTOR − ½)·L`` (5 at ``L`` = 2), level 0 then keeps every child cell that a level 0
at the children's stride would refine: such a child holds a point within ``L·d/2`` of zero (``d``
its diagonal), which lies within ``d`` of the parent's nearest corner and within each corner's
reach. It costs about 1 % more queries: the cells near the body refine under either bound. (Where
level 0's children are the finest level, below 64³, the finest level's own bounds cull them.)
At the finest level children are culled with ``fine_lipschitz`` (1 is exact for a true SDF) where
the field is no steeper than ``steep_slope`` along every edge of the parent cell, and with
``max(L, fine_lipschitz)`` where it is: learned fields are no true distances and reach gradients
of 2 and more near their small spurious fragments, which a bound of 1 would miss. Then the set is
closed over the surface: any cell face with a sign change brings in the cell beyond it, until
none is missing, so each surface component found is found whole. Those cells go to marching
cubes; every node of them is evaluated, and no other.
A child's corners are evaluated in phases (``phased``): its parent's centre, then the parent's face
centres, then its edge midpoints. Above the finest level, after each phase a child goes no further
when its known corners already cull every one of its octants at the next level; such a child adds
no cell there, so the cells meshed are those of evaluating every corner at once. At the finest
level a cell goes no further when its known corners share a sign and each unknown corner lies
within reach of a known one (the cell's bound × their distance): where the field keeps that bound,
no corner can change sign, and the crossed cells and the mesh are again those of evaluating every
corner. A field steeper than its bound inside one cell can lose a speck there that all corners
would show (the surface closure restores it where it touches the rest).
``lipschitz=0, fine_lipschitz=0, close=False`` is the sign-change-only rule (misses thin parts).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ngif_serve.engine.grid import GridPlan

# The narrow band's gradient bounds: the server's defaults (--band-lipschitz), what ngif-eval meshes with.
BAND_LIPSCHITZ = 2.0
FINE_BAND_LIPSCHITZ = 1.0
TOP_BAND_FACTOR = 3.0  # level 0's band: this × the band's bound (module docstring)
STEEP_SLOPE = 1.2  # finest level: steeper parent cells keep the coarse bound (module docstring)
SdfFn = Callable[[np.ndarray], np.ndarray]  # float32 [M,3] world points → float32 [M]
CORNERS = np.array([(i, j, k) for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=np.int64)


@dataclass
class SampledField:
    """Node values (NaN where not evaluated) and the cells to mesh, as scikit-image's marching cubes
    reads its mask: True at each cell's far corner (origin + (1, 1, 1))."""

    values: np.ndarray
    cell_mask: np.ndarray
    queries_per_level: list[int] = field(default_factory=list)

    @property
    def queries(self) -> int:
        return sum(self.queries_per_level)


class _Sampler:
    """Evaluates nodes once each, caching values in a node-shaped array."""

    def __init__(self, plan: GridPlan, sdf: SdfFn) -> None:
        self.plan = plan
        self.sdf = sdf
        self.values = np.full(plan.node_shape, np.nan, dtype=np.float32)
        self.flat = self.values.reshape(-1)
        _, ny, nz = plan.node_shape
        self.steps = np.array([ny * nz, nz, 1], dtype=np.int64)  # linear index of a node = index @ steps
        self.queries_per_level: list[int] = []

    def begin_level(self) -> None:
        self.queries_per_level.append(0)

    def corners(self, cells: np.ndarray, stride: int, evaluate: bool = True) -> np.ndarray:
        """The 8 corner values [8,M] of cells [M,3] (in stride units), evaluating missing nodes.
        Corner-major: each per-cell reduction over the corners runs on 8 contiguous rows (many
        times faster in numpy than along the short last axis of [M,8])."""
        lin = self.corner_nodes(cells, stride)
        if evaluate:
            self.evaluate(lin.reshape(-1))
        return self.flat[lin]

    def corner_nodes(self, cells: np.ndarray, stride: int) -> np.ndarray:
        """Linear node indices [8,M] of the corners of cells [M,3] (in stride units)."""
        return ((CORNERS * stride) @ self.steps)[:, None] + _linear(cells * stride, self.steps)[None, :]

    def evaluate(self, lin: np.ndarray) -> None:
        """Evaluate the nodes ``lin`` (linear indices, repeats allowed) not evaluated yet."""
        todo = lin[np.isnan(self.flat[lin])]
        # the slots of nodes not evaluated yet serve as `_distinct`'s scratch (int32 views of their
        # floats): each slot it writes is one of ``todo``'s, whose value is written next. A scratch
        # array of its own would cost a page fault per page of the grid it touches first.
        todo = _distinct(todo, self.flat.view(np.int32))
        if todo.size:
            index = np.stack(np.unravel_index(todo, self.plan.node_shape), axis=-1)
            self.flat[todo] = self.sdf(self.plan.points(index))
        self.queries_per_level[-1] += int(todo.size)


def _linear(index: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """Linear node indices of integer indices [M,3] (``index @ steps``, without numpy's slow integer
    matrix product)."""
    return index[:, 0] * steps[0] + index[:, 1] * steps[1] + index[:, 2] * steps[2]


def _distinct(lin: np.ndarray, scratch: np.ndarray) -> np.ndarray:
    """The distinct values of indices ``lin``, in O(len(lin)) whatever the size of the grid:
    each slot of ``scratch`` (int32, one per index value) ends up naming one position that holds it."""
    order = np.arange(len(lin), dtype=np.int32)
    scratch[lin] = order
    return lin[scratch[lin] == order]


def _needs_refinement(corners: np.ndarray, half_band: float) -> np.ndarray:
    crosses = (corners.min(axis=0) <= 0) & (corners.max(axis=0) >= 0)
    return crosses | (np.abs(corners).min(axis=0) < half_band)


def _child_reach() -> np.ndarray:
    """[8,8]: farthest distance (in child cells) from parent corner ``c`` to a point of octant ``o``."""
    per_axis = np.where(CORNERS[:, None, :] == CORNERS[None, :, :], 1.0, 2.0)  # [o, c, axis]
    return np.sqrt((per_axis**2).sum(axis=-1))


CHILD_REACH = _child_reach()
# [o, c]: axes on which corner c of the child in octant o is not the parent's: 0 the parent's own
# corner, 1 an edge midpoint, 2 a face centre, 3 the parent's centre
PARENT_OFFSET = (CORNERS[:, None, :] != CORNERS[None, :, :]).sum(-1)


def _reach(bound: float, stride: int, voxel: float) -> np.ndarray:
    """[o, c]: ``bound`` × the farthest distance (metres) from parent corner ``c`` to a point of
    its octant ``o``, a child cell of ``stride`` voxels (float32 one ulp up: never tighter)."""
    return np.nextafter((bound * stride * voxel * CHILD_REACH).astype(np.float32), np.inf)


def _held(distance: np.ndarray, reach: np.ndarray) -> np.ndarray:
    """[o, M]: octant o of cells with corner distances ``distance`` [C,M] (NaN: not evaluated) may
    hold surface: no corner c is farther from it than ``reach`` [o, c] allows."""
    held = np.ones((len(reach), distance.shape[1]), dtype=bool)
    for c in range(len(distance)):
        held &= ~(distance[c][None, :] > reach[:, c, None])
    return held


# A child's corner at role r is its corner r XOR its octant: role 0 is its parent's corner, 7 the
# parent's centre, 3, 5 and 6 the parent's face centres, 1, 2 and 4 its edge midpoints. XOR with
# the octant mirrors the cell, so PARENT_OFFSET and CHILD_REACH read the same by role.
ROLE_PHASES = ([7], [3, 5, 6], [1, 2, 4])
Settled = Callable[[np.ndarray, list[int], np.ndarray], np.ndarray]


def _phased_corners(
    sampler: _Sampler, children: np.ndarray, octants: np.ndarray, stride: int, settled: Settled
) -> tuple[np.ndarray, np.ndarray]:
    """The children [M,3] (in ``stride`` units; ``octants`` [M], each one's index in CORNERS) that
    go on, and their corner values [8,M']. Corners are evaluated by role, phase after phase (the
    parent's own are known); after each phase but the last, ``settled(values, roles, index)``
    names the children that go no further, from the values [R,M''] of their corners at ``roles``
    (``index``: theirs in ``children``)."""
    roles = np.arange(8)[:, None] ^ octants[None, :]  # [r, M]: the corner at role r
    lin = ((CORNERS * stride) @ sampler.steps)[roles] + _linear(children * stride, sampler.steps)[None, :]
    alive = np.arange(len(children))
    known = [0]
    for phase in ROLE_PHASES:
        sampler.evaluate(lin[phase].reshape(-1))
        known = known + phase
        if len(known) < 8:
            keep = ~settled(sampler.flat[lin[known]], known, alive)
            lin, alive = lin[:, keep], alive[keep]
    children = children[alive]
    return children, sampler.corners(children, stride, evaluate=False)


def _culled_below(reach: np.ndarray) -> Settled:
    """Above the finest level: children whose known corners cull every octant at the next level
    (``reach`` [o, c] at its bound)."""
    return lambda values, roles, _: ~_held(np.abs(values), reach[:, roles]).any(axis=0)


def _no_sign_change(scale: np.ndarray) -> Settled:
    """At the finest level: cells (``scale`` [M]: each one's bound × the voxel) whose known corners
    share a sign while each unknown corner is within the bound × its distance of a known one
    farther from zero, so that no corner can change sign."""
    reach = np.nextafter((np.sqrt(np.arange(4.0))[:, None] * scale[None, :]).astype(np.float32), np.inf)

    def settled(values: np.ndarray, roles: list[int], index: np.ndarray) -> np.ndarray:
        distance, within = np.abs(values), reach[:, index]  # by squared distance in cells
        done = (values > 0).all(axis=0) | (values < 0).all(axis=0)
        for other in sorted(set(range(8)) - set(roles)):
            covered = np.zeros(len(index), dtype=bool)
            for row, role in enumerate(roles):
                covered |= distance[row] > within[PARENT_OFFSET[role, other]]
            done &= covered
        return done

    return settled


def _dilate(cells: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Cells [M,3] plus their 26 neighbours, inside ``shape``."""
    grid = np.zeros(tuple(n + 2 for n in shape), dtype=bool)
    for offset in np.ndindex(3, 3, 3):
        grid[tuple((cells + np.array(offset)).T)] = True
    return np.argwhere(grid[1:-1, 1:-1, 1:-1])


def _face_corners() -> list[tuple[int, int, list[int]]]:
    """(axis, ±1, indices into CORNERS) for each of a cell's 6 faces."""
    return [
        (axis, 2 * side - 1, [i for i, c in enumerate(CORNERS) if c[axis] == side])
        for axis in range(3)
        for side in (0, 1)
    ]


FACES = _face_corners()
EDGES = np.array([(a, b) for a in range(8) for b in range(a) if np.abs(CORNERS[a] - CORNERS[b]).sum() == 1])


def _slope(corners: np.ndarray, edge: float) -> np.ndarray:
    """[M]: steepest finite difference of the field along the 12 edges (length ``edge``) of each cell."""
    return np.abs(corners[EDGES[:, 0]] - corners[EDGES[:, 1]]).max(axis=0) / edge


def _close_surface(sampler: _Sampler, cells: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Grow finest-level ``cells`` (corner values [8,M]) until every face with a sign change has
    both its cells.

    Marching-cubes surfaces are connected across shared faces, so this adds every crossing cell
    of each surface component that already has a cell in the set, whatever the field's gradient.
    """
    shape = sampler.plan.cells
    member = np.zeros(sampler.flat.shape, dtype=bool)  # by each cell's origin node
    member[_linear(cells, sampler.steps)] = True
    found = [cells]
    while len(cells):
        grown = []
        for axis, step, face in FACES:
            values = corners[face]
            beyond = cells[(values.min(axis=0) <= 0) & (values.max(axis=0) >= 0)]
            beyond[:, axis] += step
            grown.append(beyond[(beyond[:, axis] >= 0) & (beyond[:, axis] < shape[axis])])
        lin = _linear(np.concatenate(grown), sampler.steps)
        lin = np.unique(lin[~member[lin]])  # per round: work in the cells reached only (a few thousand)
        member[lin] = True
        cells = np.stack(np.unravel_index(lin, sampler.plan.node_shape), axis=-1)
        corners = sampler.corners(cells, 1)
        found.append(cells)
    return np.concatenate(found)


def sample_sdf(
    plan: GridPlan,
    sdf: SdfFn,
    lipschitz: float = 2.0,
    fine_lipschitz: float | None = None,
    close: bool = True,
    steep_slope: float = STEEP_SLOPE,
    phased: bool = True,
) -> SampledField:
    """Sample ``sdf`` at every node of every cell the surface may cross (see module docstring);
    ``phased=False`` evaluates every child's corners at once (more queries; the same mesh where the
    field keeps its bounds)."""
    sampler = _Sampler(plan, sdf)
    sampler.begin_level()
    stride = plan.coarse_stride
    shape = tuple(n // stride for n in plan.cells)
    cells = np.argwhere(np.ones(shape, dtype=bool))
    corners = sampler.corners(cells, stride)
    top = TOP_BAND_FACTOR * lipschitz
    if stride > 1:
        cells = _dilate(cells[_needs_refinement(corners, top * _diag(plan, stride) / 2)], shape)
        corners = sampler.corners(cells, stride, evaluate=False)
    while stride > 1:
        stride //= 2
        sampler.begin_level()
        children = 2 * cells[None, :, :] + CORNERS[:, None, :]  # [o, M, 3]: octant-major, as corners
        bound = np.full(len(cells), top if 2 * stride == plan.coarse_stride else lipschitz)  # per parent
        if stride == 1 and fine_lipschitz is not None:
            steep = _slope(corners, 2 * plan.voxel) > steep_slope
            bound = np.where(steep, max(lipschitz, fine_lipschitz), fine_lipschitz)
        keep = np.ones((8, len(cells)), dtype=bool)  # [o, M]; a bound of 0 culls nothing
        distance = np.abs(corners)
        for value in np.unique(bound[bound > 0]):  # at most two distinct bounds
            # Octant o of a parent can hold surface only if every parent corner c is within
            # L · (farthest distance from c to the octant) of it.
            parents = bound == value
            keep[:, parents] = _held(distance[:, parents], _reach(value, stride, plan.voxel))
        octants = np.broadcast_to(np.arange(8)[:, None], keep.shape)[keep]
        children = children[keep]
        # the bounds the next level may cull these children's octants with (0 culls nothing)
        next_bounds = (
            (fine_lipschitz, max(lipschitz, fine_lipschitz))
            if stride == 2 and fine_lipschitz is not None
            else (lipschitz,)
        )
        if phased and stride > 1 and min(next_bounds) > 0:
            reach = _reach(max(next_bounds), stride // 2, plan.voxel)
            children, corners = _phased_corners(sampler, children, octants, stride, _culled_below(reach))
        elif phased and stride == 1 and (bound > 0).all():  # a bound of 0 keeps every octant
            scale = np.broadcast_to(bound[None, :] * plan.voxel, keep.shape)[keep]  # per child
            children, corners = _phased_corners(sampler, children, octants, 1, _no_sign_change(scale))
        else:
            corners = sampler.corners(children, stride)
        if stride == 1:
            cells = _close_surface(sampler, children, corners) if close else children
        else:
            refine = _needs_refinement(corners, lipschitz * _diag(plan, stride) / 2)
            cells, corners = children[refine], corners[:, refine]
    mask = np.zeros(plan.node_shape, dtype=bool)
    mask[tuple((cells + 1).T)] = True
    return SampledField(sampler.values, mask, sampler.queries_per_level)


def _corner_view(nodes: np.ndarray, corner: np.ndarray) -> np.ndarray:
    """Node-shaped ``nodes`` as one value per cell: each cell's ``corner`` (a row of CORNERS)."""
    return nodes[tuple(slice(c, n - 1 + c) for c, n in zip(corner, nodes.shape, strict=True))]


def crossed_corners(values: np.ndarray) -> int:
    """How many distinct nodes of ``values`` (node-shaped, NaN where not evaluated) are corners of
    a cell the zero level set crosses (corners of both signs, or a zero; cells with an unevaluated
    corner do not count): the fewest SDF queries that give this mesh."""
    views = [_corner_view(values, c) for c in CORNERS]
    low, high = views[0].copy(), views[0].copy()
    for view in views[1:]:
        np.minimum(low, view, out=low)  # NaN wherever a corner is NaN
        np.maximum(high, view, out=high)
    crossed = (low <= 0) & (high >= 0)
    nodes = np.zeros(values.shape, dtype=bool)
    for corner in CORNERS:
        _corner_view(nodes, corner)[crossed] = True
    return int(nodes.sum())


def _diag(plan: GridPlan, stride: int) -> float:
    return math.sqrt(3.0) * stride * plan.voxel
