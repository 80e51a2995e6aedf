"""`run.mcap`: every run as an MCAP file of protobuf channels, and optionally live as a Foxglove
WebSocket server (`--view`), for Foxglove, PlotJuggler and Rerun.

Written with foxglove-sdk: one set of channels in a context of the run's own, with two possible
sinks (the file, the server). Log time = simulated time, in ns. Channels, at the rows of
timeseries.csv (every `log_interval`):
  /plant/outputs     the plant's outputs on the bus (frobot.PlantOutputs: a field per variable,
                     repeated for arrays such as ccd)
  /plant/inputs      the FMU inputs applied from that time (motor volts, rudder, fins, brake)
  /<role>/inputs     what the role was sent; /<role>/commands what it answered (on the bus)
  /setpoints         the scenario's setpoints, if it has any
  /tf                foxglove.FrameTransform world -> body (x, y, z, heading, pitch, roll)
  /scene             foxglove.SceneUpdate: the line on the floor (world) and the robot (body)
  /log               foxglove.Log: faults when they happen, the checks' verdicts at the end
Attachments: the scenario file (at t = 0; with --set overrides also scenario_as_run.yaml) and
summary.json (at the end).

Nothing in the file depends on the wall clock except the attached summary.json, which records
it: two lockstep runs give files byte-identical up to that attachment. In lockstep without a live
view the rows are written in batches (BATCH_ROWS), the same messages in the same order as one by
one.
"""

from __future__ import annotations

import math
import struct
import sys
from collections.abc import Callable, Sequence
from itertools import repeat
from pathlib import Path
from typing import Any

import numpy as np
from foxglove.channels import LogChannel
from foxglove.mcap import MCAPWriteOptions
from foxglove.mcap import MCAPWriter as McapWriter
from foxglove.messages import (
    Color,
    CubePrimitive,
    FrameTransform,
    LinePrimitive,
    LinePrimitiveLineType,
    Log,
    LogLevel,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    Timestamp,
    Vector3,
)
from google.protobuf import descriptor_pb2

import foxglove
from frobot.bridge.scenario_yaml import safe_dump, safe_load
from frobot.bridge.track import track_polyline

BODY_SIZE = (0.7, 0.3, 0.15)  # m: the robot drawn as a box, about its real size
LEG_LENGTH = 0.25  # m, as drawn
LEG_COLOR = Color(r=0.1, g=0.6, b=0.2, a=1.0)
# Rows kept before they are written together in a lockstep run without a viewer (0.64 s of
# figure8); at the latest at the end or when the run breaks. In real time or live, each at once.
BATCH_ROWS = 64
SCENE_EVERY_S = 1.0  # the track is sent again every simulated second: seeking and late viewers see it


def _schema(package: str, messages: dict[str, list[tuple[str, int]]]) -> bytes:
    """The FileDescriptorSet of flat messages of doubles (fields (name, size), numbered from 1;
    size > 1 is a packed repeated field), for the MCAP schema. proto2 `optional`: every value is
    on the wire, 0.0 and -0.0 included."""
    fdp = descriptor_pb2.FileDescriptorProto(name=f"{package}.proto", package=package, syntax="proto2")
    F = descriptor_pb2.FieldDescriptorProto
    for msg_name, fields in messages.items():
        m = fdp.message_type.add(name=msg_name)
        for number, (field, size) in enumerate(fields, start=1):
            f = m.field.add(
                name=field, number=number, type=F.TYPE_DOUBLE, label=F.LABEL_REPEATED if size > 1 else F.LABEL_OPTIONAL
            )
            if size > 1:
                f.options.packed = True
    return descriptor_pb2.FileDescriptorSet(file=[fdp]).SerializeToString()


def _varint(n: int) -> bytes:
    if n < 0:  # (protobuf writes a negative int64 in ten bytes: none of ours is one)
        raise ValueError(f"a varint of {n}: expected a number >= 0")
    out = bytearray()
    while True:
        out.append((n & 0x7F) | (0x80 if n > 0x7F else 0))
        n >>= 7
        if not n:
            return bytes(out)


