"""Conversational groups (F-formations, Kendon 1990) from floor positions and body orientations.

``gcff`` is a faithful, simplified GCFF (Setti, Russell, Bassetti & Cristani, "F-formation
detection: individuating free-standing conversational groups in images", PLoS One 2015):

1. every person i proposes an o-space centre mu_i = p_i + D * (cos theta_i, sin theta_i);
2. the candidate centres are the current group centres plus every person's own proposal (so a
   person can always leave a group and stand alone);
3. people are assigned to candidates minimising
       E = sum_i U(i, c_(l_i)) + V(i, l_i)  +  MDL * (number of candidates used),
   U the (orientation-uncertainty weighted) squared distance from mu_i to the centre, below,
   V the visibility term: a large cost when another person stands between i and the centre
   (inside the segment i -> c, closer than a body radius), whatever group that person is in;
4. each used candidate is moved to the mean proposal of its members; repeat 2-4 until the
   labelling no longer changes (at most ``max_iter`` rounds).

U: with r = |c - p_i| and delta the angle between i's orientation and the direction to c,
GCFF's ||mu_i - c||^2 = (r - D)^2 + 2 D r (1 - cos delta). The second (angular) part is what an
orientation error moves, so it is weighted by w_i = s_p^2 / (s_p^2 + D^2 s_theta_i^2): the
proposal's positional variance s_p^2 against the tangential variance an orientation SD
s_theta adds at stride D. w = 1 (exact orientations) is GCFF's cost; annotations quantised to 4
directions (CoffeeBreak: uniform +-45 deg error, SD 26 deg) give w = 0.31; orientations from
keypoints carry their own SD (egodist.scene.orientation).

The paper solves step 3 with alpha-expansion (graph cuts with label costs, Delong et al. 2012).
GCFF's energy has no pairwise terms, so each expansion move needs no graph cut: the optimal
move decomposes over the current labels (``_expand``) and is computed exactly in closed form.
Step 3 sweeps these moves over all candidates until none lowers E (a local minimum with respect
to expansions, as in the paper). On 300 random 3-6 person scenes it reached the exhaustive
minimum in 288 (docs/scene.md).

Position uncertainty (``position_cov``, from ``ray_covariance``: a monocular robot knows a
person's bearing well and their range poorly): o-space centres are precision-weighted means of the
proposals, so a far, uncertain person's vote counts little along their ray, and each part of the
cost is weighted by the position variance along / across the direction to the centre (capped at
the proposal variance, so the lenience is at most 2x).

Units: lengths in the unit of the positions (metres for every default here). ``gcff``'s defaults
(stride 0.6 m, MDL 0.6 m^2) are the old single setting, and the default detector, ``GroupDetector``
(``FixedParams``), uses them: scored leave-one-DATASET-out on four real datasets (CoffeeBreak, GDet,
SALSA, ConfLab), no setting chosen from the data (another fixed setting, or the scene-adaptive
one) beat it on every dataset (benchmarks/groups.py, docs/scene.md, 2026-12-20).
``GroupDetector(AdaptiveParams())`` scales stride and MDL with the scene's own spacing
(``SceneScale``: the distance between mutually facing nearest neighbours over recent frames) and
its facing share; its ratios were chosen by leave-one-sequence-out over CoffeeBreak and GDet and
do not transfer to SALSA (F1 0.44 against 0.81).
``detect_groups(normalise=True)`` (per-frame median nearest-neighbour scaling) is the older,
weaker alternative, kept for comparison.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.distance import cdist

# One parameter set for every sequence, metres; chosen on CoffeeBreak (sweep in docs/scene.md).
DEFAULT_STRIDE = 0.60
DEFAULT_MDL = 0.60  # m^2: a lone person pays this; joining a group costs U (about m^2)
DEFAULT_PROPOSAL_SD = 0.18  # m: spread of o-space proposals about the true centre
# Orientation SD when nothing better is known: 4-direction quantisation (90 deg / sqrt(12)).
DEFAULT_ORIENTATION_SD = math.radians(90.0) / math.sqrt(12.0)
DEFAULT_BODY_RADIUS = 0.15
DEFAULT_VISIBILITY_COST = 1e3
# Median nearest-neighbour distance in CoffeeBreak / Synth frames: 0.76-0.89 m.
SCALE_REFERENCE_M = 0.85
SCALE_CLIP = (0.6, 1.2)


@dataclass
class GroupResult:
    """Output of the group detector on one frame.

    labels: (N,) group index per person, -1 = alone (singletons are not reported as groups).
    centres: (G, 2) o-space centres; radii: (G,) mean member distance to the centre.
    members: list of G index arrays into the input order."""

    labels: np.ndarray
    centres: np.ndarray
    radii: np.ndarray
    members: list[np.ndarray]


def proposals(xy: np.ndarray, theta: np.ndarray, stride: float) -> np.ndarray:
    """Each person's o-space centre proposal: ``stride`` in front of them."""
    return xy + stride * np.stack([np.cos(theta), np.sin(theta)], axis=1)


