"""Batched ORCA (``sim.orca``) against RVO2 itself (pyrvo), and on hand-built scenes."""

import numpy as np
import pytest

from otofrl_lib.sim import orca

pyrvo = pytest.importorskip("pyrvo")

M = 9  # neighbour slots per scene
SCENES_PER_CONFIG = 1000
# (time_step, neighbor_dist, max_neighbors, time_horizon): all exact in float32.
CONFIGS = [
    (0.25, 10.0, 10, 5.0),  # CrowdNav's values
    (0.25, 10.0, 3, 5.0),  # max_neighbors < N
    (0.25, 2.0, 10, 5.0),  # many neighbours beyond neighbor_dist
    (0.1, 4.0, 5, 2.0),
    (0.5, 10.0, 1, 1.0),
    (0.25, 3.0, 6, 10.0),
]
TOL = 1e-5


def f32(x):
    """Round to float32 (RVO2 computes in float32) and back to float64."""
    return np.asarray(x, dtype=np.float32).astype(np.float64)


def random_scenes(rng, n):
    """n single-agent scenes with M neighbour slots; a mix of dense and sparse, masks, speeds."""
    dense = rng.random(n) < 0.5
    spread = np.where(dense, rng.uniform(0.3, 1.2, n), rng.uniform(2.0, 8.0, n))
    position = rng.uniform(-3, 3, (n, 2))
    nb_position = position[:, None] + spread[:, None, None] * rng.uniform(-1, 1, (n, M, 2))
    speed_scale = rng.uniform(0.2, 2.0, n)
    velocity = speed_scale[:, None] * rng.uniform(-1, 1, (n, 2))
    nb_velocity = speed_scale[:, None, None] * rng.uniform(-1, 1, (n, M, 2))
    radius = rng.uniform(0.1, 0.5, n)
    nb_radius = rng.uniform(0.1, 0.5, (n, M))
    max_speed = rng.uniform(0.2, 2.0, n)
    # Preferred velocities both inside and outside the speed disk.
    angle = rng.uniform(0, 2 * np.pi, n)
    pref_speed = max_speed * rng.uniform(0.0, 2.0, n)
    pref_velocity = pref_speed[:, None] * np.stack([np.cos(angle), np.sin(angle)], -1)
    # 1..9 real neighbours, in random slots.
    n_real = rng.integers(1, M + 1, n)
    ranks = np.argsort(rng.random((n, M)), axis=1)
    nb_mask = ranks < n_real[:, None]
    return dict(
        position=f32(position),
        velocity=f32(velocity),
        radius=f32(radius),
        max_speed=f32(max_speed),
        pref_velocity=f32(pref_velocity),
        nb_position=f32(nb_position),
        nb_velocity=f32(nb_velocity),
        nb_radius=f32(nb_radius),
        nb_mask=nb_mask,
    )


def rvo2_direct(s, params):
    """RVO2 by pyrvo, built here (independent of ``orca.orca_velocities_rvo2``)."""
    out = np.zeros((len(s["position"]), 2))
    nd, mn, th = params.neighbor_dist, params.max_neighbors, params.time_horizon
    for a in range(len(out)):
        sim = pyrvo.RVOSimulator()
        sim.set_time_step(params.time_step)
        sim.add_agent(
            tuple(s["position"][a]),
            nd,
            mn,
            th,
            th,
            float(s["radius"][a]),
            float(s["max_speed"][a]),
            tuple(s["velocity"][a]),
        )
        sim.set_agent_pref_velocity(0, tuple(s["pref_velocity"][a]))
        for m in np.flatnonzero(s["nb_mask"][a]):
            sim.add_agent(
                tuple(s["nb_position"][a, m]),
                nd,
                mn,
                th,
                th,
                float(s["nb_radius"][a, m]),
                1.0,
                tuple(s["nb_velocity"][a, m]),
            )
        sim.do_step()
        out[a] = sim.get_agent_velocity(0).to_tuple()
    return out


@pytest.fixture(scope="module")
def agreement():
    rng = np.random.default_rng(20240601)
    ours, ref, feas, overlap, beyond, capped = [], [], [], [], [], []
    for k, (dt, nd, mn, th) in enumerate(CONFIGS):
        params = orca.OrcaParams(time_step=dt, neighbor_dist=nd, max_neighbors=mn, time_horizon=th)
        s = random_scenes(rng, SCENES_PER_CONFIG)
        new, feasible = orca.orca_velocities(**s, params=params)
        # Alternate between the library's reference backend and pyrvo driven directly.
        r = orca.orca_velocities_rvo2(**s, params=params) if k % 2 else rvo2_direct(s, params)
        ours.append(new)
        ref.append(r)
        feas.append(feasible)
        d = np.linalg.norm(s["nb_position"] - s["position"][:, None], axis=-1)
        real = s["nb_mask"]
        overlap.append(np.any(real & (d < s["radius"][:, None] + s["nb_radius"]), axis=1))
        beyond.append(np.any(real & (d >= nd), axis=1))
        capped.append(real.sum(1) > mn)
    cat = np.concatenate
    return dict(
        ours=cat(ours), ref=cat(ref), feasible=cat(feas), overlap=cat(overlap), beyond=cat(beyond), capped=cat(capped)
    )


def test_scene_mix_covers_the_cases(agreement):
    n = len(agreement["feasible"])
    assert n >= 3000
    # Each kind of scene is present in quantity, else the agreement below proves little.
    assert agreement["overlap"].sum() > 300
    assert agreement["beyond"].sum() > 300
    assert agreement["capped"].sum() > 300
    assert (~agreement["feasible"]).sum() > 100
    assert agreement["feasible"].sum() > 1000


