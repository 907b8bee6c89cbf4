import json

import numpy as np
import pytest
from PIL import Image

import derrt
from derrt.cli import main
from derrt.envs import DEMOS, demo


def test_cli_plans_a_demo_world_and_writes_a_picture(tmp_path, capsys):
    out = tmp_path / "plan.png"
    assert main(["plan", "--world", "channel", "--samples", "1500", "--seed", "2", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "status=EXACT" in printed and f"wrote {out}" in printed
    img = np.asarray(Image.open(out))
    assert img.shape[0] > 100 and img.std() > 10   # a real picture, not a blank canvas


def test_cli_reads_a_world_file(tmp_path, capsys):
    problem = demo("maze").problem
    data = problem.to_dict() | {"step_size": 10.0}
    path = tmp_path / "world.json"
    path.write_text(json.dumps(data))
    assert main(["plan", "--world", str(path), "--samples", "300", "--collision", "fcl"]) == 0
    assert "samples=300" in capsys.readouterr().out


def test_cli_reports_bad_input_as_an_error(tmp_path, capsys):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"bounds": [[0, 1], [0, 1]], "start": [5, 5], "goal": [0.5, 0.5]}))
    assert main(["plan", "--world", str(path)]) == 2
    assert "outside the world bounds" in capsys.readouterr().err
    assert main(["plan", "--world", str(tmp_path / "missing.json")]) == 2
    with pytest.raises(SystemExit) as exit_:
        main(["plan", "--samples", "many"])
    assert exit_.value.code == 2 and "invalid int value: 'many'" in capsys.readouterr().err


def test_plot_draws_every_demo_world(tmp_path):
    for name in DEMOS:
        problem = demo(name).problem
        result = derrt.plan(problem, max_samples=200, seed=0)
        fig = derrt.viz.plot(result, problem, path=tmp_path / f"{name}.png")
        assert (tmp_path / f"{name}.png").stat().st_size > 1000
        ax = fig.axes[0]
        assert len(ax.collections) >= 1 and ax.get_xlim() == tuple(problem.world.bounds[0])


def test_demo_name_errors():
    with pytest.raises(derrt.InvalidInputError, match="unknown demo world 'nope'; valid names"):
        demo("nope")


def test_cli_uses_the_world_files_step_size(tmp_path, capsys):
    problem = demo("empty").problem
    path = tmp_path / "w.json"
    for step in (1.0, 50.0):
        path.write_text(json.dumps(problem.to_dict() | {"step_size": step}))
        assert main(["plan", "--world", str(path), "--samples", "40", "--goal-bias", "1.0"]) == 0
        out = capsys.readouterr().out
        # goal bias 1: every sample is the goal; with a step of 1 the tree crawls 1 m per
        # iteration and never arrives (127 m away); with 50 it arrives in 3 steps
        assert ("status=EXACT" in out) == (step == 50.0)


def test_cli_reports_an_unwritable_picture(tmp_path, capsys):
    assert main(["plan", "--world", "empty", "--samples", "20", "--out", str(tmp_path / "no" / "x.png")]) == 2
    assert "cannot write" in capsys.readouterr().err


def test_cli_plans_with_a_shipped_model_on_a_generated_instance(tmp_path, capsys):
    out = tmp_path / "np.png"
    assert main(["plan", "--world", "narrow_passage:test:3", "--model", "narrow_passage_gru", "--samples", "600",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "status=EXACT" in printed and "steer_time=" in printed and out.stat().st_size > 0
    # the same run through the API, with the model's carried settings
    from derrt.envs import narrow_passage
    from derrt.models import pretrained

    r = derrt.plan(narrow_passage("test", 3).problem, model=pretrained("narrow_passage_gru"), max_samples=600,
                   seed=0)
    assert f"cost={r.cost:.3f}" in printed


def test_cli_model_errors(tmp_path, capsys):
    assert main(["plan", "--world", "channel", "--model", "no_such_model"]) == 2
    assert "neither a shipped model" in capsys.readouterr().err
    assert main(["plan", "--world", "channel", "--k", "5"]) == 2
    assert "give --model too" in capsys.readouterr().err
    assert main(["plan", "--world", "narrow_passage:test"]) == 2
    assert "ENV:SPLIT:SEED" in capsys.readouterr().err
