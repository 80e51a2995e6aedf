"""run.mcap: read back with the mcap reader and a protobuf decoder (the schemas the file carries),
compared value by value with timeseries.csv; deterministic; loaded by Rerun; served live."""

from __future__ import annotations

import asyncio
import json
import math
import re
import shutil
import struct
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from frobot.bridge.mcap_log import quaternion
from frobot.bridge.run import run_inproc
from frobot.bridge.scenario import load

ROOT = Path(__file__).resolve().parents[1]
FROBOT = [sys.executable, "-m", "frobot.bridge.cli"]
FIGURE8 = ROOT / "tests" / "data" / "mcap_figure8.yaml"


ROLE_TOPICS = {
    "/plant/outputs",
    "/plant/inputs",
    "/motor/inputs",
    "/motor/commands",
    "/speed/inputs",
    "/speed/commands",
    "/steering/inputs",
    "/steering/commands",
    "/setpoints",
}


def compare_with_csv(topics: dict[str, list[tuple[int, dict]]], csv: np.ndarray) -> set[str]:
    """Every column of timeseries.csv found in the channels' messages (field -> value, arrays as
    lists: ccd_0 .. ccd_127 in the field ccd) at every row's time, bit for bit (the CSV's 17
    digits read back exactly). Returns the columns seen."""
    times_ns = [int(round(t * 1e9)) for t in csv["time"]]
    for topic, messages in topics.items():
        assert [t for t, _ in messages] == times_ns, topic
    seen = set()
    for col in csv.dtype.names[1:]:
        m = re.fullmatch(r"(.+)_(\d+)", col)
        for topic, messages in topics.items():
            fields = messages[0][1]
            if col in fields:
                got = [msg[col] for _, msg in messages]
            elif (
                m
                and isinstance(fields.get(m.group(1)), (list, Sequence))
                and not isinstance(fields.get(m.group(1)), str)
            ):
                got = [msg[m.group(1)][int(m.group(2))] for _, msg in messages]
            else:
                continue
            seen.add(col)
            assert np.array_equal(np.array(got, dtype=float), csv[col]), (topic, col)
        assert col in seen, f"column {col} in no channel"
    return seen


def read(path: Path):
    """(header, summary, {topic: [(log_time, decoded message)]}, {name: attachment})"""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        topics: dict[str, list] = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            assert channel.message_encoding == "protobuf" and schema.encoding == "protobuf"
            assert message.publish_time == message.log_time
            topics.setdefault(channel.topic, []).append((message.log_time, decoded))
        attachments = {a.name: a for a in reader.iter_attachments()}
        return reader.get_header(), reader.get_summary(), topics, attachments


