"""The dispatcher that recognises every accepted datagram format.

- the project's own JSON packet (:mod:`drivers.phone.packets`), the only one that can be signed;
- SensaGram's JSON sensor events (:mod:`drivers.phone.sensagram`), told apart by their ``type`` key;
- Sensorstream IMU+GPS CSV lines, layout v1 or v2 (:mod:`drivers.phone.sensorstream`).

Neither app carries buttons or a sequence number, so neither can be signed: with ``--phone-pair-key`` only the
project format is accepted.
"""

from __future__ import annotations

from drivers.phone.packets import PacketRejected, PhoneSample, load_json, parse_project, verify
from drivers.phone.sensagram import parse_sensagram
from drivers.phone.sensorstream import parse_sensorstream

APP_FORMATS = ("sensagram", "sensorstream")  # PhoneSample.source values of packets without buttons


def decode_datagram(data: bytes, key: bytes | None) -> PhoneSample:
    """Any accepted datagram -> PhoneSample; PacketRejected otherwise (never another exception)."""
    if key is not None:
        data = verify(data, key)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise PacketRejected("not_utf8", "datagram is not UTF-8") from None
    if text.lstrip().startswith("{"):
        doc = load_json(text)
        if not isinstance(doc, dict):
            raise PacketRejected("malformed", "JSON datagram is not an object")
        if "type" in doc and key is None:
            return parse_sensagram(doc)
        return parse_project(doc)
    if key is not None:
        raise PacketRejected("schema", "with --phone-pair-key only the project's JSON packets are accepted")
    return parse_sensorstream(text)
