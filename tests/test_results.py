"""Table II whole: intervals, the rows read from metrics files, the README's generated copy, the showcase rule."""

import copy
import json
import math

import numpy as np
import pytest
from dvc.repo import Repo

from otofrl_lib import methods, pipeline, results
from otofrl_lib.paths import repo_root
from otofrl_lib.policies.reference import REFERENCES
from otofrl_lib.sim.crowd import COLLISION, SUCCESS, TIMEOUT

ROOT = repo_root()


def test_wilson_interval_matches_the_textbook_values():
    # Wilson (1927) / Newcombe (1998) table: 0.5 of 100 -> [0.4038, 0.5962]; 0 of 10 -> [0, 0.2775].
    half = results.wilson_interval(50, 100, 0.95)
    assert (round(half.low, 4), round(half.high, 4)) == (0.4038, 0.5962)
    none = results.wilson_interval(0, 10, 0.95)
    assert none.low == 0.0 and round(none.high, 4) == 0.2775
    assert results.wilson_interval(10, 10, 0.95).high == 1.0
    with pytest.raises(ValueError, match="count = 11 is not within 0 .. n = 10"):
        results.wilson_interval(11, 10, 0.95)


def test_bootstrap_is_seeded_and_covers_the_mean():
    values = np.random.default_rng(1).normal(3.0, 1.0, size=400)
    a = results.bootstrap_mean(values, 0.95, 2000, np.random.default_rng(7))
    b = results.bootstrap_mean(values, 0.95, 2000, np.random.default_rng(7))
    assert a == b
    assert a.low < a.value < a.high
    # The percentile interval of a mean is close to mean +- 1.96 sd / sqrt(n).
    assert a.high - a.low == pytest.approx(2 * 1.96 * values.std() / math.sqrt(len(values)), rel=0.1)
    one = results.bootstrap_mean(np.array([2.5]), 0.95, 10, np.random.default_rng(0))
    assert one.value == 2.5 and math.isnan(one.low)
    assert math.isnan(results.bootstrap_mean(np.array([]), 0.95, 10, np.random.default_rng(0)).value)


def _metrics(name: str, events: list[int], seeds: list[int] | None = None) -> dict:
    n = len(events)
    event = np.array(events)
    time = np.linspace(9.0, 12.0, n)
    ret = np.where(event == SUCCESS, 0.9, -0.25)
    return {
        "method": name,
        "summary": {
            "episodes": n,
            "success_rate": float(np.mean(event == SUCCESS)),
            "collision_rate": float(np.mean(event == COLLISION)),
            "timeout_rate": float(np.mean(event == TIMEOUT)),
            "navigation_time": float(time[event == SUCCESS].mean()) if SUCCESS in event else math.nan,
            "reward": float(ret.mean()),
            "efficiency": 0.1,
        },
        "transitions_consumed": 1000,
        "scenario_seeds": seeds or list(range(n)),
        "per_episode": {"event": events, "time": time.tolist(), "return": ret.tolist()},
    }


def _write(tmp_path, metrics: dict):
    path = tmp_path / f"{methods.slug(metrics['method'])}.json"
    path.write_text(json.dumps(metrics))
    return path


def test_rows_come_in_the_order_given_with_the_paper_below_ours(tmp_path):
    paths = {
        name: _write(tmp_path, _metrics(name, [SUCCESS, COLLISION, SUCCESS, TIMEOUT])) for name in ("ORCA", "DT+RTGP")
    }
    rows = results.load_rows(paths, confidence=0.95, resamples=100, seed=0)
    assert [r.method for r in rows] == ["ORCA", "DT+RTGP"]
    assert rows[0].success.value == 0.5 and rows[0].timeout.value == 0.25 and rows[0].transitions == 1000
    table = results.markdown(rows, 0.95, 1e5).splitlines()
    assert table[2].startswith("| ORCA | 50.0 [")
    assert table[3] == "| *paper* | *61.2* | *38.8* | – | *11.75* | *0.3405* | *–* | – |"
    assert table[4].startswith("| DT+RTGP |")  # no paper row: the paper has no DT+RTGP
    csv_lines = results.csv_text(rows).splitlines()
    assert csv_lines[0].startswith("method,episodes,success,success_low,success_high,")
    assert csv_lines[1].endswith(",0.612,0.388,11.75,0.3405,")


