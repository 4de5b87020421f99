"""What the independent Python checks share: free ports, waiting with a timeout, a Zenoh peer session
on loopback, a subscriber callback that keeps JSON payloads, and stopping the hobtwin processes they
start."""

import json
import signal
import socket
import subprocess
import time


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(condition, what, timeout_s=90.0):
    """Waits for `condition()`; `what` (a string, or a function giving one) names it when it times out."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what() if callable(what) else what}")


def keeping(lock, keep):
    """A Zenoh callback that parses each sample's JSON payload and hands it to `keep` under `lock`."""
    def on_sample(sample):
        value = json.loads(sample.payload.to_string())
        with lock:
            keep(value)
    return on_sample


def peer_session(endpoint):
    """A Zenoh peer connected to `endpoint`, multicast scouting off."""
    import zenoh

    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("connect/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(config)


def stop(serve, emulate=None, session=None):
    """Closes `session`, ends `emulate`, sends `serve` SIGTERM; asserts serve exits 0 and says so."""
    if session is not None:
        session.close()
    if emulate is not None:
        emulate.terminate()
        emulate.wait(timeout=10)
    serve.send_signal(signal.SIGTERM)
    try:
        code = serve.wait(timeout=20)
    except subprocess.TimeoutExpired:
        serve.kill()
        raise
    stderr = serve.stderr.read()
    assert code == 0, f"serve exited with {code}: {stderr}"
    assert "stopped:" in stderr, stderr


def start_emulate(binary, endpoint, hob, prefix, speed):
    """`hobtwin emulate` of hob `hob` as a peer connected to `endpoint`."""
    return subprocess.Popen(
        [binary, "emulate", "--hob", hob, "--mode", "peer", "--connect", endpoint,
         "--speed", str(speed), "--prefix", prefix],
        stderr=subprocess.PIPE, text=True,
    )


def start_serve(binary, endpoint, prefix, speed, forecast_interval, *extra):
    """`hobtwin serve` listening on `endpoint`, its standard error piped (for `stop`)."""
    return subprocess.Popen(
        [binary, "serve", "--listen", endpoint, "--speed", str(speed), "--forecast-interval",
         str(forecast_interval), "--prefix", prefix, *extra],
        stderr=subprocess.PIPE, text=True,
    )
