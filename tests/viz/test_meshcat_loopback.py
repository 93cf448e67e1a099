"""The live viewer's meshcat server listens on 127.0.0.1 only, and the viewer and
recorder never change the simulation."""

from __future__ import annotations

import socket
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from conesim.cli import main
from conesim.loop import ClosedLoop
from conesim.scenario import load_scenario
from conesim.viz.meshcat_server import LoopbackServer, start_loopback_server
from conesim.viz.meshcat_viewer import MeshcatRecorder, MeshcatViewer
from conesim.viz.plots import PlotRecorder


def listen_addresses(port: int) -> set[str]:
    """Local addresses of the TCP sockets in LISTEN state on ``port``, from
    /proc/net/tcp and tcp6 (hex little-endian addresses, state 0A = LISTEN)."""
    found: set[str] = set()
    for table, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        try:
            lines = Path(table).read_text(encoding="ascii").splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr_hex, port_hex = local.split(":")
            if state != "0A" or int(port_hex, 16) != port:
                continue
            raw = bytes.fromhex(addr_hex)
            if width == 8:
                found.add(socket.inet_ntop(socket.AF_INET, raw[::-1]))
            else:
                words = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
                found.add(socket.inet_ntop(socket.AF_INET6, words))
    return found


def non_loopback_ip() -> str | None:
    """This machine's address on its default route (no packet is sent), if any."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("192.0.2.1", 9))
            ip = s.getsockname()[0]
        except OSError:
            return None
    return None if ip.startswith("127.") or ip == "0.0.0.0" else ip


def _refused(ip: str, port: int) -> bool:
    try:
        with socket.create_connection((ip, port), timeout=2):
            return False
    except (ConnectionRefusedError, TimeoutError, OSError):
        return True


@pytest.fixture
def server():
    s = start_loopback_server()
    yield s
    s.close()


def test_server_listens_on_loopback_only(server: LoopbackServer):
    zmq_port, web_port = server.ports
    for port in (zmq_port, web_port):
        assert listen_addresses(port) == {"127.0.0.1"}, port
    ip = non_loopback_ip()
    if ip is not None:  # the strongest check: the machine's own LAN address refuses
        assert _refused(ip, web_port) and _refused(ip, zmq_port)
    with urllib.request.urlopen(server.web_url, timeout=10) as r:  # and loopback serves
        assert r.status == 200 and b"meshcat" in r.read().lower()


def test_the_check_catches_meshcats_default_server():
    """meshcat's own server binds its web port on every interface: the same check must
    see that (else the test above could not fail)."""
    from meshcat.servers.zmqserver import start_zmq_server_as_subprocess

    proc, _zmq_url, web_url = start_zmq_server_as_subprocess()
    try:
        web_port = int(web_url.split(":")[2].split("/")[0])
        assert listen_addresses(web_port) - {"127.0.0.1"}, listen_addresses(web_port)
    finally:
        proc.kill()
        proc.wait()
        for f in (proc.stdout, proc.stderr):
            f.close()


def _run(observers, seconds: float = 1.5):
    scenario, path = load_scenario("slalom_2")
    loop = ClosedLoop(scenario, path, observers=observers, sensors=True)
    loop.run(seconds)
    return loop


def test_viewer_and_recorder_do_not_change_the_run(server: LoopbackServer):
    viewer = MeshcatViewer(realtime=False, zmq_url=server.zmq_url)
    recorder = MeshcatRecorder(every=5)
    try:
        watched = _run([viewer, recorder, PlotRecorder()])
        html = viewer.vis.static_html()
    finally:
        viewer.close()
    plain = _run([])
    for key in ("true_pose", "est_pose", "speed_mps", "steer_rad"):
        np.testing.assert_array_equal(np.array(watched.log[key]), np.array(plain.log[key]))
    # The live server holds the scene the viewer drew: car, ghost, cones, paths, cloud.
    assert len(html) > 1_000_000
    assert recorder.frames == 15  # 1.5 s = 75 control periods at 50 Hz, every 5th: 0, 5, ..., 70
    nodes = _node_paths(recorder)
    for name in ("car", "ghost", "cones", "planned", "mapped", "driven_est", "cloud", "ground"):
        assert any(p.startswith(f"/meshcat/conesim/{name}") for p in nodes), name


def _node_paths(recorder: MeshcatRecorder) -> list[str]:
    out: list[str] = []

    def walk(node, prefix):
        for k, v in node.items():
            out.append(f"{prefix}/{k}")
            walk(v, f"{prefix}/{k}")

    walk(recorder.window.tree, "")
    return out


def test_cli_viewer_prints_its_loopback_url(tmp_path, capsys):
    """``conesim run --viewer`` (stdin is not a TTY under pytest: it does not wait)."""
    rc = main(
        ["run", "slalom_2", "--duration", "0.3", "--quiet", "--viewer", "--out", str(tmp_path)]
    )
    assert rc == 0
    err = capsys.readouterr().err
    assert "viewer (127.0.0.1 only): http://127.0.0.1:" in err