def test_reference_rows_come_first_in_italics_and_the_note_names_them(tmp_path):
    rows = results.load_rows(
        {name: _write(tmp_path, _metrics(name, [COLLISION, SUCCESS])) for name in ("Straight to goal", "ORCA")},
        confidence=0.95,
        resamples=10,
        seed=0,
    )
    table = results.markdown(rows[1:], 0.95, 1e5, references=rows[:1])
    lines = table.splitlines()
    assert lines[2].startswith("| *Straight to goal* | 50.0 [") and lines[3].startswith("| ORCA | 50.0 [")
    assert "; *Straight to goal*: reference policies that observe nothing." in table


def test_a_row_does_not_move_when_another_method_joins(tmp_path):
    orca = _write(tmp_path, _metrics("ORCA", [SUCCESS, COLLISION] * 10))
    dt = _write(tmp_path, _metrics("DT", [SUCCESS] * 15 + [COLLISION] * 5))
    alone = results.load_rows({"ORCA": orca}, confidence=0.95, resamples=200, seed=3)
    joined = results.load_rows({"DT": dt, "ORCA": orca}, confidence=0.95, resamples=200, seed=3)
    assert alone[0] == joined[1]


def test_bad_metrics_files_are_refused_by_name(tmp_path):
    good = _metrics("ORCA", [SUCCESS, COLLISION])
    with pytest.raises(FileNotFoundError, match="SARL: no metrics at"):
        results.load_rows({"SARL": tmp_path / "sarl.json"}, confidence=0.95, resamples=10, seed=0)
    with pytest.raises(ValueError, match="holds the metrics of 'ORCA', expected 'DT'"):
        results.load_rows({"DT": _write(tmp_path, good)}, confidence=0.95, resamples=10, seed=0)
    edited = copy.deepcopy(good)
    edited["summary"]["success_rate"] = 0.9
    with pytest.raises(ValueError, match="ORCA: summary success_rate = 0.9 but its per-episode results give 0.5"):
        results.load_rows({"ORCA": _write(tmp_path, edited)}, confidence=0.95, resamples=10, seed=0)
    other = _write(tmp_path, _metrics("DT", [SUCCESS, SUCCESS], seeds=[5, 6]))
    with pytest.raises(ValueError, match="DT was tested on other scenarios than ORCA"):
        results.load_rows({"ORCA": _write(tmp_path, good), "DT": other}, confidence=0.95, resamples=10, seed=0)


def test_the_generated_block_is_replaced_and_nothing_else(tmp_path):
    readme = tmp_path / "README.md"
    begin, end = results.markers("figures/table2.md")
    other = "\n".join(results.markers("figures/pipeline.md"))
    readme.write_text(f"# title\n\n{begin}\nold table\n{end}\n\n{other}\nmore\n")
    results.insert_generated(readme, "figures/table2.md", "| new |\n")
    assert readme.read_text() == f"# title\n\n{begin}\n| new |\n{end}\n\n{other}\nmore\n"
    assert results.generated_block(readme.read_text(), "figures/table2.md") == "| new |\n"
    readme.write_text("no markers\n")
    with pytest.raises(ValueError, match="README.md: expected the lines"):
        results.insert_generated(readme, "figures/table2.md", "| new |\n")
    assert readme.read_text() == "no markers\n"


@pytest.mark.parametrize(
    "name", ["figures/table2.md", "figures/table_real_world.md", "figures/benchmark.md", "figures/offline_to_online.md"]
)
def test_the_readme_holds_the_generated_tables(name):
    table = ROOT / name
    assert table.is_file(), f"{name} is written by `dvc repro results`"
    assert results.generated_block((ROOT / "README.md").read_text(), name) == table.read_text(), (
        f"the README's copy of {name} differs from it: run `dvc repro results`, never edit it by hand"
    )


def test_the_generated_pipeline_table_is_the_tracked_records():
    assert (ROOT / "figures" / "pipeline.md").read_text() == pipeline.markdown(ROOT)