def test_matches_rvo2_where_feasible(agreement):
    err = np.abs(agreement["ours"] - agreement["ref"]).max(axis=1)
    feasible = agreement["feasible"]
    bad = np.flatnonzero(feasible & (err > TOL))
    print(
        f"\nORCA vs RVO2: {feasible.sum()} feasible scenes of {len(err)}, max |diff| {err[feasible].max():.2e}, "
        f"{len(bad)} beyond {TOL}"
    )
    assert len(bad) == 0, f"scenes {bad[:10]} differ from RVO2 by {err[bad[:10]]}"


def test_matches_rvo2_mostly_where_infeasible(agreement):
    err = np.abs(agreement["ours"] - agreement["ref"]).max(axis=1)
    infeasible = ~agreement["feasible"]
    frac = np.mean(err[infeasible] <= TOL)
    print(
        f"\nORCA vs RVO2: {infeasible.sum()} infeasible (linearProgram3) scenes, "
        f"{frac:.4f} within {TOL}, median |diff| {np.median(err[infeasible]):.2e}"
    )
    assert frac >= 0.9


# ---------------------------------------------------------------- hand-built scenes

PARAMS = orca.OrcaParams()


def solve(position, velocity, radius, max_speed, pref, nb_position, nb_velocity, nb_radius, params=PARAMS):
    nb_position = np.asarray(nb_position, float).reshape(len(position), -1, 2)
    return orca.orca_velocities(
        np.asarray(position, float),
        np.asarray(velocity, float),
        np.asarray(radius, float),
        np.asarray(max_speed, float),
        np.asarray(pref, float),
        nb_position,
        np.asarray(nb_velocity, float).reshape(nb_position.shape),
        np.asarray(nb_radius, float).reshape(nb_position.shape[:2]),
        np.ones(nb_position.shape[:2], dtype=bool),
        params,
    )


def test_lone_agent_takes_its_preferred_velocity_clipped():
    pref = np.array([[0.3, -0.4], [3.0, 4.0], [0.0, 0.0]])  # inside, outside (norm 5), zero
    new, feasible = orca.orca_velocities(
        np.zeros((3, 2)),
        np.ones((3, 2)),
        np.full(3, 0.3),
        np.full(3, 1.0),
        pref,
        np.zeros((3, 0, 2)),
        np.zeros((3, 0, 2)),
        np.zeros((3, 0)),
        np.zeros((3, 0), bool),
        PARAMS,
    )
    np.testing.assert_allclose(new, [[0.3, -0.4], [0.6, 0.8], [0.0, 0.0]], atol=1e-12)
    assert feasible.all()
    # A neighbour masked out, or beyond neighbor_dist, is no neighbour.
    for mask, pos in [(False, [1.0, 0.0]), (True, [20.0, 0.0])]:
        new, _ = orca.orca_velocities(
            np.zeros((1, 2)),
            np.zeros((1, 2)),
            [0.3],
            [1.0],
            [[1.0, 0.0]],
            np.array([[pos]]),
            np.array([[[-1.0, 0.0]]]),
            np.array([[0.3]]),
            np.array([[mask]]),
            PARAMS,
        )
        np.testing.assert_allclose(new, [[1.0, 0.0]], atol=1e-12)


def test_head_on_agents_deviate_and_respect_half_plane():
    # Two agents 4 m apart on the x axis, walking at each other; slight y offset breaks symmetry.
    pos = np.array([[-2.0, 0.0], [2.0, 0.05]])
    vel = np.array([[1.0, 0.0], [-1.0, 0.0]])
    new, feasible = solve(pos, vel, [0.3, 0.3], [1.0, 1.0], vel, pos[::-1], vel[::-1], [0.3, 0.3])
    assert feasible.all()
    # Each deviates sideways from its preferred velocity, in opposite y directions (reciprocal).
    assert np.all(np.abs(new[:, 1]) > 1e-3)
    assert np.sign(new[0, 1]) == -np.sign(new[1, 1])
    assert np.all(np.linalg.norm(new - vel, axis=1) > 1e-3)
    # Each result lies in its own ORCA half-plane: det(direction, point - v) <= 0.
    direction, point, active = orca.orca_lines(
        pos,
        vel,
        np.array([0.3, 0.3]),
        pos[::-1, None],
        vel[::-1, None],
        np.full((2, 1), 0.3),
        np.ones((2, 1), bool),
        PARAMS,
    )
    assert active.all()
    det = direction[:, 0, 0] * (point[:, 0, 1] - new[:, 1]) - direction[:, 0, 1] * (point[:, 0, 0] - new[:, 0])
    assert np.all(det <= 1e-9)
    # Reciprocity: the relative velocity leaves the truncated velocity obstacle, so
    # the two keep apart for the whole time horizon if both keep their new velocities.
    rel_p, rel_v = pos[1] - pos[0], new[1] - new[0]
    t = np.linspace(0, PARAMS.time_horizon, 2001)
    gap = np.linalg.norm(rel_p[None] + t[:, None] * rel_v[None], axis=1)
    assert gap.min() >= 0.6 - 1e-6


def test_output_never_exceeds_max_speed():
    rng = np.random.default_rng(7)
    s = random_scenes(rng, 2000)
    for params in (PARAMS, orca.OrcaParams(0.25, 10.0, 2, 5.0)):
        new, feasible = orca.orca_velocities(**s, params=params)
        assert (~feasible).any() and feasible.any()  # both solver paths are exercised
        speed = np.linalg.norm(new, axis=1)
        assert np.all(speed <= s["max_speed"] + 1e-9), (speed - s["max_speed"]).max()
