"""The console without a browser: configuration, input checks, the token gate, the
loop, recording, and experiment mode with a simulated operator."""

from __future__ import annotations

import contextlib
import csv
import http.server
import io
import itertools
import socket
import threading
import time
import urllib.error
import urllib.request
import wave
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("viser")

from adaptive_autonomy.console import Console, ConsoleConfig
from adaptive_autonomy.console.bell import LENGTH_S, RATE, bell_html, bell_wav
from adaptive_autonomy.console.gate import COOKIE, TokenGate, check_request
from adaptive_autonomy.console.scene import geom_mesh
from adaptive_autonomy.errors import ConfigError
from adaptive_autonomy.sim import Cell
from adaptive_autonomy.study.runner import TRIAL_COLUMNS


@pytest.fixture(scope="module")
def cell() -> Cell:
    return Cell()


def _wait(cond: Any, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


@contextlib.contextmanager
def _alive(console: Console, goal: np.ndarray, wxyz: np.ndarray):
    """A live browser: its input comes again every 50 ms (the page's heartbeat resends
    its camera; here the proxy is sent again)."""
    stop = threading.Event()

    def beat() -> None:
        while not stop.wait(0.05):
            console.on_proxy(0, goal, wxyz)

    t = threading.Thread(target=beat, daemon=True)
    t.start()
    try:
        yield
    finally:
        stop.set()
        t.join(timeout=2)


def _port_free(port: int) -> bool:
    """True when nothing listens on the port (connections in TIME_WAIT may remain, as a
    restarted server's SO_REUSEADDR allows)."""
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
            s.listen()
        except OSError:
            return False
    return True


# -- configuration -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"mode": "X"}, "unknown mode"),
        ({"operator": "robot"}, "operator"),
        ({"port": 70000}, "port"),
        ({"sample_rate_hz": 0.0}, "sample_rate_hz"),
        ({"stream_hz": 500.0}, "stream_hz"),
        ({"trials": 0}, "trials"),
        ({"time_limit_s": float("nan")}, "time_limit_s"),
        ({"token": "short"}, "16 characters"),
        ({"token": "fifteen-chars-x"}, "16 characters"),
        ({"tls_cert": "c.pem"}, "both a certificate and its key"),
        ({"time_scale": 100.0}, "time_scale"),
        ({"zenoh_domain": 233}, "zenoh_domain"),
        ({"zenoh_domain": "7"}, "zenoh_domain"),
    ],
)
def test_bad_options_are_refused_with_a_clear_error(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        ConsoleConfig(**kwargs)


@pytest.mark.parametrize(
    "host, needs",
    [("127.0.0.1", False), ("localhost", False), ("::1", False), ("127.0.0.2", False),
     ("0.0.0.0", True), ("192.168.1.20", True), ("::", True), ("my-host", True)],
)  # fmt: skip
def test_a_token_is_required_beyond_loopback(host: str, needs: bool) -> None:
    assert ConsoleConfig(host=host).needs_token() is needs
    assert ConsoleConfig(host=host, token="given-token-16-chars").needs_token() is True


# -- the token gate ----------------------------------------------------------------------


def test_the_gate_decides_on_the_url_token_and_the_cookie() -> None:
    tok = "abcdefgh12345"
    get = "GET {} HTTP/1.1\r\nHost: x\r\n{}\r\n"
    assert check_request(get.format("/", ""), tok) == ("refuse", None)
    assert check_request(get.format("/?token=wrong", ""), tok) == ("guess", None)  # counted
    assert check_request(get.format("/?token=" + tok, ""), tok) == ("redirect", "/")
    assert check_request(get.format(f"/?a=1&token={tok}", ""), tok) == ("redirect", "/?a=1")
    cookie = f"Cookie: other=1; {COOKIE}={tok}\r\n"
    assert check_request(get.format("/", cookie), tok) == ("pass", None)
    bad_cookie = f"Cookie: {COOKIE}=nope\r\n"
    assert check_request(get.format("/", bad_cookie), tok) == ("guess", None)
    assert check_request("garbage\r\n\r\n", tok) == ("refuse", None)
    # A redirect never leaves the site: "/\\evil.example" is "//evil.example" to a browser.
    for evil in ("/\\evil.example/", "//evil.example/", "/\\/evil.example"):
        assert check_request(get.format(f"{evil}?token={tok}", ""), tok) == ("redirect", "/")


def test_a_page_of_another_site_may_not_connect() -> None:
    ws = (
        "GET /ws HTTP/1.1\r\nHost: 127.0.0.1:8080\r\nUpgrade: websocket\r\n"
        "Connection: Upgrade\r\nOrigin: {}\r\n\r\n"
    )
    for token in (None, "a-token-of-16-chars"):
        cookie_ok = "pass" if token is None else "refuse"
        assert check_request(ws.format("http://127.0.0.1:8080"), token)[0] == cookie_ok
        for foreign in ("http://evil.example", "http://127.0.0.1:9999", "null"):
            assert check_request(ws.format(foreign), token) == ("foreign", None)
    plain = "GET / HTTP/1.1\r\nHost: 127.0.0.1:8080\r\n\r\n"  # no Origin: a navigation
    assert check_request(plain, None) == ("pass", None)


class _Upstream(http.server.BaseHTTPRequestHandler):
    def do_GET(self) -> None:
        body = b"upstream says hi"
        self.send_response(200)
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args: Any) -> None:
        pass


