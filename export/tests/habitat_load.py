#!/usr/bin/env python3
"""habitat-lab's own loader, ObjectNavDatasetV1.from_json, on every split and
content file of our datasets (and of the real HM3D v2 val_mini fixture, which
shows this harness loads what habitat loads).

    python3 export/tests/habitat_load.py DATASET_DIR [DATASET_DIR ...]

Needs (in a virtual environment: habitat-lab pins numpy 1.26.4):
pip install --no-deps habitat-lab==0.3.320250127, plus attrs numpy==1.26.4
numpy-quaternion gym==0.22.0 omegaconf hydra-core pillow imageio scipy numba
tqdm "opencv-python-headless<4.11". habitat-sim and magnum are not
installable here; the dataset code only names them, so they are stand-ins.
habitat.config's structured configs do not import on Python 3.11 (mutable
dataclass defaults); the dataset code needs only `read_write` from it.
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

from habitat.datasets.object_nav.object_nav_dataset import ObjectNavDatasetV1  # noqa: E402

failed = 0
for top in sys.argv[1:]:
    files = sorted(glob.glob(os.path.join(top, "**", "*.json.gz"), recursive=True))
    if not files:
        print(f"{top}: no .json.gz files")
        failed += 1
    for f in files:
        ds = ObjectNavDatasetV1()
        try:
            with gzip.open(f, "rt") as fh:
                ds.from_json(fh.read())
        except Exception as e:  # the loader's verdict, whatever it raises
            print(f"FAIL {f}: {type(e).__name__}: {e}")
            failed += 1
            continue
        goals = sum(len(v) for v in ds.goals_by_category.values())
        for ep in ds.episodes:
            assert ep.goals, f"{f}: episode {ep.episode_id} without goals"
            assert len(ep.start_position) == 3 and len(ep.start_rotation) == 4
        print(f"ok {f}: {len(ds.episodes)} episodes, {goals} goals")
sys.exit(1 if failed else 0)