@pytest.fixture(scope="module")
def figure8(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("figure8")
    run_inproc(load(FIGURE8), out, quiet=True)
    return out


def test_every_timeseries_value_is_in_the_mcap(figure8):
    header, summary, topics, attachments = read(figure8 / "run.mcap")
    csv = np.genfromtxt(figure8 / "timeseries.csv", delimiter=",", names=True)
    times_ns = [int(round(t * 1e9)) for t in csv["time"]]
    assert ROLE_TOPICS | {"/tf", "/scene", "/log"} == set(topics)
    as_dicts = {
        topic: [(t, {f.name: getattr(msg, f.name) for f in msg.DESCRIPTOR.fields}) for t, msg in topics[topic]]
        for topic in ROLE_TOPICS
    }
    assert "ccd_64" in compare_with_csv(as_dicts, csv)  # an array went through a repeated field
    # the 3D panel's pose: world -> body from x, y, psi
    tf = topics["/tf"]
    assert [t for t, _ in tf] == times_ns
    for (t, msg), x, y, psi in zip(tf, csv["x"], csv["y"], csv["psi"]):
        assert (msg.parent_frame_id, msg.child_frame_id) == ("world", "body")
        assert msg.timestamp.seconds * 10**9 + msg.timestamp.nanos == t
        assert (msg.translation.x, msg.translation.y) == (x, y)
        q = quaternion(0.0, 0.0, psi)
        assert (msg.rotation.x, msg.rotation.y, msg.rotation.z, msg.rotation.w) == pytest.approx(q, abs=1e-15)
    # the scene: the figure-8 track (|y| = |x| sqrt(1 - (x/a)^2)) at t = 0, the robot at every row
    first = topics["/scene"][0][1]
    ids = {e.id: e for e in first.entities}
    assert set(ids) == {"track", "robot"}
    track = ids["track"].lines[0].points
    a = load(FIGURE8).plant["track_size"]
    assert len(track) > 100 and all(
        abs(abs(p.y) - abs(p.x) * math.sqrt(max(0.0, 1 - (p.x / a) ** 2))) < 1e-9 for p in track
    )
    assert ids["robot"].frame_id == "body" and len(ids["robot"].lines) == 2  # the two legs
    # the verdicts, and the attachments
    logs = [msg for _, msg in topics["/log"]]
    s = json.loads((figure8 / "summary.json").read_text())
    assert [m.message.split(" ")[0] for m in logs[:-1]] == ["PASS" if c["passed"] else "FAIL" for c in s["checks"]]
    assert logs[-1].name == "verdict"
    assert attachments["mcap_figure8.yaml"].data == FIGURE8.read_bytes()
    assert "scenario_as_run.yaml" not in attachments  # no overrides
    assert attachments["summary.json"].data == (figure8 / "summary.json").read_bytes()
    assert summary.statistics.message_start_time == 0
    assert summary.statistics.message_end_time == times_ns[-1]


def _until_summary(path: Path) -> bytes:
    """The file's bytes before the summary.json attachment: all of its data but that one."""
    with open(path, "rb") as f:
        index = {i.name: i for i in make_reader(f).get_summary().attachment_indexes}
    data = path.read_bytes()
    cut = index["summary.json"].offset
    assert cut + index["summary.json"].length > 0.9 * len(data) - 10_000  # the attachment ends the data
    return data[:cut]


def _deterministic(summary_path: Path) -> dict:
    s = json.loads(summary_path.read_text())
    for key in ("run_id", "hosts", "timing", "transport", "realtime_stats"):
        s.pop(key, None)
    return s


def _pose_from_foxglove_objects(self, t_ns, tf_log, scene_log):
    """The oracle for a row of McapLog._poses: the same messages built from foxglove's message objects, field
    by field, and encoded by foxglove (as McapLog did before its byte templates)."""
    from foxglove.messages import (
        Color,
        CubePrimitive,
        FrameTransform,
        LinePrimitive,
        LinePrimitiveLineType,
        Point3,
        Pose,
        Quaternion,
        SceneEntity,
        SceneUpdate,
        Timestamp,
        Vector3,
    )

    from frobot.bridge.mcap_log import BODY_SIZE, LEG_COLOR, LEG_LENGTH, SCENE_EVERY_S

    v, p = self.values, self.pose
    get = lambda n: float(v[p[n]]) if n in p else 0.0  # noqa: E731
    stamp = Timestamp(sec=t_ns // 10**9, nsec=t_ns % 10**9)
    qx, qy, qz, qw = quaternion(get("roll"), get("pitch"), get("psi"))
    tf = FrameTransform(
        timestamp=stamp,
        parent_frame_id="world",
        child_frame_id="body",
        translation=Vector3(x=get("x"), y=get("y"), z=get("z")),
        rotation=Quaternion(x=qx, y=qy, z=qz, w=qw),
    )
    tf_log(tf.encode(), t_ns, None)
    entities = []
    if self.track is not None and t_ns >= self.next_scene_ns:
        self.next_scene_ns = t_ns + int(round(SCENE_EVERY_S * 1e9))
        entities.append(SceneEntity(timestamp=stamp, frame_id="world", id="track", lines=[self.track]))
    lx, ly, lz = BODY_SIZE
    legs = []
    for side, i in zip((1.0, -1.0), self.legs):
        phi = float(v[i])
        hip = Point3(x=-lx / 4, y=side * ly / 2, z=0.0)
        tip = Point3(x=-lx / 4 - LEG_LENGTH * math.cos(phi), y=side * (ly / 2 + LEG_LENGTH * math.sin(phi)), z=0.0)
        legs.append(
            LinePrimitive(type=LinePrimitiveLineType.LineList, thickness=0.02, points=[hip, tip], color=LEG_COLOR)
        )
    body = CubePrimitive(
        pose=Pose(position=Vector3(x=0.0, y=0.0, z=lz / 2), orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)),
        size=Vector3(x=lx, y=ly, z=lz),
        color=Color(r=0.2, g=0.5, b=0.9, a=0.8),
    )
    entities.append(
        SceneEntity(timestamp=stamp, frame_id="body", id="robot", frame_locked=True, cubes=[body], lines=legs)
    )
    scene_log(SceneUpdate(entities=entities).encode(), t_ns, None)


def _poses_from_foxglove_objects(self, rows, times):
    """McapLog._poses through the oracle, row by row (self.values: the row's copy of the bus)."""
    out = []
    for row, t_ns in zip(rows, times):
        self.values, got = row, []
        keep = got.append
        _pose_from_foxglove_objects(
            self, t_ns, lambda data, t, _, keep=keep: keep(data), lambda data, t, _, keep=keep: keep(data)
        )
        out.append(tuple(got))
    return out


def test_pose_and_scene_bytes_decode_as_foxgloves_own_messages(figure8, tmp_path, monkeypatch):
    """/tf and /scene are written from byte templates (McapLog's Template), a batch of rows at a
    time: decoded, every message of every row equals the one foxglove builds and encodes from its
    message objects (the oracle above), the legs' tips included; the other channels are
    byte-identical. The oracle's file is written by the same run with only _poses replaced."""
    from frobot.bridge import mcap_log

    # the figure8 fixture's file comes from run.mcap's writer process (85 s: 8501 rows); the
    # oracle's is written in this thread, where _poses is replaced
    assert 8501 >= mcap_log.PROCESS_ROWS
    monkeypatch.setattr(mcap_log, "PROCESS_ROWS", 10**9)
    monkeypatch.setattr(mcap_log.McapLog, "_poses", _poses_from_foxglove_objects)
    run_inproc(load(FIGURE8), tmp_path / "oracle", quiet=True)
    _, _, ours, _ = read(figure8 / "run.mcap")
    _, _, oracle, _ = read(tmp_path / "oracle" / "run.mcap")
    assert set(ours) == set(oracle)
    for topic in ("/tf", "/scene"):
        assert len(ours[topic]) == len(oracle[topic]) > 100, topic
        for (t, a), (u, b) in zip(ours[topic], oracle[topic]):
            assert t == u and type(b).FromString(a.SerializeToString()) == b, (topic, t)  # (two files: two classes)
    scene = oracle["/scene"][-1][1].entities[-1]
    assert scene.id == "robot" and len(scene.lines) == 2 and scene.lines[0].points[1].x != 0.0  # the legs were there
    for topic in set(ours) - {"/tf", "/scene", "/log"}:
        assert [m.SerializeToString() for _, m in ours[topic]] == [m.SerializeToString() for _, m in oracle[topic]]


def test_rows_in_batches_or_one_by_one_give_the_same_messages(tmp_path, monkeypatch):
    """run.mcap's rows are written in batches (BATCH_ROWS) in lockstep, one by one in real time
    or with a viewer: the same messages in the same order either way, a last partial batch and
    the scene's track (every simulated second) included."""
    from frobot.bridge import mcap_log

    def messages(batch: int) -> list[tuple[str, int, bytes]]:
        monkeypatch.setattr(mcap_log, "BATCH_ROWS", batch)
        out = tmp_path / str(batch)
        run_inproc(load(FIGURE8, ["duration=2.5", "checks=[]", "plots=[]"]), out, quiet=True)
        with open(out / "run.mcap", "rb") as f:
            return [(c.topic, m.log_time, m.data) for _, c, m in make_reader(f).iter_messages(log_time_order=False)]

    sizes: list[int] = []
    init = mcap_log.McapLog.__init__

    def recording(self, *a, **kw):
        init(self, *a, **kw)
        sizes.append(len(self.batch))

    monkeypatch.setattr(mcap_log.McapLog, "__init__", recording)
    one = messages(1)
    assert len([m for m in one if m[0] == "/plant/outputs"]) == 251 and len({m[0] for m in one}) > 10
    assert messages(64) == one
    assert messages(7) == one  # 251 rows: 35 batches of 7 and one of 6
    assert sizes == [1, 64, 7]  # the runs did batch
    from frobot.bridge.cosim import Bridge
    from frobot.bridge.links import InprocLink
    from frobot.bridge.run import _fmu_for

    sc = load(FIGURE8, ["duration=0.3", "checks=[]", "plots=[]"])
    link = InprocLink(sc.controllers)  # (in real time run.mcap is else the writer process's: test_mcap_process.py)
    Bridge(sc, _fmu_for(sc), link, tmp_path / "rt", run_id="rt", quiet=True, realtime=True, mcap_process=False).run()
    assert sizes[-1] == 1  # in real time, each row at once (a batch would hold the tick)


def test_an_interrupt_inside_a_batch_writes_no_row_twice(tmp_path, monkeypatch):
    """Ctrl-C lands while a batch is being written (here: the 80th /plant/outputs message raises
    KeyboardInterrupt, in the second batch of 64): the run ends as interrupted, and run.mcap
    holds every row of timeseries.csv once, in order, as one by one does under the same
    interrupt (the message being written when it came is lost, in both; one by one the run
    stops at that row, in batches at the batch's last). Before, the whole batch went again."""
    from frobot.bridge import mcap_log

    init = mcap_log.McapLog.__init__

    def interrupted_at_80(self, *a, **kw):
        init(self, *a, **kw)
        first, calls = self.logs[0], [0]

        def log(message, t_ns, metadata):
            calls[0] += 1
            if calls[0] == 80:
                raise KeyboardInterrupt
            first(message, t_ns, metadata)

        self.logs[0] = log

    monkeypatch.setattr(mcap_log.McapLog, "__init__", interrupted_at_80)

    def topics(batch: int) -> dict[str, list[int]]:
        monkeypatch.setattr(mcap_log, "BATCH_ROWS", batch)
        out = tmp_path / str(batch)
        s = run_inproc(load(FIGURE8, ["duration=1.5", "checks=[]", "plots=[]"]), out, quiet=True)
        assert [f["kind"] for f in s["faults"]] == ["interrupted"]
        got: dict[str, list[int]] = {
            "csv": [round(t * 1e9) for t in np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)["time"]]
        }
        with open(out / "run.mcap", "rb") as f:
            for _, channel, m in make_reader(f).iter_messages(log_time_order=False):
                got.setdefault(channel.topic, []).append(m.log_time)
        return got

    for batch, rows in ((1, 80), (64, 128)):
        got = topics(batch)
        assert len(got["csv"]) == rows, batch
        assert got["/plant/inputs"] == got["/tf"] == got["csv"], batch  # every row once, in order
        assert got["/plant/outputs"] == got["csv"][:79] + got["csv"][80:], batch  # the 80th lost, nothing twice