def test_the_gate_refuses_redirects_with_a_cookie_and_passes_through() -> None:
    up = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Upstream)
    threading.Thread(target=up.serve_forever, daemon=True).start()
    tok = "gate-test-token"
    gate = TokenGate("127.0.0.1", 0, up.server_address[1], tok)
    try:
        base = f"http://127.0.0.1:{gate.port}"
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(base + "/", timeout=5)
        assert err.value.code == 403
        err.value.close()
        # The right token: 303 with an HttpOnly cookie, to the URL without the token.
        conn = socket.create_connection(("127.0.0.1", gate.port), timeout=5)
        conn.sendall(f"GET /?token={tok} HTTP/1.1\r\nHost: x\r\n\r\n".encode())
        reply = conn.recv(4096).decode()
        conn.close()
        assert reply.startswith("HTTP/1.1 303")
        assert "Location: /\r\n" in reply
        assert f"Set-Cookie: {COOKIE}={tok}; HttpOnly" in reply
        req = urllib.request.Request(base + "/page", headers={"Cookie": f"{COOKIE}={tok}"})
        with urllib.request.urlopen(req, timeout=5) as resp:
            assert resp.read() == b"upstream says hi"
        assert gate.refused == 1
    finally:
        gate.stop()
        up.shutdown()
        up.server_close()
    assert _port_free(gate.port)


@contextlib.contextmanager
def _gate(token: str | None, limits: Any = None):
    from adaptive_autonomy.console.gate import GateLimits

    up = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Upstream)
    threading.Thread(target=up.serve_forever, daemon=True).start()
    gate = TokenGate("127.0.0.1", 0, up.server_address[1], token, limits=limits or GateLimits())
    try:
        yield gate
    finally:
        gate.stop()
        up.shutdown()
        up.server_close()


