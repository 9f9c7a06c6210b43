"""The disk cache of derived closed forms: hit, miss, corrupt, stale, switched off, unwritable."""

from __future__ import annotations

import json
import logging

import pytest
import sympy as sp

import ppm_pin
from ppm_pin.paper.symbolic import cache, derived, programs
from ppm_pin.paper.symbolic import symbols as S

CALLS: list = []


@cache._disk_cached
def _expensive(kind: str, params=None):
    """A stand-in derivation: records each real evaluation."""
    CALLS.append((kind, params))
    return {"M": sp.Matrix([[S.m1 + sp.sqrt(S.d3 - S.d1), S.l / 3]]), "flag": True, "rows": (1, 2.5, "x")}


@pytest.fixture
def store(tmp_path, monkeypatch):
    monkeypatch.setenv(cache.CACHE_DIR_ENV, str(tmp_path / "cache"))
    monkeypatch.delenv(cache.CACHE_SWITCH_ENV, raising=False)
    cache.clear_memory()
    CALLS.clear()
    yield tmp_path / "cache"
    cache.clear_memory()


def _entries(root):
    return sorted(root.glob("*/*.json"))


def test_miss_then_hit_in_a_new_process(store):
    first = _expensive("a")
    assert len(CALLS) == 1 and len(_entries(store)) == 1
    assert _expensive("a") is first and len(CALLS) == 1  # in memory
    cache.clear_memory()  # as a new process would start
    again = _expensive("a")
    assert len(CALLS) == 1, "the disk entry was not used"
    assert again == first and again["M"][0, 0] == S.m1 + sp.sqrt(S.d3 - S.d1)
    _expensive("b")
    assert len(CALLS) == 2 and len(_entries(store)) == 2


def test_parameters_are_part_of_the_key(store):
    p = ppm_pin.Parameters.paper()
    _expensive("a", p)
    _expensive("a", p.replace(mp=0.3))
    _expensive("a", ppm_pin.Parameters.paper())
    assert len(CALLS) == 2 and len(_entries(store)) == 2


