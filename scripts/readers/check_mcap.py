#!/usr/bin/env python3
"""Opens an MCAP file with the standard Python reader and decodes every message.

    PYTHONPATH=target/ci-tools/python python3 scripts/readers/check_mcap.py FILE [--time]

Uses the `mcap` package's indexed reader with CRC validation on, and `mcap-ros2-support` to
decode every message from its ros2msg schema. Checks that every field of every message is a
number (or a list of numbers), except the events' `text`, which must be a string. Prints one
JSON object on stdout: the counts per topic, the fields checked per topic (as Foxglove message
paths), the first message of each topic, the metadata and attachment names, and (with --time)
the seconds it took. Exits non-zero, with the reason on stderr, if anything fails.
"""

import argparse
import json
import sys
import time

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def paths(value, prefix=""):
    """The message paths of a decoded ROS 2 message, with their values."""
    if hasattr(value, "__slots__"):
        for name in value.__slots__:
            yield from paths(getattr(value, name), f"{prefix}.{name}")
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            yield from paths(v, f"{prefix}[{i}]")
    else:
        yield prefix, value


def plain(value):
    """A decoded message as JSON-able data."""
    if hasattr(value, "__slots__"):
        return {n: plain(getattr(value, n)) for n in value.__slots__}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("file")
    ap.add_argument("--time", action="store_true", help="report the seconds taken")
    args = ap.parse_args()
    t0 = time.perf_counter()
    counts, fields, first = {}, {}, {}
    with open(args.file, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for _schema, channel, _message, decoded in reader.iter_decoded_messages():
            topic = channel.topic
            counts[topic] = counts.get(topic, 0) + 1
            if topic not in first:
                first[topic] = plain(decoded)
                checked = []
                for path, v in paths(decoded):
                    if path == ".text":
                        if not isinstance(v, str):
                            sys.exit(f"{topic}{path} is {type(v).__name__}, not a string")
                    elif isinstance(v, bool) or not isinstance(v, (int, float)):
                        sys.exit(f"{topic}{path} is {type(v).__name__}, not a number")
                    checked.append(path)
                fields[topic] = checked
        summary = reader.get_summary()
        metadata = sorted(m.name for m in summary.metadata_indexes) if summary else []
        attachments = sorted(a.name for a in summary.attachment_indexes) if summary else []
    out = {
        "reader": "python mcap (validate_crcs=True) + mcap-ros2-support",
        "counts": counts,
        "fields": fields,
        "first": first,
        "metadata": metadata,
        "attachments": attachments,
    }
    if args.time:
        out["seconds"] = time.perf_counter() - t0
    json.dump(out, sys.stdout)
    print()


if __name__ == "__main__":
    main()
