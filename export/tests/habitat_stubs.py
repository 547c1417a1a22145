"""habitat-lab importable without habitat-sim: stand-ins for habitat_sim and
magnum (not installable here; the dataset, sensor and measure code only
names them), and the habitat package without its __init__ (which builds
every structured config; those do not import on Python 3.11: mutable
dataclass defaults). Import this module before any `habitat.` module.

Needs (in a virtual environment: habitat-lab pins numpy 1.26.4):
pip install --no-deps habitat-lab==0.3.320250127, plus attrs numpy==1.26.4
numpy-quaternion gym==0.22.0 omegaconf hydra-core pillow imageio scipy numba
tqdm "opencv-python-headless<4.11".
"""
import contextlib, glob, gzip, importlib.abc, importlib.machinery, importlib.util, os, sys, types

root = os.path.dirname(importlib.util.find_spec("habitat").origin)


class Anything(type):
    """A stand-in class whose every attribute is another stand-in."""

    def __getattr__(cls, attr):
        return Anything(attr, (), {"__init__": lambda self, *a, **k: None})


STUBBED = ("habitat_sim", "magnum")


class StubFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def find_spec(self, name, path, target=None):
        if name.split(".")[0] in STUBBED:
            return importlib.machinery.ModuleSpec(name, self, is_package=True)
        return None

    def create_module(self, spec):
        m = types.ModuleType(spec.name)
        m.__path__ = []
        m.__getattr__ = lambda attr: Anything(attr, (), {"__init__": lambda self, *a, **k: None})
        return m

    def exec_module(self, module):
        pass


sys.meta_path.insert(0, StubFinder())
# The habitat package without its __init__ (which builds every config).
pkg = types.ModuleType("habitat")
pkg.__path__ = [root]
sys.modules["habitat"] = pkg
cfg = types.ModuleType("habitat.config")
cfg.read_write = contextlib.nullcontext
cfg.__path__ = [os.path.join(root, "config")]
sys.modules["habitat.config"] = cfg
sc = types.ModuleType("habitat.config.default_structured_configs")
sc.__getattr__ = lambda name: type(name, (), {})
sys.modules["habitat.config.default_structured_configs"] = sc

