"""perception=wpnet (seed 003's waypoint regressor, uwrl/perception/models/wpnet.py) and algo=wpnet
(its closed loop, uwrl/algos/wpnet_policy.py): Table 1's layer sizes, the unit quaternion, Eq. 5's
summed loss, frame stacks, and the one-line errors of an input that does not fit."""
import gymnasium as gym
import numpy as np
import pytest
import torch

from uwrl.perception.models import MODELS


def _net(**kw):
    cls = MODELS["wpnet"]
    return cls(cls.settings_cls(**kw))


def _hand_count(cin: int, flat: int) -> int:
    """Parameters of one branch per Table 1 (weights + biases), plus the other head."""
    convs = (cin * 16 * 9 + 16) + (16 * 32 * 9 + 32) + (32 * 64 * 9 + 64)
    linears = (flat * 500 + 500) + (500 * 100 + 100) + (100 * 20 + 20)
    return convs + linears


@pytest.mark.parametrize("kind, cin", [("depth", 1), ("rgbd", 4)])
def test_layer_sizes_follow_table_1(kind, cin):
    # 64x48: 48 -> 46 -> 23 -> 21 -> 10 -> 8 -> 4 rows, 64 -> 62 -> 31 -> 29 -> 14 -> 12 -> 6 columns
    net = _net(input=kind, height=48, width=64)
    flat = 64 * 4 * 6
    want = 2 * _hand_count(cin, flat) + (20 * 3 + 3) + (20 * 4 + 4)
    assert net.num_parameters() == want
    # the seed's 73600 = 64 x 25 x 46 is a 384x216 input's
    seed = _net(input="depth", height=216, width=384)
    assert [m.in_features for m in seed.xyz if isinstance(m, torch.nn.Linear)] == [73600, 500, 100, 20]
    assert seed.quat[0].in_channels == 1 and seed.quat[-1].out_features == 4 and seed.xyz[-1].out_features == 3


def test_frame_stack_input_has_twelve_channels():
    net = _net(input="rgbd_fs", frames=3, height=48, width=64)
    assert net.xyz[0].in_channels == 12
    x = net.assemble(torch.rand(2, 3, 3, 48, 64), torch.full((2, 3, 1, 48, 64), 10.0))
    assert x.shape == (2, 12, 48, 64)
    assert torch.allclose(x[:, 3::4], torch.full((2, 3, 48, 64), 0.5))   # depth / max_depth 20 m, per frame


def test_output_quaternion_has_unit_norm():
    torch.manual_seed(0)
    net = _net(input="rgbd", height=48, width=64).eval()
    out = net(torch.rand(5, 4, 48, 64) * 3)
    assert out.shape == (5, 7)
    assert torch.allclose(out[:, 3:].norm(dim=1), torch.ones(5), atol=1e-6)


def test_loss_is_the_sum_of_the_two_branch_mses():
    net = _net(input="depth", height=48, width=64).eval()
    with torch.no_grad():                        # constant heads: xyz (1, 2, 3), quaternion (0, 0, 0, 2) -> (0, 0, 0, 1)
        for head, bias in ((net.xyz[-1], [1.0, 2.0, 3.0]), (net.quat[-1], [0.0, 0.0, 0.0, 2.0])):
            head.weight.zero_()
            head.bias.copy_(torch.tensor(bias))
    label = torch.tensor([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], [1.0, 2.0, 3.0, 0.0, 0.0, 1.0, 0.0]])
    loss, parts = net.compute_loss(torch.rand(2, 1, 48, 64), label)
    mse_xyz = (1 + 4 + 9) / 6                    # first row misses by (1, 2, 3), the second not at all
    mse_quat = (1 + 1) / 8                       # the second row's (0, 0, 1, 0) against (0, 0, 0, 1)
    assert parts["mse_xyz"] == pytest.approx(mse_xyz) and parts["mse_quat"] == pytest.approx(mse_quat)
    assert float(loss) == pytest.approx(mse_xyz + mse_quat)


def test_input_of_another_channel_count_is_a_one_line_error():
    net = _net(input="rgbd", height=48, width=64)
    with pytest.raises(ValueError) as e:
        net(torch.rand(1, 1, 48, 64))
    msg = str(e.value)
    assert "\n" not in msg and "takes 4 channels" in msg and "gives 1" in msg and "fix:" in msg


class _Frames:
    """A frame dataset's index (file, sequence, frame) and samples whose rgb is the item's number."""

    def __init__(self, frames):
        self.items = [(0, {"sequence": s, "frame": f}) for s, f in frames]

    def __len__(self):
        return len(self.items)

    def __getitem__(self, i):
        v = float(i)
        return {"rgb": torch.full((3, 2, 2), v), "depth": torch.full((1, 2, 2), v), "hit": torch.ones(1, 2, 2, dtype=torch.bool),
                "label": torch.zeros(7)}


