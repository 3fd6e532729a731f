"""The built-in components: importing this module fills the registries (uwrl.registry), each
entry declared by the module that defines it. The config schemas (uwrl.config) and the builders
(uwrl.build) import it; a component of one's own is a module that registers itself, imported
before composing (see docs/extending.md)."""
import uwrl.algos  # noqa: F401
import uwrl.data.underwater  # noqa: F401
import uwrl.data.quadrotor  # noqa: F401
import uwrl.envs  # noqa: F401
import uwrl.perception  # noqa: F401
import uwrl.recording.writer  # noqa: F401
import uwrl.sim  # noqa: F401
import uwrl.train.distill  # noqa: F401
import uwrl.train.loop  # noqa: F401
import uwrl.train.offpolicy  # noqa: F401
import uwrl.train.onpolicy  # noqa: F401
import uwrl.train.perception  # noqa: F401