def test_the_generated_table_is_the_tracked_metrics():
    """figures/table2.md is what the registry's tracked metrics give under params.yaml (no stale table)."""
    from otofrl_lib.config import Params

    params = Params.load(ROOT / "params.yaml")
    references = {name: ROOT / "data" / "metrics" / f"{methods.slug(name)}.json" for name in REFERENCES}
    rows = results.load_rows(
        {**references, **{name: ROOT / m.metrics for name, m in methods.METHODS.items()}}, **params.results.intervals
    )
    assert (ROOT / "figures" / "table2.md").read_text() == results.markdown(
        rows[len(references) :],
        params.results.confidence,
        params.evaluation.efficiency_unit,
        references=rows[: len(references)],
    )
    assert (ROOT / "figures" / "table2.csv").read_text() == results.csv_text(rows)


def test_the_reference_rows_of_table_ii_are_the_reference_policies_play(tmp_path):
    """The tracked metrics of straight to goal and stand still are what they do on the test scenarios."""
    from otofrl_lib.config import Params
    from otofrl_lib.evaluate import evaluate, write_metrics

    params = Params.load(ROOT / "params.yaml")
    for name, build in REFERENCES.items():
        played = write_metrics(
            tmp_path / "played.json", evaluate(build(params.sim), params.sim, params.evaluation, progress=False)
        )
        assert played.read_text() == (ROOT / "data" / "metrics" / f"{methods.slug(name)}.json").read_text(), name


def test_showcase_scenarios_follow_their_rules():
    events = {
        "ORCA": np.array([SUCCESS, COLLISION, COLLISION, SUCCESS]),
        "OTOFRL": np.array([COLLISION, COLLISION, SUCCESS, SUCCESS]),
        "DT": np.array([SUCCESS, SUCCESS, SUCCESS, COLLISION]),
    }
    assert results.showcase_scenarios(events) == {
        "orca_collides_otofrl_succeeds": (2, "ORCA collides, OTOFRL succeeds"),
        "most_methods_succeed": (0, "2 of 3 methods succeed"),
        "otofrl_collides": (0, "OTOFRL collides"),
    }
    events["OTOFRL"] = np.full(4, SUCCESS)
    assert "otofrl_collides" not in results.showcase_scenarios(events)  # a rule no scenario meets draws nothing
    with pytest.raises(ValueError, match=r"needs the outcomes of \['ORCA'\]"):
        results.showcase_scenarios({"OTOFRL": events["OTOFRL"]})


def test_the_real_world_table_is_the_tracked_replay():
    """Four scenes, each with every method and both reference rows on the same windows, tabulated as
    figures/table_real_world.md says."""
    from otofrl_lib.config import Params
    from otofrl_lib.policies.reference import REFERENCES
    from otofrl_lib.realworld import table as scene_table

    params = Params.load(ROOT / "params.yaml")
    real_world = json.loads((ROOT / "data" / "metrics" / "real_world.json").read_text())
    assert list(real_world["scenes"]) == list(params.realworld.scenes) == ["eth", "hotel", "zara1", "zara2"]
    for name, scene in real_world["scenes"].items():
        assert sorted(scene["methods"]) == sorted([*methods.METHODS, *REFERENCES]), name
        windows = len(scene["windows"]["start"])
        assert windows == scene["windows_played"] == len(scene["stand_still_hit"]), name
        assert all(m["summary"]["episodes"] == windows for m in scene["methods"].values()), name
        assert scene["frame_rate"] == params.realworld.scenes[name].frame_rate
    assert (ROOT / "figures" / "table_real_world.md").read_text() == scene_table.markdown(
        real_world, list(methods.METHODS), params.results.confidence
    )


