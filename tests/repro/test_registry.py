import pytest

from locsafe_core.repro.registry import (CHAPTER_DIRS, KINDS, Registry, UnknownIdError,
                                         flatten_numbers, registry)


def test_registry_loads_every_chapter():
    reg = registry()
    assert len(reg) > 70
    assert {e.chapter for e in reg} == set(CHAPTER_DIRS)
    assert all(e.kind in KINDS for e in reg)
    assert reg.get("fig4.12").thesis["success_rate_after_3000_episodes"] == 0.80
    assert [e.id for e in reg.chapter("ch3_prelims")][0] == "fig3.1"


def test_unknown_id_suggests_close_ids():
    with pytest.raises(UnknownIdError, match=r"'fig4\.99' is not a registry id.*fig4\.9"):
        registry().get("fig4.99")


def test_titles():
    reg = registry()
    assert reg.get("fig4.12").title == "Figure 4.12"
    assert reg.get("table5.1").title == "Table 5.1"
    assert reg.get("ch3.dqn").title == "ch3.dqn"


def test_flatten_numbers():
    flat = flatten_numbers({"a": {"b": [1, 2]}, "c": 3, "d": None})
    assert flat == {"a.b[0]": 1, "a.b[1]": 2, "c": 3, "d": None}
    assert registry().get("table5.1").thesis_numbers()["vo_safe.rmse_m[1]"] == 0.31


def test_bad_registry_files_are_rejected(tmp_path):
    bad = tmp_path / "r.yaml"
    bad.write_text("chapter3:\n  - {id: fig3.1, kind: painting}\n")
    with pytest.raises(ValueError, match="painting"):
        Registry.from_yaml(bad)
    bad.write_text("chapter3:\n  - {id: fig3.1, kind: plot}\n  - {id: fig3.1, kind: plot}\n")
    with pytest.raises(ValueError, match="duplicate"):
        Registry.from_yaml(bad)
    bad.write_text("chapter3:\n  - {id: fig3.1, kind: plot, colour: red}\n")
    with pytest.raises(ValueError, match="colour"):
        Registry.from_yaml(bad)
