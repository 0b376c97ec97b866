"""Batched ORCA (van den Berg et al., 2011), a vectorised port of RVO2's Agent.cc.

Every agent of every environment is solved at once. Agent ``a`` sees up to ``M``
neighbour slots (``neighbour_mask`` marks the real ones). As in RVO2 the neighbours
within ``neighbor_dist`` are ordered by distance and capped at ``max_neighbors``;
each yields one ORCA half-plane; the new velocity is the point of the speed disk
closest to the preferred velocity that satisfies all half-planes (RVO2's
``linearProgram2``), and where those are infeasible, the velocity that minimises the
largest violation (``linearProgram3``).

The incremental linear programs are sequential in the constraint index, so the Python
loops below run over constraint slots (at most ``max_neighbors``), never over agents or
environments: each iteration is one vector operation over all agents. Only the scan is
sequential: what ``linearProgram1`` returns for line i depends on lines 0..i alone, not
on the running result, so it is computed for every line at once beforehand.
RVO2 computes in float32; this port computes in float64.

Layout: the solver is slot-major, every per-line quantity an array [M, A] (slot, agent)
with x and y components apart. NumPy reduces over a first axis at full speed but over a
short last axis tens of times slower, and [..., 2] temporaries cost a copy each.
Agents whose preferred velocity already satisfies every line (RVO2 returns it
unchanged) skip the linear programs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RVO_EPSILON = 1e-5  # RVO2's Vector2.cc: threshold for (almost) parallel lines.


@dataclass(frozen=True)
class OrcaParams:
    """RVO2 agent parameters, CrowdNav's values (crowd_nav/configs/env.config)."""

    time_step: float = 0.25  # s; the collision branch projects on the time-step cut-off
    neighbor_dist: float = 10.0  # m; agents farther than this are ignored
    max_neighbors: int = 10  # closest neighbours considered
    time_horizon: float = 5.0  # s; horizon of the velocity obstacle towards agents


