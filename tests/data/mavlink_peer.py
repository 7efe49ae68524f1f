"""Independent MAVLink peer of the heliwind tests, built on pymavlink (not on the project's code).

Two sub-commands:

* ``autopilot`` plays a heliwind capture (MCAP, JSON messages) to a MAVLink link as a
  helicopter's autopilot would, in real time x ``--rate``, with optional impairments (loss,
  duplicates, reordering, a silence, a reboot). It is what the ``sensor-bridge`` service's
  MAVLink input is tested against.
* ``gcs`` is a ground station: it records every MAVLink message it receives (the heliwind
  downlink) as one JSON line each.

Usage::

    python mavlink_peer.py autopilot --capture CAP.mcap --to udpout:127.0.0.1:PORT
        [--rate R] [--imu highres|scaled] [--airspeed scaled_pressure|vfr_hud]
        [--controls actuator|servo] [--seed N] [--loss P] [--duplicate P] [--reorder P]
        [--silence-at S --silence-s D] [--reboot-at S] [--duration S]
    python mavlink_peer.py gcs --listen udpin:127.0.0.1:PORT --out RECEIVED.jsonl
        [--duration S]

Both use MAVLink 2 with the ``ardupilotmega`` dialect (it contains ``common``); ``--to`` and
``--listen`` take any pymavlink connection string (``udpout:``/``udpin:`` are the usual ones).

The capture (what ``autopilot`` reads)
--------------------------------------
Only four topics are read, by channel topic, each message a JSON object. A non-finite number
is read as NaN where the message's ``nonfinite`` list names it (a scalar field left out, an
array element ``name[i]`` written as 0: heliwind's form), or where the number is JSON ``null``
(older files):

* ``/sensors/imu``: ``t_ns``, ``gyro_radps`` [p, q, r], ``accel_mps2`` [ax, ay, az] (body FRD,
  specific force);
* ``/sensors/ins``: ``t_ns``, ``euler_rad`` [roll, pitch, yaw], ``vel_ned_mps`` [vn, ve, vd],
  ``pos_ned_m`` [n, e, d];
* ``/sensors/air``: ``t_ns``, ``airspeed_mps`` V, ``density_kgpm3`` (0 = unknown);
* ``/fcs/controls``: ``t_ns``, ``controls`` [d_ped, d_lat, d_lon, d_col].

All other topics are ignored. The samples of the four topics form one stream sorted by
``t_ns``; at equal ``t_ns`` the order is controls, ins, air, imu (the IMU last), and samples of
one topic at one time keep their order in the file.

"Capture time" below is ``t_ns`` minus the ``t_ns`` of the first sample of that stream, in
seconds (heliwind captures start at ``t_ns`` = 0, so it is ``t_ns`` itself). ``t`` is the
sample's ``t_ns`` and ``T`` the time stamp written into the messages (``T = t`` unless
``--reboot-at``, below).

The mapping (the reference the Rust tests compare against)
----------------------------------------------------------
Sender ``source_system = 1``, ``source_component = 1``. ``ms(T) = (T // 1_000_000) & 0xFFFFFFFF``
(the u32 ``time_boot_ms``), ``us(T) = T // 1000``. "round" is Python's ``round`` (ties to
even; exact ties practically never occur), and rounded integers are clamped to the field's
range (int16 for SCALED_IMU, uint16 for SERVO_OUTPUT_RAW; NaN gives 0) instead of failing.
MAVLink ``float`` fields are IEEE single precision on the wire: a receiver compares against
the values below rounded to f32.

* HEARTBEAT once per second of capture time, at capture times 0 s, 1 s, 2 s, ... each before
  the samples of the same or a later time (so the first goes before the first sample):
  ``type = MAV_TYPE_HELICOPTER (4)``, ``autopilot = MAV_AUTOPILOT_PX4 (12)``, ``base_mode = 0``,
  ``custom_mode = 0``, ``system_status = MAV_STATE_ACTIVE (4)``, ``mavlink_version = 3``.
* IMU sample -> HIGHRES_IMU: ``time_usec = us(T)``, ``xacc, yacc, zacc = accel_mps2``,
  ``xgyro, ygyro, zgyro = gyro_radps``, ``xmag, ymag, zmag, abs_pressure, diff_pressure,
  pressure_alt, temperature = 0``, ``fields_updated = 0x3F``, ``id = 0``.
  With ``--imu scaled`` SCALED_IMU instead: ``time_boot_ms = ms(T)``,
  ``x/y/zacc = round(a / 9.80665 * 1000)`` (milli-g), ``x/y/zgyro = round(w * 1000)`` (mrad/s),
  ``x/y/zmag = 0``, ``temperature = 0``.
* INS sample -> ATTITUDE then LOCAL_POSITION_NED, both ``time_boot_ms = ms(T)``:
  ATTITUDE ``roll, pitch, yaw = euler_rad``, ``rollspeed = pitchspeed = yawspeed = 0``;
  LOCAL_POSITION_NED ``x, y, z = pos_ned_m``, ``vx, vy, vz = vel_ned_mps``.
* Air sample -> SCALED_PRESSURE: with ``rho = density_kgpm3`` if it is > 0, else 1.225:
  ``time_boot_ms = ms(T)``, ``press_abs = rho * 287.05 * 288.15 / 100`` (hPa),
  ``press_diff = 0.5 * rho * V**2 / 100`` (hPa), ``temperature = 1500`` (cdegC, 15 degC),
  ``temperature_press_diff = 0``. A receiver gets back
  ``rho = press_abs * 100 / (287.05 * (T_C + 273.15))`` and
  ``V = sqrt(2 * press_diff * 100 / rho)``.
  With ``--airspeed vfr_hud`` the same SCALED_PRESSURE goes first (it gives the density; its
  ``press_diff`` is unchanged) and then VFR_HUD: ``airspeed = V * sqrt(rho / 1.225)`` (the
  indicated airspeed), ``groundspeed = heading = throttle = alt = climb = 0``.
* Controls sample -> ACTUATOR_OUTPUT_STATUS: ``time_usec = us(T)``, ``active = 4``,
  ``actuator[i] = 1500 + 500 * controls[i] / 0.5`` for i = 0..3 (unrounded floats), the other
  28 = 0. With ``--controls servo`` SERVO_OUTPUT_RAW instead: ``time_usec = us(T) & 0xFFFFFFFF``
  (u32, it wraps), ``port = 0``, ``servo{i+1}_raw = round(1500 + 500 * controls[i] / 0.5)``
  for i = 0..3, servo5..16 = 0. (The receiver's vehicle file: outputs 1..4, PWM
  min 1000 / trim 1500 / max 2000, a diagonal inverse mixer of 0.5.)

Pacing: the first packet goes out at once, every later event (sample or heartbeat) at its
capture-time offset from the first sample divided by ``--rate`` (``inf`` = as fast as
possible), waited for with ``time.sleep`` against ``time.monotonic``.

Impairments (``--seed N``, default 1, seeds one ``random.Random``)
-----------------------------------------------------------------
Every packet (heartbeats included) is packed with ``msg.pack(mav)`` by one encoder whose
sequence number then advances, so the sequence is the one the sender assigned: a dropped
packet leaves a gap in ``seq``, a duplicate repeats it. For every packet three uniform numbers
are drawn in this order, whatever the probabilities (so a seed gives the same decisions for
the same stream): loss, duplicate, reorder.

* ``--loss P``: the packet is dropped if its loss number < P.
* ``--duplicate P``: a packet that goes out is written twice in a row if its duplicate
  number < P.
* ``--reorder P``: if no packet is held back and the reorder number < P, the packet is held
  back and written right after the next packet that goes out (a held packet is not dropped
  later; at most one is held at a time). A packet still held when a silence begins or the
  playback ends is written then, in order, and not counted as reordered.
* ``--silence-at S --silence-s D``: nothing is sent for the events (samples and heartbeats)
  whose capture time is in [S, S + D); they are skipped, not delayed; the playback goes on
  with the events after.
* ``--reboot-at S``: for the samples from capture time S on, ``T = t - (t0 + S - 0.5 s)``
  with t0 the first sample's ``t_ns`` (with t0 = 0: ``t - (S - 0.5 s)``), so the autopilot's
  clock goes back to 0.5 s and continues. The packets of the events from S on (the heartbeat
  at S included) come from a new encoder, so sequence numbers restart at 0 with the first of
  them.
* ``--duration S``: only events with capture time < S are played (default: the whole capture).

At the end one JSON object is printed on stdout, and the exit status is 0::

    {"sent": {MSG_TYPE: packets written, duplicates included, drops excluded},
     "generated": {MSG_TYPE: packets packed, before impairments},
     "dropped": n, "duplicated": n, "reordered": n,
     "samples": {topic: samples played}, "silenced": samples skipped by the silence,
     "first_t_ns": t of the first sample played (or null), "last_t_ns": ..., "wall_s": s,
     "start_mono_ns": CLOCK_MONOTONIC (ns) of capture time 0: the sample of capture time c is
     due at start_mono_ns + c / rate}

Bad arguments or an unreadable capture: a message on stderr (naming the file), exit status 2.

The ``gcs`` sub-command
-----------------------
Binds ``--listen``, then prints ``listening`` on stdout (flushed), then receives every
MAVLink message (``recv_match(blocking=True, timeout=0.2)`` in a loop) and writes one JSON line
per message to ``--out``, flushed after every line::

    {"type": msg.get_type(), "sysid": ..., "compid": ..., "seq": ...,
     "recv_mono_ns": time.monotonic_ns(), "fields": msg.to_dict() without "mavpackettype"}

The output is strict JSON: non-finite floats, also inside arrays, are written as the
strings ``"nan"``, ``"inf"`` and ``"-inf"`` (never as bare ``NaN``); byte strings (e.g. the
``data`` of a ``BAD_DATA`` entry for a packet that did not parse) as lists of integers; char
arrays as pymavlink decodes them (a string). pymavlink parses the datagrams as one byte
stream, so bytes that are not MAVLink can swallow the packet after them (one or more BAD_DATA
lines instead). It runs until ``--duration`` seconds passed or SIGTERM/SIGINT, then closes
the file and exits 0. An output that cannot be opened or a connection that cannot be made: a
message on stderr, exit status 2.

It keeps up with about 9000 messages/s (a heliwind capture at ``--rate 20``); an unpaced
``autopilot --rate inf`` can overflow the receive buffer, and the lost datagrams are then
missing from the output.
"""
import argparse
import json
import math
import os
import random
import signal
import socket
import sys
import time

