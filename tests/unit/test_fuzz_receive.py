"""A bounded sample of the receive-path fuzz target (fuzz/fuzz_receive.py; the full run is
100,000 frames): 3,000 seeded hostile frames through the mock's, the companion's and the
swarm bus's decoders. The target itself asserts its invariants (no receive path raises,
mock parameters finite and in range, the companion's estimate within 1 m of the vehicle,
neighbours finite); here we also check that every kind of frame was exercised and that
each path refused something for the reasons it is meant to."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def _target():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location("fuzz_receive", REPO / "fuzz" / "fuzz_receive.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # its dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


def test_receive_paths_survive_a_sample_of_hostile_frames():
    rep = _target().run(frames=3000, seed=5)
    assert rep.crashes == [] and rep.frames == 3000
    assert set(rep.kinds) == {"junk", "mutated", "random_payload", "implausible"}
    assert rep.mock["dropped_bad_crc"] > 0 and rep.mock["dropped_garbage"] > 0
    assert rep.companion["bad_frames"] > 0 and rep.companion["gate_non_finite"] > 0
    assert rep.companion["gate_time_jump"] > 0 and rep.companion["gate_implausible"] > 0
    assert rep.bus["bad_frames"] > 0


def test_signed_receive_paths_survive_a_sample_of_hostile_frames():
    """The same with a key set on every path (``--signed``): unsigned, wrongly signed,
    replayed and mutated signed frames are each refused and counted by kind on each path,
    and correctly signed implausible frames (a stolen key) get past the signature and are
    stopped by the companion's input gate; the signed hover stream keeps the estimate."""
    rep = _target().run(frames=3000, seed=5, signed=True)
    assert rep.crashes == [] and rep.frames == 3000
    assert set(rep.kinds) == {"junk", "mutated", "random_payload", "implausible", "forged", "replayed",
                              "signed_mutated", "signed_implausible"}
    for k in ("unsigned", "bad_signature", "replay"):
        assert rep.mock[f"dropped_{k}"] > 0 and rep.companion[f"refused_{k}"] > 0 and rep.bus[k] > 0, k
    assert rep.companion["gate_implausible"] + rep.companion["gate_non_finite"] > 0
    assert rep.companion["accepted"] > 0  # the signed hover stream got through