def test_projected_hours_scale_each_kind_of_work_by_its_measured_ratio(tmp_path):
    (tmp_path / "params.yaml").write_text("offline:\n  updates: 100\n")
    metrics = tmp_path / "data" / "metrics"
    metrics.mkdir(parents=True)
    rates = {"dt_bf16_reference": 2.0, "dt_bf16_fast": 4.0, "rtgp_bf16_reference": 1.0, "rtgp_bf16_fast": 2.0}
    (metrics / "bench_train.json").write_text(
        json.dumps(
            {
                "precision": "bf16",
                "updates": {key: {"updates_per_s": rate} for key, rate in rates.items()},
                "speedups": {"dt_bf16": 2.0},
                "online_iteration_seconds": {"reference": 60.0, "fast": 30.0},
            }
        )
    )
    (metrics / "online_training.json").write_text(
        json.dumps({"OTOFRL": {"seconds": 1000.0}, "ODT": {"seconds": 400.0}, "odt_pretrain_seconds": 100.0})
    )
    assert pipeline.projected_seconds("offline", tmp_path, "reference") == 100 * (1 / 2 + 1 / 1)
    assert pipeline.projected_seconds("offline", tmp_path, "fast") == 100 * (1 / 4 + 1 / 2)
    # OTOFRL's run by the iteration ratio; ODT and its pre-training (DT updates alone) by the DT's.
    assert pipeline.projected_seconds("online", tmp_path, "fast") == 1000 * 30 / 60 + 400 / 2 + 100 / 2
    assert pipeline.projected_seconds("online", tmp_path, "reference") == 1500.0  # as recorded
    assert pipeline.projected_seconds("results", tmp_path, "fast") == 0.0  # trains nothing


def _benchmark_pipeline(root):
    """A dvc.yaml of two screening stages and two online runs, declared as the project's benchmark groups are."""
    Repo.init(str(root), no_scm=True)
    stages = {
        "benchmark": {
            "foreach": {"orca": "orca", "orca-mixed": "orca_mixed"},
            "do": {
                "cmd": "papermill notebooks/07_dataset_benchmark.ipynb out.ipynb -p benchmark_dataset ${key}",
                "outs": [{"data/checkpoints/benchmark/${item}": {}}],
                "metrics": [{"data/metrics/benchmark/${item}.json": {"cache": False}}],
            },
        },
        "benchmark_online": {
            "foreach": {
                f"orca-mixed-{methods.slug(run)}": {"run": run, "slug": methods.slug(run)} for run in ("OTOFRL", "ODT")
            },
            "do": {
                "cmd": "papermill notebooks/08_benchmark_online.ipynb out.ipynb -p benchmark_dataset orca-mixed "
                '-y "runs: [${item.run}]"',
                "outs": [{"data/checkpoints/benchmark_online/orca_mixed/${item.slug}": {}}],
                "metrics": [{"data/metrics/benchmark_online/orca_mixed/${item.slug}.json": {"cache": False}}],
            },
        },
    }
    (root / "dvc.yaml").write_text(json.dumps({"stages": stages}))  # JSON is YAML
    metrics = root / "data" / "metrics"
    (metrics / "benchmark_online" / "orca_mixed").mkdir(parents=True)
    (metrics / "benchmark").mkdir()
    (metrics / "bench_train.json").write_text(
        json.dumps(
            {
                "precision": "bf16",
                "batch_size": 256,
                "torch_threads": 2,
                "online_iteration_speedup": 1.0,
                "speedups": {"dt_bf16": 1.0, "rtgp_bf16": 1.0, "rtgp_last_step_bf16": 1.0},
            }
        )
    )
    return metrics


def test_a_benchmark_stage_counts_each_run_once_and_says_when_it_has_not_run(tmp_path):
    metrics = _benchmark_pipeline(tmp_path)
    assert pipeline.training_seconds("benchmark@orca-mixed", tmp_path) == pipeline.NOT_RUN
    rows = {
        "DT": {"run": "dt_flat", "seconds": 30.0},
        "DT+RTGP": {"run": "dt_flat", "seconds": 30.0},
        "IQL": {"run": "iql", "seconds": 5.0},
    }
    record = metrics / "benchmark" / "orca_mixed.json"
    record.write_text(json.dumps({"methods": {name: {"training": t} for name, t in rows.items()}}))
    assert pipeline.training_seconds("benchmark@orca-mixed", tmp_path) == 35.0
    rows["IQL"]["seconds"] = None
    record.write_text(json.dumps({"methods": {name: {"training": t} for name, t in rows.items()}}))
    assert pipeline.training_seconds("benchmark@orca-mixed", tmp_path) is None
    # An online run's record: its time, and ODT's with its pre-training.
    (metrics / "benchmark_online" / "orca_mixed" / "odt.json").write_text(
        json.dumps({"result": {"training": {"seconds": 100.0, "pretrain_seconds": 20.0}}})
    )
    assert pipeline.training_seconds("benchmark_online@orca-mixed-odt", tmp_path) == 120.0
    assert pipeline.training_seconds("benchmark_online@orca-mixed-otofrl", tmp_path) == pipeline.NOT_RUN