# Before pymavlink is imported: its mavutil picks the wire protocol and dialect from these.
os.environ["MAVLINK20"] = "1"
os.environ["MAVLINK_DIALECT"] = "ardupilotmega"

from mcap.reader import make_reader  # noqa: E402
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

SOURCE_SYSTEM = 1
SOURCE_COMPONENT = 1

TOPIC_CONTROLS = "/fcs/controls"
TOPIC_INS = "/sensors/ins"
TOPIC_AIR = "/sensors/air"
TOPIC_IMU = "/sensors/imu"
# The order of the topics at equal t_ns: the IMU last.
TOPIC_RANK = {TOPIC_CONTROLS: 0, TOPIC_INS: 1, TOPIC_AIR: 2, TOPIC_IMU: 3}

G0 = 9.80665  # m/s^2 per g
R_AIR = 287.05  # J/(kg K)
T_ISA_K = 288.15  # K, the 15 degC the SCALED_PRESSURE says
T_ISA_CDEGC = 1500
RHO_SEA_LEVEL = 1.225  # kg/m^3
PWM_TRIM = 1500.0
PWM_HALF_RANGE = 500.0
MIXER = 0.5  # rad per half range of PWM
HIGHRES_FIELDS_ACC_GYRO = 0x3F
ACTUATOR_COUNT = 32
ACTUATOR_ACTIVE = 4
HEARTBEAT_PERIOD_NS = 1_000_000_000
REBOOT_CLOCK_NS = 500_000_000  # the clock reads 0.5 s at the reboot instant
U32 = 0xFFFFFFFF
INT16_MIN, INT16_MAX = -32768, 32767
UINT16_MAX = 0xFFFF
GCS_RECV_TIMEOUT_S = 0.2
GCS_RCVBUF_BYTES = 1 << 22
EXIT_USAGE = 2


