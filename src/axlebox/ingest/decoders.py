"""Per-message decoders, as plug-in factories, and field access on decoded messages.

A factory is called with a channel's message encoding and schema and returns a function
``bytes -> message`` or None when the encoding is not its own (the mcap convention). Factories
are tried in the order of :data:`DECODER_FACTORIES`; each caches its decoders per schema.
These are the fallback for everything :mod:`axlebox.ingest.cdr_fast` cannot decode in bulk.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from typing import Any, Protocol

from axlebox.ingest.records import SchemaRecord

__all__ = [
    "DECODER_FACTORIES",
    "DecoderFactory",
    "JsonDecoderFactory",
    "ProtobufDecoderFactory",
    "Ros2DecoderFactory",
    "decoder_for",
    "field_getter",
    "sequence_getter",
]

Decoder = Callable[[bytes], Any]


class DecoderFactory(Protocol):
    """Returns a decoder for (message encoding, schema), or None when not its encoding."""

    def decoder_for(self, message_encoding: str, schema: SchemaRecord | None) -> Decoder | None:
        """A decoder function, or None."""
        ...


def _mcap_schema(schema: SchemaRecord) -> Any:
    from mcap.records import Schema

    return Schema(id=schema.id, name=schema.name, encoding=schema.encoding, data=schema.data)


class _McapSupportFactory:
    """One of mcap's ``*-support`` decoder factories, for one message encoding and one schema
    encoding (imported on first use: only the encodings a file has cost their import)."""

    module = ""
    encoding = ""
    schema_encoding = ""

    def __init__(self) -> None:
        self._factory: Any = None

    def decoder_for(self, message_encoding: str, schema: SchemaRecord | None) -> Decoder | None:
        """A decoder for this encoding and schema encoding, or None."""
        if (
            message_encoding != self.encoding
            or schema is None
            or schema.encoding != self.schema_encoding
        ):
            return None
        if self._factory is None:
            from importlib import import_module

            self._factory = import_module(self.module).DecoderFactory()
        dec: Decoder | None = self._factory.decoder_for(self.encoding, _mcap_schema(schema))
        return dec


class Ros2DecoderFactory(_McapSupportFactory):
    """ROS 2 CDR messages with ``ros2msg`` schemas, through mcap-ros2-support."""

    module, encoding, schema_encoding = "mcap_ros2.decoder", "cdr", "ros2msg"


class ProtobufDecoderFactory(_McapSupportFactory):
    """Protobuf messages with a ``FileDescriptorSet`` schema, through mcap-protobuf-support."""

    module, encoding, schema_encoding = "mcap_protobuf.decoder", "protobuf", "protobuf"


class JsonDecoderFactory:
    """JSON messages (schema ``jsonschema`` or none); the schema is not enforced per message."""

    def decoder_for(self, message_encoding: str, schema: SchemaRecord | None) -> Decoder | None:
        """A decoder for ``json``, or None."""
        if message_encoding != "json":
            return None
        if schema is not None and schema.encoding not in ("jsonschema", ""):
            return None
        return json.loads


#: The factories tried in order (extend this tuple to plug in another encoding).
DECODER_FACTORIES: tuple[Callable[[], DecoderFactory], ...] = (
    Ros2DecoderFactory,
    ProtobufDecoderFactory,
    JsonDecoderFactory,
)


def decoder_for(
    factories: list[DecoderFactory], message_encoding: str, schema: SchemaRecord | None
) -> Decoder | None:
    """The first decoder any factory offers, or None."""
    for factory in factories:
        dec = factory.decoder_for(message_encoding, schema)
        if dec is not None:
            return dec
    return None


_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def field_getter(path: str) -> Callable[[Any], float]:
    """A function that reads ``path`` (``a.b[2].c``) from a decoded message as a float.

    Works on attribute objects (ROS 2, protobuf) and dicts/lists (JSON) alike.
    Missing fields raise ``KeyError``.
    """
    steps: list[str | int] = []
    for name, index in _TOKEN.findall(path):
        steps.append(int(index) if index else name)

    def get(msg: Any) -> float:
        obj = msg
        for step in steps:
            if isinstance(step, int):
                try:
                    obj = obj[step]
                except (IndexError, TypeError) as err:
                    raise KeyError(path) from err
            elif isinstance(obj, dict):
                if step not in obj:
                    raise KeyError(path)
                obj = obj[step]
            else:
                try:
                    obj = getattr(obj, step)
                except AttributeError as err:
                    raise KeyError(path) from err
        if isinstance(obj, str):  # protobuf's JSON mapping writes 64-bit ints as strings
            return float(obj)
        return float(obj)

    return get


def sequence_getter(path: str) -> Callable[[Any], list[float]]:
    """A function that reads the sequence at ``path`` (e.g. ``data``) as a list of floats."""
    steps = [name for name, _ in _TOKEN.findall(path)]

    def get(msg: Any) -> list[float]:
        obj = msg
        for step in steps:
            if isinstance(obj, dict):
                if step not in obj:
                    raise KeyError(path)
                obj = obj[step]
            else:
                try:
                    obj = getattr(obj, step)
                except AttributeError as err:
                    raise KeyError(path) from err
        if isinstance(obj, str | dict):
            raise TypeError(f"{path} is not a sequence")
        return [float(x) for x in obj]

    return get
