"""Perception models (plain nn.Modules), registered under their config file's name."""
from uwrl.registry import PERCEPTION


@PERCEPTION.register("none")
def no_perception(cfg, obs_spec=None):
    """Raw observations go straight to the policy."""
    return None


from uwrl.perception import builders  # noqa: E402,F401  (registers geonet, monodepth, supervised_depth, transmission_cnn)