def test_the_stages_of_a_benchmark_notebook_share_one_row_that_counts_those_run(tmp_path):
    metrics = _benchmark_pipeline(tmp_path)
    (metrics / "benchmark" / "orca.json").write_text(
        json.dumps({"methods": {"IQL": {"training": {"run": "iql", "seconds": 3600.0}}}})
    )
    (metrics / "benchmark_online" / "orca_mixed" / "odt.json").write_text(
        json.dumps({"result": {"training": {"seconds": 7200.0}}})
    )
    lines = pipeline.markdown(tmp_path).splitlines()
    assert lines[2] == (
        "| `benchmark@<dataset>` ×2 | 07_dataset_benchmark.ipynb (`orca`, `orca-mixed`) | "
        "benchmark/<dataset>/, <dataset>.json | 1.00 (1 of 2 run) | 1.00 |"
    )
    assert lines[3] == (
        "| `benchmark_online@<dataset>-<run>` ×2 | 08_benchmark_online.ipynb (`orca-mixed`; OTOFRL, "
        "ODT) | <dataset>/<run>/, <run>.json | 2.00 (1 of 2 run) | 2.00 |"
    )
    assert lines[4] == "| **all stages run** | | | **3.0** | **3.0** |"


def test_the_benchmark_table_is_the_records_of_the_stages_that_ran():
    from otofrl_lib.benchmark import datasets as benchmark_datasets
    from otofrl_lib.benchmark import table as benchmark_table
    from otofrl_lib.config import Params

    params = Params.load(ROOT / "params.yaml")
    summary = benchmark_table.summary(ROOT, benchmark_datasets.names(params), **params.results.intervals)
    assert json.loads((ROOT / "data" / "metrics" / "benchmark.json").read_text()) == json.loads(json.dumps(summary))
    assert (ROOT / "figures" / "benchmark.md").read_text() == benchmark_table.markdown(summary)


