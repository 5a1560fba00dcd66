"""A short round of the network fuzzer (`tests/fuzzing.py`, described in `docs/fuzzing.md`)
against a server of the test's own: it must answer every hostile query, stay up, serve a clean
env afterwards, and not grow its threads or memory."""

from __future__ import annotations

from pathlib import Path

import pytest

from conftest import start_server
from fuzzing import run_fuzz

# 25-27 s on the 2-core machine of docs/fuzzing.md (15-18 s of fuzzing, 10 s for the server's
# idle blocking threads to end).
MESSAGES = 20_000
SEED = 10
# The blocking threads a burst started end 10 s after their last request (the fuzzer waits for
# that); what stays beyond this is a thread per something that never ends.
MAX_THREAD_GROWTH = 4
# With one malloc arena (below), the server's RSS reaches its working set within the first
# 2,000 messages (the warm-up: every kind of message, payloads up to 1 MiB, 4096-env makes) and
# then stayed within 8 MiB of it (5 MiB at the end) in the runs of docs/fuzzing.md. A leak of
# 1 KiB per message would add 18 MiB over the 18,000 messages after the warm-up.
MAX_RSS_GROWTH_AFTER_WARMUP_KIB = 16 * 1024
# The whole run, warm-up included: about 10 MiB measured.
MAX_RSS_GROWTH_KIB = 32 * 1024


def test_the_server_survives_hostile_queries(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # glibc gives each thread that allocates its own arena (up to 16 here), each keeping freed
    # memory for itself; with the server's up to 32 blocking threads that retention, not what
    # the server holds, would dominate RSS. One arena makes RSS a leak detector. The default
    # arenas are measured by the long run in docs/fuzzing.md.
    monkeypatch.setenv("MALLOC_ARENA_MAX", "1")
    server = start_server()
    try:
        s = run_fuzz(
            server.endpoint, server.server_id, MESSAGES, SEED, pid=server.process.pid, repro_dir=tmp_path
        )
        report = s.to_json()
        assert server.process.poll() is None and s.server_alive, f"the server died: {report}"
        assert s.messages == MESSAGES, report
        assert s.replies.get("no_reply", 0) == 0, f"queries without a reply (see {s.reproducer}): {report}"
        assert s.clean_after, f"a clean hello/make/step/close fails after fuzzing: {report}"
        assert s.ok, f"{s.problems} (reproducer {s.reproducer}): {report}"
        assert None not in (
            s.threads_before,
            s.threads_after,
            s.rss_kib_before,
            s.rss_kib_warm,
            s.rss_kib_after,
        )
        s.check_growth(MAX_THREAD_GROWTH, MAX_RSS_GROWTH_KIB, MAX_RSS_GROWTH_AFTER_WARMUP_KIB)
        assert s.ok, f"{s.problems}: {report}"
    finally:
        server.kill()