class Encoder:
    """The wire bytes of several such messages, from one float64 vector of all their values
    (message after message, each in field order): one template holds every message's tags and
    lengths back to back, a row's doubles go into their byte positions with one numpy copy, and
    each message is a slice of the result. The protobuf library would take a Python call per
    field; one copy per message cost 5 us each, 9 a row on figure8 (the tests decode the result
    with the protobuf library itself)."""

    def __init__(self, messages: Sequence[Sequence[int]]):
        """messages: for each message, the sizes of its fields (1: a double, n: n packed doubles)."""
        template = bytearray()
        positions: list[int] = []  # the template's bytes that hold the values
        self.spans: list[tuple[int, int]] = []  # each message's bytes in the template
        for sizes in messages:
            start = len(template)
            for number, size in enumerate(sizes, start=1):
                if size > 1:
                    template += _varint(number << 3 | 2) + _varint(8 * size)
                else:
                    template += _varint(number << 3 | 1)
                positions.extend(range(len(template), len(template) + 8 * size))
                template += bytes(8 * size)
            self.spans.append((start, len(template)))
        self.template = np.frombuffer(bytes(template), dtype=np.uint8).copy()
        self.positions = np.array(positions, dtype=np.intp)

    def encode_rows(self, values: np.ndarray) -> list[list[bytes]]:
        """The messages of each row of `values` (rows x values), with one numpy copy for them all
        (one row, in real time or live: into the template itself; numpy's 2-D copy costs more)."""
        if len(values) == 1:
            self.template[self.positions] = np.ascontiguousarray(values[0], dtype="<f8").view(np.uint8)
            data = self.template.tobytes()
            return [[data[a:b] for a, b in self.spans]]
        rows = np.tile(self.template, (len(values), 1))
        rows[:, self.positions] = np.ascontiguousarray(values, dtype="<f8").view(np.uint8)
        data, width = rows.tobytes(), len(self.template)
        return [[data[r + a : r + b] for a, b in self.spans] for r in range(0, len(data), width)]


def _fmt(x: Any) -> str:
    """A check's value or limit, at a precision a person reads."""
    if isinstance(x, float):
        return f"{x:.4g}"
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(_fmt(v) for v in x) + "]"
    return str(x)


def _ns(t: float) -> int:
    return int(round(t * 1e9))


