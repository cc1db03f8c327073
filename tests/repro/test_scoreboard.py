import json

import pytest

from locsafe_core.repro import scoreboard
from locsafe_core.repro.figures import record_result
from locsafe_core.repro.registry import registry
from locsafe_core.repro.scoreboard import (CITED, HIGHER, LOWER, MATCH, MET, NOT_PRODUCED, direction,
                                           format_number, quantity_label, verdict)


@pytest.mark.parametrize("key, expected", [
    ("success_rate_after_3000_episodes", HIGHER),  # a success rate, though it ends in "episodes"
    ("vo_safe.success", HIGHER),
    ("mean_reward[2]", HIGHER),
    ("mean_episode_length[0]", HIGHER),
    ("vo_safe.rmse_m[0]", LOWER),
    ("final_error_m", LOWER),
    ("localisation_failure_rate_start", LOWER),
    ("episodes", LOWER),  # episodes to learn
    ("vision_student_ms.cpu_i7_6700", LOWER),
    ("planner_ms_cited.[217]", CITED),
    ("tests_per_evaluation", MATCH),
    ("steps[1]", MATCH),
    ("replay_buffer", MATCH),
    ("target_update", MATCH),
])
def test_direction_rules(key, expected):
    assert direction(key) == expected


def test_every_thesis_number_gets_a_direction():
    keys = [k for e in registry() for k in e.thesis_numbers()]
    assert {direction(k) for k in keys} == {HIGHER, LOWER, MATCH, CITED}


@pytest.mark.parametrize("thesis, ours, how, expected", [
    (0.80, 0.80, HIGHER, MET),
    (0.80, 0.77, HIGHER, MET),  # within 5 % of 0.80
    (0.80, 0.95, HIGHER, MET),
    (0.80, 0.2333, HIGHER, "short by 0.567"),
    (0.38, 0.39, LOWER, MET),
    (0.38, 0.50, LOWER, "short by 0.12"),
    (0.14, 0.05, LOWER, MET),
    (100, 100, MATCH, MET),
    (100, 30, MATCH, "off by 70"),
    (0.998, 0.99, MATCH, "off by 0.008"),  # a setting: 0.8 % apart is not met
    (1000000, 100000, MATCH, "off by 9e5"),
    ("every 10 episodes", "every 10 episodes", MATCH, MET),
    ("every 10 episodes", "every 5 episodes", MATCH, "differs"),
    (0.5, None, HIGHER, NOT_PRODUCED),
    (15.56, None, CITED, CITED),
    (None, 0.3, HIGHER, None),
])
def test_verdicts(thesis, ours, how, expected):
    assert verdict(thesis, ours, how) == expected


def test_bad_direction_and_key_are_clear_errors():
    with pytest.raises(ValueError, match="got 'up'"):
        verdict(1.0, 1.0, "up")
    with pytest.raises(ValueError, match="got ''"):
        direction("")


@pytest.mark.parametrize("value, text", [
    (None, "-"), (0.00025, "0.00025"), (1000000, "1e6"), (7.5e5, "7.5e5"), (3300, "3300"),
    (1.0, "1"), (41.34, "41.3"), (-0.5667, "-0.567"), (2.961e-17, "2.96e-17"), ("not localisable",
                                                                              "not localisable"),
])
def test_format_number(value, text):
    assert format_number(value) == text


def test_quantity_label():
    assert quantity_label("vo_safe.rmse_m[0]") == "vo safe · rmse m [0]"


def _records():
    record_result("fig4.12", budget="smoke", numbers={"success_rate_after_3000_episodes": 0.78,
                                                      "tests_per_evaluation": 30, "C.thesis.success": 0.4})
    record_result("table6.1", budget="ci", kind="table", numbers={"steps": [7.5e5, 2.25e6, 5e6]})