def _select(mask: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.where(mask, a, b)`` for float64, ``mask`` given as int64 0 / -1 (all bits set).

    np.where branches per element, which costs ~5x more when the mask is unpredictable;
    choosing bits with xor/and does not branch and gives the same values.
    """
    a, b = a.view(np.int64), b.view(np.int64)
    return (b ^ ((a ^ b) & mask)).view(np.float64)


def _bit_mask(mask: np.ndarray) -> np.ndarray:
    """A bool mask as int64 0 / -1, for ``_select``."""
    return -mask.astype(np.int64)


def line_geometry(px, py, rvx, rvy, comb_r, params: OrcaParams):
    """ORCA line of every slot, in slot order: (dist_sq, dir_x, dir_y, half_x, half_y), each [M, A].

    ``px, py``: neighbour position minus the agent's; ``rvx, rvy``: the agent's velocity
    minus the neighbour's; ``comb_r``: agent plus neighbour radius. ``dist_sq`` is the
    squared distance; the line's point is the agent's velocity plus (half_x, half_y). The
    half-plane of a line is the set of v with det(direction, point - v) <= 0. Both of
    RVO2's branches are computed for every line and the right one is selected.
    Swapping agent and neighbour negates the four inputs, which negates direction and half
    exactly and leaves dist_sq as it is (every step below is odd or even in them).
    """
    dist_sq = px * px + py * py
    comb_r_sq = comb_r * comb_r
    colliding = dist_sq <= comb_r_sq
    # No collision: w points from the cut-off centre (rel_pos / tau) to the relative
    # velocity; in a collision RVO2 uses the cut-off circle of one time step instead.
    inv_cut = np.where(colliding, 1.0 / params.time_step, 1.0 / params.time_horizon)
    wx = rvx - inv_cut * px
    wy = rvy - inv_cut * py
    w_len_sq = wx * wx + wy * wy
    w_dot_p = wx * px + wy * py
    on_circle = _bit_mask(colliding | ((w_dot_p < 0.0) & (w_dot_p * w_dot_p > comb_r_sq * w_len_sq)))
    # Cut-off circle: direction (u_y, -u_x), u = (R / t_cut - |w|) unit(w).
    w_len = np.sqrt(w_len_sq)
    safe_len = np.where(w_len == 0.0, 1.0, w_len)
    ux, uy = wx / safe_len, wy / safe_len
    circle_scale = comb_r * inv_cut - w_len
    # Legs: left if det(rel_pos, w) > 0. The right leg's direction is the left one's
    # with leg -> -leg (RVO2 writes it negated, which is the same in floating point).
    leg = np.sqrt(np.maximum(dist_sq - comb_r_sq, 0.0))
    signed_leg = leg * ((px * wy - py * wx > 0.0) * 2.0 - 1.0)
    inv_d = 1.0 / np.where(dist_sq == 0.0, 1.0, dist_sq)
    leg_dx = (px * signed_leg - py * comb_r) * inv_d
    leg_dy = (px * comb_r + py * signed_leg) * inv_d
    proj = rvx * leg_dx + rvy * leg_dy
    dir_x = _select(on_circle, uy, leg_dx)
    dir_y = _select(on_circle, -ux, leg_dy)
    half_x = 0.5 * _select(on_circle, circle_scale * ux, proj * leg_dx - rvx)
    half_y = 0.5 * _select(on_circle, circle_scale * uy, proj * leg_dy - rvy)
    return dist_sq, dir_x, dir_y, half_x, half_y


def _stable_rank(key: np.ndarray) -> np.ndarray:
    """[M, A] -> [M, A]: the place of each slot when the slots are sorted by ``key`` (stable)."""
    rank = np.zeros(key.shape, dtype=np.intp)
    for m in range(1, len(key)):
        for k in range(m):
            k_first = key[k] <= key[m]  # ties keep slot order
            rank[m] += k_first
            rank[k] += ~k_first
    return rank


def _sorted_lines(lines, rank: np.ndarray, agents: np.ndarray, n_lines: int) -> np.ndarray:
    """The first ``n_lines`` lines of ``agents`` in rank order: [4, n_lines, len(agents)]."""
    n_slots, n_agents = rank.shape
    n = len(agents)
    # source[r, i]: flat index (slot * A + agent) of the line that goes to place r of agent i.
    source = np.empty((n_slots, n), dtype=np.intp)
    source[rank[:, agents], np.arange(n)] = np.arange(n_slots)[:, None] * n_agents + agents
    out = np.empty((4, n_lines, n))
    for q, o in zip(lines, out):
        np.take(q, source[:n_lines], out=o)
    return out


def _lp2(lines: np.ndarray, radius, opt_x, opt_y, direction_opt: bool):
    """RVO2 linearProgram2 over ``lines`` [4, K, n] (dir_x, dir_y, point_x, point_y).

    Lines that are all zero are no constraint (they are never violated, and for
    linearProgram1 they are parallel with numerator 0). Returns (result_x, result_y [n],
    index of the failing line [n]; K if none).
    """
    dx, dy, px, py = lines
    n_lines = len(dx)
    # linearProgram1 of each line i against lines < i, all lines at once: [K, n].
    dot = px * dx + py * dy
    disc = dot * dot + radius * radius - (px * px + py * py)
    feasible = disc >= 0.0
    sq = np.sqrt(np.maximum(disc, 0.0))
    t_left, t_right = -dot - sq, -dot + sq
    for i in range(1, n_lines):  # line i against lines j < i: [i, n]
        denom = dx[i] * dy[:i] - dy[i] * dx[:i]
        numer = dx[:i] * (py[i] - py[:i]) - dy[:i] * (px[i] - px[:i])
        parallel = np.abs(denom) <= RVO_EPSILON
        t = numer / np.where(parallel, 1.0, denom)
        # Non-parallel line j bounds line i on the right where denom > 0, on the left where < 0.
        t_right[i] = np.minimum(t_right[i], np.where(denom > RVO_EPSILON, t, np.inf).min(axis=0))
        t_left[i] = np.maximum(t_left[i], np.where(denom < -RVO_EPSILON, t, -np.inf).max(axis=0))
        feasible[i] &= ~(parallel & (numer < 0.0)).any(axis=0)
    feasible &= t_left <= t_right
    if direction_opt:
        t = np.where(opt_x * dx + opt_y * dy > 0.0, t_right, t_left)
    else:
        t = np.clip(dx * (opt_x - px) + dy * (opt_y - py), t_left, t_right)
    cand_x, cand_y = px + t * dx, py + t * dy

    if direction_opt:
        res_x, res_y = opt_x * radius, opt_y * radius
    else:
        norm = np.sqrt(opt_x * opt_x + opt_y * opt_y)
        scale = np.where(norm > radius, radius / np.where(norm == 0.0, 1.0, norm), 1.0)
        res_x, res_y = opt_x * scale, opt_y * scale
    fail = np.full(len(res_x), n_lines)
    for line in range(n_lines):
        violated = dx[line] * (py[line] - res_y) - dy[line] * (px[line] - res_x) > 0.0
        violated &= fail == n_lines  # after a failure RVO2 stops, keeping the last result
        take = _bit_mask(violated & feasible[line])
        res_x = _select(take, cand_x[line], res_x)
        res_y = _select(take, cand_y[line], res_y)
        fail[violated & ~feasible[line]] = line
    return res_x, res_y, fail


def _lp3(lines: np.ndarray, active: np.ndarray, begin: np.ndarray, radius, res_x, res_y):
    """RVO2 linearProgram3 for agents whose linearProgram2 failed at line ``begin`` [n].

    ``lines`` [4, K, n], ``active`` [K, n]. The inner linearProgram2 of line i starts
    afresh from the direction opposite to line i, so its outcome depends on the lines
    alone: it is solved for every line i at once (i as a second agent axis) and only
    the scan over i, which keeps the largest violation, is sequential.
    """
    dx, dy, px, py = lines
    n_lines, n = dx.shape
    # Projected lines [j, i, n]: line j projected on line i, for j < i. Line 0 has none
    # (its result is the direction itself, scaled) and line K-1 projects on none, so
    # j runs over 0..K-2 and i over 1..K-1.
    dxi, dyi, pxi, pyi = dx[None, 1:], dy[None, 1:], px[None, 1:], py[None, 1:]
    dxj, dyj, pxj, pyj = dx[:-1, None], dy[:-1, None], px[:-1, None], py[:-1, None]
    determinant = dxi * dyj - dyi * dxj
    parallel = np.abs(determinant) <= RVO_EPSILON
    shift = (dxj * (pyi - pyj) - dyj * (pxi - pxj)) / np.where(parallel, 1.0, determinant)
    proj_px = np.where(parallel, 0.5 * (pxi + pxj), pxi + shift * dxi)
    proj_py = np.where(parallel, 0.5 * (pyi + pyj), pyi + shift * dyi)
    proj_dx, proj_dy = dxj - dxi, dyj - dyi
    norm = np.sqrt(proj_dx * proj_dx + proj_dy * proj_dy)
    norm = np.where(norm == 0.0, 1.0, norm)
    # RVO2 leaves out lines j >= i and lines parallel to i pointing the same way: zero them.
    keep = np.tri(n_lines - 1, dtype=bool).T[:, :, None] & ~(parallel & (dxi * dxj + dyi * dyj > 0.0))
    proj = np.stack([proj_dx / norm, proj_dy / norm, proj_px, proj_py]) * keep
    n_proj = (n_lines - 1) * n
    cand_x, cand_y, fail = _lp2(
        proj.reshape(4, n_lines - 1, n_proj), np.tile(radius, n_lines - 1), -dy[1:].ravel(), dx[1:].ravel(), True
    )
    # A failure is float error only (RVO2): keep the result.
    solved = np.concatenate([np.ones(n, dtype=bool), fail == n_lines - 1]).reshape(n_lines, n)
    cand_x = np.concatenate([-dy[0] * radius, cand_x]).reshape(n_lines, n)
    cand_y = np.concatenate([dx[0] * radius, cand_y]).reshape(n_lines, n)
    distance = np.zeros(n)
    for line in range(n_lines):
        consider = (
            active[line] & (line >= begin) & (dx[line] * (py[line] - res_y) - dy[line] * (px[line] - res_x) > distance)
        )
        take = consider & solved[line]
        res_x = np.where(take, cand_x[line], res_x)
        res_y = np.where(take, cand_y[line], res_y)
        distance = np.where(consider, dx[line] * (py[line] - res_y) - dy[line] * (px[line] - res_x), distance)
    return res_x, res_y


def _prepare(dist_sq, dir_x, dir_y, half_x, half_y, vel_x, vel_y, mask, params: OrcaParams):
    """Lines in slot order with inactive slots zeroed, their distance ranks and activity: [M, A] each."""
    active = dist_sq < params.neighbor_dist**2
    if mask is not None:
        active &= mask
    # RVO2 keeps its neighbour list sorted by distance (Agent::insertAgentNeighbor);
    # out-of-range slots sort last so active lines keep RVO2's indices.
    rank = _stable_rank(np.where(active, dist_sq, np.inf))
    if len(rank) > params.max_neighbors:
        active &= rank < params.max_neighbors
    lines = dir_x, dir_y, vel_x + half_x, vel_y + half_y
    if not active.all():
        lines = tuple(np.where(active, q, 0.0) for q in lines)
    return lines, rank, active


def solve(
    rel_px, rel_py, rel_vx, rel_vy, comb_radius, vel_x, vel_y, max_speed, pref_x, pref_y, params: OrcaParams, mask=None
):
    """New velocities as RVO2's Agent::computeNewVelocity (no obstacles), slot-major.

    ``rel_px, rel_py`` [M, A]: neighbour position minus the agent's; ``rel_vx, rel_vy``
    [M, A]: the agent's velocity minus the neighbour's; ``comb_radius``: agent plus
    neighbour radius, broadcastable to [M, A]; ``vel_x, vel_y, max_speed, pref_x,
    pref_y`` [A]; ``mask`` [M, A] bool marks real neighbours (None: all are).
    Returns (new_x, new_y [A], feasible [A]); ``feasible`` is False where RVO2 falls
    back to linearProgram3.
    """
    geometry = line_geometry(rel_px, rel_py, rel_vx, rel_vy, comb_radius, params)
    return solve_lines(geometry, vel_x, vel_y, max_speed, pref_x, pref_y, params, mask)


def solve_lines(geometry, vel_x, vel_y, max_speed, pref_x, pref_y, params: OrcaParams, mask=None):
    """``solve`` from the slots' ``line_geometry`` (five [M, A] arrays), other arguments as ``solve``."""
    lines, rank, active = _prepare(*geometry, vel_x, vel_y, mask, params)
    dx, dy, px, py = lines
    norm = np.sqrt(pref_x * pref_x + pref_y * pref_y)
    scale = np.where(norm > max_speed, max_speed / np.where(norm == 0.0, 1.0, norm), 1.0)
    new_x, new_y = pref_x * scale, pref_y * scale
    # Only agents with a violated line need the linear programs (the line order does not matter here).
    violated = (dx * (py - new_y) - dy * (px - new_x) > 0.0).any(axis=0)
    agents = np.flatnonzero(violated)
    feasible = np.ones(len(new_x), dtype=bool)
    if len(agents) == 0:
        return new_x, new_y, feasible
    n_lines = min(len(rank), params.max_neighbors)
    sub = _sorted_lines(lines, rank, agents, n_lines)
    res_x, res_y, fail = _lp2(sub, max_speed[agents], pref_x[agents], pref_y[agents], False)
    failed = np.flatnonzero(fail < n_lines)
    if len(failed):
        n_active = active[:, agents[failed]].sum(axis=0)  # active lines come first in rank order
        res_x[failed], res_y[failed] = _lp3(
            sub[:, :, failed],
            np.arange(n_lines)[:, None] < n_active,
            fail[failed],
            max_speed[agents[failed]],
            res_x[failed],
            res_y[failed],
        )
        feasible[agents[failed]] = False
    new_x[agents], new_y[agents] = res_x, res_y
    return new_x, new_y, feasible


def _slot_major(position, velocity, nb_position, nb_velocity):
    """Relative positions and velocities [M, A] from agent-major arrays ([A, 2], [A, M, 2])."""
    rel_p = np.asarray(nb_position, dtype=np.float64) - np.asarray(position, dtype=np.float64)[:, None, :]
    rel_v = np.asarray(velocity, dtype=np.float64)[:, None, :] - np.asarray(nb_velocity, dtype=np.float64)
    return [np.ascontiguousarray(q.T) for q in (rel_p[..., 0], rel_p[..., 1], rel_v[..., 0], rel_v[..., 1])]


def orca_lines(
    position: np.ndarray,  # [A, 2]
    velocity: np.ndarray,  # [A, 2]
    radius: np.ndarray,  # [A]
    nb_position: np.ndarray,  # [A, M, 2]
    nb_velocity: np.ndarray,  # [A, M, 2]
    nb_radius: np.ndarray,  # [A, M]
    nb_mask: np.ndarray,  # [A, M] bool
    params: OrcaParams,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ORCA half-planes, RVO2 order (by distance). Returns directions, points [A, K, 2], active [A, K].

    K = min(M, max_neighbors). The half-plane of line k is the set of v with
    det(direction_k, point_k - v) <= 0.
    """
    rel = _slot_major(position, velocity, nb_position, nb_velocity)
    comb_r = (np.asarray(radius, dtype=np.float64)[:, None] + nb_radius).T
    velocity = np.asarray(velocity, dtype=np.float64)
    geometry = line_geometry(*rel, comb_r, params)
    lines, rank, active = _prepare(*geometry, velocity[:, 0], velocity[:, 1], np.asarray(nb_mask).T, params)
    n_lines = min(len(rank), params.max_neighbors)
    dx, dy, px, py = _sorted_lines(lines, rank, np.arange(rank.shape[1]), n_lines).transpose(0, 2, 1)
    n_active = active.sum(axis=0)
    return np.stack([dx, dy], axis=-1), np.stack([px, py], axis=-1), np.arange(n_lines) < n_active[:, None]


def orca_velocities(
    position: np.ndarray,  # [A, 2]
    velocity: np.ndarray,  # [A, 2]
    radius: np.ndarray,  # [A]
    max_speed: np.ndarray,  # [A]
    pref_velocity: np.ndarray,  # [A, 2]
    nb_position: np.ndarray,  # [A, M, 2]
    nb_velocity: np.ndarray,  # [A, M, 2]
    nb_radius: np.ndarray,  # [A, M]
    nb_mask: np.ndarray,  # [A, M] bool
    params: OrcaParams,
) -> tuple[np.ndarray, np.ndarray]:
    """New velocity of every agent, as RVO2's Agent::computeNewVelocity (no obstacles).

    Agent-major front of ``solve``. Returns (new_velocity [A, 2], feasible [A]);
    ``feasible`` is False where RVO2 would fall back to linearProgram3.
    """
    velocity = np.asarray(velocity, dtype=np.float64)
    pref_velocity = np.asarray(pref_velocity, dtype=np.float64)
    new_x, new_y, feasible = solve(
        *_slot_major(position, velocity, nb_position, nb_velocity),
        (np.asarray(radius, dtype=np.float64)[:, None] + nb_radius).T,
        velocity[:, 0],
        velocity[:, 1],
        np.asarray(max_speed, dtype=np.float64),
        pref_velocity[:, 0],
        pref_velocity[:, 1],
        params,
        np.asarray(nb_mask).T,
    )
    return np.stack([new_x, new_y], axis=-1), feasible


def orca_velocities_rvo2(
    position, velocity, radius, max_speed, pref_velocity, nb_position, nb_velocity, nb_radius, nb_mask, params
) -> np.ndarray:
    """Reference backend: the same computation by RVO2 itself (pyrvo), one agent at a time.

    Arguments as ``orca_velocities``. Each agent gets a fresh RVO2 simulator holding it
    and its neighbours, is stepped once, and its new velocity is read back, which is
    how CrowdNav's ORCA policy uses RVO2.
    """
    import pyrvo

    new_velocity = np.zeros((len(position), 2))
    for a in range(len(position)):
        sim = pyrvo.RVOSimulator()
        sim.set_time_step(params.time_step)
        args = (params.neighbor_dist, params.max_neighbors, params.time_horizon, params.time_horizon)
        sim.add_agent(tuple(position[a]), *args, float(radius[a]), float(max_speed[a]), tuple(velocity[a]))
        sim.set_agent_pref_velocity(0, tuple(pref_velocity[a]))
        for m in np.flatnonzero(nb_mask[a]):
            sim.add_agent(tuple(nb_position[a, m]), *args, float(nb_radius[a, m]), 1.0, tuple(nb_velocity[a, m]))
        sim.do_step()
        new_velocity[a] = sim.get_agent_velocity(0).to_tuple()
    return new_velocity
