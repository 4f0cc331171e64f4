"""The bench harness on a tiny video with stand-in processors (the real systems run in the model
tests and in `panotrack bench`): tracks files, scores, Table 1, plots, the paper's ordering check."""
import json

import cv2
import numpy as np
import pytest

from panotrack.app.bench.paper_comparison import BenchVideo, run_bench, summarise
from panotrack.app.cli import main
from panotrack.app.commands import bench as bench_cmd
from panotrack.pipeline.camera import EquirectCamera
from panotrack.pipeline.scoring.report import paper_ordering, table1_markdown
from panotrack.pipeline.types import FrameResult, TrackOutput

from scoring_cases import person, write_annotations

W, H = 192, 96
CAM = EquirectCamera(W, H)
PATH = [(2.0 + 0.1 * f, 0.5) for f in range(8)]


@pytest.fixture
def video(tmp_path):
    path = tmp_path / "clip.avi"
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (W, H))
    for _ in PATH:
        wr.write(np.full((H, W, 3), 90, np.uint8))
    wr.release()
    ann = write_annotations(tmp_path / "clip.json", [person(f, 1, x, y, target=True, cam=CAM) for f, (x, y) in enumerate(PATH)],
                            range(len(PATH)), size=(W, H))
    return BenchVideo("clip", path, ann)


def oracle(offset):
    def process(frame, index, t):
        x, y = PATH[index]
        tr = TrackOutput(1, True, True, x + offset, y, 1.45, 0.0, 0.0)
        return FrameResult(index, t, (frame.shape[1], frame.shape[0]), "stand-in", 1, [tr])
    return process


def blind(frame, index, t):
    return FrameResult(index, t, (frame.shape[1], frame.shape[0]), "stand-in", None, [])


def test_run_bench_scores_every_strategy(tmp_path, video):
    procs = {"roi": oracle(0.05), "tiles": oracle(0.2), "mplt": blind}
    runs = run_bench([video], list(procs), lambda s, v: procs[s], tmp_path / "out", max_frames=6, gt_source="exact")
    by = {r.strategy: r for r in runs}
    assert by["roi"].frames == 6 and (tmp_path / "out/tracks/clip.roi.jsonl").exists()
    assert by["roi"].evaluation.score.annotated_frames == 6  # only the frames processed are scored
    assert by["roi"].evaluation.score.m3 == pytest.approx(0.05, abs=1e-3)
    assert by["tiles"].evaluation.score.m3 == pytest.approx(0.2, abs=1e-3)
    assert by["mplt"].evaluation.score.m1 == 0.0
    results = summarise(runs, list(procs))
    claims = paper_ordering(results)
    # M1: ROI 1 >= TILES 1 > MPLT 0 holds; M3 has no MPLT value (never tracked) -> undecided
    assert claims[0]["holds"] is True and claims[1]["holds"] is None
    md = table1_markdown(results, list(procs))
    assert "| clip | **1.00** | **1.00** | 0.00 |" in md and "| **average** |" in md  # best in bold, as the paper


