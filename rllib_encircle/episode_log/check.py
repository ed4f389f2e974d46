"""Validate an episode file and summarise it: what ``encircle mcap info`` prints.

A file is one of:

- ``ok``: a complete episode. Magic, chunk, data-section and summary CRCs check out; the summary
  (statistics, chunk and message indexes) is there and agrees with the data; every channel has the
  expected topic, schema and encoding; every message decodes; log times increase and equal
  ``step * dt``; scene and metrics counts equal the outcome's length + 1; the name ends in ``.mcap``.
- ``incomplete``: an episode that did not end normally: a ``.part`` file (finished on the way out
  with ``ended_by`` ``interrupted`` / ``closed_early``, or cut short by a killed writer), or a
  ``.mcap`` whose outcome says ``interrupted`` / ``closed_early``.
- ``bad``: anything else, e.g. a ``.mcap`` file cut short (no footer), a CRC mismatch, or a message
  that does not decode.

Example:
    >>> import tempfile
    >>> from pathlib import Path
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     empty = Path(folder) / "empty.mcap"
    ...     _ = empty.write_bytes(b"")
    ...     report = check_file(empty)
    >>> report.status, report.problems[0]
    ('bad', 'not an MCAP file: it does not start with the MCAP magic bytes')
"""

from __future__ import annotations

import io
import os
import zlib
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import (
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Message,
    Metadata,
    Schema,
    Statistics,
)
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory

from rllib_encircle.episode_log.metadata import (
    METADATA_CONFIG,
    METADATA_EPISODE,
    METADATA_OUTCOME,
    SUFFIX,
    EpisodeMeta,
    Outcome,
    config_from_metadata,
)
from rllib_encircle.episode_log.schema import (
    ENCODING,
    EPISODE_INFO_MESSAGES,
    TOPIC_EPISODE,
    TOPIC_METRICS,
    TOPIC_SCENE,
    TOPIC_SCHEMAS,
    sim_time_ns,
)
from rllib_encircle.episode_log.writer import PART_SUFFIX

MAGIC = b"\x89MCAP0\r\n"
MAGIC_SIZE = len(MAGIC)
CRC_SIZE = 4
STATUSES: tuple[str, ...] = ("ok", "incomplete", "bad")


@dataclass
class ChannelInfo:
    """One channel of a file: its topic, schema name and message count."""

    topic: str
    schema: str
    messages: int


@dataclass
class FileReport:
    """What :func:`check_file` found.

    Attributes:
        path: the file.
        size: its size in bytes.
        problems: what makes the file bad (empty for a good file).
        incomplete: why the episode is not complete (empty for a complete one).
        channels: its channels, by topic.
        metadata: its metadata records, name -> key -> value.
        messages: messages read.
        chunks: chunks read.
        compression: the chunks' compression names.
        first_ns: first log time (ns), None without messages.
        last_ns: last log time (ns), None without messages.
    """

    path: Path
    size: int
    problems: list[str] = field(default_factory=list)
    incomplete: list[str] = field(default_factory=list)
    channels: list[ChannelInfo] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    messages: int = 0
    chunks: int = 0
    compression: set[str] = field(default_factory=set)
    first_ns: int | None = None
    last_ns: int | None = None

    @property
    def status(self) -> str:
        """``bad`` with a problem, else ``incomplete`` with a reason, else ``ok``."""
        if self.problems:
            return "bad"
        return "incomplete" if self.incomplete else "ok"

    @property
    def ok(self) -> bool:
        """A complete, valid episode file."""
        return self.status == "ok"


def _records(data: bytes) -> Iterator[McapRecord]:
    """Every record of the file in order (chunks opened), checking chunk and data-section CRCs."""
    yield from StreamReader(io.BytesIO(data), validate_crcs=True).records


def _read_prefix(data: bytes, report: FileReport) -> int:
    """Messages readable before a truncated file's cut; its metadata records go into the report."""
    count = 0
    try:
        for record in StreamReader(io.BytesIO(data)).records:
            count += isinstance(record, Message)
            if isinstance(record, Metadata):
                report.metadata[record.name] = dict(record.metadata)
    except Exception:  # the cut: any error ends the read
        pass
    return count


