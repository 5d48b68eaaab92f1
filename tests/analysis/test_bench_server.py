"""The load benchmark's figures: the keys the issue asks for, and when in the run the slow
requests came. (A whole run takes minutes: it is run by hand, `python -m analysis.bench_server`.)"""

from __future__ import annotations

from analysis.bench_server import TIMELINE_S, Ledger, Recorder, Sample, summarise


def test_the_figures_have_the_keys_asked_for_and_a_timeline_of_the_run() -> None:
    samples = [
        Sample("GET /static/{file}", 200, 2.0, at_s=1.0),
        Sample("POST /api/participant/pages/{key}", 200, 10.0, at_s=2.0),
        Sample("POST /api/participant/pages/{key}", 503, 900.0, at_s=TIMELINE_S + 1),
        Sample("POST /api/participant/pages/{key}", None, 30_000.0, True, TIMELINE_S + 2),
        Sample("GET /healthz", 200, 5.0, at_s=TIMELINE_S + 3),  # not a participant's
    ]
    ledgers = [Ledger("a", completed=True), Ledger("b")]
    rec = Recorder()
    rec.samples = samples
    rec.lags = [(0.5, 1.0), (1.5, 3.0), (TIMELINE_S + 0.5, 250.0)]  # the driver late once
    out = summarise(2, ledgers, rec, {"lost_or_doubled": 0}, "sqlite")

    assert {"participants", "completed", "p50_ms", "p95_ms", "p99_ms", "max_ms"} <= out.keys()
    assert {"status_counts", "transport_errors", "lost_or_doubled", "database"} <= out.keys()
    assert (out["participants"], out["completed"], out["database"]) == (2, 1, "sqlite")
    assert out["status_counts"] == {"200": 3, "503": 1}
    assert (out["transport_errors"], out["timeouts"]) == (1, 1)
    assert out["endpoints"]["POST /api/participant/pages/{key}"]["count"] == 3
    first, second = out["timeline"]
    assert (first["from_s"], second["from_s"]) == (0.0, TIMELINE_S)
    assert first["per_s"] == round(2 / TIMELINE_S, 1) and first["max_ms"] == 10.0
    assert second["max_ms"] == 900.0  # the time-out has no latency; the health poll is not in
    assert (first["lag_p99_ms"], second["lag_p99_ms"]) == (round(1.0 + 0.99 * 2.0, 1), 250.0)
    assert out["driver_lag"]["max_ms"] == 250.0 and out["driver_lag"]["p50_ms"] == 3.0