def orientation_weight(stride: float, orientation_sd, proposal_sd: float = DEFAULT_PROPOSAL_SD) -> np.ndarray:
    """w = s_p^2 / (s_p^2 + D^2 s_theta^2), per person when ``orientation_sd`` is an array."""
    sd = np.asarray(orientation_sd, dtype=float)
    return proposal_sd**2 / (proposal_sd**2 + (stride * sd) ** 2)


def unary_cost(xy: np.ndarray, theta: np.ndarray, centres: np.ndarray, stride: float,
               weight=1.0, position_cov: np.ndarray | None = None, proposal_sd: float = DEFAULT_PROPOSAL_SD,
               orientation_var=None) -> np.ndarray:
    """(N, K) cost of person i belonging to the o-space centred at c_k: w_r,ik (r - D)^2 +
    w_a,ik 2 D r (1 - cos delta) (module doc). ``weight`` w: scalar or (N,); 1 = GCFF exactly.

    ``position_cov`` (N, 2, 2): the person's position error moves r by its component along the
    direction i -> c, and the angular part by its component across it, so each part is weighted
    by s_p^2 / (s_p^2 + that variance [+ (D s_theta)^2 for the angular part, from
    ``orientation_var`` = (D s_theta)^2 per person, which ``weight`` already holds when
    position_cov is None]). A person uncertain along their viewing ray is then judged leniently
    for o-spaces along the ray, strictly for those across it. None or zeros: the cost above."""
    d = centres[None, :, :] - xy[:, None, :]
    r = np.hypot(d[..., 0], d[..., 1])
    cos_delta = np.where(r > 1e-12, (d[..., 0] * np.cos(theta)[:, None] + d[..., 1] * np.sin(theta)[:, None])
                         / np.maximum(r, 1e-12), 1.0)
    angular = 2 * stride * r * (1 - cos_delta)
    if position_cov is None:
        w = np.broadcast_to(np.asarray(weight, dtype=float), (len(xy),))[:, None]
        return (r - stride) ** 2 + w * angular
    cov = np.asarray(position_cov, dtype=float).reshape(-1, 2, 2)
    sp2 = proposal_sd**2
    u = d / np.maximum(r, 1e-12)[..., None]  # i -> c
    v = np.stack([-u[..., 1], u[..., 0]], axis=-1)
    # Capped at s_p^2 (the discount floors at 1/2): however uncertain, a person is not free to join
    # any o-space along their ray (on CoffeeBreak an uncapped discount merged strangers; docs/scene.md).
    var_r = np.minimum(np.einsum("ikd,ide,ike->ik", u, cov, u), sp2)
    var_t = np.minimum(np.einsum("ikd,ide,ike->ik", v, cov, v), sp2)
    ov = np.zeros(len(xy)) if orientation_var is None else np.broadcast_to(
        np.asarray(orientation_var, dtype=float), (len(xy),))
    return sp2 / (sp2 + var_r) * (r - stride) ** 2 + sp2 / (sp2 + ov[:, None] + var_t) * angular


