"""The bus benchmark runs end to end and its wire limit follows the byte count."""

from __future__ import annotations

import pytest

from acef.emulators.bus_bench import bytes_per_loop, run_bus_bench, wire_limit_hz


def test_wire_limit_formula() -> None:
    assert bytes_per_loop(3) == 103  # 17 (sync read) + 3 × 21 (status) + 23 (sync write)
    assert wire_limit_hz(4_000_000, 3) == pytest.approx(4_000_000 / 1030)
    assert wire_limit_hz(1_000_000, 3) == pytest.approx(1_000_000 / 1030)
    assert wire_limit_hz(1_000_000, 3, return_delay_us=10.0) == pytest.approx(1 / 1.06e-3)


@pytest.mark.parametrize("emulator", ["thread", "process"])
def test_bench_reports_a_rate(emulator: str) -> None:
    r = run_bus_bench(seconds=0.3, baud=4_000_000, motors=3, emulator=emulator)
    print(r)  # figures for the record, not asserted
    assert r["loop_hz_median"] > 0 and r["iterations"] > 0
    assert r["wire_limit_hz"] == pytest.approx(wire_limit_hz(4_000_000, 3))
    assert r["motors"] == 3 and r["baud"] == 4_000_000
    assert r["loop_us_p99"] >= r["loop_us_median"]