def check_file(path: str | os.PathLike[str]) -> FileReport:
    """Validate one episode file (see the module docstring for what is checked).

    Args:
        path: the file.

    Returns:
        The report; ``report.ok`` is True only for a complete, valid episode.
    """
    path = Path(path)
    data = path.read_bytes()
    report = FileReport(path=path, size=len(data))
    if path.name.endswith(SUFFIX + PART_SUFFIX):
        report.incomplete.append(f"named *{SUFFIX}{PART_SUFFIX}: still being written, or left by an interrupted run")
    elif not path.name.endswith(SUFFIX):
        report.problems.append(f"the name does not end in {SUFFIX!r}")
    if not data.startswith(MAGIC):
        if report.incomplete and MAGIC.startswith(data):  # a .part file killed before its header reached disk
            report.incomplete.append(f"truncated: cut after {len(data)} bytes, before the MCAP header")
        else:
            report.problems.append("not an MCAP file: it does not start with the MCAP magic bytes")
        return report
    if len(data) < 2 * MAGIC_SIZE or not data.endswith(MAGIC):
        cut = (
            "truncated: no footer or closing magic (the writer never finished; killed while writing?); "
            f"{_read_prefix(data, report)} messages readable before the cut"
        )
        # Expected of a .part file whose writer was killed; a finished name must never be cut short.
        (report.incomplete if report.incomplete else report.problems).append(cut)
        return report
    try:
        records = list(_records(data))
    except Exception as err:  # CRC, decompression or record errors on corrupt bytes: a bad file, not a crash
        report.problems.append(f"unreadable: {type(err).__name__}: {err}")
        return report
    if _check_structure(data, records, report):
        _check_content(records, report)
    return report


def _check_structure(data: bytes, records: list[McapRecord], report: FileReport) -> bool:
    """Header, footer, summary CRC, statistics and indexes; False if the content cannot be checked."""
    problems = report.problems
    kinds = Counter(type(record).__name__ for record in records)
    messages = [r for r in records if isinstance(r, Message)]
    report.messages = len(messages)
    if messages:
        report.first_ns = min(m.log_time for m in messages)
        report.last_ns = max(m.log_time for m in messages)
    if not isinstance(records[0], Header):
        problems.append(f"the first record is a {type(records[0]).__name__}, not a Header")
    footer = records[-1]
    if not isinstance(footer, Footer):
        problems.append("no Footer record")
        return False
    if kinds["DataEnd"] != 1:
        problems.append(f"expected one DataEnd record, found {kinds['DataEnd']}")
    if not any(isinstance(r, DataEnd) and r.data_section_crc != 0 for r in records):
        problems.append("the data section has no CRC")
    if footer.summary_start == 0:
        problems.append("no summary section (Foxglove cannot seek)")
        return True
    summary_end = len(data) - MAGIC_SIZE - CRC_SIZE  # the CRC covers the summary and the footer up to itself
    if footer.summary_crc == 0:
        problems.append("the summary has no CRC")
    elif zlib.crc32(data[footer.summary_start : summary_end]) != footer.summary_crc:
        problems.append("summary CRC mismatch")

    statistics = [r for r in records if isinstance(r, Statistics)]
    if len(statistics) != 1:
        problems.append(f"expected one Statistics record in the summary, found {len(statistics)}")
    else:
        stats = statistics[0]
        counted = Counter(m.channel_id for m in messages)
        if stats.message_count != len(messages):
            problems.append(f"statistics say {stats.message_count} messages, the file holds {len(messages)}")
        if dict(stats.channel_message_counts) != dict(counted):
            problems.append(f"statistics count per channel {dict(stats.channel_message_counts)}, found {dict(counted)}")
    chunk_indexes = [r for r in records if isinstance(r, ChunkIndex)]
    report.chunks = len(chunk_indexes)
    report.compression = {c.compression or "none" for c in chunk_indexes}
    if messages and not chunk_indexes:
        problems.append("no chunk indexes (Foxglove cannot seek)")
    if any(not c.message_index_offsets for c in chunk_indexes) or (chunk_indexes and kinds["MessageIndex"] == 0):
        problems.append("chunks without message indexes")
    if not problems:
        try:
            indexed = sum(1 for _ in make_reader(io.BytesIO(data)).iter_messages())
        except Exception as err:  # corrupt indexes
            problems.append(f"reading through the indexes failed: {type(err).__name__}: {err}")
            return True
        if indexed != len(messages):
            problems.append(f"the indexes reach {indexed} messages, the file holds {len(messages)}")
    return True