def test_the_benchmark_table_gives_each_cell_and_names_the_datasets_not_run(tmp_path):
    from otofrl_lib.benchmark import table as benchmark_table

    def record(dataset, outcomes):
        methods = {name: _metrics(name, events) | {"avoidance_gain": {"gain": gain}} for name, events, gain in outcomes}
        card = {"table1": {"success_rate": 0.5}, "shares": [{"behaviour": "ORCA"}]}
        path = benchmark_table.record_path(tmp_path, dataset)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"dataset": dataset, "card": card, "methods": methods}))

    assert (
        benchmark_table.markdown(benchmark_table.summary(tmp_path, ["orca"], confidence=0.95, resamples=10, seed=0))
        == "No benchmark stage has run yet (`orca`).\n"
    )
    record("orca-mixed", [("IQL", [SUCCESS, SUCCESS, COLLISION, SUCCESS], 1.1), ("DT", [COLLISION] * 4, 0.7)])
    table = benchmark_table.summary(tmp_path, ["orca", "orca-mixed"], confidence=0.95, resamples=10, seed=0)
    assert table["not_run"] == ["orca"] and list(table["datasets"]) == ["orca-mixed"]
    iql = table["datasets"]["orca-mixed"]["methods"]["IQL"]
    assert iql["success"][0] == 0.75 and iql["success"][1] < 0.75 < iql["success"][2] and iql["avoidance_gain"] == 1.1
    text = benchmark_table.markdown(table)
    assert "| IQL | 75.0 [" in text and ", 1.10 |" in text and "Not run yet: `orca`." in text
    assert "*(online)*" not in text

    def online(dataset, run, events, *, recorded_as=None):
        path = benchmark_table.online_record_path(tmp_path, dataset, run)
        path.parent.mkdir(parents=True, exist_ok=True)
        curve = {"transitions": [0, len(events)], "success_rate": [0.0, events.count(SUCCESS) / len(events)]}
        result = _metrics(run, events) | {"avoidance_gain": {"gain": 1.2}, "training": {"validation": curve}}
        path.write_text(json.dumps({"dataset": dataset, "run": recorded_as or run, "result": result}))

    online("orca-mixed", "ODT", [COLLISION, SUCCESS, SUCCESS, SUCCESS])  # recorded before OTOFRL: rows keep Table
    online("orca-mixed", "OTOFRL", [SUCCESS] * 4)  # II's order whatever ran first
    table = benchmark_table.summary(tmp_path, ["orca-mixed"], confidence=0.95, resamples=10, seed=0)
    assert list(table["datasets"]["orca-mixed"]["online"]) == ["OTOFRL", "ODT"]
    text = benchmark_table.markdown(table).splitlines()
    assert text[-4].startswith("| OTOFRL *(online)* | 100.0 [") and text[-3].startswith("| ODT *(online)* | 75.0 [")
    assert "fine-tuned from the dataset's flat DT and RTGP" in text[-1]
    curves = benchmark_table.online_curves(tmp_path, ["orca", "orca-mixed"])
    assert curves["orca"] == {} and list(curves["orca-mixed"]) == ["OTOFRL", "ODT"]
    assert curves["orca-mixed"]["ODT"] == {"transitions": [0, 4], "success_rate": [0.0, 0.75]}
    online("orca-mixed", "ODT", [SUCCESS] * 4, recorded_as="OTOFRL")
    with pytest.raises(ValueError, match=r"odt.json: holds the online run 'OTOFRL' from 'orca-mixed', expected 'ODT'"):
        benchmark_table.summary(tmp_path, ["orca-mixed"], confidence=0.95, resamples=10, seed=0)
    with pytest.raises(ValueError, match=r"odt.json: holds the online run 'OTOFRL'"):
        benchmark_table.online_curves(tmp_path, ["orca-mixed"])
    record("orca", [("IQL", [SUCCESS] * 4, 1.0)])
    (tmp_path / "data" / "metrics" / "benchmark" / "orca.json").write_text(
        (tmp_path / "data" / "metrics" / "benchmark" / "orca_mixed.json").read_text()
    )
    with pytest.raises(ValueError, match="holds the benchmark of 'orca-mixed', expected 'orca'"):
        benchmark_table.summary(tmp_path, ["orca"], confidence=0.95, resamples=10, seed=0)


def _status(readme: str) -> str:
    """The README's status paragraph, from its heading to the next one."""
    return readme.split("## Status\n", 1)[1].split("\n## ", 1)[0]