def test_a_failure_after_the_loop_keeps_the_last_batch(tmp_path):
    """The bridge raising after its tick loop (while it closes the plant, or writes the summary),
    in a process of its own that the error ends: run.mcap holds every row of timeseries.csv, the
    last partial batch too (37 of 64; foxglove finishes the file at the exit)."""
    code = (
        "import sys; from pathlib import Path; import frobot.bridge.cosim as c\n"
        "from frobot.bridge.run import run_inproc; from frobot.bridge.scenario import load\n"
        "def boom(*a, **k): raise RuntimeError('a bug after the loop')\n"
        "BREAK\n"
        f"sc = load(Path({str(FIGURE8)!r}), ['duration=1', 'checks=[]', 'plots=[]'])\n"
        "run_inproc(sc, Path(sys.argv[1]), quiet=True)"
    )
    for name, broken in (("whole", "pass"), ("summary", "c.finish_summary = boom"), ("plant", "c.Plant.close = boom")):
        out = tmp_path / name
        r = subprocess.run(
            [sys.executable, "-c", code.replace("BREAK", broken), str(out)], capture_output=True, text=True, timeout=120
        )
        failed = broken != "pass"
        assert (r.returncode != 0) == failed and ("a bug after the loop" in r.stderr) == failed, r.stderr[-500:]
        rows = np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True)["time"]
        assert len(rows) == 101
        with open(out / "run.mcap", "rb") as f:
            reader = make_reader(f)
            times = [m.log_time for _, c, m in reader.iter_messages() if c.topic == "/plant/outputs"]
        assert times == [round(t * 1e9) for t in rows], name