def _get(port: int, path: str, cookie: str = "", source: str = "127.0.0.1") -> str:
    """A raw GET from a given loopback source address; the reply's status line."""
    with socket.create_connection(("127.0.0.1", port), timeout=5, source_address=(source, 0)) as c:
        extra = f"Cookie: {cookie}\r\n" if cookie else ""
        c.sendall(f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n{extra}\r\n".encode())
        return c.recv(4096).decode("latin-1").split("\r\n", 1)[0]


def test_idle_sockets_time_out_and_cannot_lock_out_the_user() -> None:
    from adaptive_autonomy.console.gate import GateLimits

    tok = "the-right-token-16"
    limits = GateLimits(header_timeout_s=1.0, pending_per_peer=8, pending=32)
    with _gate(tok, limits) as gate:
        # An attacker opens 200 sockets from one address and sends nothing.
        idle = []
        for _ in range(200):
            try:
                idle.append(socket.create_connection(("127.0.0.1", gate.port), timeout=5,
                                                     source_address=("127.0.0.2", 0)))  # fmt: skip
            except OSError:
                break
        try:
            # The user, from another address, still gets in at once.
            t0 = time.monotonic()
            assert _get(gate.port, "/", f"{COOKIE}={tok}") == "HTTP/1.0 200 OK"
            assert time.monotonic() - t0 < 1.0
            assert gate.dropped >= 150  # beyond the per-address cap, dropped at once
            # The ones let wait are closed after the header timeout.
            time.sleep(1.5)
            assert gate.timed_out >= 1
            closed = 0
            for s_ in idle[:8]:
                s_.settimeout(2)
                try:
                    closed += s_.recv(1) == b""
                except OSError:
                    closed += 1
            assert closed == 8
        finally:
            for s_ in idle:
                s_.close()


def test_token_guesses_are_throttled_and_logged_once(caplog: Any) -> None:
    from adaptive_autonomy.console.gate import GateLimits

    tok = "the-right-token-16"
    with _gate(tok, GateLimits(guesses=10, guess_window_s=60.0)) as gate:
        with caplog.at_level("WARNING", logger="adaptive_autonomy.console.gate"):
            codes = [_get(gate.port, f"/?token=guess{i:012d}") for i in range(30)]
        assert codes[:10] == ["HTTP/1.1 403 Forbidden"] * 10
        assert codes[10:] == ["HTTP/1.1 429 Too Many Requests"] * 20
        # The right token from another address is not held back.
        assert _get(gate.port, f"/?token={tok}", source="127.0.0.3") == "HTTP/1.1 303 See Other"
        assert gate.throttled == 20
        logged = [r for r in caplog.records if "127.0.0.1" in r.getMessage()]
        assert len(logged) == 1  # once per address per 10 s, not once per guess


def test_the_share_tunnel_is_refused_on_the_server(cell: Cell, caplog: Any) -> None:
    c = Console(ConsoleConfig(port=0), cell=cell)
    try:
        with caplog.at_level("WARNING", logger="adaptive_autonomy.console"):
            assert c.server.request_share_url() is None
        assert c.server._share_tunnel is None
        assert any("share URL" in r.getMessage() for r in caplog.records)
    finally:
        c.stop()


def test_a_self_signed_certificate_names_the_machine_and_leaves_no_key_behind() -> None:
    pytest.importorskip("cryptography")
    import glob
    import tempfile

    from cryptography import x509

    from adaptive_autonomy.console.tls import forget, self_signed

    before = set(glob.glob(f"{tempfile.gettempdir()}/aa-console-tls-*"))
    cert, key = self_signed("0.0.0.0", ["192.0.2.7", "127.0.0.1"])
    loaded = x509.load_pem_x509_certificate(cert.read_bytes())
    names = loaded.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    ips = {str(a) for a in names.get_values_for_type(x509.IPAddress)}
    assert {"192.0.2.7", "127.0.0.1"} <= ips  # a headset on the network finds its host
    forget(cert)
    assert (
        not key.exists() and set(glob.glob(f"{tempfile.gettempdir()}/aa-console-tls-*")) == before
    )


def test_tls_with_a_self_signed_certificate_and_a_secure_cookie(cell: Cell) -> None:
    import ssl

    pytest.importorskip("cryptography")
    tok = "the-right-token-16"
    c = Console(ConsoleConfig(port=0, token=tok, tls_self_signed=True), cell=cell).start()
    try:
        assert c.url.startswith("https://127.0.0.1:") and c.fingerprint is not None
        assert len(c.fingerprint.split(":")) == 32
        ctx = ssl.create_default_context()
        ctx.check_hostname, ctx.verify_mode = False, ssl.CERT_NONE
        with (
            socket.create_connection(("127.0.0.1", c.port), timeout=10) as raw,
            ctx.wrap_socket(raw) as tls,
        ):
            der = tls.getpeercert(binary_form=True)
            tls.sendall(f"GET /?token={tok} HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n".encode())
            reply = tls.recv(4096).decode()
        assert reply.startswith("HTTP/1.1 303") and "; Secure" in reply
        import hashlib

        fp = ":".join(f"{b:02X}" for b in hashlib.sha256(der).digest())
        assert fp == c.fingerprint  # the printed fingerprint is the served certificate's
    finally:
        c.stop()


def test_a_generated_token_has_128_bits() -> None:
    import base64

    from adaptive_autonomy.console.config import new_token

    tokens = {new_token() for _ in range(100)}
    assert len(tokens) == 100
    assert all(len(base64.urlsafe_b64decode(t + "==")) == 16 for t in tokens)


# -- the console's input checks ----------------------------------------------------------


@pytest.fixture
def console(cell: Cell) -> Any:
    c = Console(ConsoleConfig(port=0, mode="D"), cell=cell)
    c.controller_id = 0  # as if a browser had connected and taken control
    yield c
    c.stop()


def test_malformed_or_out_of_range_input_is_ignored(console: Console) -> None:
    before = console.input.proxy
    bad = [
        ((np.nan, 0.0, 0.5), (1.0, 0.0, 0.0, 0.0)),
        ((5.0, 0.0, 0.5), (1.0, 0.0, 0.0, 0.0)),  # outside the workspace
        ((0.5, 0.0, 0.5), (0.0, 0.0, 0.0, 0.0)),  # not a rotation
        ((0.5, 0.0, 0.5), (np.inf, 0.0, 0.0, 0.0)),
        ((0.5, 0.0), (1.0, 0.0, 0.0, 0.0)),  # malformed
        ("abc", (1.0, 0.0, 0.0, 0.0)),
    ]
    for position, wxyz in bad:
        assert console.on_proxy(0, position, wxyz) is False
    assert console.input.proxy is before
    for position, wxyz in [((np.nan, 0, 1), (1, 0, 0, 0)), ((100.0, 0, 1), (1, 0, 0, 0))]:
        assert console.on_camera(0, position, wxyz) is False
    assert console.input.head is None
    assert console.ignored_inputs == len(bad) + 2
    assert console.on_button(0, "mode", "Q") is False  # not offered
    assert console.on_button(0, "tracking", "yes") is False  # not a bool
    assert console.on_button(0, "warp", True) is False
    # Good input is taken, normalised.
    assert console.on_proxy(0, (0.6, 0.1, 0.4), (1.2, 0.0, 0.0, 0.0)) is True
    np.testing.assert_allclose(console.input.proxy.wxyz, (1.0, 0.0, 0.0, 0.0))  # type: ignore[union-attr]
    assert console.on_camera(0, (-1.0, -1.0, 1.0), (1.0, 0.0, 0.0, 0.0)) is True
    assert console.on_button(0, "mode", "I") is True and console.pipeline.mode.value == "I"
    assert console.on_button(0, "mode", "S") is True and console.pipeline.mode.value == "S"


def test_only_the_controller_is_heard(console: Console) -> None:
    assert console.on_proxy(1, (0.6, 0.1, 0.4), (1.0, 0.0, 0.0, 0.0)) is False
    assert console.on_camera(1, (-1.0, -1.0, 1.0), (1.0, 0.0, 0.0, 0.0)) is False
    assert console.on_button(1, "tracking", True) is False
    assert console.input.tracking is False and console.input.head is None


def test_the_arm_holds_until_tracking_is_on_and_then_follows(console: Console) -> None:
    cell = console.cell
    goal = cell.tcp_position() + np.array([0.1, 0.1, -0.05])
    console.on_proxy(0, goal, console.input.proxy.wxyz)  # type: ignore[union-attr]
    console.start()
    _wait(lambda: console.command is not None, 5, "the first command")
    start = cell.tcp_position().copy()
    time.sleep(0.4)
    assert console.command.hold_reason == "tracking off"  # type: ignore[union-attr]
    assert np.linalg.norm(cell.tcp_position() - start) < 1e-3
    console.on_button(0, "tracking", True)
    with _alive(console, goal, console.input.proxy.wxyz):  # type: ignore[union-attr]
        _wait(lambda: np.linalg.norm(cell.tcp_position() - goal) < 0.01, 10, "the arm to follow")
    lat = list(console.latency)
    assert lat and all(r.applied >= r.received for r in lat)
    assert all(r.applied - r.received < 1.0 for r in lat)


def test_when_the_browser_goes_silent_the_arm_stops_short_and_resumes_on_input(
    cell: Cell,
) -> None:
    console = Console(ConsoleConfig(port=0, mode="D"), cell=cell)
    console.controller_id = 0  # a client in control, without a browser
    try:
        far = cell.tcp_position() + np.array([0.0, -0.4, 0.0])
        wxyz = console.input.proxy.wxyz  # type: ignore[union-attr]
        console.on_proxy(0, far, wxyz)
        console.start()
        console.on_button(0, "tracking", True)  # one input, then silence
        _wait(lambda: console.stops == 1, 5, "the stale-input stop")
        time.sleep(1.0)  # the ramp is over
        with console.lock:
            a = cell.tcp_position().copy()
            stale, speed = console.rollout.watchdog.stale, console.rollout.applied_speed
        time.sleep(0.3)
        with console.lock:
            b = cell.tcp_position().copy()
        assert stale and speed == 0.0 and console.command.speed == 1.0  # type: ignore[union-attr]
        assert np.linalg.norm(b - a) < 1e-3 and np.linalg.norm(far - b) > 0.1  # short of it
        with _alive(console, far, wxyz):  # input again: it goes on
            _wait(lambda: np.linalg.norm(cell.tcp_position() - far) < 0.01, 10, "the arm")
        assert console.stops >= 1
    finally:
        console.stop()


def test_a_tracking_value_that_is_not_a_boolean_is_ignored(cell: Cell) -> None:
    console = Console(ConsoleConfig(port=0, mode="D"), cell=cell)
    console.controller_id = 0
    for value in ("false", "no", 1, None):
        assert console.on_button(0, "tracking", value) is False
        assert console.input.tracking is False
    assert console.on_button(0, "tracking", True) is True and console.input.tracking


def test_the_port_is_freed_on_stop_and_a_busy_port_is_an_error(cell: Cell) -> None:
    c = Console(ConsoleConfig(port=0), cell=cell).start()
    port = c.port
    with pytest.raises(ConfigError, match="in use"):
        Console(ConsoleConfig(port=port), cell=cell)
    c.stop()
    assert _port_free(port)


def test_a_console_session_records_a_bag(cell: Cell, tmp_path: Path) -> None:
    pytest.importorskip("mcap")
    from adaptive_autonomy.transport import topics
    from adaptive_autonomy.transport.record import read_messages

    bag = tmp_path / "console_bag"
    c = Console(ConsoleConfig(port=0, operator="simulated", record=str(bag)), cell=cell).start()
    time.sleep(1.5)
    c.stop()
    msgs = list(read_messages(bag))
    names = {m[0] for m in msgs}
    assert {topics.HEAD, topics.PROXY, topics.USER_ALPHA, topics.SHARED_TARGET} <= names
    stamps = [t for name, t, _ in msgs if name == topics.HEAD]
    assert len(stamps) > 60 and all(b > a for a, b in itertools.pairwise(stamps))


# -- experiment mode ---------------------------------------------------------------------


def test_experiment_input_is_checked(cell: Cell, tmp_path: Path) -> None:
    c = Console(ConsoleConfig(port=0, experiment=True, results=str(tmp_path)), cell=cell)
    try:
        exp = c.experiment
        for bad in ("", "has space", "x" * 40, "semi;colon"):
            with pytest.raises(ConfigError, match="subject id"):
                exp.start(bad)
        with pytest.raises(ConfigError, match="1-5"):
            exp.submit(0, 3)
        with pytest.raises(ConfigError, match="colour"):
            exp.answer_colour("purple")
        c.controller_id = 0
        assert c.on_button(0, "reset") is False  # the protocol places the cups
        assert c.on_button(0, "mode", "D") is False  # and hides the mode
    finally:
        c.stop()
    other = tmp_path / "other"
    other.mkdir()
    (other / "trials.csv").write_text("a,b,c\n1,2,3\n")
    c = Console(ConsoleConfig(port=0, experiment=True, results=str(other)), cell=cell)
    try:
        with pytest.raises(ConfigError, match="other columns"):
            c.experiment.start("p01")
    finally:
        c.stop()


def test_the_protocol_for_people_is_the_thesis_2x2_unless_s_is_asked_for(
    cell: Cell, tmp_path: Path
) -> None:
    for modes, want in (((), {"D", "I"}), (("D", "I", "S"), {"D", "I", "S"})):
        extra = {"modes": modes} if modes else {}
        c = Console(
            ConsoleConfig(port=0, experiment=True, trials=60, results=str(tmp_path / "r"),
                          **extra),
            cell=cell,
        )  # fmt: skip
        try:
            c.controller_id = 0
            c.experiment.start("p08")
            assert {s.mode for s in c.experiment.plan} == want
        finally:
            c.stop()
    with pytest.raises(ConfigError, match="modes"):
        ConsoleConfig(modes=("D", "X"))


def test_practice_trials_come_first_in_their_own_file_and_the_subject_is_recorded(
    cell: Cell, tmp_path: Path
) -> None:
    results = tmp_path / "r"
    plans = {}
    for practice in (0, 2):
        cfg = ConsoleConfig(port=0, experiment=True, trials=4, practice=practice, seed=5,
                            results=str(results / str(practice)))  # fmt: skip
        c = Console(cfg, cell=cell)
        try:
            exp = c.experiment
            with pytest.raises(ConfigError, match="handedness"):
                exp.start("p02", "sideways")
            with pytest.raises(ConfigError, match="age range"):
                exp.start("p02", "left", "12")
            exp.start("p02", "left", "25-34")
            plans[practice] = list(exp.plan)
            if practice == 0:
                continue
            assert exp.numbering() == ("Practice trial", 1, 2)
            first, second = exp.plan[:2]
            assert first.mode.value == "D" and not first.distractor
            assert second.mode.value == "D" and second.distractor and second.distraction
            for _ in range(2):  # each practice trial: begin, end, answer
                exp.begin()
                assert exp.state == "running"
                exp._end(2.0, True)
                exp.submit(3, 4)
            assert exp.numbering() == ("Trial", 1, 4) and not exp.in_practice
        finally:
            c.stop()
    # The real trials are the plan without practice, unchanged.
    assert [s.condition for s in plans[2][2:]] == [s.condition for s in plans[0]]
    assert [s.seed for s in plans[2][2:]] == [s.seed for s in plans[0]]
    folder = results / "2"
    with (folder / "practice.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["condition"] for r in rows] == ["0D", "1D"] and rows[0]["q1_ease"] == "3"
    assert not (folder / "trials.csv").exists()
    with (folder / "subjects.csv").open(newline="") as fh:
        (subject,) = list(csv.DictReader(fh))
    assert subject["subject"] == "p02" and subject["handedness"] == "left"
    assert subject["age_range"] == "25-34" and subject["practice"] == "2"


def test_a_simulated_subject_runs_the_protocol_and_aa_analyze_reads_it(
    cell: Cell, tmp_path: Path
) -> None:
    from adaptive_autonomy.cli import main

    cfg = ConsoleConfig(
        port=0,
        operator="simulated",
        experiment=True,
        trials=3,
        seed=11,
        modes=("D", "I", "S"),  # (the S trial's autonomy columns are checked below)
        results=str(tmp_path),
        time_scale=8.0,
    )
    c = Console(cfg, cell=cell).start()
    try:
        c.experiment.start("sim01")
        _wait(lambda: c.experiment.state == "done", 120, "the protocol to finish")
    finally:
        c.stop()
    with (tmp_path / "trials.csv").open(newline="") as fh:
        reader = csv.DictReader(fh)
        assert tuple(reader.fieldnames or ()) == TRIAL_COLUMNS
        rows = list(reader)
    assert [r["trial"] for r in rows] == ["1", "2", "3"]
    assert all(r["operator"] == "simulated" and r["subject"] == "sim01" for r in rows)
    assert all(r["q1_ease"] == "" for r in rows)  # a simulated subject answers nothing
    plan = c.experiment.plan
    assert [r["condition"] for r in rows] == [s.condition for s in plan]
    for r, s in zip(rows, plan, strict=True):
        if s.distractor:
            assert r["colour_answer"] == s.distraction.colour  # type: ignore[union-attr]
            assert float(r["distraction_end_s"]) > float(r["distraction_start_s"])
    assert any(r["success"] == "1" for r in rows)
    # Mode S trials fill the autonomy's columns as the simulated study's do; others not.
    shared = ("mean_auto_alpha", "mean_helpfulness", "prediction_accuracy",
              "prediction_accuracy_memory", "prediction_accuracy_amnesic")  # fmt: skip
    assert "S" in {r["mode"] for r in rows}, "the plan should hold a mode-S trial"
    for r in rows:
        if r["mode"] == "S":
            assert all(0.0 <= float(r[k]) <= 1.0 for k in shared if k != "mean_helpfulness")
            assert -1.0 <= float(r["mean_helpfulness"]) <= 1.0
        else:
            assert all(r[k] == "" for k in shared)
    assert main(["analyze", str(tmp_path), "--no-figures"]) == 0
    from adaptive_autonomy.study.report import heading

    assert heading(rows)[0] == "The thesis's study at the console, with its simulated operator"


# -- pieces ------------------------------------------------------------------------------


def test_the_bell_is_a_real_sound() -> None:
    with wave.open(io.BytesIO(bell_wav())) as w:
        assert (w.getnchannels(), w.getsampwidth(), w.getframerate()) == (1, 2, RATE)
        pcm = np.frombuffer(w.readframes(w.getnframes()), dtype="<i2")
    assert len(pcm) == int(RATE * LENGTH_S)
    assert np.abs(pcm[:2000]).max() > 10000  # loud at the strike ...
    assert np.abs(pcm[-500:]).max() < np.abs(pcm[:2000]).max() / 4  # ... then it decays
    html = bell_html(3)
    assert 'data-bell="3"' in html and "autoplay" in html and "data:audio/wav;base64," in html


def test_meshes_are_the_model_geoms(cell: Cell) -> None:
    import mujoco

    m = cell.model
    kinds = {}
    for g in range(m.ngeom):
        mesh = geom_mesh(m, g)
        kind = int(m.geom_type[g])
        if kind == mujoco.mjtGeom.mjGEOM_PLANE:
            assert mesh is None
            continue
        assert mesh is not None
        kinds[kind] = g
        centre = (mesh.bounds[0] + mesh.bounds[1]) / 2
        np.testing.assert_allclose(centre, m.geom_pos[g], atol=1e-6)  # placed at the geom
    box = kinds[int(mujoco.mjtGeom.mjGEOM_BOX)]
    mesh = geom_mesh(m, box)
    assert mesh is not None
    assert np.isclose(mesh.volume, 8 * np.prod(m.geom_size[box]), rtol=1e-6)


def test_aa_console_serves_then_stops(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    from adaptive_autonomy.cli import main

    bag = tmp_path / "bag"
    args = ["console", "--port", "0", "--seconds", "1.5", "--operator", "simulated"]
    assert main([*args, "--record", str(bag)]) == 0
    out = capsys.readouterr().out
    assert "open http://127.0.0.1:" in out and "operator: simulated" in out
    assert f"recorded to {bag}" in out and bag.exists()
    assert main(["console", "--mode", "Q", "--port", "0"]) == 2
    assert "valid modes" in capsys.readouterr().err
    assert main(["console", "--host", "127.0.0.1", "--token", "abc", "--port", "0"]) == 2


def test_the_console_publishes_the_vr_rig_on_zenoh(cell: Cell) -> None:
    pytest.importorskip("zenoh")
    from adaptive_autonomy.transport import topics
    from adaptive_autonomy.transport.zenoh_link import ZenohNode

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    listener = ZenohNode("test_listener", listen=[endpoint])
    got: list[tuple[float, Any]] = []
    listener.subscribe(topics.HEAD, lambda stamp, values: got.append((stamp, values)))
    cfg = ConsoleConfig(port=0, operator="simulated", publish="zenoh", zenoh_connect=(endpoint,))
    c = Console(cfg, cell=cell).start()
    seen: list[Any] = []
    c.on_sample(lambda sample, command: seen.append(sample))
    try:
        _wait(lambda: len(got) > 20, 20, "head poses over Zenoh")
    finally:
        c.stop()
        listener.close()
    stamps = [st for st, _ in got]  # the header stamps
    assert all(b > a for a, b in itertools.pairwise(stamps))
    times = np.array([s.t for s in seen])
    matched = 0
    for st, values in got:
        i = int(np.argmin(np.abs(times - st)))
        if abs(times[i] - st) < 1e-6:  # a header stamp holds nanoseconds
            np.testing.assert_allclose(values[:3], seen[i].head.position, atol=1e-12)
            matched += 1
    assert matched > 10, "the published poses are not the console's samples"


def test_mode_s_in_the_console_reaches_the_cup_with_a_simulated_operator(cell: Cell) -> None:
    cfg = ConsoleConfig(port=0, mode="S", operator="simulated", time_scale=5.0, seed=2)
    c = Console(cfg, cell=cell).start()
    try:
        _wait(lambda: c.cell.success(), 30, "the shared-mode reach")
        assert c.command is not None and c.command.shared is not None
        assert c.command.shared.auto is not None
    finally:
        c.stop()


def test_a_wildcard_address_prints_the_machines_real_addresses(cell: Cell) -> None:
    from adaptive_autonomy.console.app import machine_addresses

    addrs = machine_addresses()
    assert addrs[0] == "127.0.0.1" and "0.0.0.0" not in addrs
    c = Console(ConsoleConfig(port=0), cell=cell)  # on loopback (tests bind nowhere else)
    try:
        object.__setattr__(c.config, "host", "0.0.0.0")  # as --host 0.0.0.0 would print
        urls = c.urls()
        assert urls == [f"http://{a}:{c.port}/" for a in addrs]
        assert all("0.0.0.0" not in u for u in urls)
    finally:
        object.__setattr__(c.config, "host", "127.0.0.1")
        c.stop()


def test_a_new_cup_is_where_the_operator_can_see_it(cell: Cell) -> None:
    """From the start view the arm hides about one cup in seven (seeds 0-199: 27); the
    console draws again until the cup is in view."""
    c = Console(ConsoleConfig(port=0, seed=5), cell=cell)
    try:
        for seed in (5, 7, 13, 15, 28, 41):  # each hidden by a link on its first draw
            c.reset(seed=seed)
            assert c.cup_in_view(), seed
        cell.reset(5)
        assert not c.cup_in_view()  # the check does see a hidden cup
    finally:
        c.stop()
