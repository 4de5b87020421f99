"""An independent client of the live twin: PyPI eclipse-zenoh against `hobtwin serve` and
`hobtwin emulate`, each in its own process. Run by .ci/run in a venv it creates:

    python tests/python/test_client.py target/release/hobtwin

It subscribes to the twin's outputs, queries twin/{id}/state, sends one bad payload, and asserts on
what comes back.
"""

import json
import sys
import threading
import time


from common import free_port, peer_session, start_emulate, start_serve, stop, wait_for

PREFIX = "pyclient/"
HOB = "pyhob"






def main():
    binary = sys.argv[1] if len(sys.argv) > 1 else "target/release/hobtwin"
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    serve = start_serve(binary, endpoint, PREFIX, 60, 60)
    emulate = None
    session = None
    try:
        time.sleep(1.0)
        session = peer_session(endpoint)

        lock = threading.Lock()
        received = {}

        def on_sample(sample):
            topic = str(sample.key_expr).rsplit("/", 1)[-1]
            value = json.loads(sample.payload.to_string())
            with lock:
                received.setdefault(topic, []).append(value)

        # The outputs by name: twin/{id}/* would match twin/{id}/section too and make the twin draw
        # its section every step for this client.
        subscribers = [
            session.declare_subscriber(f"{PREFIX}twin/{HOB}/{topic}", on_sample)
            for topic in ["core_temperature", "doneness", "weight_loss", "moisture", "shrinkage", "status"]
        ]

        def latest(topic):
            with lock:
                values = received.get(topic, [])
                return values[-1] if values else None

        emulate = start_emulate(binary, endpoint, HOB, PREFIX, 60)
        # The burger is placed after the 110 s preheat and cooks; wait for a minute of cooking.
        wait_for(lambda: (latest("core_temperature") or {}).get("time_s", 0) > 60, "a minute of cooking")
        core = latest("core_temperature")
        assert core["core_c"] > 23.0 and core["z2mm_c"] > core["core_c"], core
        for topic in ["moisture", "weight_loss", "shrinkage", "status"]:
            assert latest(topic) is not None, f"nothing on twin/{HOB}/{topic}"
        assert latest("status")["health"] == "running", latest("status")
        # Doneness from the field: a cold spot no warmer than the core, a forecast made at
        # placement (one per minute of cooking here) whose core time lies ahead.
        doneness = latest("doneness")
        assert doneness is not None, f"nothing on twin/{HOB}/doneness"
        assert doneness["state"] in ("heating", "predicting"), doneness
        assert doneness["cold_spot_c"] <= doneness["core_c"] + 1e-9, doneness
        assert 0.0 <= doneness["percent_to_target_pct"] <= 100.0, doneness
        assert doneness["forecast_made_at_s"] is not None, doneness
        assert doneness["core_target_at_s"] > doneness["time_s"], doneness
        assert doneness["core_target_earliest_s"] <= doneness["core_target_at_s"], doneness

        # The full snapshot, fields included.
        replies = list(session.get(f"{PREFIX}twin/{HOB}/state"))
        assert len(replies) == 1, f"{len(replies)} replies"
        snapshot = json.loads(replies[0].ok.payload.to_string())
        assert snapshot["hob"] == HOB and snapshot["scene"] == "burger-f2", snapshot.keys()
        assert snapshot["outputs"]["core_c"] > 23.0
        product = [n for n in snapshot["fields"] if n["body"] == "Product"]
        assert len(product) > 100 and all("temperature_c" in n for n in product)

        # One bad payload: refused with the reason, the twin keeps running.
        before = latest("status")["rejected_inputs"]
        session.put(f"{PREFIX}hob/{HOB}/power", '{"power_w": -3.0, "source_time_s": 1e6}')
        wait_for(lambda: latest("status")["rejected_inputs"] == before + 1, "the rejection on the status topic")
        status = latest("status")
        assert "power_w" in status["last_rejection"], status
        t0 = latest("core_temperature")["time_s"]
        wait_for(lambda: latest("core_temperature")["time_s"] > t0 + 5, "the twin to keep running")
        assert latest("status")["health"] == "running"
        for subscriber in subscribers:
            subscriber.undeclare()
        print(f"python client: core {core['core_c']:.2f} °C at {core['time_s']:.0f} s, "
              f"snapshot with {len(product)} product nodes, bad payload reported: {status['last_rejection']}")
    finally:
        stop(serve, emulate, session)

if __name__ == "__main__":
    main()