def _stamp(t_ns: int) -> Timestamp:
    return Timestamp(sec=t_ns // 1_000_000_000, nsec=t_ns % 1_000_000_000)


def _stamp_field(t_ns: int) -> bytes:
    """Field 1 of FrameTransform and SceneEntity, their timestamp, as protobuf bytes (what
    foxglove writes for `_stamp(t_ns)`: seconds, nanos, each left out when 0)."""
    sec, nsec = divmod(t_ns, 1_000_000_000)
    body = (b"\x08" + _varint(sec) if sec else b"") + (b"\x10" + _varint(nsec) if nsec else b"")
    return b"\x0a" + _varint(len(body)) + body


_DOUBLE = struct.Struct("<d")


class Template:
    """One foxglove message's protobuf bytes, a timestamp and some doubles to put in per row:
    foxglove encodes it once with a sentinel in each of those doubles, whose bytes then say where
    each value goes; a batch of rows fills copies of those bytes with one numpy copy. Building
    the message objects per row instead: McapLog.add 87 us a row, not 66 (docs/performance.md)."""

    def __init__(self, encoded: bytes, t_ns: int, sentinels: Sequence[float]):
        """encoded: the message with timestamp `_stamp(t_ns)` and `sentinels` in its doubles."""
        head = _stamp_field(t_ns)
        if not encoded.startswith(head):  # our timestamps would not decode as foxglove's: stop at once
            raise RuntimeError("foxglove no longer encodes the timestamp first, as Template expects")
        self.body = encoded[len(head) :]
        self.positions = []
        for x in sentinels:
            pattern = _DOUBLE.pack(x)
            if self.body.count(pattern) != 1:
                raise RuntimeError(f"Template: sentinel {x!r} is not exactly once in the message")
            self.positions.append(self.body.index(pattern))
        self.array = np.frombuffer(self.body, dtype=np.uint8)
        self.bytes_at = np.array([at + i for at in self.positions for i in range(8)], dtype=np.intp)

    def encode_rows(self, stamps: Sequence[bytes], values: Sequence[Sequence[float]]) -> list[bytes]:
        """The message of each row: its timestamp field (`_stamp_field`) and its doubles (one
        row by struct: numpy's calls cost more than they save there)."""
        if len(stamps) == 1:
            body = bytearray(self.body)
            for at, x in zip(self.positions, values[0]):
                _DOUBLE.pack_into(body, at, x)
            return [stamps[0] + body]
        rows = np.tile(self.array, (len(stamps), 1))
        rows[:, self.bytes_at] = np.array(values, dtype="<f8").reshape(len(stamps), -1).view(np.uint8)
        data, width = rows.tobytes(), len(self.array)
        return [stamp + data[r * width : (r + 1) * width] for r, stamp in enumerate(stamps)]


def _sentinels(n: int) -> list[float]:
    """n doubles no message of ours holds (see Template)."""
    return [-1.2345678901234567e-300 * (i + 1) for i in range(n)]


def quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the rotation yaw about z, then pitch about y, then roll about x (rad)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


class NoLog:
    """`--no-mcap` without `--view`: nothing to write."""

    def add(self, row: np.ndarray) -> None:
        pass

    def flush(self) -> None:
        pass

    def wait_ready(self) -> None:
        pass

    def close(self, summary: dict[str, Any] | None = None) -> None:
        pass


class McapLog:
    """Rows in, protobuf messages out to run.mcap and/or a live Foxglove server. Same shape as
    TimeseriesWriter: `add(row)` for every logged row, `close(summary)` at the end."""

    def __init__(
        self,
        path: Path | None,
        *,
        scenario,
        bus_values: np.ndarray,
        slices: dict[str, slice],
        plant_outputs: Sequence[str],
        roles: dict[str, Any],
        fmu_inputs: Sequence[str],
        faults: list[dict[str, Any]],
        view: str | None = None,
        quiet: bool = True,
        batch_rows: int = 1,
    ):
        """path: run.mcap (None: no file); bus_values, slices: the bridge's bus, read at every row
        (it then holds the plant's outputs at the row's time and the commands applied from it);
        roles: name -> Role of the scenario's controllers; faults: the bridge's list, read as it
        grows; view: "HOST:PORT" to serve the run live; batch_rows: rows kept (a copy of the bus
        each) before they are encoded and written together, at most (1: each row at once)."""
        self.sc, self.bus, self.faults = scenario, bus_values, faults
        self.batch = np.empty((max(1, batch_rows), len(bus_values)))
        self.batch_times: list[int] = []  # ns, of the rows in `batch`
        # the encoded batch, message by message, and how many went out (flush again after an
        # interruption goes on from there): (log, message, ns); log None: the faults up to ns
        self.pending: list[tuple[Callable[..., None] | None, bytes, int]] = []
        self.written = 0
        self.ctx: foxglove.Context | None = foxglove.Context()  # None once closed
        self.path = path
        # one compression thread: the same bytes whatever the machine, no thread per run
        self.writer = (
            foxglove.open_mcap(
                path,
                allow_overwrite=True,
                context=self.ctx,
                writer_options=MCAPWriteOptions(profile="", compression_threads=0),
            )
            if path is not None
            else None
        )
        self.server = None
        if view:
            host, _, port = view.rpartition(":")
            try:
                self.server = foxglove.start_server(
                    name=f"frobot {scenario.name}", host=host or "127.0.0.1", port=int(port), context=self.ctx
                )
            except RuntimeError as e:  # e.g. the port was taken since the command line checked it
                raise ConnectionError(f"live view on {view}: {e}") from None
            if not quiet:
                print(
                    f"  live view: Foxglove WebSocket on ws://{host or '127.0.0.1'}:{self.server.port}",
                    file=sys.stderr,
                    flush=True,
                )

        def size(n: str) -> int:
            return slices[n].stop - slices[n].start

        groups: dict[str, tuple[str, list[str]]] = {  # topic -> (message name, signals)
            "/plant/outputs": ("PlantOutputs", list(plant_outputs)),
            "/plant/inputs": ("PlantInputs", list(fmu_inputs)),
        }
        for name, role in roles.items():
            title = name.capitalize()
            groups[f"/{name}/inputs"] = (f"{title}Inputs", list(role.input_names))
            groups[f"/{name}/commands"] = (f"{title}Commands", list(role.output_names))
        if scenario.setpoints:
            groups["/setpoints"] = ("Setpoints", list(scenario.setpoints))
        fds = _schema("frobot", {m: [(n, size(n)) for n in sig] for m, sig in groups.values()})
        self.channels = []
        fields, indices = [], []
        for topic, (msg, signals) in groups.items():
            self.channels.append(
                foxglove.Channel(
                    topic,
                    message_encoding="protobuf",
                    context=self.ctx,
                    schema=foxglove.Schema(name=f"frobot.{msg}", encoding="protobuf", data=fds),
                )
            )
            fields.append([size(n) for n in signals])
            indices += [np.arange(slices[n].start, slices[n].stop) for n in signals]
        # every channel's message of a row from one read of the bus (one numpy gather)
        self.encoder = Encoder(fields)
        self.index = np.concatenate(indices) if indices else np.zeros(0, dtype=np.intp)
        # the channels' Rust log, past foxglove's Python wrapper (its checks cost 1 us a message)
        self.logs = [ch.base.log for ch in self.channels]

        names = ("x", "y", "z", "psi", "roll", "pitch")
        self.pose: dict[str, int] = {n: slices[n].start for n in names if n in slices}
        has_pose = "x" in self.pose and "y" in self.pose
        self.legs = [slices[n].start for n in ("phi_l", "phi_r") if n in slices]
        # the pose's bus indices for _poses, in its order; those not on the bus read as 0
        self.pose_index = np.array([self.pose.get(n, 0) for n in names] + self.legs, dtype=np.intp)
        self.pose_missing = [j for j, n in enumerate(names) if n not in self.pose]
        self.track = self._track() if has_pose else None
        self.tf_log: Callable[..., None] | None = None
        self.scene_log: Callable[..., None] | None = None
        if has_pose:
            self.tf_log, self.scene_log = (  # foxglove's schemas, our bytes (see Template)
                foxglove.Channel(topic, message_encoding="protobuf", schema=m.get_schema(), context=self.ctx).base.log
                for topic, m in (("/tf", FrameTransform), ("/scene", SceneUpdate))
            )
            self._pose_templates()
        self.log = LogChannel("/log", context=self.ctx)
        self.faults_logged = 0
        self.next_scene_ns = 0
        self.last_ns = 0
        if self.writer is not None:
            self._attach_scenario(self.writer)

    def _attach_scenario(self, writer: McapWriter) -> None:
        """The scenario file as it is, and, when --set changed it, the scenario as run."""
        path = Path(self.sc.path)
        data = path.read_bytes() if path.is_file() else b""
        if data:
            writer.attach(log_time=0, create_time=0, name=path.name, media_type="application/yaml", data=data)
        if not data or safe_load(data.decode()) != self.sc.raw:
            writer.attach(
                log_time=0,
                create_time=0,
                name="scenario_as_run.yaml",
                media_type="application/yaml",
                data=safe_dump(self.sc.raw, sort_keys=False).encode(),
            )

    # --- per row -----------------------------------------------------------------------------
    def add(self, row: np.ndarray) -> None:
        """The row at row[0] s, from the bus as it is now: kept, and written with the batch."""
        t_ns = _ns(float(row[0]))
        self.last_ns = t_ns
        self.batch[len(self.batch_times)] = self.bus
        self.batch_times.append(t_ns)
        if len(self.batch_times) == len(self.batch):
            self.flush()

    def wait_ready(self) -> None:
        """Ready from the start (McapProcess's writer may not be)."""

    def flush(self) -> None:
        """Write the rows kept, in order, each as one by one: its channels' messages, /tf and
        /scene, then the faults up to its time. In a batch the channels' bytes take one numpy
        copy for all, and the rows' Python work runs back to back in warm caches: figure8's rows
        cost about a quarter less than one by one (docs/performance.md). Called again after an
        interruption (Ctrl-C in the middle of a batch), it goes on where it stopped."""
        while True:
            pending = self.pending
            while self.written < len(pending):
                log, message, t_ns = pending[self.written]
                if log is None:  # (again after an interruption: _log_faults counts each fault first)
                    self._log_faults(t_ns)
                    self.written += 1
                else:
                    self.written += 1  # first: an interruption may lose this message, never write it twice
                    log(message, t_ns, None)
            pending.clear()
            self.written = 0
            if not self.batch_times:
                return
            self._encode_batch()

    def _encode_batch(self) -> None:
        """The kept rows as `pending` messages; the rows are then let go."""
        times = self.batch_times
        rows = self.batch[: len(times)]
        tf_log, scene_log = self.tf_log, self.scene_log
        scene_ns = self.next_scene_ns
        try:  # (interrupted: nothing changed, the rows are encoded again)
            poses = self._poses(rows, times) if tf_log is not None and scene_log is not None else ()
            out: list[tuple[Callable[..., None] | None, bytes, int]] = []
            for t_ns, messages, pose in zip(
                times, self.encoder.encode_rows(rows[:, self.index]), poses or repeat(None)
            ):
                out += [(log, message, t_ns) for log, message in zip(self.logs, messages)]
                if pose is not None:
                    out += [(tf_log, pose[0], t_ns), (scene_log, pose[1], t_ns)]
                out.append((None, b"", t_ns))
        except BaseException:
            self.next_scene_ns = scene_ns
            raise
        self.pending = out
        times.clear()

    def _pose_templates(self) -> None:
        """/tf and the robot's entity of /scene as Templates (their doubles: the pose; the legs'
        tips), and the bytes that put an entity into a SceneUpdate."""
        t0 = 1_234_567_891  # any time with seconds and nanos
        s = _sentinels(7)
        self.tf_template = Template(
            FrameTransform(
                timestamp=_stamp(t0),
                parent_frame_id="world",
                child_frame_id="body",
                translation=Vector3(x=s[0], y=s[1], z=s[2]),
                rotation=Quaternion(x=s[3], y=s[4], z=s[5], w=s[6]),
            ).encode(),
            t0,
            s,
        )
        lx, ly, lz = BODY_SIZE
        body = CubePrimitive(
            pose=Pose(position=Vector3(x=0.0, y=0.0, z=lz / 2), orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)),
            size=Vector3(x=lx, y=ly, z=lz),
            color=Color(r=0.2, g=0.5, b=0.9, a=0.8),
        )
        s = _sentinels(2 * len(self.legs))
        legs = [  # left, right: the leg from its hip, its tip at phi to the heading (filled per row)
            LinePrimitive(
                type=LinePrimitiveLineType.LineList,
                thickness=0.02,
                points=[Point3(x=-lx / 4, y=side * ly / 2, z=0.0), Point3(x=s[2 * j], y=s[2 * j + 1], z=0.0)],
                color=LEG_COLOR,
            )
            for j, side in zip(range(len(self.legs)), (1.0, -1.0))
        ]
        robot = SceneEntity(
            timestamp=_stamp(t0), frame_id="body", id="robot", frame_locked=True, cubes=[body], lines=legs
        )
        self.robot_template = Template(robot.encode(), t0, s)
        # a SceneUpdate of entities is their bytes after a tag and a length each (a repeated field)
        one, alone = SceneUpdate(entities=[robot]).encode(), robot.encode()
        self.entity_tag = one[: len(one) - len(alone) - len(_varint(len(alone)))]
        if self.entity_tag + _varint(len(alone)) + alone != one:
            raise RuntimeError("foxglove's SceneUpdate is not a repeated field of entities, as _poses expects")

    def _poses(self, rows: np.ndarray, times: Sequence[int]) -> list[tuple[bytes, bytes]]:
        """The /tf and /scene messages of each row (rows: copies of the bus; times: ns). The
        track is in the scene of the first row of each simulated second."""
        lx, ly, _ = BODY_SIZE
        transforms, tips = [], []
        for pose in rows[:, self.pose_index].tolist():  # x, y, z, psi, roll, pitch, the legs
            for j in self.pose_missing:
                pose[j] = 0.0
            x, y, z, psi, roll, pitch, *legs = pose
            transforms.append((x, y, z, *quaternion(roll, pitch, psi)))
            tip: list[float] = []
            for side, phi in zip((1.0, -1.0), legs):
                tip += [-lx / 4 - LEG_LENGTH * math.cos(phi), side * (ly / 2 + LEG_LENGTH * math.sin(phi))]
            tips.append(tip)
        stamps = [_stamp_field(t_ns) for t_ns in times]
        out = []
        for t_ns, tf, robot in zip(
            times, self.tf_template.encode_rows(stamps, transforms), self.robot_template.encode_rows(stamps, tips)
        ):
            scene = b""
            if self.track is not None and t_ns >= self.next_scene_ns:
                self.next_scene_ns = t_ns + _ns(SCENE_EVERY_S)
                track = SceneEntity(timestamp=_stamp(t_ns), frame_id="world", id="track", lines=[self.track])
                scene = SceneUpdate(entities=[track]).encode()
            out.append((tf, scene + self.entity_tag + _varint(len(robot)) + robot))
        return out

    def _track(self) -> LinePrimitive | None:
        """The line on the floor as the plant draws it; a straight one as far as the robot could go."""
        shape, size = int(self.sc.plant.get("track", 0)), float(self.sc.plant.get("track_size", 1.5))
        line = track_polyline(shape, size)
        if shape == 1:
            reach = 2.0 + 1.5 * self.sc.duration
            line = np.array([[-reach, 0.0], [reach, 0.0]])
        if not len(line):
            return None
        return LinePrimitive(
            type=LinePrimitiveLineType.LineStrip,
            thickness=0.03,
            color=Color(r=0.1, g=0.1, b=0.1, a=1.0),
            points=[Point3(x=float(a), y=float(b), z=0.0) for a, b in line],
        )

    def _log(self, t_ns: int, level: str, message: str, *, name: str) -> None:
        self.log.log(
            Log(timestamp=_stamp(t_ns), level=getattr(LogLevel, level), message=message, name=name), log_time=t_ns
        )

    # --- the end -----------------------------------------------------------------------------
    def close(self, summary: dict[str, Any] | None = None) -> None:
        """The checks' verdicts as Log messages and summary.json (the file beside run.mcap, written
        just before) as an attachment, at the last row's time; then the file is finished and the
        server stopped."""
        if self.ctx is None:
            return
        self.flush()
        self._log_faults()
        if summary is not None:
            t = self.last_ns
            stopped = bool(summary.get("interrupted"))  # (checks on the part that ran: no verdicts, as the console)
            for c in summary.get("checks", []):
                cut = stopped or bool(c.get("no_verdict"))  # (its window ran past the run's end)
                mark = "--" if cut else "PASS" if c["passed"] else "FAIL"
                self._log(
                    t,
                    "Warning" if cut else "Info" if c["passed"] else "Error",
                    f"{mark} {c['name']}: {_fmt(c['value'])} (limit {_fmt(c['limit'])})",
                    name="check",
                )
            verdict = "interrupted, no verdict" if stopped else "passed" if summary.get("passed") else "failed"
            self._log(
                t,
                "Warning" if stopped else "Info" if summary.get("passed") else "Error",
                f"{summary.get('scenario')}: {verdict}",
                name="verdict",
            )
            # summary.json beside run.mcap: the file as written, byte for byte
            written = self.path.parent / "summary.json" if self.path is not None else None
            if self.writer is not None and written is not None and written.is_file():
                self.writer.attach(
                    log_time=t,
                    create_time=t,
                    name="summary.json",
                    media_type="application/json",
                    data=written.read_bytes(),
                )
        if self.writer is not None:
            self.writer.close()
        if self.server is not None:
            self.server.stop()
        self.ctx = None

    def _log_faults(self, up_to_ns: int | None = None) -> None:
        """The faults recorded since the last call, up to the row at `up_to_ns` (a row is written
        one exchange late, and a fault of that exchange belongs after the next row, as it did)."""
        while self.faults_logged < len(self.faults):
            f = self.faults[self.faults_logged]
            if up_to_ns is not None and _ns(f["time"]) > up_to_ns:
                break
            self.faults_logged += 1
            self._log(
                _ns(f["time"]),
                "Error",
                f"fault: {f['role']} {f['kind']} at t = {f['time']:.3f} s: {f['detail']} ({f['action']})",
                name=f"fault/{f['role']}",
            )