def _check_content(records: list[McapRecord], report: FileReport) -> None:
    """Channels, schemas, decoding, metadata, log times and counts."""
    problems = report.problems
    before = len(problems)  # structural problems found so far do not stop these checks
    schemas = {r.id: r for r in records if isinstance(r, Schema)}
    channels = {r.id: r for r in records if isinstance(r, Channel)}
    messages = [r for r in records if isinstance(r, Message)]
    report.metadata = {r.name: dict(r.metadata) for r in records if isinstance(r, Metadata)}
    counts = Counter(m.channel_id for m in messages)
    topic_of = {cid: channel.topic for cid, channel in channels.items()}

    for cid, channel in sorted(channels.items()):
        schema = schemas.get(channel.schema_id)
        name = schema.name if schema is not None else "(none)"
        report.channels.append(ChannelInfo(topic=channel.topic, schema=name, messages=counts[cid]))
        expected = TOPIC_SCHEMAS.get(channel.topic)
        if expected is None:
            problems.append(f"unexpected topic {channel.topic!r}")
        elif name != expected:
            problems.append(f"topic {channel.topic!r} has schema {name!r}, expected {expected!r}")
        if channel.message_encoding != ENCODING or (schema is not None and schema.encoding != ENCODING):
            problems.append(f"topic {channel.topic!r} is not {ENCODING}-encoded")
    missing = sorted(set(TOPIC_SCHEMAS) - set(topic_of.values()))
    if missing:
        problems.append(f"missing topics {missing}")
    if len(set(topic_of.values())) != len(topic_of):
        problems.append("a topic has more than one channel")
    if missing or any(topic not in TOPIC_SCHEMAS for topic in topic_of.values()) or len(problems) > before:
        return

    decoded = _decode(messages, channels, schemas, problems)
    meta = _parse_metadata(report)
    if len(problems) > before or meta is None:
        return
    config, outcome = meta

    by_topic: dict[str, list[tuple[int, Any]]] = {topic: [] for topic in TOPIC_SCHEMAS}
    for message, value in zip(messages, decoded, strict=True):
        by_topic[topic_of[message.channel_id]].append((message.log_time, value))
    times = [m.log_time for m in messages]
    if any(b < a for a, b in zip(times, times[1:], strict=False)):
        problems.append("log times decrease in file order")
    for topic in (TOPIC_SCENE, TOPIC_METRICS):
        stamps = [t for t, _ in by_topic[topic]]
        if any(b <= a for a, b in zip(stamps, stamps[1:], strict=False)):
            problems.append(f"log times on {topic} do not strictly increase")
    steps = [value.step for _, value in by_topic[TOPIC_METRICS]]
    if steps != list(range(len(steps))):
        problems.append(f"{TOPIC_METRICS} steps are not 0, 1, 2, ...: {steps[:5]}...")
    expected_times = [sim_time_ns(step, config.dt) for step in steps]
    for topic in (TOPIC_SCENE, TOPIC_METRICS):
        if [t for t, _ in by_topic[topic]] != expected_times:
            problems.append(f"log times on {topic} are not step * dt from the epoch")
    scenes, metrics, infos = (len(by_topic[t]) for t in (TOPIC_SCENE, TOPIC_METRICS, TOPIC_EPISODE))
    if scenes != metrics:
        problems.append(f"{scenes} scene messages but {metrics} metrics messages")
    if outcome is None:
        report.incomplete.append("no outcome metadata (the episode was never closed)")
        return
    if metrics != outcome.length + 1:
        problems.append(f"{metrics} metrics messages, expected length + 1 = {outcome.length + 1}")
    if outcome.complete and infos != EPISODE_INFO_MESSAGES:
        problems.append(f"{infos} {TOPIC_EPISODE} messages, expected {EPISODE_INFO_MESSAGES}")
    if not outcome.complete:
        report.incomplete.append(f"ended_by={outcome.ended_by} after {outcome.length} steps")
    elif outcome.success != bool(by_topic[TOPIC_METRICS][-1][1].encircled):
        problems.append("the outcome's success disagrees with the last step's encircled flag")