class UsageError(Exception):
    """A problem with the arguments or the input files: reported on stderr, exit status 2."""


# --------------------------------------------------------------------------------------------
# Reading the capture


def _num(value):
    """A JSON number of the capture as a float; JSON null (a non-finite number) is NaN."""
    return math.nan if value is None else float(value)


def _vec(values, n):
    if values is None or len(values) != n:
        raise ValueError(f"expected an array of {n} numbers, got {values!r}")
    return [_num(v) for v in values]


def _restore_nonfinite(data):
    """The message with each float its ``nonfinite`` list names set to None (read as NaN)."""
    for entry in data.pop("nonfinite", []):
        name, bracket, index = entry.partition("[")
        if bracket:
            data[name][int(index.rstrip("]"))] = None
        else:
            data[name] = None
    return data


def _parse_sample(topic, data):
    """The fields of one sample that the autopilot needs, as floats."""
    data = _restore_nonfinite(data)
    if topic == TOPIC_IMU:
        return {"gyro": _vec(data["gyro_radps"], 3), "accel": _vec(data["accel_mps2"], 3)}
    if topic == TOPIC_INS:
        return {
            "euler": _vec(data["euler_rad"], 3),
            "vel": _vec(data["vel_ned_mps"], 3),
            "pos": _vec(data["pos_ned_m"], 3),
        }
    if topic == TOPIC_AIR:
        return {"airspeed": _num(data["airspeed_mps"]), "density": _num(data.get("density_kgpm3"))}
    return {"controls": _vec(data["controls"], 4)}


