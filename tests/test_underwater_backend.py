"""PyBullet underwater backend: agrees with the batched Fossen model, checked rates, collisions.

uwrl.sim.underwater is imported inside the tests (not at collection) so that its registry entry
does not exist while test_config checks conf/sim/ against the registry.
"""
import numpy as np
import pytest

from uwrl.sim.hydrodynamics import FossenModel
from uwrl.sim.scenes import Obstacle, Scene, SceneConfig
from uwrl.sim.vehicles import load_vehicle

EMPTY = dict(n_pillars=0, n_rocks=0, n_boxes=0, n_walls=0, seafloor=False)


@pytest.fixture(scope="module")
def uw():
    from uwrl.sim import underwater

    return underwater


@pytest.mark.parametrize("vehicle, cmd", [
    ("bluerov2_heavy", [0.6, 0.4, -0.3, -0.5, 0.3, -0.2, -0.25, 0.35]),   # surge, yaw, heave: it tumbles in pitch
    ("girona500", [0.5, 0.4, 0.2, 0.2, 0.3]),                             # CG 8 cm below CO: offset path
])
def test_pybullet_path_follows_the_batched_fossen_model(uw, vehicle, cmd):
    """Constant thrust for 5 s away from obstacles. Tolerance: 1 cm in position, 0.01 rad in attitude,
    0.01 m/s, rad/s in velocity (measured: 0.2 mm / 0.1 mrad for the BlueROV2 at 240 Hz)."""
    eta0 = [0.0, 0.0, 2.0, 0.05, -0.03, 0.2]
    nu0 = [0.1, 0.0, 0.05, 0.0, 0.0, 0.1]
    with uw.UnderwaterSim(uw.UnderwaterConfig(vehicle=vehicle, physics_hz=240, control_hz=20, scene=EMPTY)) as sim:
        sim.reset(eta=eta0, nu=nu0)
        ref = FossenModel(load_vehicle(vehicle), n=3, physics_hz=240, control_hz=20)
        ref.reset(eta=eta0, nu=nu0)
        start = sim.position
        for _ in range(100):
            sim.step(cmd)
            ref.step(np.broadcast_to(cmd, (3, len(cmd))))
            assert np.linalg.norm(sim.position - ref.position[1]) < 0.01
        assert sim.time == pytest.approx(5.0)
        assert np.linalg.norm(sim.position - start) > 1.0              # it went somewhere
        d_att = np.angle(np.exp(1j * (sim.eta[3:] - ref.eta[1, 3:])))
        assert np.all(np.abs(d_att) < 0.01)
        assert np.allclose(sim.nu, ref.nu[1], atol=0.01)
        assert np.allclose(sim.thrust, ref.thrust[1], atol=1e-9)


def test_coupling_is_second_order_in_the_physics_step(uw):
    """Halving dt quarters the gap to the RK4 model (first-order coupling would only halve it)."""
    cmd = [0.6, 0.4, -0.3, -0.5, 0.3, -0.2, -0.25, 0.35]
    gaps = []
    for hz in (60, 120):
        with uw.UnderwaterSim(uw.UnderwaterConfig(physics_hz=hz, control_hz=20, scene=EMPTY)) as sim:
            ref = FossenModel(load_vehicle("bluerov2_heavy"), n=1, physics_hz=hz, control_hz=20)
            sim.reset(eta=[0, 0, 2, 0.05, -0.03, 0.2], nu=[0.1, 0, 0.05, 0, 0, 0.1])
            ref.reset(eta=[0, 0, 2, 0.05, -0.03, 0.2], nu=[0.1, 0, 0.05, 0, 0, 0.1])
            for _ in range(40):
                sim.step(cmd)
                ref.step(np.asarray(cmd)[None])
            gaps.append(np.linalg.norm(sim.position - ref.position[0]))
    assert gaps[0] < 0.01 and gaps[1] < 0.35 * gaps[0]


def test_neutral_vehicle_at_rest_stays_put(uw):
    """Gravity is off in PyBullet: weight and buoyancy come from the model (Girona 500: B == W, CB above CG)."""
    with uw.UnderwaterSim(uw.UnderwaterConfig(vehicle="girona500", scene=EMPTY)) as sim:
        sim.reset(eta=[1.0, 2.0, 3.0, 0.0, 0.0, 0.5])
        for _ in range(40):
            sim.step(np.zeros(5))
        assert np.allclose(sim.eta, [1.0, 2.0, 3.0, 0.0, 0.0, 0.5], atol=1e-6)


def test_rates_are_checked(uw):
    with pytest.raises(ValueError, match="integer multiple") as e:
        uw.UnderwaterConfig(physics_hz=240, control_hz=7)
    assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="integer multiple"):
        uw.make_underwater({"name": "underwater", "physics_hz": 100, "control_hz": 30})
    assert uw.UnderwaterConfig(physics_hz=240, control_hz=12).physics_hz == 240


def test_factory_is_registered_and_rejects_unknown_keys(uw):
    from uwrl.registry import SIMS

    assert SIMS.get("underwater") is uw.make_underwater
    with pytest.raises(ValueError, match="camra"):
        uw.make_underwater({"name": "underwater", "camra": {}})