# a run in process that logs this many rows has run.mcap written by a process of its own
# (bridge/mcap_process.py): its start (about 0.3 s of a core) is then paid back
PROCESS_ROWS = 3000


def in_process_of_its_own(bridge) -> bool:
    """Whether the run's run.mcap is written by a process of its own (McapProcess): without a
    live view, a run in real time, over a network (its start overlaps the controllers'; in the
    thread, a row's 20-30 us came between the bridge's replies and its next step: 5 % of a
    constant_swing tick), or in process with at least PROCESS_ROWS rows."""
    if not bridge.mcap or bridge.view or not bridge.mcap_process:
        return False
    rows = bridge.sc.steps // bridge.sc.log_every + 1
    return bridge.realtime or bridge.link.transport != "inproc" or rows >= PROCESS_ROWS


def for_bridge(bridge, bus_values: np.ndarray | None = None, writer=None):
    """The run's log as the bridge's options say: run.mcap in the result folder unless
    `bridge.mcap` is false (`--no-mcap`), and the live view on `bridge.view` ("HOST:PORT",
    `--view`) if given. bus_values: what it reads at each row, the bridge's bus by default (or
    a copy of it taken at the row). Written by a process of its own where
    `in_process_of_its_own` (writer: that process, from mcap_process.spawn_writer, if started
    already), else in this thread (McapLog)."""
    from frobot.controllers.roles import FMU_INPUTS, ROLES

    want_file, view = bridge.mcap, bridge.view
    if not want_file and not view:
        return NoLog()
    sc = bridge.sc
    options: dict[str, Any] = dict(
        scenario=sc,
        bus_values=bridge.bus.values if bus_values is None else bus_values,
        slices=bridge.bus.slices,
        plant_outputs=bridge.plant_outputs,
        roles={n: ROLES[n] for n in sc.controllers},
        fmu_inputs=FMU_INPUTS,
        faults=bridge.faults,
        batch_rows=1 if bridge.realtime or view else BATCH_ROWS,
    )
    if in_process_of_its_own(bridge):
        from frobot.bridge.mcap_process import McapProcess

        return McapProcess(bridge.out / "run.mcap", writer=writer, **options)
    assert writer is None, "a writer process for a run.mcap written in this thread"
    return McapLog(bridge.out / "run.mcap" if want_file else None, view=view, quiet=bridge.quiet, **options)