def read_capture(path, duration_ns=None):
    """The samples of the four topics as a list of (t_ns, topic, fields), in playing order.

    With ``duration_ns``, reading stops at the first message whose log time is more than that
    after the first one's (heliwind writes log time = t_ns; the player cuts by t_ns again)."""
    samples = []
    first_log_time = None
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            messages = reader.iter_messages(topics=list(TOPIC_RANK), log_time_order=True)
            for _schema, channel, message in messages:
                if first_log_time is None:
                    first_log_time = message.log_time
                if duration_ns is not None and message.log_time - first_log_time > duration_ns:
                    break
                data = json.loads(message.data)
                fields = _parse_sample(channel.topic, data)
                samples.append((int(data["t_ns"]), channel.topic, fields))
    except Exception as e:  # any failure to read or understand the file
        raise UsageError(f"cannot read the capture {path}: {type(e).__name__}: {e}") from e
    if not samples:
        raise UsageError(f"the capture {path} has no samples of {', '.join(TOPIC_RANK)}")
    # sort is stable: one topic's samples at one time keep their order in the file.
    samples.sort(key=lambda s: (s[0], TOPIC_RANK[s[1]]))
    return samples


# --------------------------------------------------------------------------------------------
# The mapping from samples to MAVLink messages


def pwm(deflection):
    """The PWM value of a control deflection: trim 1500, 500 per 0.5 rad."""
    return PWM_TRIM + PWM_HALF_RANGE * deflection / MIXER


def _round_clamped(x, lo, hi):
    if math.isnan(x):
        return 0
    if math.isinf(x):
        return hi if x > 0 else lo
    return max(lo, min(hi, round(x)))


