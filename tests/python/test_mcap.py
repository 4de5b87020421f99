"""An independent check of the MCAP files: PyPI `mcap` reads a shipped sample session and a
session recorded live by `hobtwin record` while `hobtwin replay` played the sample into `hobtwin
serve`, each in its own process around an in-process `hobtwin router`. Run by .ci/run in a venv:

    python tests/python/test_mcap.py target/release/hobtwin

It asserts the channels, schemas, message counts and time range the recording must have.
"""

import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections import Counter

from mcap.reader import make_reader

PREFIX = "pymcap/"
HOB = "burger-f2"
SAMPLE = "replay/burger-f2.mcap"
RATE = 40.0
OFFSET_S = 100.0
DURATION_S = 120.0
NS = 1_000_000_000


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def read(path):
    """(schemas by channel topic, messages as (topic, log_time, publish_time, data), metadata)."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        messages = []
        channels = {}
        for schema, channel, message in reader.iter_messages():
            channels[channel.topic] = (
                channel.message_encoding,
                schema.name if schema else None,
                schema.encoding if schema else None,
            )
            messages.append((channel.topic, message.log_time, message.publish_time, message.data))
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        summary = reader.get_summary()
    return channels, messages, metadata, summary


def check_sample():
    channels, messages, metadata, summary = read(SAMPLE)
    assert summary is not None, "the sample has a summary"
    for kind, schema in [("pan/temperature", "hobtwin.pan_temperature"), ("power", "hobtwin.power"),
                         ("event", "hobtwin.event")]:
        topic = f"hob/{HOB}/{kind}"
        assert channels[topic] == ("json", schema, "jsonschema"), channels.get(topic)
    counts = Counter(t for t, *_ in messages)
    assert counts[f"hob/{HOB}/event"] == 2, counts
    assert counts[f"hob/{HOB}/pan/temperature"] == counts[f"hob/{HOB}/power"] > 1000, counts
    events = [json.loads(d) for t, _, _, d in messages if t.endswith("/event")]
    assert [e["event"] for e in events] == ["placed", "removed"], events
    assert "emulated, not measured" in metadata["hobtwin"]["source"], metadata
    # publish_time is the hob's clock: the payload's source_time_s in ns.
    for t, log, pub, data in messages:
        assert pub == round(json.loads(data)["source_time_s"] * NS), (t, pub, data)
    return messages


def main():
    binary = sys.argv[1] if len(sys.argv) > 1 else "target/release/hobtwin"
    sample = check_sample()
    first = min(log for _, log, _, _ in sample)
    window = [m for m in sample if first + OFFSET_S * NS <= m[1] <= first + (OFFSET_S + DURATION_S) * NS]
    expected = Counter(PREFIX + t for t, *_ in window)

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    tmp = tempfile.mkdtemp()
    out = os.path.join(tmp, "live.mcap")
    served = os.path.join(tmp, "served.mcap")
    env = dict(os.environ, RUST_LOG="error")
    router = subprocess.Popen([binary, "router", "--listen", endpoint], env=env)
    processes = [router]
    try:
        time.sleep(1.0)
        serve = subprocess.Popen([binary, "serve", "--connect", endpoint, "--prefix", PREFIX,
                                  "--speed", str(RATE), "--forecast-interval", "60", "--record", served],
                                 env=env)
        processes.append(serve)
        record = subprocess.Popen([binary, "record", "--connect", endpoint, "--prefix", PREFIX,
                                   "--out", out, "--scene", HOB], env=env)
        processes.append(record)
        time.sleep(2.0)
        replay = subprocess.run([binary, "replay", SAMPLE, "--connect", endpoint, "--rate", str(RATE),
                                 "--start-offset", str(OFFSET_S), "--duration", str(DURATION_S),
                                 "--remap", f"hob={PREFIX}hob"], env=env, timeout=120)
        assert replay.returncode == 0, replay
        time.sleep(1.5)
        record.send_signal(signal.SIGINT)
        assert record.wait(timeout=30) == 0, "the recorder exits cleanly on Ctrl-C"
        serve.send_signal(signal.SIGTERM)
        assert serve.wait(timeout=30) == 0, "serve --record exits cleanly on SIGTERM"
    finally:
        for p in reversed(processes):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
                try:
                    p.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    p.kill()

    channels, messages, metadata, summary = read(out)
    assert summary is not None and summary.statistics is not None, "the recording was finished"
    assert summary.statistics.message_count == len(messages)
    counts = Counter(t for t, *_ in messages)
    # Every replayed input arrived and was recorded, on the channels and schemas of the sample.
    for topic, n in expected.items():
        assert counts[topic] == n, (topic, counts[topic], n)
        kind = topic.split("/", 3)[3]
        assert channels[topic] == ("json", "hobtwin." + kind.replace("/", "_"), "jsonschema"), channels[topic]
    # The twin's outputs, each with its schema.
    for kind in ["core_temperature", "moisture", "weight_loss", "shrinkage", "doneness", "status"]:
        topic = f"{PREFIX}twin/{HOB}/{kind}"
        assert counts[topic] > 0, (topic, counts)
        assert channels[topic] == ("json", "hobtwin." + kind, "jsonschema"), channels[topic]
    # At most one prediction per model step (1 s of the hob's clock), and most of them.
    cooked = sum(1 for m in window if m[0].endswith("pan/temperature") and m[2] >= 110 * NS) / 2
    assert 0.5 * cooked <= counts[f"{PREFIX}twin/{HOB}/core_temperature"] <= cooked + 2, (counts, cooked)
    # Inputs keep the hob's clock as publish time, the same as in the sample.
    sample_pub = sorted(m[2] for m in window if m[0].endswith("power"))
    live_pub = sorted(pub for t, _, pub, _ in messages if t.endswith(f"hob/{HOB}/power"))
    assert sample_pub == live_pub
    # Log time is the receive time: the window took DURATION_S / RATE of wall time to replay.
    inputs = [log for t, log, _, _ in messages if "/hob/" in t]
    span = (max(inputs) - min(inputs)) / NS
    assert 0.8 * DURATION_S / RATE <= span <= DURATION_S / RATE + 2.0, span
    assert abs(min(inputs) / NS - time.time()) < 600, "log times are Unix times"
    assert metadata["hobtwin"]["scene"] == HOB, metadata
    assert metadata["hobtwin.session"]["hobs"] == HOB, metadata
    # `serve --record` holds the same inputs and predictions as the separate recorder.
    _, served_messages, served_metadata, served_summary = read(served)
    assert served_summary is not None, "serve --record finished its file"
    served_counts = Counter(t for t, *_ in served_messages)
    for topic, n in counts.items():
        if not topic.endswith("/status"):
            assert served_counts[topic] == n, (topic, served_counts[topic], n)
    assert served_metadata["hobtwin"]["recorder"] == "hobtwin serve --record", served_metadata
    print(f"mcap check: {len(messages)} messages on {len(channels)} channels over {span:.2f} s; "
          f"{counts[f'{PREFIX}twin/{HOB}/core_temperature']} predictions")


if __name__ == "__main__":
    main()
