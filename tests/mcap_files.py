"""MCAP files that are not episodes, for tests of the readers' refusals."""

from __future__ import annotations

from pathlib import Path

from mcap.writer import Writer as McapWriter


def write_foreign_mcap(path: Path) -> Path:
    """A valid MCAP file at ``path`` with one JSON message on ``/things`` and none of our episode's channels."""
    with open(path, "wb") as stream:
        writer = McapWriter(stream)
        writer.start()
        schema = writer.register_schema("Thing", "jsonschema", b"{}")
        channel = writer.register_channel("/things", "json", schema)
        writer.add_message(channel, log_time=1, publish_time=1, data=b"{}")
        writer.finish()
    return path