def position_precision(position_cov: np.ndarray, proposal_sd: float) -> np.ndarray:
    """(N, 2, 2) A_i = s_p^2 (s_p^2 I + C_i)^-1 for position covariances C_i: how much person i's
    proposal counts in the centre of their o-space, per direction (A = I when C = 0)."""
    c = np.asarray(position_cov, dtype=float).reshape(-1, 2, 2)
    return proposal_sd**2 * np.linalg.inv(proposal_sd**2 * np.eye(2)[None] + c)


def ray_covariance(xy: np.ndarray, camera_xy, along_sd, across_sd) -> np.ndarray:
    """(N, 2, 2) position covariance of people seen from ``camera_xy``: SD ``along_sd`` along the
    viewing ray (a monocular range error), ``across_sd`` across it (bearing; small). Scalars or (N,)."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    ray = xy - np.asarray(camera_xy, dtype=float).reshape(1, 2)
    ray = ray / np.maximum(np.hypot(ray[:, 0], ray[:, 1]), 1e-9)[:, None]
    across = np.stack([-ray[:, 1], ray[:, 0]], axis=1)
    a = np.broadcast_to(np.asarray(along_sd, dtype=float), (len(xy),))
    c = np.broadcast_to(np.asarray(across_sd, dtype=float), (len(xy),))
    return ((a**2)[:, None, None] * ray[:, :, None] * ray[:, None, :]
            + (c**2)[:, None, None] * across[:, :, None] * across[:, None, :])


def weighted_centres(mu: np.ndarray, precision: np.ndarray, labels: np.ndarray, used: np.ndarray) -> np.ndarray:
    """Each label's o-space centre: the precision-weighted mean of its members' proposals, so an
    uncertain person's vote counts less (along the direction it is uncertain in)."""
    out = np.empty((len(used), 2))
    for k, u in enumerate(used):
        m = labels == u
        a = precision[m].sum(axis=0)
        out[k] = np.linalg.solve(a, np.einsum("ide,ie->d", precision[m], mu[m]))
    return out


def visibility_cost(xy: np.ndarray, centres: np.ndarray, body_radius: float, cost: float) -> np.ndarray:
    """(N, K) cost: ``cost`` where someone else stands between person i and centre k."""
    n, k = len(xy), len(centres)
    out = np.zeros((n, k))
    if n < 2 or k == 0:
        return out
    seg = centres[None, :, :] - xy[:, None, :]  # (N, K, 2) i -> c
    seg_len2 = np.maximum((seg**2).sum(-1), 1e-12)  # (N, K)
    rel = xy[None, :, :] - xy[:, None, :]  # (N, N, 2) i -> j
    # t of j's projection on segment i->c, for every (i, k, j)
    t = np.einsum("ikd,ijd->ikj", seg, rel) / seg_len2[:, :, None]
    proj = xy[:, None, None, :] + t[..., None] * seg[:, :, None, :]
    d2 = ((xy[None, None, :, :] - proj) ** 2).sum(-1)  # (N, K, N)
    blocked = (t > 0) & (t < 1) & (d2 < body_radius**2)
    idx = np.arange(n)
    blocked[idx, :, idx] = False
    out[blocked.any(-1)] = cost
    return out