@pytest.mark.parametrize(
    "damage",
    [
        lambda text: text[: len(text) // 2],  # truncated
        lambda text: "not json at all",
        lambda text: text.replace("m1", "m2"),  # payload changed, checksum not
        lambda text: "",
    ],
    ids=["truncated", "garbage", "payload-edited", "empty"],
)
def test_a_corrupt_entry_is_detected_and_rebuilt(store, damage, caplog):
    good = _expensive("a")
    (path,) = _entries(store)
    path.write_text(damage(path.read_text()))
    cache.clear_memory()
    with caplog.at_level(logging.WARNING, logger="ppm_pin.paper.symbolic.cache"):
        again = _expensive("a")
    assert len(CALLS) == 2 and again == good
    assert any("ignoring" in r.message for r in caplog.records)
    cache.clear_memory()
    assert _expensive("a") == good and len(CALLS) == 2, "the rebuilt entry was not written back"


def test_an_entry_for_another_key_is_stale_even_with_a_valid_checksum(store, caplog):
    _expensive("a")
    (path,) = _entries(store)
    doc = json.loads(path.read_text())
    doc["key"]["package"] = "0.0.0-old"
    path.write_text(json.dumps(doc))
    cache.clear_memory()
    with caplog.at_level(logging.WARNING, logger="ppm_pin.paper.symbolic.cache"):
        _expensive("a")
    assert len(CALLS) == 2 and any("stale" in r.message for r in caplog.records)


def test_a_changed_derivation_source_misses(store, monkeypatch):
    _expensive("a")
    monkeypatch.setattr(cache, "source_hash", lambda: "f" * 64)
    cache.clear_memory()
    _expensive("a")
    assert len(CALLS) == 2 and len({p.parent for p in _entries(store)}) == 2


def test_a_tampered_payload_cannot_run_code(store):
    _expensive("a")
    (path,) = _entries(store)
    doc = json.loads(path.read_text())
    payload = json.dumps({"sympy": "sympify('__import__(\"os\").getcwd()')"})
    import hashlib

    doc.update(payload=payload, sha256=hashlib.sha256(payload.encode()).hexdigest())
    path.write_text(json.dumps(doc))
    cache.clear_memory()
    assert _expensive("a")["flag"] is True and len(CALLS) == 2


def test_switched_off_and_unwritable_caches_still_compute(store, monkeypatch, tmp_path):
    monkeypatch.setenv(cache.CACHE_SWITCH_ENV, "off")
    assert cache.cache_dir() is None
    _expensive("a")
    assert not store.exists()
    monkeypatch.delenv(cache.CACHE_SWITCH_ENV)
    blocker = tmp_path / "a-file"
    blocker.write_text("I am not a directory")
    monkeypatch.setenv(cache.CACHE_DIR_ENV, str(blocker))
    cache.clear_memory()
    assert _expensive("a")["flag"] is True and len(CALLS) == 2


def test_the_real_derived_forms_round_trip_exactly():
    # Whatever the cache holds must equal what sympy derives: encode/decode of the live objects.
    for fn, args in (
        (derived.derived_dynamics, ()),
        (derived._derived_layout, ()),
        (programs._symbolic_form, ("derived",)),
        (programs._partial_form, ("paper",)),
    ):
        value = fn(*args)
        again = cache._decode(json.loads(json.dumps(cache._encode(value))))
        assert again == value
        for a, b in ((again, value), (getattr(again, "exprs", {}), getattr(value, "exprs", {}))):
            if isinstance(a, dict):
                assert list(a) == list(b), "the order of the entries must survive the cache"


def test_cached_forms_equal_a_fresh_derivation():
    # The cheap layer re-derived without the cache: the evaluation form from the (cached) entries.
    fresh = programs._symbolic_form.uncached("paper")
    assert fresh == programs._symbolic_form("paper")
    fresh_partials = programs._partial_form.uncached("derived")
    assert fresh_partials == programs._partial_form("derived")


def test_the_shipped_entries_are_the_code_s():
    """The precomputed derivations shipped with the package were written by today's code: regenerate
    them with ``python scripts/precompute_derivations.py`` after a change to ``ppm_pin/paper/symbolic``."""
    shipped = sorted(cache.PRECOMPUTED.glob("*.json"))
    assert shipped, "no shipped entries"
    for path in shipped:
        key = json.loads(path.read_text())["key"]
        assert key["sources"] == cache.source_hash() and key["package"] == ppm_pin.__version__, (
            f"{path.name} is stale: run `python scripts/precompute_derivations.py`"
        )


def test_a_miss_reads_the_shipped_entry_and_keeps_it(store, caplog):
    """An empty user cache takes the shipped derivation (no sympy work) and copies it into the cache."""
    name = f"derived.{derived.derived_dynamics.__wrapped__.__qualname__}-"
    assert any(p.name.startswith(name) for p in cache.PRECOMPUTED.glob("*.json"))
    with caplog.at_level(logging.DEBUG, logger=cache.log.name):
        value = derived.derived_dynamics()
    assert value is not None
    assert any("read the shipped entry" in r.message and name in r.message for r in caplog.records), (
        caplog.text
    )
    assert any(p.name.startswith(name) for p in _entries(store))


def test_a_shipped_entry_for_another_key_is_not_used(store, tmp_path, monkeypatch):
    """A shipped entry whose key differs (another source hash) is derived again, not trusted."""
    monkeypatch.setattr(cache, "PRECOMPUTED", tmp_path / "shipped")
    first = _expensive("a")
    entry = _entries(store)[0]
    (tmp_path / "shipped").mkdir()
    doc = json.loads(entry.read_text())
    doc["key"]["sources"] = "0" * 64
    (tmp_path / "shipped" / entry.name).write_text(json.dumps(doc))
    entry.unlink()
    cache.clear_memory()
    assert _expensive("a") == first and len(CALLS) == 2