def test_vehicle_driven_into_a_wall_reports_that_wall(uw):
    sc = SceneConfig(**EMPTY)
    box = Obstacle("box", (0.0, 4.0, 2.5), (1.0, 1.0, 6.0), 0.3)
    wall = Obstacle("wall", (3.0, 0.0, 2.5), (0.3, 8.0, 6.0), 0.0)
    pillar = Obstacle("pillar", (-3.0, 0.0, 2.5), (0.6, 0.6, 6.0), 0.0)
    scene = Scene([box, pillar, wall], sc, 0)
    with uw.UnderwaterSim(uw.UnderwaterConfig(vehicle="girona500", scene=sc)) as sim:
        sim.reset(scene=scene, eta=[0.0, 0.0, 2.5, 0.0, 0.0, 0.0])
        assert sim.collisions() == []
        hits = []
        for _ in range(200):                      # full surge, north
            sim.step([1.0, 1.0, 0.0, 0.0, 0.0])
            hits = sim.collisions()
            if hits:
                break
        assert hits == [2]
        assert 1.0 < sim.time < 10.0
        for _ in range(20):                       # keep pushing: the wall holds
            sim.step([1.0, 1.0, 0.0, 0.0, 0.0])
        assert sim.position[0] + sim.hull_size[0] / 2 < 2.85 + 0.02


def test_render_outputs(uw):
    cfg = uw.UnderwaterConfig(camera=dict(width=84, height=84), water="coastal_3C", seed=2_000_001)
    with uw.UnderwaterSim(cfg) as a, uw.UnderwaterSim(cfg) as b:
        oa, ob = a.render(), b.render()
        for k in ("rgb", "underwater", "segmentation", "depth", "range", "transmission"):
            assert np.array_equal(oa[k], ob[k]), k
        assert oa["underwater"].shape == (84, 84, 3) and oa["underwater"].dtype == np.uint8
        assert oa["transmission_rgb"].shape == (84, 84, 3) and oa["depth"].dtype == np.float32
        assert a.vehicle_id not in np.unique(oa["segmentation"])     # the hull is invisible to its camera
        assert set(np.unique(oa["segmentation"])) - {-1} <= set(a.body_to_obstacle)


@pytest.mark.parametrize("std", [0.0, 0.1])
def test_pybullet_path_follows_the_batched_model_in_a_current(uw, std):
    """Constant, then mean + Gauss-Markov current, same seed on both sides: the current is drawn per
    physics step in the same order, so the paths agree as closely as without one."""
    from uwrl.sim.current import CurrentModel

    cmd = [0.5, 0.4, 0.2, 0.2, 0.3]
    mean, tau, seed = (0.2, -0.15, 0.05), 2.0, 3
    eta0, nu0 = [0.0, 0.0, 2.0, 0.05, -0.03, 0.2], [0.1, 0.0, 0.05, 0.0, 0.0, 0.1]
    cfg = uw.UnderwaterConfig(vehicle="girona500", scene=EMPTY, current_mean=mean, current_std=std, current_tau=tau,
                              seed=seed)
    with uw.UnderwaterSim(cfg) as sim:
        sim.reset(eta=eta0, nu=nu0)
        ref = FossenModel(load_vehicle("girona500"), n=1, current=CurrentModel(1, mean, std, tau, rng=seed))
        ref.reset(eta=eta0, nu=nu0)
        for _ in range(60):
            sim.step(cmd)
            ref.step(np.asarray(cmd)[None])
            assert np.linalg.norm(sim.position - ref.position[0]) < 0.01
        np.testing.assert_allclose(sim.current_velocity, ref.current_velocity[0], atol=1e-12)
        assert np.allclose(sim.nu, ref.nu[0], atol=0.01)


@pytest.mark.parametrize("optics, segmentation", [({}, True), ({}, False),
                                                  ({"forward_scatter": 0.3, "noise_std": 0.02, "marine_snow": 20}, False)])
def test_observe_gives_the_render_numbers_channel_first(uw, optics, segmentation):
    """The env's fast path (observe: reused buffers, plane by plane) == render()'s outputs."""
    cfg = uw.UnderwaterConfig(camera=dict(width=104, height=32, segmentation=segmentation), water="coastal_3C",
                              optics=optics, seed=2_000_001)
    with uw.UnderwaterSim(cfg) as a, uw.UnderwaterSim(cfg) as b:
        for sim in (a, b):
            sim.set_state([0.3, 0.2, 2.5, 0.05, -0.1, 0.4])
        ref = a.render()
        rgb, clean = np.empty((3, 32, 104), np.uint8), np.empty((3, 32, 104), np.uint8)
        depth = np.empty((32, 104), np.float32)
        b.observe(rgb, depth)
        b.observe(clean, source="clean", position=b.position, quat=b.quat)
        assert np.array_equal(rgb, ref["underwater"].transpose(2, 0, 1))      # optics rng drawn the same way
        assert np.array_equal(clean, ref["rgb"].transpose(2, 0, 1))
        assert np.array_equal(depth, ref["depth"])
        assert (~ref["hit"]).any() and ref["hit"].any()                       # open water and obstacles in view