def _expand(unary: np.ndarray, mdl: float, labels: np.ndarray, alpha: int,
            current: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """The optimal alpha-expansion move (everyone keeps their label or takes ``alpha``) for
    E = sum_i unary[i, l_i] + mdl * |used labels|. Without pairwise terms it decomposes over the
    current labels: each label either sends its members with a gain to alpha, or all of them
    (which also saves its label cost). Returns (labels, energy change). Vectorised over labels.
    ``current``: unary[i, labels[i]], when the caller has it."""
    n, k = unary.shape
    if current is None:
        current = unary[np.arange(n), labels]
    delta = unary[:, alpha] - current
    neg = delta < 0
    cnt = np.bincount(labels, minlength=k)
    cnt_neg = np.bincount(labels, weights=neg, minlength=k)
    whole = np.bincount(labels, weights=delta, minlength=k) - mdl
    partial = np.bincount(labels, weights=np.where(neg, delta, 0.0), minlength=k) - np.where(
        (cnt_neg == cnt) & (cnt > 0), mdl, 0.0)
    best = np.minimum(partial, whole)
    active = (cnt > 0) & (best < 0)
    active[alpha] = False
    if not active.any():
        return labels, 0.0
    take_all = whole <= partial
    move = active[labels] & (take_all[labels] | neg)
    change = float(best[active].sum())
    if move.any() and cnt[alpha] == 0:
        change += mdl
    if change < -1e-12:
        out = labels.copy()
        out[move] = alpha
        return out, change
    return labels, 0.0


def _may_expand(unary: np.ndarray, mdl: float, labels: np.ndarray, current: np.ndarray,
                margin: float = 1e-9) -> np.ndarray:
    """(K,) False where the expansion move to that alpha certainly changes nothing: ``_expand``'s
    sums for every alpha at once (one-hot products instead of bincounts), a label counted as able
    to move unless its best gain is above -``margin`` (far beyond the two sums' rounding apart). So
    ``_assign`` calls ``_expand`` only where it may move someone, with the same result: most
    alphas of a sweep move nobody, and each call costs the same few numpy operations."""
    n, k = unary.shape
    delta = unary - current[:, None]  # (N, alpha)
    neg = delta < 0
    member = np.zeros((k, n))
    member[labels, np.arange(n)] = 1.0  # (label, N)
    cnt = member.sum(axis=1)[:, None]
    cnt_neg = member @ neg
    whole = member @ delta - mdl  # (label, alpha)
    partial = member @ np.where(neg, delta, 0.0) - np.where((cnt_neg == cnt) & (cnt > 0), mdl, 0.0)
    best = np.where(cnt > 0, np.minimum(partial, whole), np.inf)
    np.fill_diagonal(best, np.inf)  # a label does not expand into itself
    # Into a used alpha any gain is a move; into an unused one the gains must pay its label cost.
    gain = np.minimum(best, 0.0).sum(axis=0)
    return np.where(cnt[:, 0] > 0, (best < margin).any(axis=0), gain + mdl < margin)


def _assign(unary: np.ndarray, mdl: float, labels: np.ndarray, max_sweeps: int = 50,
            screen: bool = True) -> np.ndarray:
    """Minimise sum_i unary[i, l_i] + mdl * |used labels| from ``labels`` by alpha-expansion:
    sweep the optimal expansion move of every label until none lowers the energy. ``screen``: skip
    the expansions ``_may_expand`` rules out (the same labels, fewer calls; False: try every one)."""
    labels = labels.copy()
    rows = np.arange(len(labels))
    # An expansion to alpha moves someone only when alpha is cheaper for them (delta < 0) or when whole
    # labels move to save their label costs; a label nobody uses and nobody prefers to their own can
    # still gather whole labels, so every alpha is tried, but the current costs are looked up once per move.
    current = unary[rows, labels]
    for _ in range(max_sweeps):
        improved = False
        may = _may_expand(unary, mdl, labels, current) if screen else None
        for alpha in range(unary.shape[1]):
            if may is not None and not may[alpha]:
                continue  # _expand would return the labels unchanged
            new, change = _expand(unary, mdl, labels, alpha, current)
            if new is not labels:
                labels = new
                current = unary[rows, labels]
                if may is not None:
                    may = _may_expand(unary, mdl, labels, current)
            improved |= change < 0
        # Dissolve moves (not expansions): empty a label into the other used labels, each member
        # to its best one, when the saved label cost pays for it.
        used = np.unique(labels)
        for lab in used:
            idx = np.flatnonzero(labels == lab)
            others = used[used != lab]
            if len(idx) == 0 or len(others) == 0:
                continue
            sub = unary[np.ix_(idx, others)]
            if sub.min(axis=1).sum() - unary[idx, lab].sum() - mdl < -1e-12:
                labels[idx] = others[np.argmin(sub, axis=1)]
                current = unary[rows, labels]
                used = np.unique(labels)
                improved = True
        if not improved:
            break
    return labels


def gcff(
    xy: np.ndarray,
    theta: np.ndarray,
    *,
    stride: float = DEFAULT_STRIDE,
    mdl: float = DEFAULT_MDL,
    body_radius: float = DEFAULT_BODY_RADIUS,
    visibility: float = DEFAULT_VISIBILITY_COST,
    orientation_sd=DEFAULT_ORIENTATION_SD,
    proposal_sd: float = DEFAULT_PROPOSAL_SD,
    position_cov: np.ndarray | None = None,
    max_iter: int = 10,
) -> GroupResult:
    """GCFF on one frame: positions (N, 2) and orientations (N,) radians, 0 along +x.

    Lengths in the same unit as ``xy`` (``mdl`` in that unit squared). ``orientation_sd``:
    radians, scalar or (N,) (0 = exact: GCFF's own cost). ``position_cov`` (N, 2, 2), e.g. from
    ``ray_covariance``: each cost part is weighted by the position variance along / across the
    direction to the centre (``unary_cost``), and centres are precision-weighted means of the
    proposals (``position_precision``: an uncertain person's vote counts less along the
    direction it is uncertain in). None or zeros: GCFF with the angular weight, plain means. See the module doc."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    theta = np.asarray(theta, dtype=float).reshape(-1)
    n = len(xy)
    if len(theta) != n:
        raise ValueError(f"{n} positions but {len(theta)} orientations")
    if n == 0:
        return GroupResult(np.zeros(0, int), np.zeros((0, 2)), np.zeros(0), [])
    mu = proposals(xy, theta, stride)
    w = orientation_weight(stride, orientation_sd, proposal_sd)
    prec = None if position_cov is None else position_precision(position_cov, proposal_sd)
    ovar = (stride * np.broadcast_to(np.asarray(orientation_sd, dtype=float), (n,))) ** 2

    def centres_of(labels: np.ndarray, used: np.ndarray) -> np.ndarray:
        if prec is None:
            return np.array([mu[labels == u].mean(axis=0) for u in used])
        return weighted_centres(mu, prec, labels, used)

    labels = np.arange(n)
    for _ in range(max_iter):
        # Candidates: current centres of used labels, then every individual proposal.
        used = np.unique(labels)
        cand = np.vstack([centres_of(labels, used), mu])
        init = np.searchsorted(used, labels)
        unary = unary_cost(xy, theta, cand, stride, w, position_cov, proposal_sd, ovar)
        if visibility:
            unary += visibility_cost(xy, cand, body_radius, visibility)
        new = _assign(unary, mdl, init)
        # Relabel compactly so labels index the next round's group list.
        _, new = np.unique(new, return_inverse=True)
        if np.array_equal(_canon(new), _canon(labels)):
            labels = new
            break
        labels = new
    return _result(xy, labels, centres_of(labels, np.unique(labels)))


def _canon(labels: np.ndarray) -> tuple:
    """Partition identity independent of label numbering."""
    _, first = np.unique(labels, return_index=True)
    order = {lab: r for r, lab in enumerate(labels[np.sort(first)])}
    return tuple(order[x] for x in labels)


def _result(xy: np.ndarray, labels: np.ndarray, centres: np.ndarray | None) -> GroupResult:
    """Keep groups of two or more; number them 0..G-1; singletons get -1."""
    out = -np.ones(len(xy), dtype=int)
    cs: list[np.ndarray] = []
    rs: list[float] = []
    ms: list[np.ndarray] = []
    for u in np.unique(labels):
        idx = np.flatnonzero(labels == u)
        if len(idx) < 2:
            continue
        c = centres[u] if centres is not None else xy[idx].mean(axis=0)
        out[idx] = len(ms)
        cs.append(c)
        rs.append(float(np.linalg.norm(xy[idx] - c, axis=1).mean()))
        ms.append(idx)
    return GroupResult(out, np.array(cs).reshape(-1, 2), np.array(rs), ms)


def distance_groups(xy: np.ndarray, threshold: float) -> GroupResult:
    """Baseline: people closer than ``threshold`` are linked; groups are connected components."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(xy) == 0:
        return GroupResult(np.zeros(0, int), np.zeros((0, 2)), np.zeros(0), [])
    from scipy.sparse.csgraph import connected_components  # here: scipy.sparse costs every command's start

    adj = cdist(xy, xy) < threshold
    _, labels = connected_components(adj, directed=False)
    return _result(xy, labels, None)


def normalise_scale(xy: np.ndarray, reference: float = SCALE_REFERENCE_M, clip=SCALE_CLIP) -> float:
    """Scale factor of a frame: median nearest-neighbour distance / ``reference``, clipped to
    ``clip`` (the clip keeps two far-apart strangers from being scaled into conversation).
    Metre parameters are multiplied by it. Fewer than 3 people: 1."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(xy) < 3:
        return 1.0
    d = cdist(xy, xy)
    np.fill_diagonal(d, np.inf)
    med = float(np.median(d.min(axis=1)))
    return float(np.clip(med / reference, *clip))


def detect_groups(
    xy: np.ndarray,
    theta: np.ndarray,
    *,
    stride: float = DEFAULT_STRIDE,
    mdl: float = DEFAULT_MDL,
    body_radius: float = DEFAULT_BODY_RADIUS,
    orientation_sd=DEFAULT_ORIENTATION_SD,
    proposal_sd: float = DEFAULT_PROPOSAL_SD,
    normalise: bool = False,
) -> GroupResult:
    """GCFF with parameters in metres; scaled by the frame's ``normalise_scale`` when asked.

    Positions in metres (REP 103 floor x, y or any metric ground frame)."""
    s = normalise_scale(xy) if normalise else 1.0
    return gcff(xy, theta, stride=stride * s, mdl=mdl * s * s, body_radius=body_radius * s,
                orientation_sd=orientation_sd, proposal_sd=proposal_sd * s)


def join_spot(
    xy: np.ndarray,
    centre: np.ndarray,
    radius: float,
    robot_xy=(0.0, 0.0),
    side_weight: float = 0.25,
) -> tuple[np.ndarray, float]:
    """Where a newcomer could stand: on the o-space circle, in the widest angular gap between
    members, weighted towards the robot's side.

    Returns (point (2,), gap width in radians). Score = gap width * (1 + side_weight * cos of the
    angle between the gap's middle and the direction centre -> robot), so a slightly narrower gap
    facing the robot beats a wider one behind the group."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    centre = np.asarray(centre, dtype=float)
    ang = np.sort(np.arctan2(xy[:, 1] - centre[1], xy[:, 0] - centre[0]))
    gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * math.pi]))
    mids = ang + gaps / 2
    to_robot = math.atan2(robot_xy[1] - centre[1], robot_xy[0] - centre[0])
    score = gaps * (1 + side_weight * np.cos(mids - to_robot))
    b = int(np.argmax(score))
    m = mids[b]
    return centre + radius * np.array([math.cos(m), math.sin(m)]), float(gaps[b])


