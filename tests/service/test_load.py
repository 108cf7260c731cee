"""16 clients at once: each gets its GLB, or 429/503 with Retry-After and then its GLB."""

import threading
import time

import scenes
from helpers import FAST, bake

CLIENTS = 16


def test_concurrent_clients(start_server, record_property, capsys):
    server = start_server("--workers", "2", "--max-queue", "2")
    scene = scenes.floor_with_lamp(6)  # ~0.1 s a bake: the queue, not the solve, is tested
    outcomes = [[] for _ in range(CLIENTS)]
    start = threading.Barrier(CLIENTS)

    def client(index):
        start.wait()
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            response = bake(server, scene, dict(FAST, threads=1))
            outcomes[index].append(response.status_code)
            if response.status_code == 200:
                assert scenes.irradiance(response.content)
                return
            assert response.status_code in (429, 503), response.text
            retry_after = int(response.headers["Retry-After"])
            assert retry_after >= 1
            assert response.json()["error"]["code"] in ("queue_full", "shutting_down")
            time.sleep(min(retry_after, 0.5))  # clients here retry sooner than told

    threads = [threading.Thread(target=client, args=(i,)) for i in range(CLIENTS)]
    began = time.monotonic()
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(120)
    seconds = time.monotonic() - began
    peak_kb = server.peak_rss_kb()
    record_property("server_peak_rss_kb", peak_kb)
    with capsys.disabled():
        print(f"\n[load] {CLIENTS} clients, {sum(len(o) for o in outcomes)} requests "
              f"({sum(o.count(429) for o in outcomes)} x 429) in {seconds:.1f} s; "
              f"server peak RSS (VmHWM) {peak_kb / 1024:.1f} MiB")
    assert all(o and o[-1] == 200 for o in outcomes), outcomes
    assert any(429 in o for o in outcomes), "the queue of 2 never filled: the test proves little"
    assert server.healthy()
