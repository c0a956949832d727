"""assetgen.review.server: 127.0.0.1 only, the bake folder and nothing above it, byte ranges for the audio, marks
as a POST; ``assetgen review --serve`` prints its address and stops cleanly on Ctrl-C."""
from __future__ import annotations

import http.client
import json
import os
import signal
import subprocess
import sys
import threading

import pytest
from review_bake import bake_script

from assetgen.errors import ReviewError
from assetgen.review import ServeOptions, serve_review, write_review


@pytest.fixture(scope="module")
def bake(tmp_path_factory):
    root = tmp_path_factory.mktemp("review_server")
    bake = bake_script(root, ['{id: l001, text: "Hola."}', '{id: l002, text: "Adiós."}'])
    (root / "secret.txt").write_text("outside the bake")
    (bake / "lines" / "l001" / "link.txt").symlink_to(root / "secret.txt")
    (bake / "lines" / "l001" / "take.wav").write_bytes(bytes(range(256)) * 4)
    write_review(bake)
    return bake


@pytest.fixture(scope="module")
def server(bake):
    server = serve_review(bake, ServeOptions(port=0))
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server
    server.shutdown()
    server.server_close()
    thread.join(5)


def request(server, method: str, path: str, body: bytes | None = None, headers: dict | None = None):
    port = server.server_address[1]
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    connection.putrequest(method, path, skip_host=True, skip_accept_encoding=True)
    for key, value in {"Host": f"127.0.0.1:{port}", **(headers or {})}.items():
        connection.putheader(key, value)
    if body is not None:
        connection.putheader("Content-Length", str(len(body)))
    connection.endheaders(body)
    response = connection.getresponse()
    data = response.read()
    connection.close()
    return response, data


def test_it_listens_on_127_0_0_1_and_serves_the_page(server):
    assert server.server_address[0] == "127.0.0.1" and server.url.startswith("http://127.0.0.1:")
    response, data = request(server, "GET", "/review/index.html")
    assert response.status == 200 and response.getheader("Content-Type").startswith("text/html") and b"review-data" in data
    response, _ = request(server, "GET", "/review/static/player.js")
    assert response.getheader("Content-Type").startswith("text/javascript")  # module scripts need a JavaScript type
    response, _ = request(server, "GET", "/")
    assert response.status == 302 and response.getheader("Location") == "/review/index.html"


@pytest.mark.parametrize("path", [
    "/../secret.txt", "/review/../../secret.txt", "/%2e%2e/secret.txt", "/lines/%2E%2E/%2e%2e/%2e%2e/secret.txt",
    "/lines/l001/link.txt", "/.assetgen-digests.json", "/lines/..%2f..%2fsecret.txt", "/%5c..%5csecret.txt", "//etc/passwd",
    "/lines", "/C:/Windows/win.ini", "/lines/l001/nothing.wav",
])
def test_nothing_outside_the_bake_folder_nor_its_bookkeeping_is_served(server, path):
    response, data = request(server, "GET", path)
    assert response.status == 404 and b"outside the bake" not in data and b"root:" not in data


def test_byte_ranges_let_the_audio_seek(server):
    response, data = request(server, "GET", "/lines/l001/take.wav", headers={"Range": "bytes=250-261"})
    assert response.status == 206 and data == bytes([250, 251, 252, 253, 254, 255, 0, 1, 2, 3, 4, 5])
    assert response.getheader("Content-Range") == "bytes 250-261/1024" and response.getheader("Accept-Ranges") == "bytes"
    response, data = request(server, "GET", "/lines/l001/take.wav", headers={"Range": "bytes=-4"})
    assert response.status == 206 and data == bytes([252, 253, 254, 255])
    response, _ = request(server, "GET", "/lines/l001/take.wav", headers={"Range": "bytes=2000-"})
    assert response.status == 416 and response.getheader("Content-Range") == "bytes */1024"


def test_a_mark_posts_to_review_json(server, bake):
    response, data = request(server, "GET", "/review.json")
    assert response.status == 200 and json.loads(data) == {"schema_version": 1, "marks": {}}  # none yet
    body = json.dumps({"id": "l002", "status": "flagged", "note": "too fast"}).encode()
    response, data = request(server, "POST", "/review.json", body, {"Content-Type": "application/json"})
    assert response.status == 200 and json.loads(data)["marks"]["l002"]["note"] == "too fast"
    assert json.loads((bake / "review.json").read_text())["marks"]["l002"]["status"] == "flagged"
    body = json.dumps({"id": "l002", "status": None}).encode()
    response, data = request(server, "POST", "/review.json", body, {"Content-Type": "application/json"})
    assert response.status == 200 and json.loads(data)["marks"] == {}


@pytest.mark.parametrize("body, headers, status, message", [
    (b'{"id": "l009", "status": "flagged"}', {"Content-Type": "application/json"}, 400, "no line 'l009' in this bake"),
    (b'{"id": "l001", "status": "great"}', {"Content-Type": "application/json"}, 400, "is not one of approved, flagged"),
    (b'[1, 2]', {"Content-Type": "application/json"}, 400, "not JSON {id, status, note}"),
    (b'id=l001', {"Content-Type": "application/x-www-form-urlencoded"}, 415, "application/json"),
    (b'{"id": "l001", "status": "flagged"}', {"Content-Type": "application/json", "Origin": "http://evil.example"}, 403,
     "only its own pages"),
    (b'{"id": "l001", "status": "flagged"}', {"Content-Type": "application/json", "Host": "evil.example:80"}, 403,
     "only its own pages"),
])
def test_a_bad_or_foreign_post_is_refused(server, bake, body, headers, status, message):
    response, data = request(server, "POST", "/review.json", body, headers)
    assert response.status == status and message in json.loads(data)["error"]
    assert not (bake / "review.json").exists() or json.loads((bake / "review.json").read_text())["marks"] == {}


def test_a_busy_port_is_named(bake, server):
    with pytest.raises(ReviewError, match=rf"127.0.0.1:{server.server_address[1]}: cannot listen .*pass another --port"):
        serve_review(bake, ServeOptions(port=server.server_address[1]))


def test_serve_prints_its_address_and_ctrl_c_stops_it(bake):
    process = subprocess.Popen([sys.executable, "-m", "assetgen", "review", str(bake), "--serve", "--port", "0"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        assert process.stdout.readline().startswith("wrote ")
        line = process.stdout.readline()
        assert line.startswith(f"serving {bake} at http://127.0.0.1:") and "Ctrl-C stops" in line
        url = line.split(" at ", 1)[1].split()[0]
        host, port = url.removeprefix("http://").split("/", 1)[0].split(":")
        connection = http.client.HTTPConnection(host, int(port), timeout=10)
        connection.request("GET", "/manifest.json")
        assert connection.getresponse().status == 200
        connection.close()
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=20)
    finally:
        process.kill()
    assert process.returncode == 0 and out.strip() == "stopped" and "Traceback" not in err