# --- Scene-adaptive parameters --------------------------------------------------------------
# GCFF's stride and MDL are lengths (and a squared length) of the scene's own spacing: the original
# evaluation tuned them per sequence. Here they follow the spacing the scene shows: the distance
# between mutually facing nearest neighbours, pooled over the recent frames.
SCALE_PRIOR_M = 1.0  # a facing pair's spacing before anything is seen (Hall's personal zone, far phase)
SCALE_PRIOR_WEIGHT = 5.0  # the prior counts as this many observed pairs
SCALE_WINDOW = 200  # pairs pooled (the last tens of frames of a busy scene)
FACING_MIN_COS = 0.0  # each faces the other within +-90 degrees
MIN_PAIR_M = 0.05  # closer than this is one person seen twice (a tracker's duplicate), not a pair
# Share of people in such pairs: how much orientations tell about groups here. Where people stand
# together without facing each other (at a machine, side by side) it is low and grouping must lean
# on proximity, so the MDL grows (AdaptiveParams.facing_exponent).
FACING_SHARE_PRIOR = 0.5
# The facing shares the MDL's facing factor was chosen on: the real sequences span 0.27-0.61
# (benchmarks/groups.py). Outside that range the factor is held at its ends rather than
# extrapolated: a lone pair facing each other frame after frame drives the share towards 1, and an
# MDL shrunk by (0.5 / 1)^3 splits that very pair (the ROS node's two-person test did).
FACING_SHARE_RANGE = (0.25, 0.6)
FACING_SHARE_PRIOR_WEIGHT = 20.0  # people
FACING_SHARE_WINDOW = 30  # frames