def test_the_readme_status_quotes_the_tracked_records():
    """Every number of the status paragraph, as it is written there, read back from the file it cites."""
    from otofrl_lib.benchmark import table as benchmark_table

    status = " ".join(_status((ROOT / "README.md").read_text()).split())
    metrics = ROOT / "data" / "metrics"
    success = {
        name: 100 * json.loads((metrics / f"{name}.json").read_text())["summary"]["success_rate"]
        for name in ("otofrl", "cql")
    }
    gain = json.loads((metrics / "avoidance_gain.json").read_text())
    orca = {g: 100 * gain["orca_success_by_gain"][g] for g in ("1.0", "0.9")}
    quoted = [
        f"OTOFRL succeeds {success['otofrl']:.1f} %",
        f"CQL {success['cql']:.1f} %",
        f"from {orca['1.0']:.0f} % to {orca['0.9']:.0f} %",
        f"acts with a gain of {gain['measured_on_test']['DT']['gain']:.2f}",
    ]
    datasets = json.loads((metrics / "benchmark.json").read_text())["datasets"]

    def benchmark_success(name: str, row: str) -> float:  # "behaviour": the dataset's own success
        record = datasets[name]
        if row == "behaviour":
            return 100 * record["behaviour"]["success_rate"]
        run = row.removesuffix(" (online)")  # an online row of the benchmark table
        return 100 * (record["online"][run] if run != row else record["methods"][row])["success"][0]

    # (phrase as the README words it, the (dataset, row) successes it quotes in order)
    phrases = [
        ("`sarl-expert` (SARL with ε = 0.1, its success {:.1f} %)", [("sarl-expert", "behaviour")]),
        ("set encoder is best at {:.1f} %, with or without the RTGP", [("sarl-expert", "DT (set)")]),
        ("set encoder is best at {:.1f} %, with or without the RTGP", [("sarl-expert", "DT+RTGP (set)")]),
        (
            "the paper's DT+RTGP reaches {:.1f} %, set-encoder cloning {:.1f} % and TD3+BC {:.1f} %",
            [("sarl-expert", "DT+RTGP"), ("sarl-expert", "BC (set)"), ("sarl-expert", "TD3+BC")],
        ),
        (
            "TD3+BC reaches {:.1f} %, {:.1f} % and {:.1f} %",
            [("orca-mixed", "TD3+BC"), ("orca-noisy", "TD3+BC"), ("orca", "TD3+BC")],
        ),
        ("`orca-mixed` (ORCA at five safety spaces, its success {:.1f} %)", [("orca-mixed", "behaviour")]),
        ("`orca-noisy` (our best reading of the paper's, its success {:.1f} %)", [("orca-noisy", "behaviour")]),
        ("and `orca` (the paper's, {:.1f} %)", [("orca", "behaviour")]),
        (
            "no other row passes {:.1f} %, {:.1f} % and {:.1f} % and the paper's DT+RTGP reaches "
            "{:.1f} %, {:.1f} % and {:.1f} %",
            [
                ("orca-mixed", "BC (set)"),
                ("orca-noisy", "DT+RTGP (set)"),
                ("orca", "DT+RTGP (set)"),
                ("orca-mixed", "DT+RTGP"),
                ("orca-noisy", "DT+RTGP"),
                ("orca", "DT+RTGP"),
            ],
        ),
        (
            "taking `sarl-expert`'s DT+RTGP from {:.1f} % to {:.1f} % (OTOFRL) and `orca-mixed`'s from {:.1f} % to "
            "{:.1f} %",
            [
                ("sarl-expert", "DT+RTGP"),
                ("sarl-expert", "OTOFRL (online)"),
                ("orca-mixed", "DT+RTGP"),
                ("orca-mixed", "OTOFRL (online)"),
            ],
        ),
    ]
    quoted += [phrase.format(*(benchmark_success(name, row) for name, row in cells)) for phrase, cells in phrases]

    def odt_from_to(dataset: str) -> str:  # ODT's validation success before its online phase, then its test success
        result = json.loads(benchmark_table.online_record_path(ROOT, dataset, "ODT").read_text())["result"]
        start, end = result["training"]["validation"]["success_rate"][0], result["summary"]["success_rate"]
        return f"from {100 * start:.0f} % to {100 * end:.1f} %"

    quoted.append(f"ODT {odt_from_to('sarl-expert')} and {odt_from_to('orca-mixed')} (validation, then test")
    for name, row, besides in [
        ("sarl-expert", "DT (set)", ()),
        ("orca-mixed", "TD3+BC", ()),
        ("orca-noisy", "TD3+BC", ()),
        ("orca", "TD3+BC", ()),
        ("orca-mixed", "BC (set)", ("TD3+BC",)),  # "no other row passes"
        ("orca-noisy", "DT+RTGP (set)", ("TD3+BC",)),
        ("orca", "DT+RTGP (set)", ("TD3+BC",)),
    ]:
        best = max(benchmark_success(name, other) for other in datasets[name]["methods"] if other not in besides)
        assert benchmark_success(name, row) == best, f"the README's status calls {row!r} the best row on {name!r}"
    for name, start, run in [
        ("sarl-expert", "DT+RTGP", "OTOFRL"),
        ("sarl-expert", "DT+RTGP", "OTOFRL (uniform sampling)"),
        ("sarl-expert", "DT+RTGP", "OTOFRL (single timescale)"),
        ("sarl-expert", "DT", "OTOFRL (fixed RTG)"),
        ("orca-mixed", "DT+RTGP", "OTOFRL"),
    ]:
        online = benchmark_success(name, f"{run} (online)")
        assert online <= benchmark_success(name, start), f"the README's status says {run!r} adds nothing on {name!r}"
    for text in quoted:
        assert text in status, f"the README's status should say {text!r}, as the tracked records give"