def test_frame_stacks_go_back_in_the_sequence_and_repeat_the_oldest_at_its_start():
    from uwrl.perception.models.wpnet import FrameStack

    ds = _Frames([(0, 0), (0, 1), (0, 2), (0, 3), (0, 4), (1, 0), (1, 1), (1, 2)])
    st = FrameStack(ds, frames=3, gap=2)
    assert st[4]["rgb_stack"][:, 0, 0, 0].tolist() == [0, 2, 4]     # frames 0, 2, 4 of sequence 0
    assert st[3]["rgb_stack"][:, 0, 0, 0].tolist() == [1, 1, 3]     # frame -1 does not exist: frame 1 again
    assert st[7]["rgb_stack"][:, 0, 0, 0].tolist() == [5, 5, 7]     # never a frame of another sequence
    assert st[2]["depth_stack"].shape == (3, 1, 2, 2) and st[2]["label"].shape == (7,)


def test_the_wpnet_is_no_map_for_the_observation_path():
    from uwrl.perception.builders import build_perception

    with pytest.raises(ValueError, match="not a map for the observation path.*fix: algo=wpnet"):
        build_perception({"name": "wpnet", "checkpoint": "x.pt"})


class _Core:
    """What the policy reads of a quad_waypoint core."""
    waypoint_mode = True

    def __init__(self, keys, n=2, h=48, w=64):
        shapes = {"rgb": (3, h, w), "depth": (1, h, w)}
        self.observation_space = gym.spaces.Dict({k: gym.spaces.Box(0, 255, shapes[k], np.float32) for k in keys})
        self.resets = np.zeros(n, np.int64)
        self.n = n

        class S:
            max_waypoint = 3.0
        self.s = S()


def _policy(tmp_path, **kw):
    from omegaconf import OmegaConf

    from uwrl.algos.wpnet_policy import WPNetPolicy
    from uwrl.perception.checkpoint import save_checkpoint

    torch.manual_seed(0)
    path = save_checkpoint(tmp_path / "wpnet.pt", _net(height=48, width=64, **kw))
    cfg = OmegaConf.create({"checkpoint": str(path), "depth_key": "depth", "rgb_key": "rgb", "frame_gap": 1})
    return WPNetPolicy(cfg)


def test_policy_refuses_an_observation_without_the_net_s_input(tmp_path):
    pol = _policy(tmp_path, input="rgbd")
    with pytest.raises(ValueError) as e:
        pol.attach_core(_Core(["depth"]))
    assert "\n" not in str(e.value) and "input=rgbd" in str(e.value) and "reads rgb" in str(e.value)


def test_policy_actions_are_valid_waypoints_and_stacks_restart_with_an_episode(tmp_path):
    pol = _policy(tmp_path, input="rgbd_fs", frames=3)
    core = _Core(["rgb", "depth"])
    pol.attach_core(core)
    obs = lambda v: {"rgb": torch.full((2, 3, 48, 64), v, dtype=torch.uint8), "depth": torch.full((2, 1, 48, 64), 2.0)}  # noqa: E731
    a, _ = pol.act_greedy(obs(10))
    assert a.shape == (2, 7) and (a[:, :3].norm(dim=1) <= 3.0 + 1e-6).all()
    assert torch.allclose(a[:, 3:].norm(dim=1), torch.ones(2), atol=1e-6)
    pol.act_greedy(obs(20))
    core.resets[1] += 1                          # env 1 begins a new episode: its stack is its first frame thrice
    pol.act_greedy(obs(30))
    stack = torch.cat(pol._stack, 1)[:, 0::4, 0, 0] * 255
    assert stack[0].round().tolist() == [10, 20, 30] and stack[1].round().tolist() == [30, 30, 30]


def test_predicted_depth_replaces_the_frames_depth(tmp_path):
    from conftest import tiny_perception_checkpoint
    from uwrl.train.perception import PredictedDepth

    class Frames32(_Frames):
        def __getitem__(self, i):
            return {"rgb": torch.rand(3, 32, 40), "depth": torch.full((1, 32, 40), 7.0),
                    "hit": torch.zeros(1, 32, 40, dtype=torch.bool), "label": torch.zeros(7)}

    ds = PredictedDepth(Frames32([(0, 0), (0, 1)]), tiny_perception_checkpoint("supervised_depth", tmp_path), 20.0)
    s = ds[1]
    assert s["depth"].shape == (1, 32, 40) and s["hit"].all() and (s["depth_gt"] == 7.0).all()
    assert 0.0 <= float(s["depth"].min()) and float(s["depth"].max()) <= 20.0 and not torch.equal(s["depth"], s["depth_gt"])
    assert len(ds) == 2 and ds.items[1][1]["frame"] == 1                 # the frame index reads through
    with pytest.raises(ValueError, match="depth_source=predicted needs the depth model"):
        MODELS["wpnet"].settings_cls(depth_source="predicted")


def test_a_missing_policy_checkpoint_names_algo_checkpoint(tmp_path):
    from omegaconf import OmegaConf

    from uwrl.algos.wpnet_policy import WPNetPolicy

    cfg = OmegaConf.create({"checkpoint": str(tmp_path / "none.pt"), "depth_key": "depth", "rgb_key": "rgb", "frame_gap": 1})
    with pytest.raises(ValueError) as e:
        WPNetPolicy(cfg)
    assert "\n" not in str(e.value) and "algo.checkpoint=" in str(e.value) and "perception.checkpoint" not in str(e.value)