def facing_pair_distances(xy: np.ndarray, theta: np.ndarray, min_cos: float = FACING_MIN_COS) -> np.ndarray:
    """Distances of the mutually facing nearest-neighbour pairs of one frame: i and j each face
    the other (cos of the angle between facing and the direction to the other > ``min_cos``) and
    each is the other's nearest such person. The spacing conversational partners keep here."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    theta = np.asarray(theta, dtype=float).reshape(-1)
    if len(xy) < 2:
        return np.zeros(0)
    d = xy[None, :, :] - xy[:, None, :]
    r = np.hypot(d[..., 0], d[..., 1])
    np.fill_diagonal(r, np.inf)
    u = d / np.maximum(r, 1e-12)[..., None]
    faces = np.cos(theta)[:, None] * u[..., 0] + np.sin(theta)[:, None] * u[..., 1]  # i faces j
    rr = np.where((faces > min_cos) & (faces.T > min_cos) & (r >= MIN_PAIR_M), r, np.inf)
    nn = rr.argmin(axis=1)
    i = np.arange(len(xy))
    ok = np.isfinite(rr[i, nn]) & (nn[nn] == i) & (i < nn)
    return rr[i[ok], nn[ok]]


class SceneScale:
    """The scene's spacing (metres) over recent frames: the median of the last ``window`` facing-pair
    distances, shrunk in log space towards ``prior_m`` with the weight of ``prior_weight`` pairs,
    so one frame with a single pair cannot swing it; and ``facing_share``, the share of people in
    such pairs over the last ``share_window`` frames (shrunk towards ``FACING_SHARE_PRIOR``)."""

    def __init__(self, prior_m: float = SCALE_PRIOR_M, prior_weight: float = SCALE_PRIOR_WEIGHT,
                 window: int = SCALE_WINDOW, min_cos: float = FACING_MIN_COS,
                 share_window: int = FACING_SHARE_WINDOW):
        from collections import deque

        self.prior_m, self.prior_weight, self.min_cos = prior_m, prior_weight, min_cos
        self.pairs: deque[float] = deque(maxlen=window)
        self.shares: deque[tuple[int, int]] = deque(maxlen=share_window)

    def update(self, xy: np.ndarray, theta: np.ndarray) -> float:
        d = facing_pair_distances(xy, theta, self.min_cos)
        self.pairs.extend(d.tolist())
        n = len(np.asarray(xy).reshape(-1, 2))
        if n >= 2:
            self.shares.append((2 * len(d), n))
        return self.value

    @property
    def facing_share(self) -> float:
        paired = sum(a for a, _ in self.shares)
        people = sum(b for _, b in self.shares)
        k = FACING_SHARE_PRIOR_WEIGHT
        return (k * FACING_SHARE_PRIOR + paired) / (k + people)

    @property
    def value(self) -> float:
        n = len(self.pairs)
        if n == 0:
            return self.prior_m
        med = float(np.median(np.fromiter(self.pairs, float)))
        k = self.prior_weight
        return float(math.exp((k * math.log(self.prior_m) + n * math.log(max(med, 1e-3))) / (k + n)))


@dataclass(frozen=True)
class AdaptiveParams:
    """GCFF parameters relative to the scene's spacing s (``SceneScale``): stride = stride_per_scale s,
    MDL = mdl_per_scale2 s^2, proposal SD = proposal_sd_per_scale s (lengths follow the scene),
    body radius fixed (bodies do not). Chosen by leave-one-sequence-out (docs/scene.md)."""

    stride_per_scale: float = 0.6
    mdl_per_scale2: float = 0.45
    proposal_sd_per_scale: float = 0.16
    facing_exponent: float = 3.0
    body_radius_m: float = DEFAULT_BODY_RADIUS
    orientation_sd: float = DEFAULT_ORIENTATION_SD

    def at(self, scale: float, facing_share: float = FACING_SHARE_PRIOR) -> dict:
        """gcff keyword arguments at spacing ``scale`` (m) and facing share: MDL *
        (FACING_SHARE_PRIOR / share) ** facing_exponent, the share held within FACING_SHARE_RANGE."""
        share = min(max(facing_share, FACING_SHARE_RANGE[0]), FACING_SHARE_RANGE[1])
        f = (FACING_SHARE_PRIOR / share) ** self.facing_exponent
        return {"stride": self.stride_per_scale * scale, "mdl": self.mdl_per_scale2 * scale**2 * f,
                "proposal_sd": self.proposal_sd_per_scale * scale, "body_radius": self.body_radius_m}


@dataclass(frozen=True)
class FixedParams:
    """GCFF with parameters fixed in metres, whatever the scene: stride = o-space radius (the
    distance from a member to the o-space centre), MDL = a lone person's cost (m^2). The default
    is the old single setting (stride 0.6 m, MDL 0.6 m^2, first chosen on CoffeeBreak): under
    leave-one-DATASET-out over the four real datasets, the settings a selection rule picks from
    the data (fixed ones of a 0.4-0.8 m x 0.3-1.35 m^2 grid, scene-adaptive ones) lose to it on
    CoffeeBreak and SALSA, so nothing is chosen from the data (benchmarks/groups.py, docs/scene.md).
    Physical bounds: Kendon's (1990) o-space of a small F-formation is about 1-1.5 m across
    (radius 0.5-0.75 m); Hall's (1966) personal distance, 0.46-1.22 m between conversation
    partners, gives a face-to-face pair a radius of 0.23-0.61 m; Setti et al. (2015) tuned GCFF's
    stride per sequence at 10-70 cm (settings_gc.mat). 0.6 m sits where these overlap."""

    stride_m: float = DEFAULT_STRIDE
    mdl_m2: float = DEFAULT_MDL
    proposal_sd_m: float = DEFAULT_PROPOSAL_SD
    body_radius_m: float = DEFAULT_BODY_RADIUS
    orientation_sd: float = DEFAULT_ORIENTATION_SD

    def at(self, scale: float, facing_share: float = FACING_SHARE_PRIOR) -> dict:
        """gcff keyword arguments (the scene's spacing and facing share play no part)."""
        return {"stride": self.stride_m, "mdl": self.mdl_m2, "proposal_sd": self.proposal_sd_m,
                "body_radius": self.body_radius_m}


class GroupDetector:
    """The default group detector (what `egodist scene` and `run --scene` use): GCFF with
    ``FixedParams()``, the old single setting in metres, unless handed ``AdaptiveParams`` (stride
    and MDL following the scene's spacing, estimated over the frames seen: one instance per stream).
    The scene's spacing and facing share are estimated either way and reported in ``last``."""

    def __init__(self, params: AdaptiveParams | FixedParams | None = None, scale: SceneScale | None = None):
        self.params: AdaptiveParams | FixedParams = params or FixedParams()
        self.scale = scale or SceneScale()
        self.last: dict = {}  # the parameters of the latest call (scale_m, facing_share, gcff's)

    def __call__(self, xy: np.ndarray, theta: np.ndarray, *, orientation_sd=None,
                 position_cov: np.ndarray | None = None) -> GroupResult:
        s = self.scale.update(xy, theta)
        sd = self.params.orientation_sd if orientation_sd is None else orientation_sd
        kw = self.params.at(s, self.scale.facing_share)
        self.last = {"scale_m": s, "facing_share": self.scale.facing_share, **kw}
        return gcff(xy, theta, orientation_sd=sd, position_cov=position_cov, **kw)


def group_geometry(xy: np.ndarray, theta: np.ndarray, stride: float, position_cov: np.ndarray | None = None,
                   proposal_sd: float = DEFAULT_PROPOSAL_SD) -> tuple[np.ndarray, float]:
    """O-space centre (the members' proposals, precision-weighted when ``position_cov`` is given)
    and radius (mean member distance to it) of one group's members."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    mu = proposals(xy, np.asarray(theta, dtype=float).reshape(-1), stride)
    if position_cov is None:
        c = mu.mean(axis=0)
    else:
        c = weighted_centres(mu, position_precision(position_cov, proposal_sd), np.zeros(len(xy), int),
                             np.array([0]))[0]
    return c, float(np.linalg.norm(xy - c, axis=1).mean())
