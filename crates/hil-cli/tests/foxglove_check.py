#!/usr/bin/env python3
"""An independent reader of hil-cli recordings: the `mcap` Python package, Foxglove's published
protobuf schemas (`foxglove-schemas-protobuf`) and `mcap-protobuf-support`.

    python3 crates/hil-cli/tests/foxglove_check.py FILE.mcap [FILE2.mcap ...]

Decodes every message of each file: JSON channels against their JSON schema (`jsonschema`),
`foxglove.FrameTransform` / `foxglove.SceneUpdate` with Foxglove's published message classes
and with the descriptor embedded in the file. Checks: every channel has a schema, the
well-known schema names are exact, the frame tree has one root and no frame two parents,
every scene entity names a frame of that tree, log times never go back.
Exit status 0 if every check passes, 1 otherwise.
"""

import json
import sys

import jsonschema
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

WELL_KNOWN = {"/tf": "foxglove.FrameTransform", "/scene": "foxglove.SceneUpdate"}
PUBLISHED = {"foxglove.FrameTransform": FrameTransform, "foxglove.SceneUpdate": SceneUpdate}


def check(path):
    errors = []
    counts = {}
    parents = {}  # child -> parent
    entity_frames = set()
    decoder_factory = DecoderFactory()
    decoders = {}
    validators = {}
    last_time = 0
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None:
            errors.append("no summary section (the file is not complete)")
        else:
            for ch in summary.channels.values():
                schema = summary.schemas.get(ch.schema_id)
                if schema is None:
                    errors.append(f"{ch.topic}: no schema")
                    continue
                want = WELL_KNOWN.get(ch.topic)
                if want is not None and schema.name != want:
                    errors.append(f"{ch.topic}: schema {schema.name!r}, expected {want!r}")
        for schema, channel, message in reader.iter_messages():
            topic = channel.topic
            counts[topic] = counts.get(topic, 0) + 1
            if message.log_time < last_time:
                errors.append(f"{topic}: log time goes back at {message.log_time}")
            last_time = message.log_time
            if schema is None:
                errors.append(f"{topic}: message without a schema")
                continue
            try:
                if channel.message_encoding == "json":
                    if schema.encoding != "jsonschema":
                        errors.append(f"{topic}: json channel with schema encoding {schema.encoding}")
                        continue
                    v = validators.get(schema.id)
                    if v is None:
                        v = jsonschema.Draft202012Validator(json.loads(schema.data))
                        validators[schema.id] = v
                    v.validate(json.loads(message.data))
                elif channel.message_encoding == "protobuf":
                    cls = PUBLISHED.get(schema.name)
                    if cls is None:
                        errors.append(f"{topic}: protobuf schema {schema.name} is not a Foxglove one")
                        continue
                    published = cls()
                    published.ParseFromString(message.data)
                    dec = decoders.get(schema.id)
                    if dec is None:
                        dec = decoder_factory.decoder_for(channel.message_encoding, schema)
                        decoders[schema.id] = dec
                    embedded = dec(message.data)
                    if embedded.SerializeToString(deterministic=True) != published.SerializeToString(
                        deterministic=True
                    ):
                        errors.append(f"{topic}: the embedded and the published schema decode differently")
                    if schema.name == "foxglove.FrameTransform":
                        child, parent = published.child_frame_id, published.parent_frame_id
                        if parents.get(child, parent) != parent:
                            errors.append(f"frame {child} has two parents: {parents[child]}, {parent}")
                        parents[child] = parent
                    else:
                        for e in published.entities:
                            entity_frames.add((e.id, e.frame_id))
                else:
                    errors.append(f"{topic}: unknown message encoding {channel.message_encoding}")
            except Exception as e:  # noqa: BLE001 - report every failure, keep going
                errors.append(f"{topic}: message at {message.log_time} does not decode: {e}")
                if len(errors) > 20:
                    break
    frames = set(parents) | set(parents.values())
    roots = sorted(frames - set(parents))
    if len(roots) != 1:
        errors.append(f"the frame tree has {len(roots)} roots: {roots}")
    for child in parents:
        seen = set()
        f = child
        while f in parents:
            if f in seen:
                errors.append(f"frame cycle through {child}")
                break
            seen.add(f)
            f = parents[f]
    for eid, frame in sorted(entity_frames):
        if frame not in frames:
            errors.append(f"scene entity {eid} names frame {frame!r}, not in the tree {sorted(frames)}")
    total = sum(counts.values())
    print(
        f"{path}: {total} messages on {len(counts)} channels decoded; frame tree root {roots}, "
        f"{len(frames)} frames; {len(entity_frames)} scene entities"
    )
    for e in errors:
        print(f"  FAIL: {e}")
    return not errors


def main():
    if len(sys.argv) < 2:
        print(__doc__)
        return 2
    ok = [check(p) for p in sys.argv[1:]]
    passed = sum(ok)
    print(f"{passed} passed, {len(ok) - passed} failed")
    return 0 if all(ok) else 1


if __name__ == "__main__":
    sys.exit(main())