def test_the_readme_status_quotes_the_offline_to_online_runs():
    """The status's sentence on the Markov offline-to-online runs, read back from the results stage's summary."""
    table = json.loads((ROOT / "data" / "metrics" / "offline_to_online.json").read_text())
    cells = table["cells"]["orca"]
    td3, kept, iql, rlpd = cells["TD3+BC"], cells["TD3+BC kept"], cells["IQL"], cells["RLPD"]
    status = " ".join(_status((ROOT / "README.md").read_text()).split())
    mixed, expert = table["cells"]["orca-mixed"]["RLPD"], table["cells"]["sarl-expert"]["RLPD"]
    scratch = table["cells"]["orca"]["SAC"]
    gainer = table["cells"]["sarl-expert"]["IQL"]
    quoted = [
        f"RLPD, SAC with the dataset in half of every batch, goes from {100 * rlpd['start'][0]:.1f} % to "
        f"{100 * rlpd['end'][0]:.1f} % of the test scenarios in 5·10⁴ online transitions ({_seeds(rlpd)})",
        f"from `orca-mixed` to {100 * mixed['end'][0]:.1f} % ({_seeds(mixed)}) and from `sarl-expert` to "
        f"{100 * expert['end'][0]:.1f} % ({_seeds(expert)}); SAC without the dataset stays at "
        f"{100 * scratch['end'][0]:.1f} % ({_seeds(scratch)})",
        f"TD3+BC's validation-selected starts succeed in {100 * td3['start'][0]:.1f} % over {len(td3['seeds'])} seeds",
        f"takes them to {100 * td3['end'][0]:.1f} %",
        f"TD3+BC with its cloning kept to {100 * kept['end'][0]:.1f} %",
        f"IQL's go from {100 * iql['start'][0]:.1f} % to {100 * iql['end'][0]:.1f} % over {len(iql['seeds'])} seeds",
        f"Only IQL from `sarl-expert` gains, by {100 * gainer['gain'][0]:.1f} points ({100 * gainer['start'][0]:.1f} % "
        f"to {100 * gainer['end'][0]:.1f} %, {len(gainer['seeds'])} seeds); no offline-trained start gains 20.",
    ]
    for text in quoted:
        assert text in status, f"the README's status should say {text!r}, as the tracked records give"
    offline_trained = {"IQL", "TD3+BC", "TD3+BC kept"}
    for dataset, runs in table["cells"].items():
        assert not offline_trained & set(table["gains"][dataset]), f"an offline-trained start gains 20 on {dataset}"
        for method in offline_trained & set(runs):
            gain = runs[method]["gain"]
            if (dataset, method) == ("sarl-expert", "IQL"):
                assert gain[1] > 0, "'Only IQL from `sarl-expert` gains': its gain's interval above 0"
            else:
                assert gain[0] <= 0, f"'Only IQL from `sarl-expert` gains', but {method} from {dataset} gains too"
    behaviour = json.loads((ROOT / "data" / "metrics" / "benchmark.json").read_text())["datasets"]["orca"]["behaviour"]
    assert rlpd["end"][0] > behaviour["success_rate"], "'above the dataset's own ORCA robot'"
    assert all(run["start"][0] == 0.0 for run in (rlpd, mixed, expert)), "RLPD starts from an untrained actor: 0 %"
    assert scratch["end"][2] < 0.01, "'SAC without the dataset stays at' 0: its interval's upper end below 1 %"


def _seeds(cell: dict) -> str:
    """'1 seed so far' or 'n seeds': how the status counts a cell's recorded training seeds."""
    return {1: "1 seed so far"}.get(len(cell["seeds"]), f"{len(cell['seeds'])} seeds")