def test_two_lockstep_runs_give_the_same_bytes(figure8, tmp_path):
    """Byte-identical up to the attached summary.json, which records the wall clock (run time,
    run id, pids): every message, schema, channel and the scenario. A second run over Zenoh with
    the controllers in their own processes gives the same bytes as the in-process one."""
    run_inproc(load(FIGURE8), tmp_path / "again", quiet=True)
    r = subprocess.run(
        FROBOT + ["run", str(FIGURE8), "--out", str(tmp_path / "zenoh"), "--quiet"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )
    assert r.returncode == 1, r.stderr  # the scenario has a check that fails on purpose
    first = _until_summary(figure8 / "run.mcap")
    for other in ("again", "zenoh"):
        assert _until_summary(tmp_path / other / "run.mcap") == first, other
        assert _deterministic(tmp_path / other / "summary.json") == _deterministic(figure8 / "summary.json")


def test_a_fault_over_zenoh_is_a_log_message(tmp_path):
    """Real controller processes over Zenoh: the killed motor controller's fault is on /log at
    its simulated time, the role channels hold the rows up to the end."""
    sc = ROOT / "scenarios" / "faults" / "kill_stop.yaml"
    r = subprocess.run(
        FROBOT + ["run", str(sc), "--out", str(tmp_path), "--quiet", "--set", "duration=3"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=180,
    )
    assert r.returncode == 1, r.stderr
    _, _, topics, attachments = read(tmp_path / "run.mcap")
    assert attachments["kill_stop.yaml"].data == sc.read_bytes()
    assert yaml.safe_load(attachments["scenario_as_run.yaml"].data)["duration"] == 3  # the --set went in
    faults = [(t, msg) for t, msg in topics["/log"] if msg.name.startswith("fault/")]
    s = json.loads((tmp_path / "summary.json").read_text())
    assert len(faults) == len(s["faults"]) >= 1
    t, msg = faults[0]
    assert t == int(round(s["faults"][0]["time"] * 1e9)) and msg.name == "fault/motor" and msg.level == 4  # ERROR
    csv = np.genfromtxt(tmp_path / "timeseries.csv", delimiter=",", names=True)
    assert len(topics["/motor/commands"]) == len(csv)
    assert np.array_equal([m.u_motor_l for _, m in topics["/motor/commands"]], csv["u_motor_l"])


def test_no_mcap_option(tmp_path):
    r = subprocess.run(
        FROBOT
        + [
            "run",
            str(FIGURE8),
            "--transport",
            "inproc",
            "--quiet",
            "--no-mcap",
            "--set",
            "duration=0.5",
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=120,
    )
    assert r.returncode in (0, 1), r.stderr
    assert (tmp_path / "timeseries.csv").exists() and not (tmp_path / "run.mcap").exists()


def test_rerun_loads_it(figure8, tmp_path):
    """Rerun's MCAP importer decodes every channel: Foxglove's FrameTransform as a Transform3D,
    Log as TextLog, our protobuf messages as their own components, one row per message (no raw
    fallback allowed)."""
    rerun = shutil.which("rerun", path=str(Path(sys.executable).parent))
    assert rerun, "rerun-sdk's command line is part of the test dependencies"
    rrd = tmp_path / "run.rrd"
    r = subprocess.run(
        [rerun, "mcap", "convert", str(figure8 / "run.mcap"), "-o", str(rrd), "--disable-raw-fallback"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    printed = subprocess.run([rerun, "rrd", "print", str(rrd)], capture_output=True, text=True, timeout=120).stdout
    rows: dict[str, int] = {}
    columns: dict[str, str] = {}
    for n, entity, cols in re.findall(r"with (\d+) rows .* - (/\S+) - data columns: \[([^\]]*)\]", printed):
        if not cols.startswith("McapChannel"):
            rows[entity] = rows.get(entity, 0) + int(n)
            columns[entity] = cols
    _, summary, _, _ = read(figure8 / "run.mcap")
    counts = {summary.channels[i].topic: n for i, n in summary.statistics.channel_message_counts.items()}
    for topic, n in counts.items():
        assert rows.get(topic) == n, topic
    assert columns["/tf"].startswith("Transform3D:")
    assert columns["/log"].startswith("TextLog:")
    assert columns["/plant/outputs"] == "frobot.PlantOutputs:message"
    assert columns["/scene"] == "foxglove.SceneUpdate:message"


def test_live_view_serves_the_run_over_a_foxglove_websocket(tmp_path):
    """`frobot run --view --realtime` (real controller processes over Zenoh): a WebSocket client
    speaking the Foxglove protocol subscribes to /plant/outputs and /tf while the run goes on and
    receives their messages, with simulated log times that advance."""
    import websockets

    proc = subprocess.Popen(
        FROBOT
        + [
            "run",
            str(FIGURE8),
            "--realtime",
            "--view",
            "127.0.0.1:0",
            "--set",
            "duration=10",
            "--set",
            "checks=[]",
            "--out",
            str(tmp_path),
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        port = None
        deadline = time.monotonic() + 60
        while port is None and time.monotonic() < deadline:
            line = proc.stderr.readline()
            m = re.search(r"live view: Foxglove WebSocket on ws://127\.0\.0\.1:(\d+)", line)
            if m:
                port = int(m.group(1))
            assert line or proc.poll() is None, "frobot run ended before serving"
        assert port, "no live view announced"

        async def watch() -> dict[str, list[int]]:
            async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"]) as ws:
                channels = {}
                while not {"/plant/outputs", "/tf"} <= set(channels):
                    m = json.loads(await ws.recv())
                    if m["op"] == "advertise":
                        channels.update({c["topic"]: c for c in m["channels"]})
                assert channels["/plant/outputs"]["encoding"] == "protobuf"
                assert channels["/tf"]["schemaName"] == "foxglove.FrameTransform"
                subs = {1: "/plant/outputs", 2: "/tf"}
                await ws.send(
                    json.dumps(
                        {
                            "op": "subscribe",
                            "subscriptions": [{"id": i, "channelId": channels[t]["id"]} for i, t in subs.items()],
                        }
                    )
                )
                got: dict[str, list[int]] = {t: [] for t in subs.values()}
                while min(len(v) for v in got.values()) < 10:
                    data = await asyncio.wait_for(ws.recv(), 10)
                    if isinstance(data, bytes) and data[0] == 1:  # message data: sub id, log time, payload
                        sub, log_time = struct.unpack_from("<IQ", data, 1)
                        got[subs[sub]].append(log_time)
                return got

        got = asyncio.run(watch())
        for topic, times in got.items():
            assert times == sorted(times) and times[-1] > times[0], topic
        # they came while the run went on: the server stops with the run
        assert proc.wait(timeout=120) in (0, 1)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert (tmp_path / "run.mcap").exists()  # the file as well


def test_view_bad_address_or_taken_port_exits_2(tmp_path):
    import socket

    r = subprocess.run(
        FROBOT + ["run", str(FIGURE8), "--view", "localhost:http"], capture_output=True, text=True, cwd=ROOT, timeout=60
    )
    assert r.returncode == 2 and "--view 'localhost:http': expected [HOST:]PORT" in r.stderr
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        r = subprocess.run(
            FROBOT + ["run", str(FIGURE8), "--view", str(port), "--out", str(tmp_path)],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=60,
        )
    assert r.returncode == 2 and f"--view 127.0.0.1:{port}: cannot listen there (Address already in use)" in r.stderr
    assert not (tmp_path / "timeseries.csv").exists()  # nothing ran


def test_cost_benchmark_measures_both_runs():
    from frobot.bench.mcap_cost import mcap_cost

    r = mcap_cost(FIGURE8, repeats=1)
    assert r["sim_s"] == 3.0 and r["rows_per_s"] == 100
    assert r["mcap_kB_per_sim_s"] > r["csv_kB_per_sim_s"] / 10 > 0
    assert (
        r["cpu_with_s"] > 0 and r["cpu_without_s"] > 0 and 0 < r["mcap_write_ms_per_sim_s"] < 1e3 * r["cpu_with_s"] / 3
    )


FOXGLOVE = ROOT / "tests" / "foxglove"


@pytest.fixture(scope="module")
def foxglove_reader() -> list[str]:
    """tests/foxglove/read_mcap.mjs with its pinned npm packages (installed from the npm registry
    on first use, like the FMUs are built on first use)."""
    node, npm = shutil.which("node"), shutil.which("npm")
    assert node and npm, "Node.js and npm are needed to read run.mcap with Foxglove's libraries"
    if not (FOXGLOVE / "node_modules" / "@mcap" / "support").is_dir():
        r = subprocess.run(
            [npm, "ci", "--no-audit", "--no-fund"], cwd=FOXGLOVE, capture_output=True, text=True, timeout=300
        )
        assert r.returncode == 0, r.stderr
    return [node, str(FOXGLOVE / "read_mcap.mjs")]


def test_foxgloves_decoder_reads_it(figure8, foxglove_reader):
    """The libraries the Foxglove app reads MCAP with (@mcap/core, @mcap/support: protobufjs from
    the file's descriptors) decode every channel; the values are timeseries.csv's, bit for bit."""
    r = subprocess.run(foxglove_reader + [str(figure8 / "run.mcap")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    topics = {topic: [(int(t), msg) for t, msg in messages] for topic, messages in json.loads(r.stdout).items()}
    assert set(topics) == ROLE_TOPICS | {"/tf", "/scene", "/log"}
    csv = np.genfromtxt(figure8 / "timeseries.csv", delimiter=",", names=True)
    assert "ccd_64" in compare_with_csv({t: topics[t] for t in ROLE_TOPICS}, csv)
    tf = topics["/tf"]
    assert [(m["translation"]["x"], m["translation"]["y"]) for _, m in tf] == list(zip(csv["x"], csv["y"]))
    assert tf[0][1]["parent_frame_id"] == "world" and tf[0][1]["child_frame_id"] == "body"
    scene = topics["/scene"][0][1]
    assert {e["id"] for e in scene["entities"]} == {"track", "robot"}
    assert [m["name"] for _, m in topics["/log"]][-1] == "verdict"
