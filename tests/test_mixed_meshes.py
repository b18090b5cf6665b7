"""One batch of worlds mixing mesh and primitive objects (docs/meshes.md): an inactive mesh geom
shows a tiny tetrahedron (batched geom_dataid), so it makes no contacts of its own."""

from __future__ import annotations

import numpy as np
import pytest
from stand_ins import assert_contacts_only_where_active

from warpcatch.sim.simulator import SimConfig, Simulator

N = 8
OBJECTS = ("cylinder0", "mug", "ball")  # a primitive, an 8-hull mesh, a primitive


@pytest.fixture(scope="module")
def sim():
    return Simulator(SimConfig(nworld=N, objects=OBJECTS, robot=False, seed=5, on_overflow="reset"))


def test_mixed_batch_picks_each_worlds_mesh(sim):
    sc = sim.scene
    assert sc.inactive_mesh >= 0
    variants = np.array([0, 1, 2, 1, 0, 1, 2, 1])
    sim.reset(variants=variants)
    did = sim.m.geom_dataid.numpy()
    mug_geoms = sc.variant_geoms[1]
    for w, v in enumerate(variants):
        for g in mug_geoms:
            assert did[w, g] == (sc.mjm.geom_dataid[g] if v == 1 else sc.inactive_mesh)


def test_inactive_meshes_make_no_contacts(sim):
    """Pinned upright at heights where exactly one variant reaches into the floor: a world has
    contacts exactly when its active object does, whatever the inactive (mesh or primitive)
    variants would reach."""
    from warpcatch.assets.objects import load_catalog

    cat = load_catalog()
    depth = {n: -float(cat[n].bounds()[0][2]) for n in OBJECTS}  # lowest point below the com, upright
    # heights: 5 mm below each variant's lowest point (it touches), the others clear or not
    heights = [depth[n] - 0.005 for n in OBJECTS]
    variants = np.array([0, 1, 2, 0, 1, 2, 1, 1])
    zs = np.array([heights[k] for k in (1, 0, 0, 2, 2, 1, 1, 0)])
    touches = np.array([zs[w] < depth[OBJECTS[v]] for w, v in enumerate(variants)])
    assert touches.any() and (~touches).any()
    th = {"pos": np.array([[1.5, -0.4 + 0.1 * i, zs[i]] for i in range(N)]),
          "quat": np.tile([1.0, 0.0, 0.0, 0.0], (N, 1)), "linvel": np.zeros((N, 3)), "angvel": np.zeros((N, 3))}
    # and no contact of any geom at all in the worlds where only an inactive variant would touch
    assert_contacts_only_where_active(sim, th, variants, touches)


def test_a_dropped_mesh_rests_as_in_its_own_scene(sim):
    """The mug dropped in the mixed batch comes to rest where it rests in a scene of its own."""
    th = {"pos": np.tile([1.5, 0.0, 0.3], (N, 1)), "quat": np.tile([1.0, 0.0, 0.0, 0.0], (N, 1)),
          "linvel": np.zeros((N, 3)), "angvel": np.zeros((N, 3))}
    alone = Simulator(SimConfig(nworld=2, objects=("mug",), robot=False, seed=5, on_overflow="reset"))
    th2 = {k: v[:2] for k, v in th.items()}
    sim.reset(throws=th, variants=np.array([1, 0, 1, 2, 1, 0, 1, 2]))
    alone.reset(throws=th2)
    for _ in range(40):  # 0.8 s
        sim.step()
        alone.step()
    z_mixed = sim.views["obj_pos"][[0, 2, 4, 6], 2]
    z_alone = alone.views["obj_pos"][0, 2]
    assert z_alone < 0.1  # it fell and rests
    assert np.allclose(z_mixed, z_alone, atol=2e-3), (z_mixed, z_alone)
