"""SensaGram (github.com/umer0586/SensaGram, v1.5.0): one compact JSON object per sensor event or GPS fix.

What the app sends (``SensorStreamer.onSensorChanged``): a map built in the order ``timestamp`` (the event's
``Long`` nanoseconds since boot), ``values`` (its ``float[]``), ``type`` (the sensor's string type), written
by Jackson 2.10 (no spaces; floats as ``Float.toString``), e.g.
``{"timestamp":3600500000000,"values":[0.0,6.9343486,6.9343486],"type":"android.sensor.gravity"}``.
``android.sensor.rotation_vector`` carries x, y, z, w and the heading accuracy [rad] on Android 4.3 and
later (x, y, z[, w] before). With GPS streaming on, location fixes come as separate datagrams whose
``type`` is ``android.gps`` (counted as ``ignored_sensor``). Every sensor uses one socket, so one source
port, until streaming is restarted.
"""

from __future__ import annotations

from collections.abc import Sequence

from drivers.phone.javafmt import double_to_string, float_to_string
from drivers.phone.packets import (
    PacketRejected,
    PhoneSample,
    checked_gravity,
    numbers,
    orientation_from_rotation_vector,
)

GRAVITY, ROTATION_VECTOR = "android.sensor.gravity", "android.sensor.rotation_vector"
USED_TYPES = (GRAVITY, ROTATION_VECTOR)
MAX_TIMESTAMP_NS = 2**63 - 1  # a Java long


def parse_sensagram(doc: dict) -> PhoneSample:
    """One SensaGram datagram (sensor types other than gravity and rotation vector: ``ignored_sensor``)."""
    kind = doc.get("type")
    if kind not in USED_TYPES:
        raise PacketRejected("ignored_sensor", f"SensaGram type {kind!r} is not used; stream gravity and "
                             "rotation vector")
    stamp_ns = doc.get("timestamp")
    if type(stamp_ns) is not int or not 0 <= stamp_ns <= MAX_TIMESTAMP_NS:
        raise PacketRejected("schema", "SensaGram timestamp must be an integer in [0, 2^63) [ns]")
    if kind == GRAVITY:
        gravity = checked_gravity(numbers(doc.get("values"), "values", (3,)))
        return PhoneSample("sensagram", phone_time_s=stamp_ns * 1e-9, gravity_mps2=gravity)
    values = numbers(doc.get("values"), "values", (3, 4, 5))
    return PhoneSample("sensagram", phone_time_s=stamp_ns * 1e-9,
                       orientation_rad=orientation_from_rotation_vector(values[:4]))


def encode_event(kind: str, timestamp_ns: int, values: Sequence[float]) -> bytes:
    """The datagram SensaGram sends for one sensor event (``values`` are rounded to 32-bit floats)."""
    body = ",".join(float_to_string(v) for v in values)
    return f'{{"timestamp":{int(timestamp_ns)},"values":[{body}],"type":"{kind}"}}'.encode()


def encode_location(longitude_deg: float, latitude_deg: float, altitude_m: float, time_ms: int,
                    elapsed_ns: int, bearing_deg: float = 0.0, accuracy_m: float = 5.0, speed_mps: float = 0.0,
                    api_level: int = 34) -> bytes:
    """The ``android.gps`` datagram of ``SensorStreamer``'s ``Location.toJson`` (fields by ``api_level``)."""
    fields = [('"type"', '"android.gps"'), ('"longitude"', double_to_string(longitude_deg)),
              ('"latitude"', double_to_string(latitude_deg)), ('"altitude"', double_to_string(altitude_m)),
              ('"bearing"', float_to_string(bearing_deg)), ('"accuracy"', float_to_string(accuracy_m)),
              ('"speed"', float_to_string(speed_mps)), ('"time"', str(int(time_ms)))]
    if api_level >= 26:
        fields += [('"speedAccuracyMetersPerSecond"', float_to_string(0.5)),
                   ('"bearingAccuracyDegrees"', float_to_string(10.0)),
                   ('"elapsedRealtimeNanos"', str(int(elapsed_ns))),
                   ('"verticalAccuracyMeters"', float_to_string(3.0))]
    if api_level >= 33:
        fields.append(('"elapsedRealtimeAgeMillis"', "0"))
    if api_level >= 29:
        fields.append(('"elapsedRealtimeUncertaintyNanos"', double_to_string(1.0e6)))
    return ("{" + ",".join(f"{k}:{v}" for k, v in fields) + "}").encode()