def test_build_pairs_thesis_numbers_with_verdicts():
    _records()
    rows = {r.id: r for r in scoreboard.build()}
    nums = {n.key: n for n in rows["fig4.12"].numbers}
    assert nums["success_rate_after_3000_episodes"].verdict == MET
    assert nums["tests_per_evaluation"].verdict == "off by 70"
    assert nums["C.thesis.success"].verdict is None and nums["C.thesis.success"].thesis is None
    # the registry's YAML reads 7.5e5 as text; the scoreboard compares it as a number
    steps = {n.key: n for n in rows["table6.1"].numbers}
    assert steps["steps[0]"].thesis == 7.5e5 and steps["steps[0]"].verdict == MET
    assert steps["steps[2]"].verdict == "off by 4.5e7"
    assert steps["mean_reward[0]"].verdict == NOT_PRODUCED
    assert {n.verdict for n in rows["fig4.16"].numbers} == {NOT_PRODUCED}
    data = json.loads(scoreboard.to_json(list(rows.values())))
    assert data["summary"]["met_numbers"] == 3  # success, steps[0], steps[1]
    item = next(i for i in data["items"] if i["id"] == "fig4.12")
    assert item["numbers"][0]["direction"] == HIGHER and item["numbers"][0]["verdict"] == MET
    text = scoreboard.to_text(list(rows.values()))
    assert "tests_per_evaluation: thesis 100  ours 30  diff -70  off by 70" in text
    assert text.endswith("3 met")


def test_markdown_headline_then_folded_chapters():
    _records()
    md = scoreboard.to_markdown(scoreboard.build(), link_notebooks=False)
    head, _, rest = md.partition("\n## Chapter 3")
    lines = head.splitlines()
    assert "| item | quantity | thesis | ours | gap | verdict | budget |" in lines
    thesis_rows = [line for line in lines if line.startswith("| ") and "quantity" not in line]
    assert len(thesis_rows) == sum(v is not None for e in registry() for v in e.thesis_numbers().values())
    assert "| Figure 4.12 | success rate after 3000 episodes | 0.8 | 0.78 | -0.02 | met | smoke |" in lines
    assert "|  | tests per evaluation | 100 | 30 | -70 | off by 70 | smoke |" in lines
    assert "| Figure 4.16 | success rate | 0.85 | - | - | not yet produced | - |" in lines
    assert scoreboard.rule_sentence() in head
    # per chapter: the status table and the other numbers, both folded
    chapter4 = rest[rest.index("## Chapter 4"):rest.index("## Chapter 5")]
    assert chapter4.count("<details>") == chapter4.count("</details>") == 2
    assert "| `fig4.12` | plot | yes | smoke | `chapters/ch4_ugv/03_outdoor_agents.md` |" in chapter4
    assert "| Figure 4.12 | C · thesis · success | 0.4 | smoke |" in chapter4
    assert "C · thesis · success" not in head


def test_readings_of_a_thesis_number_sit_beneath_it_and_are_not_counted():
    record_result("fig4.12", budget="paper", numbers={
        "success_rate_after_3000_episodes": 0.41, "tests_per_evaluation": 100,
        "success_rate_after_3000_episodes.lenient_2m": 0.68,
        "success_rate_after_3000_episodes.layout_yard": 0.88, "C.thesis.success": 0.68})
    rows = {r.id: r for r in scoreboard.build()}
    keys = [n.key for n in rows["fig4.12"].numbers]
    assert keys[0] == "success_rate_after_3000_episodes"
    assert set(keys[1:3]) == {"success_rate_after_3000_episodes.lenient_2m",
                              "success_rate_after_3000_episodes.layout_yard"}
    nums = {n.key: n for n in rows["fig4.12"].numbers}
    yard = nums["success_rate_after_3000_episodes.layout_yard"]
    assert yard.thesis == 0.8 and yard.verdict == MET and yard.reading_of == "success_rate_after_3000_episodes"
    assert nums["success_rate_after_3000_episodes.lenient_2m"].verdict == "short by 0.12"
    assert scoreboard.summary(list(rows.values()))["met_numbers"] == 1  # tests_per_evaluation only
    lines = scoreboard.headline_table(list(rows.values()), link_notebooks=False).splitlines()
    assert "|  | ↳ layout yard | 0.8 | 0.88 | +0.08 | met | paper |" in lines