def test_bench_command_writes_markdown_json_and_plots(tmp_path, video, monkeypatch, capsys):
    procs = {"full": oracle(0.3), "roi": oracle(0.05), "tiles": oracle(0.1), "mplt": blind}
    monkeypatch.setattr(bench_cmd, "_processor_factory", lambda model, args=None, config=None: (lambda s, v: procs[s]))
    out = tmp_path / "b"
    before = video.annotations.read_bytes()
    rc = main(["bench", "--video", str(video.video), str(video.annotations), "--out", str(out), "--gt-source", "exact", "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["results"]["roi"]["clip"]["M1"] == 1.0 and doc["results"]["mplt"]["clip"]["M1"] == 0.0
    assert json.loads((out / "bench.json").read_text())["runs"][0]["sequence"]
    assert "M1, normalised tracking time" in (out / "bench.md").read_text()
    for png in ("error_vs_distance.png", "tracked_bars.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert video.annotations.read_bytes() == before
    # rescoring the same tracks gives the same scores and keeps the measured speed
    assert main(["bench", "--rescore", str(out), "--gt-source", "exact", "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["results"]["roi"]["clip"]["M3"] == pytest.approx(doc["results"]["roi"]["clip"]["M3"])
    assert again["results"]["roi"]["average"]["fps"] == pytest.approx(doc["results"]["roi"]["average"]["fps"], rel=1e-3)
    assert main(["bench", "--rescore", str(tmp_path)]) == 2
    assert "bench.json not found" in capsys.readouterr().err


def test_bench_bad_arguments(tmp_path, capsys):
    assert main(["bench", "--strategies", "roi,fast", "--video", "x", "y"]) == 2
    assert "--strategies: fast" in capsys.readouterr().err
    assert main(["bench", "--video", str(tmp_path / "none.mp4"), str(tmp_path / "a.json")]) == 2
    assert "video" in capsys.readouterr().err
    for flag, value, says in (("--looks", "-1", "--looks must be 0..16"), ("--looks", "99", "--looks must be 0..16"),
                              ("--budget-ms", "0", "--budget-ms must be > 0"), ("--budget-ms", "nan", "--budget-ms must be > 0")):
        assert main(["bench", flag, value, "--video", "x", "y"]) == 2
        err = capsys.readouterr().err
        assert says in err and err.count("\n") == 1, err


def test_stride_scores_only_the_frames_processed(tmp_path, video):
    seen = []

    def proc(frame, index, t):
        seen.append(index)
        return oracle(0.0)(frame, index, t)

    (r,) = run_bench([video], ["roi"], lambda s, v: proc, tmp_path / "o", stride=3, gt_source="exact")
    assert seen == [0, 3, 6] and r.evaluation.score.annotated_frames == 3 and r.evaluation.score.m1 == 1.0


def test_paper_ordering_on_the_papers_own_table_1():
    paper = {"roi": {"average": {"M1": 0.97, "M3": 0.256, "fps": 18.7}},
             "tiles": {"average": {"M1": 0.96, "M3": 0.277, "fps": 13.7}},
             "mplt": {"average": {"M1": 0.81, "M3": 0.392, "fps": 1.12}}}
    assert [c["holds"] for c in paper_ordering(paper)] == [True, True, True]
    paper["tiles"]["average"].update(M1=0.80, M3=0.5, fps=20.0)  # TILES now worse than MPLT and fastest
    assert [c["holds"] for c in paper_ordering(paper)] == [False, False, False]


def test_m3_on_common_frames(tmp_path, video):
    def partial(offset, upto):
        full = oracle(offset)

        def process(frame, index, t):
            return full(frame, index, t) if index < upto else blind(frame, index, t)
        return process

    # MPLT tracks frames 0-2 only; ROI and TILES all 8: common frames are 0-2
    procs = {"roi": partial(0.1, 99), "tiles": partial(0.2, 99), "mplt": partial(0.3, 3)}
    runs = run_bench([video], list(procs), lambda s, v: procs[s], tmp_path / "o", gt_source="exact")
    res = summarise(runs, list(procs))
    assert res["mplt"]["average"]["M3_common_frames"] == 3
    assert [res[s]["average"]["M3_common"] for s in procs] == [pytest.approx(0.1, abs=1e-3), pytest.approx(0.2, abs=1e-3), pytest.approx(0.3, abs=1e-3)]
    assert paper_ordering(res)[2]["claim"].startswith("M3 on the frames all three tracked") and paper_ordering(res)[2]["holds"]


def test_bench_json_holds_no_machine_paths_and_rescores_from_them(tmp_path, monkeypatch, capsys):
    cache = tmp_path / "cache"
    monkeypatch.setenv("PANOTRACK_CACHE", str(cache))
    scene = BenchVideo("clip", cache / "scenes" / "clip.avi", cache / "scenes" / "clip.json")
    scene.video.parent.mkdir(parents=True)
    wr = cv2.VideoWriter(str(scene.video), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (W, H))
    for _ in PATH:
        wr.write(np.full((H, W, 3), 90, np.uint8))
    wr.release()
    write_annotations(scene.annotations, [person(f, 1, x, y, target=True, cam=CAM) for f, (x, y) in enumerate(PATH)],
                      range(len(PATH)), size=(W, H))
    procs = {"roi": oracle(0.05)}
    monkeypatch.setattr(bench_cmd, "_processor_factory", lambda model, args=None, config=None: (lambda s, v: procs[s]))
    out = tmp_path / "b"
    assert main(["bench", "--video", str(scene.video), str(scene.annotations), "--strategies", "roi", "--out", str(out),
                 "--gt-source", "exact", "--json"]) == 0
    first = json.loads(capsys.readouterr().out)
    doc = json.loads((out / "bench.json").read_text())
    assert doc["videos"] == [{"name": "clip", "video": "<cache>/scenes/clip.avi", "annotations": "<cache>/scenes/clip.json"}]
    assert doc["runs"][0]["tracks"] == "tracks/clip.roi.jsonl"
    assert str(tmp_path) not in (out / "bench.json").read_text()
    assert main(["bench", "--rescore", str(out), "--gt-source", "exact", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["results"]["roi"]["clip"]["M3"] == pytest.approx(first["results"]["roi"]["clip"]["M3"])


def test_committed_results_hold_no_machine_paths():
    from pathlib import Path

    docs = Path(__file__).resolve().parents[3] / "docs"
    for f in sorted(docs.rglob("*.json")):
        text = f.read_text()
        assert not any(s in text for s in ('"/root', '"/home', '"/tmp', '"/work', '"/Users')), f.name


def test_bench_shows_a_progress_bar_with_the_total_and_the_time_left(tmp_path, video, monkeypatch, capsys):
    procs = {"roi": oracle(0.05), "tiles": oracle(0.1)}
    monkeypatch.setattr(bench_cmd, "_processor_factory", lambda model, args=None, config=None: (lambda s, v: procs[s]))
    monkeypatch.setenv("PANOTRACK_PROGRESS", "1")  # as on a terminal
    rc = main(["bench", "--video", str(video.video), str(video.annotations), "--strategies", "roi,tiles",
               "--out", str(tmp_path / "b"), "--gt-source", "exact", "--stride", "2"])
    assert rc == 0
    err = capsys.readouterr().err
    assert "bench:" in err and "4/4" in err  # 8 frames, every 2nd: the total is known before the start
    assert "frame/s" in err and "<" in err  # a rate and the elapsed<left ETA of tqdm
    # --json: nothing on stderr but warnings, the JSON alone on stdout
    rc = main(["bench", "--video", str(video.video), str(video.annotations), "--strategies", "roi",
               "--out", str(tmp_path / "c"), "--gt-source", "exact", "--json"])
    captured = capsys.readouterr()
    assert rc == 0 and "bench:" not in captured.err and json.loads(captured.out)["results"]


def test_bench_help_has_a_summary_and_shows_the_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["bench", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "The paper's comparison: each strategy" in text and "Table 1" in text
    assert "(default: bench_out)" in text and "(default: keypoints)" in text and "(default: 1)" in text
    assert "(default: full,tiles,roi,mplt)" in text


def test_track_and_serve_say_why_their_default_strategies_differ(capsys):
    for cmd, mine, other in (("track", "default: roi", "`serve` defaults to tiles"), ("serve", "default: tiles", "`track` defaults to roi")):
        with pytest.raises(SystemExit):
            main([cmd, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert mine in text and other in text, text