def _decode(
    messages: list[Message], channels: dict[int, Channel], schemas: dict[int, Schema], problems: list[str]
) -> list[Any]:
    """Decode every message with the file's own schemas; record the first failure per topic."""
    factory = DecoderFactory()
    decoders = {cid: factory.decoder_for(c.message_encoding, schemas.get(c.schema_id)) for cid, c in channels.items()}
    decoded: list[Any] = []
    failed: set[int] = set()
    for index, message in enumerate(messages):
        decoder = decoders.get(message.channel_id)
        try:
            if decoder is None:
                raise McapError("no protobuf decoder for this channel")
            decoded.append(decoder(message.data))
        except Exception as err:
            decoded.append(None)
            if message.channel_id not in failed:
                failed.add(message.channel_id)
                topic = channels[message.channel_id].topic
                problems.append(f"message {index} on {topic} does not decode: {type(err).__name__}: {err}")
    return decoded


def _parse_metadata(report: FileReport) -> tuple[Any, Outcome | None] | None:
    """(config, outcome or None) from the metadata, or None after recording a problem."""
    records = report.metadata
    for name in (METADATA_EPISODE, METADATA_CONFIG):
        if name not in records:
            report.problems.append(f"no {name!r} metadata record")
            return None
    try:
        EpisodeMeta.from_metadata(records[METADATA_EPISODE])
        config = config_from_metadata(records[METADATA_CONFIG])
        outcome = Outcome.from_metadata(records[METADATA_OUTCOME]) if METADATA_OUTCOME in records else None
    except ValueError as err:
        report.problems.append(f"metadata does not parse: {err}")
        return None
    return config, outcome


def _kib(size: int) -> str:
    return f"{size / 1024:.1f} KiB"


def format_report(report: FileReport) -> str:
    """A few lines for a person: status, problems or reasons, channels, task, outcome.

    Example:
        >>> print(format_report(FileReport(path=Path("x.mcap"), size=10, problems=["no Footer record"])))
        x.mcap: BAD
          problem: no Footer record
    """
    lines = [f"{report.path}: {report.status.upper()}"]
    lines += [f"  problem: {problem}" for problem in report.problems]
    lines += [f"  incomplete: {reason}" for reason in report.incomplete]
    if report.channels:
        span = ""
        if report.first_ns is not None and report.last_ns is not None:
            span = f", log times {report.first_ns / 1e9:.3f}-{report.last_ns / 1e9:.3f} s (simulation time)"
        compression = "/".join(sorted(report.compression)) or "none"
        lines.append(
            f"  {_kib(report.size)}, {report.chunks} chunk(s) ({compression}), {report.messages} messages{span}"
        )
        width = max(len(c.topic) for c in report.channels)
        schema_width = max(len(c.schema) for c in report.channels)
        for c in report.channels:
            lines.append(f"  {c.topic:<{width}}  {c.schema:<{schema_width}}  {c.messages:>5} msgs")
    episode = report.metadata.get(METADATA_EPISODE, {})
    if episode:
        keys: tuple[str, ...] = ("run", "stage", "episode", "seed", "episode_seed", "policy")
        lines.append("  episode: " + " ".join(f"{k}={episode.get(k, '?')}" for k in keys))
    config = report.metadata.get(METADATA_CONFIG, {})
    if config:
        keys = ("n_robots", "n_obstacles", "target_speed", "frame", "max_steps")
        lines.append("  task: " + " ".join(f"{k}={config.get(k, '?')}" for k in keys))
    outcome = report.metadata.get(METADATA_OUTCOME, {})
    if outcome:
        keys = ("ended_by", "success", "length", "collided", "collision_steps", "mean_per_step_reward")
        lines.append("  outcome: " + " ".join(f"{k}={outcome.get(k, '?')}" for k in keys))
    return "\n".join(lines)
