"""ExplORB's utility: D-optimality of the pose graph hallucinated along the path to each candidate.

For a candidate (paper section III, reference section 4):

1. hallucinated keyframes: k = ceil(path points / 60) points of the planned path (evenly spaced, or
   seeded-random), plus the candidate itself, heading along the path;
2. an odometry edge from each hallucinated node to the previous node (the first to the newest real
   keyframe) with the information of the last real odometry edge (eq. 7);
3. loop-closure edges to the real keyframes that share enough landmarks with a hallucinated node: the
   node "sees" the mapped landmarks inside its frustum (3 m, 90°, line of sight on the estimated map);
   n = landmarks the keyframe also observes; p = 0 below ``n_min``, 1 above ``n_max``, n / n_max in
   between (eq. 6); information p * sum over the shared landmarks of J^T W J, the whitened
   bearing-range Jacobians of the node's pose (eq. 8);
4. novelty scaling of every new edge by (1 + sigma_f) (eq. 9);
5. weights gamma = D-opt of each edge's information (eq. 5);
6. utility (n * t(G))^(1/n), t = weighted spanning-tree count (matrix-tree theorem) through a
   log-determinant of the reduced weighted Laplacian, node 0 the anchor; a disconnected graph gives 0.

The graph can be built as explorl builds it (the defaults) or as the original does (``graph=original``:
covisibility edges down to 3 shared landmarks, hallucinated nodes at NavFn's path spacing, no new
edges at novelty 0; ``real_weights='last'`` or ``--parity``: the original's aliased real edge weights);
docs/explorb.md measures both.

Speed: the real graph's reduced Laplacian is factorised once per decision (Cholesky); a candidate only
adds a few nodes and edges, so its determinant follows from the determinant lemma and a Schur
complement on the few real nodes it touches (no factorisation per candidate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from explorl.core.errors import ConfigError
from explorl.core.types import CellState
from explorl.decision.base import Candidate, Choice, DecisionContext
from explorl.sensors.raycast import points_in_view
from explorl.slam.covisibility import (
    CovisibilityGraph,
    bearing_range_jacobians,
    d_optimality_many,
    weighted_laplacian,
)
from explorl.world.gridmap import GridMap


@dataclass(frozen=True)
class DoptConfig:
    points_per_node: int = 60
    """one hallucinated keyframe per this many path points (0.1 m apart: one per ~6 m)"""
    random_nodes: bool = False
    """pick the hallucinated path points at random (seeded) instead of evenly spaced"""
    n_min: int = 8
    """fewer shared landmarks than this: no loop closure (150 ORB points in the original)"""
    n_max: int = 20
    """more than this: loop-closure probability 1 (400 ORB points in the original; our frames see
    10-70 landmarks where ORB-SLAM sees ~1000 features, so the thresholds scale by ~1/20)"""
    frustum_m: float = 3.0
    """a hallucinated node sees landmarks up to this depth (ExplORB's frustum culling) [m]"""
    hfov_rad: float = math.pi / 2
    novelty_scaling: bool = True
    """scale new edges by (1 + novelty)"""
    max_loops_per_node: int | None = None
    """keep only the keyframes sharing the most landmarks with a hallucinated node (None: all)"""
    last_edge: str = "odometry"
    """which real edge's information the hallucinated odometry edges copy: 'odometry' (the newest
    keyframe's odometry edge) or 'covisibility' (its strongest covisibility edge)"""
    bearing_sigma_rad: float = 0.01
    range_sigma_m: float = 0.02
    range_sigma_per_m: float = 0.01
    score: str = "rate"
    """what the selector maximises: 'rate', the rise of the log spanning-tree count per metre of
    travel, Delta log t(G) / (path + rate_offset_m) (explorl's default, a departure: see
    docs/explorb.md); or 'paper', the paper's utility (n t(G))^(1/n) (selector ``explorb_paper``)"""
    rate_offset_m: float = 2.0
    """added to the path length in the 'rate' score so that a frontier at the robot's feet does not
    win on a near-zero denominator [m]"""
    covisibility_min_shared: int | None = None
    """the real graph's covisibility threshold [shared landmarks, >= 2]; None: the SLAM's own
    (``SlamConfig.covisibility_min_shared``, 10). The original's graph (``graph=original``): 3, ORB-SLAM's
    50 map points at the 1/20 scale of ``n_min`` / ``n_max``"""
    path_point_spacing_m: float | None = None
    """count the path's points as if it were resampled at this spacing [m]; the original's path comes
    from NavFn, which steps half a cell (0.05 m on its 0.1 m costmap), so one hallucinated node per ~3 m
    (``graph=original``). None: explorl's own path points, one per cell (0.1-0.14 m apart, one node
    per ~6-8 m)"""
    zero_novelty_edges: bool = True
    """a candidate of novelty 0 still gets its edges, scaled by 1; False (``graph=original``): the
    original's rule, no new edges, so its hallucinated graph is disconnected and it scores 0 (paper)
    or -inf (rate)"""
    real_weights: str = "own"
    """'own': every real edge weighs its own D-opt; 'last': the original's aliasing defect (``Map.py``
    appends one Hessian array by reference, so every real edge weighs what the last one read does:
    here the newest keyframe's last edge). ``--parity`` turns it on for every ExplORB selector"""

    def __post_init__(self) -> None:
        if self.score not in ("rate", "paper"):
            raise ConfigError(f"DoptConfig.score: {self.score!r} is not 'rate' or 'paper'")
        if self.rate_offset_m <= 0:
            raise ConfigError(f"DoptConfig.rate_offset_m: must be > 0, got {self.rate_offset_m}")
        if self.real_weights not in ("own", "last"):
            raise ConfigError(f"DoptConfig.real_weights: {self.real_weights!r} is not 'own' or 'last'")
        if self.covisibility_min_shared is not None and self.covisibility_min_shared < 2:
            raise ConfigError(
                f"DoptConfig.covisibility_min_shared: must be >= 2, got {self.covisibility_min_shared}"
            )
        if self.path_point_spacing_m is not None and self.path_point_spacing_m <= 0:
            raise ConfigError(
                f"DoptConfig.path_point_spacing_m: must be > 0, got {self.path_point_spacing_m}"
            )
        if self.points_per_node < 1:
            raise ConfigError(f"DoptConfig.points_per_node: must be >= 1, got {self.points_per_node}")


ORIGINAL_GRAPH = {"covisibility_min_shared": 3, "path_point_spacing_m": 0.05, "zero_novelty_edges": False}
"""the options that build the hallucinated and real graphs as the original does (``graph=original``)"""


def with_overrides(base: DoptConfig, text: str, where: str = "explorb") -> DoptConfig:
    """``base`` with ``KEY=VALUE,KEY=VALUE`` applied: any DoptConfig field (``none`` for None,
    ``true``/``false`` for flags) or ``graph=original`` (:data:`ORIGINAL_GRAPH`) / ``graph=explorl``
    (today's graph); a one-line ConfigError naming the key otherwise."""
    import dataclasses

    types = {f.name: str(f.type) for f in dataclasses.fields(DoptConfig)}
    changes: dict[str, object] = {}
    for item in (t.strip() for t in text.split(",")):
        if not item:
            continue
        key, sep, raw = (x.strip() for x in item.partition("="))
        if not sep:
            raise ConfigError(f"{where}: {item!r} is not KEY=VALUE")
        if key == "graph":
            if raw == "original":
                changes.update(ORIGINAL_GRAPH)
            elif raw == "explorl":
                changes.update({k: getattr(DoptConfig(), k) for k in ORIGINAL_GRAPH})
            else:
                raise ConfigError(f"{where}: graph={raw!r} is not 'original' or 'explorl'")
            continue
        if key not in types:
            raise ConfigError(f"{where}: unknown option {key!r}; choose from graph, {', '.join(types)}")
        changes[key] = _parse_value(raw, types[key], f"{where}: {key}")
    return dataclasses.replace(base, **changes)  # type: ignore[arg-type]


def _parse_value(raw: str, type_name: str, where: str) -> object:
    if raw.lower() == "none" and "None" in type_name:
        return None
    kind = type_name.split(" ")[0]
    try:
        if kind == "bool":
            if raw.lower() not in ("true", "false", "1", "0"):
                raise ValueError(raw)
            return raw.lower() in ("true", "1")
        if kind == "int":
            return int(raw)
        if kind == "float":
            return float(raw)
    except ValueError:
        wanted = {"bool": "true or false", "int": "an integer", "float": "a number"}[kind]
        raise ConfigError(f"{where}: {raw!r} is not {wanted}") from None
    return raw


@dataclass
class RealGraph:
    """The real pose graph prepared for many candidates: reduced Laplacian factor and keyframe data."""

    n: int
    logdet: float
    chol: tuple[np.ndarray, bool] | None
    last_odom_info: np.ndarray
    poses: np.ndarray
    incidence: np.ndarray
    """bool [K, M]: keyframe k observes landmark column m"""
    lm_ids: np.ndarray
    """sorted landmark ids (columns of ``incidence``)"""
    lm_xy: np.ndarray
    lm_gxy: np.ndarray | None = None
    """landmark positions in the grid frame of the decision's map (set once per decision)"""
    inv_cols: dict[int, np.ndarray] = field(default_factory=dict)
    """columns of the reduced Laplacian's inverse, by real node, computed once per decision"""

    def inverse_block(self, nodes: list[int]) -> np.ndarray:
        """(L_red^-1)[nodes, nodes] for real nodes >= 1, solving only for columns not seen yet."""
        missing = [v for v in nodes if v not in self.inv_cols]
        if missing:
            assert self.chol is not None
            e = np.zeros((self.n - 1, len(missing)))
            e[np.array(missing) - 1, np.arange(len(missing))] = 1.0
            cols = sla.cho_solve(self.chol, e, check_finite=False)
            for a, v in enumerate(missing):
                self.inv_cols[v] = cols[:, a]
        rows = np.array(nodes) - 1
        return np.column_stack([self.inv_cols[v][rows] for v in nodes])


def _last_edge_information(graph: CovisibilityGraph, which: str) -> np.ndarray:
    """Information of the 'last real edge' (eq. 7): the newest keyframe's odometry edge, or its strongest
    covisibility edge (the edge ORB-SLAM itself would hold between the newest keyframes)."""
    newest = graph.n_nodes - 1
    if which == "covisibility":
        cov = [e for e in graph.edges if e.kind == "covisibility" and newest in (e.i, e.j)]
        if cov:
            return max(cov, key=lambda e: e.weight).information
    odo = graph.edges_of("odometry")
    return odo[-1].information if odo else np.eye(3) * 1e4


def prepare_graph(
    graph: CovisibilityGraph,
    keyframe_landmarks: list[np.ndarray],
    lm_ids: np.ndarray,
    lm_xy: np.ndarray,
    last_edge: str = "odometry",
    real_weights: str = "own",
) -> RealGraph:
    """Factorise the real graph once per decision (``real_weights='last'``: every edge with the weight
    of the newest keyframe's last edge, the original's aliasing)."""
    n = graph.n_nodes
    if real_weights == "last" and graph.edges:
        newest = max(max(e.i, e.j) for e in graph.edges)
        w_last = [e for e in graph.edges if max(e.i, e.j) == newest][-1].weight
        lap = weighted_laplacian(n, [(e.i, e.j, w_last) for e in graph.edges])
    else:
        lap = graph.laplacian()
    chol = None
    logdet = 0.0
    if n > 1:
        red = lap[1:, 1:]
        try:
            c, low = sla.cho_factor(red, lower=True, check_finite=False)
            chol = (c, low)
            logdet = 2.0 * float(np.sum(np.log(np.diag(c))))
        except np.linalg.LinAlgError:
            logdet = -math.inf
    last_info = _last_edge_information(graph, last_edge)
    inc = np.zeros((n, len(lm_ids)), dtype=bool)
    if len(lm_ids) and n:
        rows = [np.full(len(ids), k, dtype=np.int64) for k, ids in enumerate(keyframe_landmarks[:n])]
        all_ids = np.concatenate(list(keyframe_landmarks[:n]))
        all_rows = np.concatenate(rows)
        cols = np.searchsorted(lm_ids, all_ids)
        ok = (cols < len(lm_ids)) & (lm_ids[np.minimum(cols, len(lm_ids) - 1)] == all_ids)
        inc[all_rows[ok], cols[ok]] = True
    return RealGraph(n, logdet, chol, last_info, graph.poses.copy(), inc, lm_ids, lm_xy)


def hallucinated_nodes(
    path: np.ndarray, config: DoptConfig, rng: np.random.Generator | None = None
) -> np.ndarray:
    """[k + 1, 3] poses along ``path`` (heading along the path), the last at the candidate.

    The path counts v points: its own, or (``path_point_spacing_m``) as many as it would have resampled
    at that spacing; k = ceil(v / points_per_node) of them are picked (evenly, or seeded-random among
    the interior ones) and placed at the nearest point of ``path`` by arc length."""
    m = len(path)
    spacing = config.path_point_spacing_m
    arc = None
    if spacing is not None and m >= 2:
        arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
        v = int(arc[-1] / spacing) + 1
    else:
        v = m
    k = math.ceil(v / config.points_per_node) if v else 0
    if m >= 2 and k > 0:
        if config.random_nodes and rng is not None:
            # interior points only, as the original's draw from [1, n-3]: the candidate's own point
            # (v - 1) is appended below and must not be drawn twice
            pool = np.arange(1, max(v - 1, 1))
            pick = np.sort(rng.choice(pool, size=min(k, len(pool)), replace=False)) if len(pool) else pool
        else:
            pick = np.linspace(0, v - 1, k + 2)[1:-1].round().astype(np.int64)
        if arc is not None and spacing is not None:  # virtual point -> nearest interior path point
            near = np.abs(arc[None, :] - (pick * spacing)[:, None]).argmin(axis=1)
            pick = np.unique(np.clip(near, 1 if m > 2 else 0, max(m - 2, 0)))
        idx = np.concatenate([pick, [m - 1]]).astype(np.int64)
    else:
        idx = np.array([m - 1]) if m else np.zeros(0, dtype=np.int64)
    pts = path[idx]
    prev = path[np.maximum(idx - 3, 0)]
    heading = np.arctan2(pts[:, 1] - prev[:, 1], pts[:, 0] - prev[:, 0])
    return np.column_stack([pts, heading])


def visible_landmarks(
    grid: GridMap,
    solid: np.ndarray,
    pose: np.ndarray,
    lm_xy: np.ndarray,
    config: DoptConfig,
    gxy: np.ndarray | None = None,
) -> np.ndarray:
    """Column indices of the landmarks a hallucinated keyframe at ``pose`` would see (``gxy``: the
    landmarks already in grid coordinates)."""
    if len(lm_xy) == 0:
        return np.zeros(0, dtype=np.int64)
    if gxy is None:
        gxy = np.ascontiguousarray(np.column_stack(grid.world_to_grid(lm_xy[:, 0], lm_xy[:, 1])))
    gx, gy = grid.grid_point(float(pose[0]), float(pose[1]))
    heading = float(pose[2]) - grid.origin[2]
    out = np.empty(len(lm_xy), dtype=np.int64)
    # the line of sight stops half a cell short: the landmark sits on the surface of an occupied cell
    n = points_in_view(
        solid,
        gxy,
        gx,
        gy,
        math.cos(heading),
        math.sin(heading),
        config.frustum_m / grid.resolution,
        math.tan(config.hfov_rad / 2),
        True,
        0.5,
        out,
    )
    return out[:n].copy()


@dataclass(frozen=True)
class Hallucination:
    nodes: np.ndarray
    """[h, 3] hallucinated poses"""
    edges: list[tuple[int, int, float, str]]
    """(i, j, weight, kind) with node indices: real 0..K-1, hallucinated K..K+h-1"""
    log_trees: float
    utility: float


def _info_blocks(pose: np.ndarray, lm: np.ndarray, cfg: DoptConfig) -> np.ndarray:
    """[M, 3, 3] whitened J^T W J of the node's bearing-range measurement of each landmark."""
    jp, _, r = bearing_range_jacobians(pose, lm)
    w_b = 1.0 / cfg.bearing_sigma_rad**2
    w_r = 1.0 / (cfg.range_sigma_m + cfg.range_sigma_per_m * r) ** 2
    return w_b * np.einsum("ma,mb->mab", jp[:, 0], jp[:, 0]) + w_r[:, None, None] * np.einsum(
        "ma,mb->mab", jp[:, 1], jp[:, 1]
    )


def hallucinate(
    real: RealGraph,
    candidate: Candidate,
    grid: GridMap,
    solid: np.ndarray,
    config: DoptConfig,
    rng: np.random.Generator | None = None,
) -> Hallucination:
    """Build the hallucinated graph of one candidate and score it."""
    cfg = config
    k_real = real.n
    nodes = hallucinated_nodes(candidate.path, cfg, rng)
    h = len(nodes)
    if not cfg.zero_novelty_edges and candidate.novelty <= 0.0:
        return Hallucination(nodes, [], -math.inf, 0.0)  # the original adds no edge: disconnected
    scale = (1.0 + candidate.novelty) if cfg.novelty_scaling else 1.0
    edges: list[tuple[int, int, float, str]] = []
    odo_w = float(d_optimality_many(real.last_odom_info[None])[0]) * scale
    prev = k_real - 1
    for j in range(h):
        edges.append((prev, k_real + j, odo_w, "odometry"))
        prev = k_real + j
    if len(real.lm_xy) and k_real:
        for j in range(h):
            if real.lm_gxy is None:
                real.lm_gxy = np.ascontiguousarray(
                    np.column_stack(grid.world_to_grid(real.lm_xy[:, 0], real.lm_xy[:, 1]))
                )
            vis = visible_landmarks(grid, solid, nodes[j], real.lm_xy, cfg, real.lm_gxy)
            if len(vis) < cfg.n_min:
                continue
            shared = real.incidence[:, vis]  # [K, V]
            counts = shared.sum(axis=1)
            kfs = np.nonzero(counts >= cfg.n_min)[0]
            if len(kfs) == 0:
                continue
            if cfg.max_loops_per_node and len(kfs) > cfg.max_loops_per_node:
                kfs = kfs[np.argsort(-counts[kfs], kind="stable")[: cfg.max_loops_per_node]]
            blocks = _info_blocks(nodes[j], real.lm_xy[vis], cfg).reshape(len(vis), 9)
            p = np.minimum(counts[kfs] / cfg.n_max, 1.0)
            infos = (shared[kfs].astype(np.float64) @ blocks).reshape(-1, 3, 3) * (p * scale)[:, None, None]
            for kf, wgt in zip(kfs.tolist(), d_optimality_many(infos).tolist(), strict=True):
                if wgt > 0:
                    edges.append((kf, k_real + j, wgt, "loop"))
    log_t = _log_trees_with(real, h, edges)
    n = k_real + h
    utility = 0.0 if not math.isfinite(log_t) else math.exp((math.log(n) + log_t) / n)
    return Hallucination(nodes, edges, log_t, utility)


def _log_trees_with(real: RealGraph, h: int, edges: list[tuple[int, int, float, str]]) -> float:
    """log det of the reduced Laplacian of the real graph plus ``h`` nodes and ``edges`` (anchor 0).

    With L the real reduced Laplacian (factorised), the new edges add a diagonal D on the set R of real
    nodes they touch and couplings B to the new nodes (block C):
    det = det(L) * det(I + D S) * det(C - B^T G B), S = L^-1 on R, G = (L + D)^-1 on R = S (I + D S)^-1.
    """
    k = real.n
    if k == 0:
        return -math.inf
    if not math.isfinite(real.logdet):
        return -math.inf
    touched = sorted({x for i, j, _, _ in edges for x in (i, j) if 0 < x < k})
    pos = {node: a for a, node in enumerate(touched)}
    r = len(touched)
    d = np.zeros(r)
    b = np.zeros((r, h))
    c = np.zeros((h, h))
    for i, j, w, _ in edges:
        for u, v in ((i, j), (j, i)):
            if u >= k:  # u is hallucinated
                c[u - k, u - k] += w
                if v >= k:
                    c[u - k, v - k] -= w
                elif v > 0:
                    b[pos[v], u - k] -= w
            elif u > 0:
                d[pos[u]] += w
    logdet = real.logdet
    if r:
        s = real.inverse_block(touched)
        m1 = np.eye(r) + d[:, None] * s
        sign, ld = np.linalg.slogdet(m1)
        if sign <= 0:
            return -math.inf
        logdet += ld
        g = s @ np.linalg.inv(m1)
        schur = c - b.T @ g @ b
    else:
        schur = c
    if h:
        sign, ld = np.linalg.slogdet(schur)
        if sign <= 0:
            return -math.inf
        logdet += ld
    return float(logdet)


def reference_log_trees(n: int, edges: list[tuple[int, int, float, str]]) -> float:
    """Direct log det of the reduced Laplacian (tests and small graphs)."""
    lap = np.zeros((n, n))
    for i, j, w, _ in edges:
        lap[i, j] -= w
        lap[j, i] -= w
        lap[i, i] += w
        lap[j, j] += w
    if n <= 1:
        return 0.0
    sign, ld = np.linalg.slogdet(lap[1:, 1:])
    return float(ld) if sign > 0 else -math.inf


def solid_from_grid(grid: GridMap) -> np.ndarray:
    """uint8 mask of the estimated map's occupied cells (line of sight for hallucinated views)."""
    return np.ascontiguousarray(grid.data == CellState.OCCUPIED, dtype=np.uint8)


class ExplorbSelector:
    """ExplORB-SLAM's decision: the candidate whose hallucinated pose graph is most D-optimal.

    ``DoptConfig.score`` says what "most" means: the paper's utility ('paper'), or its rise per metre
    of travel ('rate', the default). The Choice carries the score that was maximised, so the recorded
    best centroid is the chosen one, and the hallucinated nodes of every candidate as overlays.

    One candidate: sent as is. No graph edge yet (fewer than two keyframes): the nearest candidate,
    which moves the robot as the original's nudge does.
    """

    name = "explorb"
    clustering = "mean_shift"
    needs_graph = True

    def __init__(self, config: DoptConfig | None = None, name: str = "explorb"):
        self.config = config or DoptConfig()
        self.name = name

    @property
    def graph_min_shared(self) -> int | None:
        """the covisibility threshold the real graph is built with (None: the SLAM's own)"""
        return self.config.covisibility_min_shared

    def select(self, ctx: DecisionContext) -> Choice:
        cands = ctx.candidates
        if not cands:
            return Choice(None)
        if len(cands) == 1:
            return Choice(0, (float("nan"),))
        g = ctx.graph
        if g is None or g.n_nodes < 2 or ctx.keyframe_landmarks is None or ctx.landmark_xy is None:
            return Choice(int(np.argmin([c.path_length for c in cands])))
        assert ctx.landmark_ids is not None
        weights = "last" if ctx.parity else self.config.real_weights
        real = prepare_graph(
            g, ctx.keyframe_landmarks, ctx.landmark_ids, ctx.landmark_xy, self.config.last_edge, weights
        )
        solid = solid_from_grid(ctx.grid)
        hals = [hallucinate(real, c, ctx.grid, solid, self.config, ctx.rng) for c in cands]
        if self.config.score == "paper":
            scores = [hal.utility for hal in hals]
        else:
            scores = [
                rate_score(hal.log_trees - real.logdet, c.path_length, self.config.rate_offset_m)
                for hal, c in zip(hals, cands, strict=True)
            ]
        return Choice(int(np.argmax(scores)), tuple(float(v) for v in scores), tuple(h.nodes for h in hals))


def rate_score(gain: float, path_length: float, offset: float) -> float:
    """Information per metre: ``gain`` (the rise of log t(G)) / (path + offset).

    A loss (gain < 0, only possible with edge weights below 1) is multiplied by the distance instead,
    so a longer path is worse in both cases; a disconnected hallucinated graph scores -inf.
    """
    if not math.isfinite(gain):
        return -math.inf
    d = path_length + offset
    return gain / d if gain >= 0 else gain * d
