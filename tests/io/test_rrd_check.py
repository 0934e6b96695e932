"""A recording with an arrow payload pyarrow cannot read is refused before rerun's reader sees it.

rerun 0.41's reader aborts the whole process (a Rust panic in a worker thread) on some damaged arrow schemas:
``laneless inspect`` of such a file died of SIGABRT (scripts/fuzz.py --seed 11, case 4949). The payloads are
damaged here by hand: the messages walked by their (kind, length) headers, one bit of an arrow payload's IPC
continuation marker flipped (a stream pyarrow refuses: "negative continuation token")."""

from __future__ import annotations

import struct

import pytest

from sandbox.cli import main
from sandbox.io.rrd_check import damaged_payloads


def _arrow_messages(data: bytes) -> list[tuple[int, int]]:
    """(offset, length) of each arrow message (kind 2) before the end-of-stream message (kind 0)."""
    out, pos = [], 12
    while pos + 16 <= len(data):
        kind, length = struct.unpack_from("<QQ", data, pos)
        if kind == 0:
            break
        if kind == 2:
            out.append((pos, length))
        pos += 16 + length
    return out


def test_a_whole_recording_has_no_damaged_payload(quick_convoy_run):
    data = quick_convoy_run.rrd_path.read_bytes()
    assert len(_arrow_messages(data)) > 10
    assert damaged_payloads(data, len(data)) == []


@pytest.mark.parametrize("which", [0, -1])
def test_a_payload_pyarrow_cannot_read_is_refused_with_exit_2(tmp_path, quick_convoy_run, capsys, which):
    data = bytearray(quick_convoy_run.rrd_path.read_bytes())
    pos, length = _arrow_messages(bytes(data))[which]
    # The payload is the envelope's field 5, its last length-delimited bytes: its LZ4 block's first token is
    # followed by the IPC stream's continuation marker 0xFFFFFFFF as literals; one bit off makes it a length.
    body = bytes(data[pos + 16:pos + 16 + length])
    at = body.index(b"\xff\xff\xff\xff")
    data[pos + 16 + at] ^= 0x01
    broken = tmp_path / "broken.rrd"
    broken.write_bytes(bytes(data))
    found = damaged_payloads(bytes(data), len(data))
    assert [f[1] for f in found] == [pos]
    assert main(["inspect", str(broken)]) == 2
    err = capsys.readouterr().err
    assert str(broken) in err and "damaged" in err and "Traceback" not in err


def test_damaged_texts_inside_readable_payloads_are_problems_not_tracebacks(tmp_path, capsys):
    """A flipped bit in an LZ4 literal changes a character and leaves the payload readable: a stored summary
    that is no JSON, ``--set`` overrides that are none, a number that is none (scripts/fuzz.py --seed 1,
    cases 4747 and 6158: JSONDecodeError tracebacks out of ``inspect``). They are read as problems."""
    import uuid

    import rerun as rr

    from sandbox.io import layout as L
    from sandbox.io.readback import read_recording
    from sandbox.io.recording import RerunRecorder
    from sandbox.io.scenario import load_scenario
    from sandbox.run.assembly import observers_for
    from sandbox.run.tick import simulate

    scn = load_scenario("scenarios/quick_convoy.yaml", ["time.duration_s=1"])
    path = tmp_path / "texts.rrd"
    rec = RerunRecorder.for_scenario(path, scn, recording_id=str(uuid.uuid4()), command=["test"],
                                     properties={"overrides": "{\"a\": 1", "car_width_m": "1.8\x01"})
    try:
        simulate(scn, rec, observers=observers_for(scn, rec, theory=False))
        rec.rec.log(L.SUMMARY.path, rr.AnyValues(**{L.SUMMARY_JSON: "{\n  \"status\": \"done\",\n  x\n}"}),
                    static=True)
    finally:
        rec.close()
    got = read_recording(path)
    assert got.summary is None and not got.complete
    assert any("run summary" in p and "damaged" in p for p in got.problems)
    assert any("car_width_m" in p for p in got.problems) and "car_width_m" not in got.properties
    assert main(["inspect", str(path), "--json"]) in (0, 1)
    out = capsys.readouterr()
    assert "Traceback" not in out.err and '"overrides": {}' in out.out
