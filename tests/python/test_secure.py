"""An independent client of the secured fleet (issue #25): PyPI eclipse-zenoh with the dashboard's own
certificate and password against `hobtwin router` with twin-config/zenoh/router.json5 (mutual TLS,
user/password, access control), `hobtwin serve` and `hobtwin emulate` each with their own. Run by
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

from common import free_port, keeping, wait_for

HOB = "hob1"


def configs(tmp, port):
    """The shipped configs with the temporary certificates and port, written to `tmp`."""
    out = {}
    for name in ["router", "service", "hob1", "dashboard"]:
        text = pathlib.Path(f"twin-config/zenoh/{name}.json5").read_text()
        text = text.replace("twin-config/zenoh/pki/", f"{tmp}/pki/")
        text = text.replace("tls/127.0.0.1:7447", f"tls/127.0.0.1:{port}")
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
        router = subprocess.Popen([binary, "router", "--zenoh-config", str(files["router"])],
                                  stderr=subprocess.PIPE, text=True)
        serve = emulate = session = None
        try:
            time.sleep(1.0)
            serve = subprocess.Popen([binary, "serve", "--zenoh-config", str(files["service"]), "--speed", "60",
                                      "--forecast-interval", "0"], stderr=subprocess.PIPE, text=True)
            time.sleep(1.0)
            emulate = subprocess.Popen([binary, "emulate", "--hob", HOB, "--zenoh-config", str(files["hob1"]),
                                        "--speed", "60"], stderr=subprocess.PIPE, text=True)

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
        finally:
            if session is not None:
                session.close()
            for p in [emulate, serve, router]:
                if p is not None:
                    p.send_signal(signal.SIGTERM)
                    try:
                        p.wait(timeout=20)
                    except subprocess.TimeoutExpired:
                        p.kill()


if __name__ == "__main__":
    main()