def time_boot_ms(stamp_ns):
    return (stamp_ns // 1_000_000) & U32


def time_usec(stamp_ns):
    return stamp_ns // 1000


def servo_time_usec(stamp_ns):
    """SERVO_OUTPUT_RAW's time_usec is a u32: it wraps every 2^32 us (71.6 min)."""
    return (stamp_ns // 1000) & U32


def air_data(airspeed, density):
    """(rho, press_abs hPa, press_diff hPa, indicated airspeed) of an air sample."""
    rho = density if density > 0 else RHO_SEA_LEVEL
    press_abs = rho * R_AIR * T_ISA_K / 100.0
    press_diff = 0.5 * rho * airspeed * airspeed / 100.0
    ias = airspeed * math.sqrt(rho / RHO_SEA_LEVEL)
    return rho, press_abs, press_diff, ias


def heartbeat(mav):
    return mav.heartbeat_encode(
        mavlink.MAV_TYPE_HELICOPTER,
        mavlink.MAV_AUTOPILOT_PX4,
        0,
        0,
        mavlink.MAV_STATE_ACTIVE,
    )


def sample_messages(mav, topic, fields, stamp_ns, options):
    """The MAVLink messages of one sample, in sending order."""
    if topic == TOPIC_IMU:
        ax, ay, az = fields["accel"]
        p, q, r = fields["gyro"]
        if options.imu == "scaled":

            def mg(a):
                return _round_clamped(a / G0 * 1000.0, INT16_MIN, INT16_MAX)

            def mrad(w):
                return _round_clamped(w * 1000.0, INT16_MIN, INT16_MAX)

            ms = time_boot_ms(stamp_ns)
            acc = (mg(ax), mg(ay), mg(az))
            gyro = (mrad(p), mrad(q), mrad(r))
            return [mav.scaled_imu_encode(ms, *acc, *gyro, 0, 0, 0, 0)]
        mag_pressure_temperature = (0, 0, 0, 0, 0, 0, 0)
        return [
            mav.highres_imu_encode(
                time_usec(stamp_ns), ax, ay, az, p, q, r, *mag_pressure_temperature,
                HIGHRES_FIELDS_ACC_GYRO, 0,
            )
        ]
    if topic == TOPIC_INS:
        roll, pitch, yaw = fields["euler"]
        vn, ve, vd = fields["vel"]
        n, e, d = fields["pos"]
        ms = time_boot_ms(stamp_ns)
        return [
            mav.attitude_encode(ms, roll, pitch, yaw, 0, 0, 0),
            mav.local_position_ned_encode(ms, n, e, d, vn, ve, vd),
        ]
    if topic == TOPIC_AIR:
        _rho, press_abs, press_diff, ias = air_data(fields["airspeed"], fields["density"])
        ms = time_boot_ms(stamp_ns)
        msgs = [mav.scaled_pressure_encode(ms, press_abs, press_diff, T_ISA_CDEGC, 0)]
        if options.airspeed == "vfr_hud":
            msgs.append(mav.vfr_hud_encode(ias, 0, 0, 0, 0, 0))
        return msgs
    outputs = [pwm(d) for d in fields["controls"]]
    if options.controls == "servo":
        raw = [_round_clamped(x, 0, UINT16_MAX) for x in outputs]
        return [mav.servo_output_raw_encode(servo_time_usec(stamp_ns), 0, *raw, 0, 0, 0, 0)]
    actuator = outputs + [0.0] * (ACTUATOR_COUNT - len(outputs))
    return [mav.actuator_output_status_encode(time_usec(stamp_ns), ACTUATOR_ACTIVE, actuator)]


# --------------------------------------------------------------------------------------------
# The link: packing, impairments, counting


class ImpairedLink:
    """Packs messages with the current encoder and writes them with loss, duplicates and
    reordering drawn from one seeded random generator."""

    def __init__(self, conn, seed, loss, duplicate, reorder):
        self.conn = conn
        self.rng = random.Random(seed)
        self.loss = loss
        self.duplicate = duplicate
        self.reorder = reorder
        self.mav = new_encoder()
        self.held = None  # (type, bytes, duplicate?) of the packet held back
        self.generated = {}
        self.sent = {}
        self.dropped = 0
        self.duplicated = 0
        self.reordered = 0

    def reboot(self):
        """A new encoder: sequence numbers start at 0 again."""
        self.mav = new_encoder()

    def send(self, msg):
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        kind = msg.get_type()
        _count(self.generated, kind)
        u_loss, u_dup, u_reorder = self.rng.random(), self.rng.random(), self.rng.random()
        if u_loss < self.loss:
            self.dropped += 1
            return
        dup = u_dup < self.duplicate
        if self.held is None and u_reorder < self.reorder:
            self.held = (kind, buf, dup)
            return
        self._write(kind, buf, dup)
        if self.held is not None:
            self._write(*self.held)
            self.held = None
            self.reordered += 1

    def flush(self):
        """Writes a packet still held back, in order (not a reordering)."""
        if self.held is not None:
            self._write(*self.held)
            self.held = None

    def _write(self, kind, buf, dup):
        for _ in range(2 if dup else 1):
            self.conn.write(buf)
            _count(self.sent, kind)
        if dup:
            self.duplicated += 1


def _count(counts, key, n=1):
    counts[key] = counts.get(key, 0) + n


def new_encoder():
    return mavlink.MAVLink(None, srcSystem=SOURCE_SYSTEM, srcComponent=SOURCE_COMPONENT)


# --------------------------------------------------------------------------------------------
# autopilot


def _seconds_ns(s):
    return None if s is None else int(round(s * 1e9))


def play(samples, link, options):
    """Plays the samples (and the heartbeats) to the link, paced; returns the summary."""
    t0 = samples[0][0]
    duration_ns = _seconds_ns(options.duration)
    silence = None
    if options.silence_at is not None:
        start = _seconds_ns(options.silence_at)
        silence = (start, start + _seconds_ns(options.silence_s))
    reboot_ns = _seconds_ns(options.reboot_at)
    reboot_offset = None if reboot_ns is None else t0 + reboot_ns - REBOOT_CLOCK_NS
    rebooted = False

    played = {}
    silenced = 0
    first_t = last_t = None
    next_heartbeat_ns = 0  # capture time of the next heartbeat
    wall_start = time.monotonic()

    def wait_until(capture_ns):
        if options.rate == math.inf:
            return
        delay = wall_start + capture_ns / 1e9 / options.rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)

    def reboot_if_due(capture_ns):
        nonlocal rebooted
        if reboot_ns is not None and not rebooted and capture_ns >= reboot_ns:
            link.reboot()
            rebooted = True

    def in_silence(capture_ns):
        if silence is not None and silence[0] <= capture_ns < silence[1]:
            link.flush()  # nothing held back across the silence
            return True
        return False

    for t_ns, topic, fields in samples:
        capture_ns = t_ns - t0
        if duration_ns is not None and capture_ns >= duration_ns:
            break
        while next_heartbeat_ns <= capture_ns:
            if not in_silence(next_heartbeat_ns):
                reboot_if_due(next_heartbeat_ns)
                wait_until(next_heartbeat_ns)
                link.send(heartbeat(link.mav))
            next_heartbeat_ns += HEARTBEAT_PERIOD_NS
        if in_silence(capture_ns):
            silenced += 1
            continue
        reboot_if_due(capture_ns)
        stamp_ns = t_ns - reboot_offset if rebooted else t_ns
        wait_until(capture_ns)
        for msg in sample_messages(link.mav, topic, fields, stamp_ns, options):
            link.send(msg)
        _count(played, topic)
        if first_t is None:
            first_t = t_ns
        last_t = t_ns
    link.flush()
    return {
        "sent": link.sent,
        "generated": link.generated,
        "dropped": link.dropped,
        "duplicated": link.duplicated,
        "reordered": link.reordered,
        "samples": played,
        "silenced": silenced,
        "first_t_ns": first_t,
        "last_t_ns": last_t,
        "wall_s": round(time.monotonic() - wall_start, 6),
        "start_mono_ns": int(wall_start * 1e9),
    }


def _check_autopilot_args(args):
    for name in ("loss", "duplicate", "reorder"):
        p = getattr(args, name)
        if not 0.0 <= p <= 1.0:
            raise UsageError(f"--{name} must be a probability in [0, 1], got {p}")
    if not args.rate > 0:
        raise UsageError(f"--rate must be > 0 (inf: as fast as possible), got {args.rate}")
    if (args.silence_at is None) != (args.silence_s is None):
        raise UsageError("--silence-at and --silence-s go together")
    for name in ("silence_at", "reboot_at", "duration"):
        v = getattr(args, name)
        if v is not None and not (math.isfinite(v) and v >= 0):
            raise UsageError(f"--{name.replace('_', '-')} must be a finite number >= 0, got {v}")
    if args.silence_s is not None and not (math.isfinite(args.silence_s) and args.silence_s > 0):
        raise UsageError(f"--silence-s must be a finite number > 0, got {args.silence_s}")


def run_autopilot(args):
    _check_autopilot_args(args)
    samples = read_capture(args.capture, _seconds_ns(args.duration))
    try:
        conn = mavutil.mavlink_connection(
            args.to,
            source_system=SOURCE_SYSTEM,
            source_component=SOURCE_COMPONENT,
            dialect="ardupilotmega",
        )
    except Exception as e:
        raise UsageError(f"cannot open the link {args.to}: {e}") from e
    try:
        link = ImpairedLink(conn, args.seed, args.loss, args.duplicate, args.reorder)
        summary = play(samples, link, args)
    finally:
        conn.close()
    print(json.dumps(summary), flush=True)
    return 0


# --------------------------------------------------------------------------------------------
# gcs


def json_safe(value):
    """A value of msg.to_dict() as strict JSON: non-finite floats as "nan"/"inf"/"-inf",
    byte strings as lists of integers, tuples as lists."""
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return value
    if isinstance(value, (bytes, bytearray)):
        return list(value)
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    return value


def message_record(msg, recv_mono_ns):
    fields = msg.to_dict()
    fields.pop("mavpackettype", None)
    return {
        "type": msg.get_type(),
        "sysid": msg.get_srcSystem(),
        "compid": msg.get_srcComponent(),
        "seq": msg.get_seq(),
        "recv_mono_ns": recv_mono_ns,
        "fields": json_safe(fields),
    }


def run_gcs(args):
    if args.duration is not None and not (args.duration >= 0):
        raise UsageError(f"--duration must be >= 0, got {args.duration}")
    stop = []

    def on_signal(_signum, _frame):
        stop.append(True)

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    try:
        out = open(args.out, "w", encoding="utf-8")
    except OSError as e:
        raise UsageError(f"cannot write {args.out}: {e}") from e
    with out:
        try:
            conn = mavutil.mavlink_connection(args.listen, dialect="ardupilotmega")
        except Exception as e:
            raise UsageError(f"cannot listen on {args.listen}: {e}") from e
        port = getattr(conn, "port", None)
        if isinstance(port, socket.socket):
            try:  # room for bursts: loopback UDP drops what does not fit in the buffer
                port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, GCS_RCVBUF_BYTES)
            except OSError:
                pass
        print("listening", flush=True)
        deadline = None if args.duration is None else time.monotonic() + args.duration
        try:
            while not stop and (deadline is None or time.monotonic() < deadline):
                msg = conn.recv_match(blocking=True, timeout=GCS_RECV_TIMEOUT_S)
                if msg is None:
                    continue
                record = message_record(msg, time.monotonic_ns())
                out.write(json.dumps(record, allow_nan=False) + "\n")
                out.flush()
        finally:
            conn.close()
    return 0


