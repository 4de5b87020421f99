"""An independent client of the secured fleet (issue #25): PyPI eclipse-zenoh with the dashboard's own
certificate and password against `hobtwin router` with twin-config/zenoh/router.json5 (mutual TLS,
user/password, access control), `hobtwin serve` and `hobtwin emulate` each with their own; `hobtwin
record` as the recorder records the cook, and `hobtwin replay` as hob2 replays it to hob2's twin. Run by
.ci/run in its venv:

    python tests/python/test_secure.py target/release/hobtwin

The certificates are a throwaway test CA made by twin-config/zenoh/make-test-certs.sh; the configs are
the shipped ones pointed at them and at a free port.
"""

import json
import pathlib
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter

from mcap.reader import make_reader

from common import free_port, keeping, wait_for

HOB = "hob1"
# Wall seconds the recorder records (the emulator and the service run at 60×).
RECORD_S = 8.0


def configs(tmp, port):
    """The shipped configs with the temporary certificates and port, written to `tmp`."""
    out = {}
    for name in ["router", "service", "hob1", "hob2", "dashboard", "recorder"]:
        text = pathlib.Path(f"twin-config/zenoh/{name}.json5").read_text()
        text = text.replace("twin-config/zenoh/pki/", f"{tmp}/pki/")
        text = text.replace("/127.0.0.1:7447", f"/127.0.0.1:{port}")
        path = pathlib.Path(tmp) / f"{name}.json5"
        path.write_text(text)
        out[name] = path
    return out


def main():
    import zenoh

    binary = sys.argv[1] if len(sys.argv) > 1 else "target/release/hobtwin"
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(["bash", "twin-config/zenoh/make-test-certs.sh", f"{tmp}/pki", "hob1", "hob2"], check=True)
        files = configs(tmp, free_port())
        logs = pathlib.Path(tmp)

        def start(name, *args):
            """`hobtwin ARGS...`, its standard error in a file (a pipe nobody reads can fill and stall it)."""
            return subprocess.Popen([binary, *args], stderr=open(logs / f"{name}.err", "w"), text=True)

        router = start("router", "router", "--zenoh-config", str(files["router"]))
        serve = emulate = record = replay = session = None
        recording = pathlib.Path(tmp) / "hob1.mcap"
        try:
            time.sleep(1.0)
            serve = start("serve", "serve", "--zenoh-config", str(files["service"]), "--speed", "60",
                          "--forecast-interval", "0")
            # Without a certificate of the fleet's CA this client does not get in.
            text = files["dashboard"].read_text()
            bare = "\n".join(line for line in text.splitlines() if "connect_private_key" not in line
                             and "connect_certificate" not in line)
            refused = zenoh.Config.from_json5(bare)
            try:
                zenoh.open(refused).close()
                raise AssertionError("a client without its certificate connected")
            except zenoh.ZError as e:
                print(f"without a certificate: refused ({e})")

            session = zenoh.open(zenoh.Config.from_file(str(files["dashboard"])))
            lock = threading.Lock()
            cores = []
            subscriber = session.declare_subscriber(f"twin/{HOB}/core_temperature",
                                                    keeping(lock, lambda v: cores.append(v["core_c"])))

            def count():
                with lock:
                    return len(cores)

            # The recorder from before the burger is placed: the session holds the whole cook's start.
            # The hob starts once both are listening (at 60x its cook lasts 11 s).
            record = start("record", "record", "--zenoh-config", str(files["recorder"]), "--out", str(recording),
                           "--duration", str(RECORD_S))
            time.sleep(1.0)
            emulate = start("emulate", "emulate", "--hob", HOB, "--zenoh-config", str(files["hob1"]),
                            "--speed", "60")
            wait_for(lambda: count() >= 5, "five core temperatures of hob1's twin over the secured router")
            replies = list(session.get(f"twin/{HOB}/state", timeout=5.0))
            ok = [r for r in replies if r.ok is not None]
            assert ok, "the dashboard's state query is answered"
            state = json.loads(ok[0].ok.payload.to_string())
            assert state["hob"] == HOB and state["fields"], state.keys()
            # The dashboard may not write the hobs' keys: the router drops it, the twin goes on.
            session.put(f"hob/{HOB}/event", json.dumps({"event": "reset", "source_time_s": 0.0}))
            before = count()
            wait_for(lambda: count() >= before + 3, "hob1's twin going on after the dashboard's dropped reset")
            with lock:
                assert all(b >= a - 5.0 for a, b in zip(cores, cores[1:])), "no restart: the core kept rising"
            subscriber.undeclare()
            print(f"secured fleet: {count()} core temperatures, the state answered, the dashboard's put dropped")

            # The recorder read the hob's inputs and its twin's outputs.
            record.wait(timeout=RECORD_S + 30)
            assert record.returncode == 0, f"record as the recorder failed: {(logs / 'record.err').read_text()}"
            with open(recording, "rb") as f:
                topics = Counter(channel.topic for _, channel, _ in make_reader(f).iter_messages())
            for topic in [f"hob/{HOB}/pan/temperature", f"hob/{HOB}/event", f"twin/{HOB}/core_temperature"]:
                assert topics[topic] > 0, f"the recorder recorded {topic}: {dict(topics)}"
            # hob2 replays hob1's inputs under its own id; hob2's twin predicts from them.
            replayed = []
            hob2_keys = Counter()

            def on_hob2(sample):
                with lock:
                    key = str(sample.key_expr)
                    hob2_keys[key] += 1
                    if key.endswith("/core_temperature"):
                        replayed.append(json.loads(sample.payload.to_string())["core_c"])
                    elif key.endswith("/status"):
                        hob2_keys["last status: " + sample.payload.to_string()[:300]] = 1

            subscriber = session.declare_subscriber("twin/hob2/**", on_hob2)
            replay = start("replay", "replay", str(recording), "--topics", "hob/**", "--remap", f"hob/{HOB}=hob/hob2",
                           "--zenoh-config", str(files["hob2"]))

            def replayed_count():
                with lock:
                    return len(replayed)

            wait_for(lambda: replayed_count() >= 3,
                     lambda: f"hob2's twin predicting from the replayed session (twin/hob2/**: {dict(hob2_keys)})")
            subscriber.undeclare()
            print(f"recorded {sum(topics.values())} messages as the recorder; hob2's replay: "
                  f"{replayed_count()} core temperatures")
        except BaseException:
            for log in sorted(logs.glob("*.err")):
                print(f"--- {log.name} (last 2000 characters)\n{log.read_text()[-2000:]}", file=sys.stderr)
            raise
        finally:
            if session is not None:
                session.close()
            for p in [replay, record, emulate, serve, router]:
                if p is not None:
                    p.send_signal(signal.SIGTERM)
                    try:
                        p.wait(timeout=20)
                    except subprocess.TimeoutExpired:
                        p.kill()


if __name__ == "__main__":
    main()
