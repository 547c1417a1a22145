#!/usr/bin/env python3
"""Our recordings replayed through habitat-lab's own code: every MCAP
message validated against its Foxglove JSON schema (jsonschema), images
decoded, and at every step habitat-lab's EpisodicGPSSensor,
EpisodicCompassSensor, Success, SPL and SoftSPL fed the recorded agent
state (and our distance_to_goal: the geodesic is the simulator's) must give
the GPS, compass and measures we recorded, and the last step's must match
the episode rows `hlpo eval --out` wrote.

    python3 hlpo/tests/habitat_measures.py RECORD_DIR/AGENT ROWS.jsonl

Runs in the virtual environment export/tests/habitat_stubs.py describes,
plus `pip install mcap jsonschema`.
"""
import base64, glob, io, json, os, sys
from types import SimpleNamespace as NS

here = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(here, "..", "..", "export", "tests"))
import habitat_stubs  # noqa: E402,F401  (before any habitat module)

import jsonschema  # noqa: E402
import numpy as np  # noqa: E402
import quaternion  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from PIL import Image  # noqa: E402
from habitat.tasks.nav.nav import (  # noqa: E402
    SPL, DistanceToGoal, EpisodicCompassSensor, EpisodicGPSSensor, SoftSPL, Success)

record_dir, rows_file = sys.argv[1], sys.argv[2]
rows = {json.loads(l)["episode_id"] + "@" + json.loads(l)["scene"]: json.loads(l)
        for l in open(rows_file)}


class Sim:
    state = None

    def get_agent_state(self):
        return self.state


def state(pose):
    p, q = pose["position"], pose["orientation"]
    return NS(position=np.array([p["x"], p["y"], p["z"]]),
              rotation=quaternion.quaternion(q["w"], q["x"], q["y"], q["z"]))


checked = 0
for path in sorted(glob.glob(os.path.join(record_dir, "*.mcap"))):
    with open(path, "rb") as f:
        reader = make_reader(f)
        meta = {m.name: m.metadata for m in reader.iter_metadata()}["episode"]
        by_topic = {}
        for schema, channel, message in reader.iter_messages():
            m = json.loads(message.data)
            jsonschema.validate(m, json.loads(schema.data))
            by_topic.setdefault(channel.topic, []).append(m)
    for img in by_topic["/camera/rgb"]:
        Image.open(io.BytesIO(base64.b64decode(img["data"]))).verify()
    for d in by_topic["/camera/depth"]:
        assert len(base64.b64decode(d["data"])) == d["step"] * d["height"], path
    grid = by_topic["/map"][0]
    assert len(base64.b64decode(grid["data"])) % grid["column_count"] == 0
    poses, metrics, actions = by_topic["/agent/pose"], by_topic["/metrics"], by_topic["/action"]
    assert len(poses) == len(metrics) == len(actions) + 1, path
    episode = NS(start_position=json.loads(meta["start_position"]),
                 start_rotation=json.loads(meta["start_rotation"]))
    sim = Sim()
    gps = EpisodicGPSSensor(sim, NS(dimensionality=2))
    compass = EpisodicCompassSensor(sim, NS())
    cfg = NS(success_distance=float(meta["success_distance"]))
    measures = {"success": Success(sim, cfg), "spl": SPL(sim, cfg), "soft_spl": SoftSPL(sim, cfg)}
    dist = NS(value=None)
    task = NS(is_stop_called=False, measurements=NS(
        check_measure_dependencies=lambda *a: None,
        measures={DistanceToGoal.cls_uuid: NS(get_metric=lambda: dist.value),
                  Success.cls_uuid: measures["success"]}))
    for k, (pose, m) in enumerate(zip(poses, metrics)):
        sim.state = state(pose["pose"])
        dist.value = m["distance_to_goal"]
        if k > 0:
            task.is_stop_called = actions[k - 1]["action"] == "stop"
        for name in ("success", "spl", "soft_spl"):  # habitat's dependency order
            if k == 0:
                measures[name].reset_metric(episode=episode, task=task)
            else:
                measures[name].update_metric(episode=episode, task=task)
            assert abs(measures[name].get_metric() - m[name]) < 1e-5, (path, k, name, measures[name].get_metric(), m[name])
        g = gps.get_observation(None, episode)
        c = compass.get_observation(None, episode)
        assert np.allclose(g, m["gps"], atol=1e-5), (path, k, g, m["gps"])
        assert abs(float(c[0]) - m["compass"]) < 1e-5, (path, k, c, m["compass"])
    row = rows[meta["episode_id"] + "@" + os.path.basename(os.path.dirname(meta["scene_id"]))]
    for name in ("success", "spl", "soft_spl"):
        assert abs(row[name] - measures[name].get_metric()) < 1e-5, (path, name)
    checked += 1
assert checked, f"no recordings in {record_dir}"
print(f"habitat-lab's sensors and measures agree on {checked} recorded episodes")