# --------------------------------------------------------------------------------------------


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.print_usage(sys.stderr)
        raise UsageError(f"{self.prog}: {message}")


def build_parser():
    parser = _Parser(prog="mavlink_peer.py", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    ap = sub.add_parser("autopilot", help="play a heliwind capture as an autopilot")
    ap.add_argument("--capture", required=True, metavar="CAP.mcap", help="the capture to play")
    ap.add_argument("--to", required=True, metavar="LINK", help="e.g. udpout:127.0.0.1:PORT")
    ap.add_argument("--rate", type=float, default=1.0, metavar="R",
                    help="times real time (default 1; inf: unpaced)")
    ap.add_argument("--imu", choices=["highres", "scaled"], default="highres")
    ap.add_argument("--airspeed", choices=["scaled_pressure", "vfr_hud"], default="scaled_pressure")
    ap.add_argument("--controls", choices=["actuator", "servo"], default="actuator")
    ap.add_argument("--seed", type=int, default=1, metavar="N",
                    help="seed of the impairments (default 1)")
    ap.add_argument("--loss", type=float, default=0.0, metavar="P",
                    help="probability of dropping a packet")
    ap.add_argument("--duplicate", type=float, default=0.0, metavar="P",
                    help="probability of sending a packet twice")
    ap.add_argument("--reorder", type=float, default=0.0, metavar="P",
                    help="probability of sending a packet after the next one")
    ap.add_argument("--silence-at", type=float, metavar="S",
                    help="capture time (s) a silence starts")
    ap.add_argument("--silence-s", type=float, metavar="D", help="length (s) of the silence")
    ap.add_argument("--reboot-at", type=float, metavar="S",
                    help="capture time (s) of an autopilot reboot")
    ap.add_argument("--duration", type=float, metavar="S",
                    help="seconds of capture time to play (default: all)")
    ap.set_defaults(run=run_autopilot)

    gcs = sub.add_parser("gcs", help="record every MAVLink message received as JSON lines")
    gcs.add_argument("--listen", required=True, metavar="LINK", help="e.g. udpin:127.0.0.1:PORT")
    gcs.add_argument("--out", required=True, metavar="RECEIVED.jsonl",
                     help="the JSON-lines file to write")
    gcs.add_argument("--duration", type=float, metavar="S",
                     help="seconds to run (default: until SIGTERM/SIGINT)")
    gcs.set_defaults(run=run_gcs)
    return parser


def main(argv=None):
    try:
        args = build_parser().parse_args(argv)
        return args.run(args)
    except UsageError as e:
        print(e, file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
