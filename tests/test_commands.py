"""The CLI commands not run elsewhere: nodes (text and --groot), train, score and bench, each
checked on what it printed or wrote, with the README's figures parsed from the output.

run, inject (and --coverage), evaluate and collect are run in test_cli.py, test_faults.py,
test_evaluation.py and test_collect.py.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import torch
from lxml import etree
from test_placenet import synthetic_dataset

from placing_bt.commands.cli import main
from placing_bt.estimation.dataset import (
    dataset_meta_for_write,
    merge_datasets,
    read_dataset,
    write_dataset,
)
from placing_bt.estimation.placenet import load_placenet

NUMBER = r"(\d+(?:\.\d+)?)"


def test_nodes_lists_every_node_with_its_ports(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["nodes"]) == 0
    out = capsys.readouterr().out
    assert "CheckPlacement  [Action]  (sim_world.behaviours.CheckPlacement)" in out
    assert "in  max_tilt_deg      : float = 10.0" in out
    assert re.search(r"in  detector\s+: str = tactile", out)
    assert "out placement_success : bool" in out


def test_nodes_groot_writes_a_tree_nodes_model(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "nodes.xml"
    assert main(["nodes", "--groot", str(path)]) == 0
    assert f"wrote {path}" in capsys.readouterr().out
    root = etree.fromstring(path.read_bytes())
    assert root.tag == "root" and root.get("BTCPP_format") == "4"
    model = root.find("TreeNodesModel")
    nodes = {node.get("ID"): node for node in model}
    assert {"CheckPlacement", "DescendUntilContact", "SolveReorientationIK"} <= set(nodes)
    descend = {port.get("name"): port for port in nodes["DescendUntilContact"]}
    assert descend["threshold"].tag == "input_port"
    assert (descend["threshold"].get("type"), descend["threshold"].get("default")) == (
        "double", "0.01")  # BT.CPP's type names
    assert descend["contact_time"].tag == "output_port"


def test_train_then_score_print_their_figures(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    data = write_dataset(tmp_path / "data", synthetic_dataset(60).samples,
                         {"seed": 0, "created_by": "test"})
    weights = tmp_path / "models" / "placenet-tactile.pt"
    weights.parent.mkdir()
    assert main(["train", "--data", str(data), "--modality", "tactile", "--epochs", "2",
                 "--seed", "0", "--out", str(weights)]) == 0
    out = capsys.readouterr().out
    match = re.search(rf"placenet-tactile: best test loss {NUMBER} rad at epoch ([12])/2, "
                      rf"59222 parameters, 48 train / 12 test samples -> {re.escape(str(weights))}"
                      rf" \(trained in {NUMBER} s\)", out)
    assert match, out
    # The wall time is printed, not judged: two epochs on 60 samples may round to 0.0 s.
    assert 0.0 < float(match.group(1)) < 3.2 and float(match.group(3)) >= 0.0
    card = load_placenet(weights, expected_modality="tactile").card
    assert card["epochs"] == 2 and card["n_samples"] == 60
    assert f"{card['test_loss_rad']:.4f}" == match.group(1)

    assert main(["score", "--data", str(data), "--methods", "pca,placenet-tactile",
                 "--models", str(weights.parent)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"60 samples of cylinder from {data}"
    assert lines[1] == "| method | cylinder mean ± sd (rad) | invalid | p50 latency (ms) |"
    rows = {line.split(" | ")[0].strip("| "): line for line in lines[3:]}
    assert set(rows) == {"pca", "placenet-tactile"}
    for line in rows.values():
        cells = re.fullmatch(rf"\| [\w-]+ \| {NUMBER} ± {NUMBER} \| (\d+) \| {NUMBER} \|", line)
        assert cells, line
        assert float(cells.group(1)) < 3.2 and int(cells.group(3)) <= 60
        assert float(cells.group(4)) > 0.0
    # PCA on clean synthetic stripes is accurate: the score is a real evaluation.
    assert float(re.search(rf"\| pca \| {NUMBER}", rows["pca"]).group(1)) < 0.1


def test_train_on_several_datasets_merges_them_in_order(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]) -> None:
    first = write_dataset(tmp_path / "a", synthetic_dataset(40, seed=1).samples,
                          {"seed": 1, "created_by": "test"})
    second = write_dataset(tmp_path / "b", synthetic_dataset(30, seed=2).samples,
                           {"seed": 2, "created_by": "test", "size_scale": 2.5})
    merged = merge_datasets([read_dataset(first), read_dataset(second)])
    written = write_dataset(tmp_path / "ab", merged.samples, dataset_meta_for_write(merged))
    two, one = tmp_path / "two.pt", tmp_path / "one.pt"
    common = ["--modality", "tactile", "--epochs", "1", "--seed", "0"]
    assert main(["train", "--data", str(first), "--data", str(second), *common,
                 "--out", str(two)]) == 0
    assert main(["train", "--data", str(written), *common, "--out", str(one)]) == 0
    card = load_placenet(two, expected_modality="tactile").card
    assert card["n_samples"] == 70 and card["data_dir"] == f"{first} + {second}"
    assert card["size_scale"] == "mixed: 1.0, 2.5"
    same = load_placenet(one).model.state_dict()
    for name, tensor in load_placenet(two).model.state_dict().items():
        assert torch.equal(tensor, same[name]), name  # the same samples in the same order
    capsys.readouterr()
    assert main(["train", "--data", str(first), "--data", str(first), *common,
                 "--out", str(tmp_path / "x.pt")]) == 2
    assert "the same dataset is given twice" in capsys.readouterr().err
    assert not (tmp_path / "x.pt").exists()


def test_score_refuses_missing_weights(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                       ) -> None:
    data = write_dataset(tmp_path / "data", synthetic_dataset(5).samples,
                         {"seed": 0, "created_by": "test"})
    assert main(["score", "--data", str(data), "--methods", "placenet-ft",
                 "--models", str(tmp_path / "none")]) == 2
    assert "placenet-ft.pt" in capsys.readouterr().err


def test_bench_world_prints_its_ratios(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "world", "--seconds", "0.2"]) == 0
    out = capsys.readouterr().out
    assert float(re.search(rf"physics only:\s+{NUMBER} steps/s", out).group(1)) > 0
    pair = re.search(rf"tactile frame pair:\s+{NUMBER} ms\s+\({NUMBER} x a bare rayTestBatch",
                     out)
    assert pair and float(pair.group(1)) > 0 and float(pair.group(2)) > 0
    assert re.search(rf"mesh object frame pair:\s+{NUMBER} ms\s+\({NUMBER} x", out)
    assert float(re.search(rf"placing-like motion RTF:\s+{NUMBER}", out).group(1)) > 0


@pytest.mark.parametrize("named", [[], ["kinematic-arm"]])
def test_bench_world_compare_physics_prints_three_ratios(
        named: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "world", "--compare-physics", *named, "--seconds", "0.2",
                 "--pairs", "1"]) == 0
    out = capsys.readouterr().out
    compared = named[0] if named else "fast"
    assert f"in lockstep chunks of 0.1 s, {compared} physics (reference physics):" in out, out
    for label in ("physics only", "with pads at 100 Hz", "placing-like motion"):
        found = re.search(rf"{label}:\s+{NUMBER} \(reference physics\s+{NUMBER}\) = {NUMBER} x"
                          rf"  \(by CPU time {NUMBER} x\)", out)
        assert found, out
        fast, reference, ratio = (float(found.group(index)) for index in (1, 2, 3))
        assert fast > 0 and reference > 0
        assert ratio > 0


@pytest.mark.parametrize("named", [[], ["kinematic-arm"]])
def test_bench_episode_compare_physics_places_with_both(
        named: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "episode", "--compare-physics", *named, "--pairs", "1"]) == 0
    out = capsys.readouterr().out
    for key in (named[0] if named else "fast", "reference"):
        assert re.search(rf"episode, {key} physics:\s+SUCCESS, {NUMBER} s simulated in {NUMBER} s "
                         rf"wall: real-time factor {NUMBER} \(physics {key}\)", out), out
    ratio = re.search(rf"episode real-time factor: {NUMBER} x the reference physics \(by CPU "
                      rf"time {NUMBER} x; best of 1 alternating pairs\)", out)
    assert ratio and float(ratio.group(1)) > 0 and float(ratio.group(2)) > 0


def test_bench_episode_prints_the_readmes_figures(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "episode", "--pairs", "1"]) == 0
    out = capsys.readouterr().out
    episode = re.search(rf"episode: SUCCESS, {NUMBER} s simulated in {NUMBER} s wall: real-time "
                        rf"factor {NUMBER} \(best of 1\)", out)
    assert episode, out
    overhead = re.search(rf"executive overhead \(ticking \+ blackboard\): {NUMBER} s = "
                         rf"{NUMBER}% of the episode; the ticks also took {NUMBER} s computing "
                         rf"the simulated frames the nodes read", out)
    assert overhead and 0.0 < float(overhead.group(2)) < 100.0
    assert float(overhead.group(3)) > 0.0  # the descent reads a frame every tick
    record = re.search(rf"with --record: {NUMBER} s wall = {NUMBER} x without \(best of 1 each\);"
                       rf" {NUMBER} MB, {NUMBER} MB per sim s", out)
    assert record and float(record.group(3)) > 0.0
    static = re.search(rf"of the recording: {NUMBER} MB = {NUMBER}% is the static scene", out)
    assert static, out
    assert 0.0 < float(static.group(1)) < float(record.group(3))
    assert re.search(rf"20-seed IK: median {NUMBER} ms, p90 {NUMBER} ms over \d+ solves", out)
    for option, served in ((r"--groot \(a client polling at 20 Hz\)", True), ("--btlog", False)):
        ratio = re.search(rf"with {option}: wall time {NUMBER} x the plain run \(median of 1 "
                          rf"interleaved repetitions; spread {NUMBER}\.\.{NUMBER}\)", out)
        assert ratio and float(ratio.group(1)) > 0.0, out
        cost = re.search(rf"with {option}: .*\n  direct cost {NUMBER}% of the episode \((within|"
                         rf"OVER) the [25]% target; medians\): the tick-path hooks {NUMBER}% of "
                         rf"its wall time \((\d+) calls\), other threads' CPU time beyond the "
                         rf"plain run's [+-]{NUMBER}% of its tick thread's \(the server's thread "
                         rf"{NUMBER}%, the 20 Hz client's {NUMBER}%, (\d+) replies\); without "
                         rf"the client's thread {NUMBER}%", out)
        assert cost, out
        assert float(cost.group(3)) > 0.0 and int(cost.group(4)) > 900  # a hook call per tick
        server, client, replies = float(cost.group(6)), float(cost.group(7)), int(cost.group(8))
        assert (server > 0.0 and client > 0.0 and replies > 0) if served else (
            server == client == replies == 0)


@pytest.mark.parametrize("args", [["bench", "world", "--seconds", "0"],
                                  ["bench", "world", "--seconds", "nan"],
                                  ["bench", "world", "--seconds", "inf"],
                                  ["bench", "episode", "--pairs", "0"]])
def test_bench_refuses_bad_options(args: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(args)
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "Traceback" not in err
    assert f"argument {args[2]}: {args[3]} is outside the allowed range" in err, err


@pytest.mark.parametrize("name,why", [
    ("nope", "unknown physics 'nope'; allowed: reference, fast, kinematic-arm"),
    ("reference", "it is what the other settings are compared with")])
def test_bench_refuses_physics_it_cannot_compare(name: str, why: str,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "world", "--compare-physics", name]) == 2
    err = capsys.readouterr().err
    assert f"--compare-physics {name}: {why}" in err and "Traceback" not in err


def test_bench_refuses_to_compare_physics_where_nothing_is_simulated(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["bench", "trees", "--compare-physics"]) == 2
    assert "--compare-physics is for world and episode, not trees" in capsys.readouterr().err
