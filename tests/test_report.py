"""`apf-highway report`: tables from stored episodes, the published tables regenerated, the
HTML page in a real browser (headless Chromium)."""

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from test_bench import _fake_metrics

from apf_highway import report
from apf_highway.cli import main
from apf_highway.errors import UsageError
from apf_highway.store import ResultsStore

ROOT = Path(__file__).resolve().parents[1]


def _store(folder: Path, env: str = "highway-fast-v0", controllers=("focal-relative",
                                                                      "centred-ellipse")):
    with ResultsStore(folder / "results.sqlite") as s:
        for c in controllers:
            for seed in range(6):
                s.record((c, env, 1.0, "{}", seed), _fake_metrics(seed))


def test_every_published_table_equals_its_regeneration_from_the_stores():
    files = report.published_files(ROOT)
    marked = sum(len(report.MARKER.findall(f.read_text())) for f in files)
    assert marked >= 8  # README's tables at least: the check is not vacuous
    assert report.stale_tables(files) == []


def test_a_stale_table_is_found_and_rewritten(tmp_path):
    _store(tmp_path / "run")
    doc = tmp_path / "page.md"
    doc.write_text("# t\n\n<!-- report short run -->\n| old |\n<!-- /report -->\n")
    assert [spec for _, spec in report.stale_tables([doc])] == ["short run"]
    report.publish([doc])
    assert report.stale_tables([doc]) == []
    text = doc.read_text()
    assert "| centred-ellipse | highway-fast-v0 | 1 | 6 |" in text and "| old |" not in text


def test_a_highway_table_shows_no_arrival_and_a_route_table_does(tmp_path):
    _store(tmp_path / "highway")
    _store(tmp_path / "exit", env="exit-v0")
    highway = report.table("short", report.folder_rows(tmp_path / "highway"))
    exit_ = report.table("short", report.folder_rows(tmp_path / "exit"))
    assert "arrived" not in highway and "overtook" not in highway
    assert "arrived" in exit_.splitlines()[0] and "overtook" not in exit_
    paired = report.table("paired", report.folder_rows(tmp_path / "highway"))
    assert "arrived" not in paired.splitlines()[0]
    with pytest.raises(UsageError, match="metrics=offroad: no such paired metric"):
        report.table("paired", report.folder_rows(tmp_path / "highway"),
                     {"metrics": "score,offroad"})


@pytest.mark.parametrize("spec, message", [("wide docs/highway", "is not 'KIND FOLDER"),
                                           ("short", "is not 'KIND FOLDER"),
                                           ("short docs/highway colour=red", "'colour=red'")])
def test_a_bad_marker_is_refused(spec, message):
    with pytest.raises(UsageError, match=message):
        report.parse_spec(spec)


def test_the_report_writes_markdown_and_one_self_contained_page(tmp_path, capsys):
    _store(tmp_path / "run")
    (tmp_path / "videos").mkdir()
    (tmp_path / "videos" / "highway-fast-v0_focal-relative_seed1.mp4").write_bytes(b"x")
    assert main(["report", str(tmp_path / "run"), "--out", str(tmp_path / "out"),
                 "--videos", str(tmp_path / "videos")]) == 0
    md = (tmp_path / "out" / "report.md").read_text()
    page = (tmp_path / "out" / "report.html").read_text()
    assert "| focal-relative | highway-fast-v0 | 1 | 6 |" in md
    tables = sum(1 for line in md.splitlines() if line.startswith("|---"))
    assert page.count("<table>") == tables >= 2  # the short table and the paired one
    assert "../videos/highway-fast-v0_focal-relative_seed1.mp4" in page
    assert "src=\"http" not in page and "<link" not in page  # nothing loaded from elsewhere


def test_the_report_of_a_folder_without_episodes_is_one_line(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["report", str(tmp_path / "empty"), "--out", str(tmp_path / "o")]) == 2
    assert "holds no results.sqlite" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
PROBE = """<script>
window.addEventListener("error", () => { document.title = "script error"; });
window.addEventListener("load", () => {
  const images = [...document.images];
  const drawn = images.filter(i => i.complete && i.naturalWidth > 0).length;
  const cells = document.querySelectorAll("table td").length;
  document.title = `tables=${document.querySelectorAll("table").length} cells=${cells} ` +
                   `images=${images.length} drawn=${drawn}`;
});
</script>"""


@pytest.mark.skipif(CHROMIUM is None and not os.environ.get("APF_HIGHWAY_REQUIRE_BROWSER"),
                    reason="no Chromium here (.ci/run installs Debian's)")
def test_the_html_report_renders_in_headless_chromium(tmp_path):
    """The page of a real bench folder (docs/other_envs: its tables and PNG figures), opened
    by Chromium: every table has cells, every figure is drawn, no script error, no console
    error."""
    assert CHROMIUM, "APF_HIGHWAY_REQUIRE_BROWSER is set and no chromium is installed"
    md_path, html_path = report.write_report([ROOT / "docs" / "other_envs"], tmp_path / "out")
    probed = tmp_path / "probed.html"
    probed.write_text(html_path.read_text().replace("</body>", PROBE + "</body>"))
    result = subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--enable-logging=stderr",
         "--v=0", f"--user-data-dir={tmp_path / 'profile'}", "--virtual-time-budget=5000",
         "--dump-dom", probed.as_uri()], capture_output=True, text=True, timeout=120)
    title = re.search(r"<title>(.*?)</title>", result.stdout)
    assert title, result.stderr[-2000:]
    counts = dict(item.split("=") for item in title.group(1).split())
    figures = len(re.findall(r"!\[", md_path.read_text()))
    assert int(counts["tables"]) >= 2 and int(counts["cells"]) > 20
    assert int(counts["images"]) == figures >= 2 and counts["drawn"] == counts["images"]
    console = [line for line in result.stderr.splitlines() if "CONSOLE" in line]
    assert console == [], console


def _twin_row(env, seed, speed, crashed=0):
    return {"env": env, "controller": "focal-relative", "density": 0.0, "params": "{}",
            "seed": seed, "crashed": crashed, "crashed_at_fault": 0, "distance_m": 10 * speed,
            "mean_speed_mps": speed, "min_gap_m": 5.0, "rms_jerk_mps3": 1.0,
            "score": speed / 100}


def test_the_twins_table_pairs_a_connected_lane_twin_with_its_older_id_by_seed():
    from apf_highway.report import twins_markdown

    rows = [_twin_row("merge-v0", s, v) for s, v in ((1, 20.0), (2, 21.0), (3, 22.0))]
    rows += [_twin_row("merge-v1", s, v) for s, v in ((1, 20.0), (2, 23.0), (3, 25.0), (4, 9.0))]
    text = twins_markdown(rows)
    cells = [c.strip() for c in text.splitlines()[2].strip("|").split("|")]
    assert cells[:6] == ["focal-relative", "merge-v1", "merge-v0", "0", "3", "1"]
    assert cells[10].startswith("+1.67 [")  # mean speed: (0 + 2 + 3) / 3 over seeds 1-3
    assert cells[9] == "–"  # merge-v0 has no destination: arrived does not apply
    with pytest.raises(UsageError, match="no connected-lane twin"):
        twins_markdown([r for r in rows if r["env"] == "merge-v1"])


def test_the_settings_table_pairs_a_controllers_settings_with_its_defaults_by_seed():
    from apf_highway.report import settings_markdown

    tuned = '{"env.duration":25,"field.kv":0.7}'
    rows = [{**_twin_row("roundabout-v0", s, v), "params": '{"env.duration":25}'}
            for s, v in ((1, 8.0), (2, 9.0), (3, 7.0))]
    rows += [{**_twin_row("roundabout-v0", s, v), "params": tuned}
             for s, v in ((1, 9.0), (2, 9.0), (3, 10.0), (5, 1.0))]
    rows += [{**_twin_row("roundabout-v0", 1, 3.0), "params": "{}"}]  # another env config
    text = settings_markdown(rows, ("mean_speed_mps",))
    lines = text.splitlines()
    assert len(lines) == 3  # one comparison: seeds 1-3 of the 25 s episodes
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    assert cells[:3] == ["focal-relative", "defaults", "roundabout-v0"]
    assert cells[-2] == "3" and cells[-1].startswith("+1.33 [")  # (1 + 0 + 3) / 3
    with pytest.raises(UsageError, match="2 parameter settings"):
        settings_markdown(rows + [{**rows[-2], "params": '{"field.kv":0.1}'}])
    with pytest.raises(UsageError, match="no controller ran both"):
        settings_markdown([r for r in rows if r["params"] == tuned])


def test_shared_keys_pair_a_setting_with_the_defaults_rows_of_the_same_value():
    """A table run before a default changed (`"routes.commit": false` in every row of it):
    with `shared=routes.commit` its setting is paired with the defaults' rows of that time,
    not with today's defaults."""
    from apf_highway.report import table

    then, now, kv = '{"routes.commit":false}', "{}", '{"field.kv":0.7,"routes.commit":false}'
    rows = [{**_twin_row("roundabout-v0", s, v), "params": then}
            for s, v in ((1, 8.0), (2, 9.0), (3, 7.0))]
    rows += [{**_twin_row("roundabout-v0", s, v), "params": now}
             for s, v in ((1, 1.0), (2, 1.0), (3, 1.0))]
    rows += [{**_twin_row("roundabout-v0", s, v), "params": kv}
             for s, v in ((1, 9.0), (2, 9.0), (3, 10.0))]
    with pytest.raises(UsageError, match="2 parameter settings"):
        table("settings", rows, {"metrics": "mean_speed_mps"})
    text = table("settings", rows, {"metrics": "mean_speed_mps", "shared": "routes.commit"})
    cells = [c.strip() for c in text.splitlines()[2].strip("|").split("|")]
    assert len(text.splitlines()) == 3 and cells[-1].startswith("+1.33 [")  # against then's
    with pytest.raises(UsageError, match="unknown parameter"):
        table("settings", rows, {"shared": "routes.no_such_key"})


def test_the_tuned_table_pairs_each_controller_at_its_own_setting_by_seed():
    from apf_highway.report import tuned_markdown

    def run(controller, params, speeds):
        return [{**_twin_row("roundabout-v0", s, v), "controller": controller, "params": params}
                for s, v in speeds]

    rows = (run("focal-relative", '{"env.duration":25,"field.kv":0.1}', ((1, 9.0), (2, 8.0)))
            + run("centred-ellipse", '{"env.duration":25,"field.centred_a_m":9}',
                  ((1, 7.0), (2, 7.0), (3, 1.0)))
            + run("centred-ellipse", '{"env.duration":25}', ((1, 30.0), (2, 30.0))))
    lines = tuned_markdown(rows, "centred-ellipse", ("mean_speed_mps",)).splitlines()
    assert len(lines) == 3  # one comparison, the defaults' rows left out
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    assert cells[:3] == ["focal-relative", "centred-ellipse", "roundabout-v0"]
    assert cells[-2] == "2" and cells[-1].startswith("+1.50 [")  # (2 + 1) / 2, seeds 1-2
    with pytest.raises(UsageError, match="ran with no parameter setting"):
        tuned_markdown(rows, "circular")
    with pytest.raises(UsageError, match="2 parameter settings here; the tuned table"):
        tuned_markdown(rows + run("focal-relative", '{"field.kv":0.2}', ((1, 1.0),)),
                       "centred-ellipse")


def test_the_ranking_gives_each_shapes_mean_and_the_references_lead_over_it_by_seed():
    from apf_highway.report import ranking_markdown

    def run(controller, params, speeds):
        return [{**_twin_row("roundabout-v0", s, v), "controller": controller, "params": params}
                for s, v in speeds]

    rows = (run("focal-relative", '{"env.duration":25,"field.kv":0.1}',
                ((1, 90.0), (2, 80.0), (3, 70.0)))
            + run("circular", '{"env.duration":25,"field.rho0_m":8}', ((1, 70.0), (2, 70.0)))
            + run("circular", '{"env.duration":25}', ((1, 10.0), (2, 10.0), (3, 10.0))))
    lines = ranking_markdown(rows, "focal-relative").splitlines()
    assert lines[0] == ("| env | density | n | focal-relative score | circular (focal-relative's "
                        "lead, p) |")
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    # focal-relative's mean over its 3 seeds; circular's tuned rows only (its defaults left
    # out), the lead on the 2 seeds both ran: (0.2 + 0.1) / 2
    assert cells[:4] == ["roundabout-v0 (duration 25)", "0", "3", "0.800"]
    assert cells[4].startswith("0.700 (+0.150, p = ")
    with pytest.raises(UsageError, match="the reference idm-mobil ran with no parameter"):
        ranking_markdown(rows, "idm-mobil")


def test_the_ego_filter_keeps_one_car_of_a_multi_ego_env():
    rows = [{**_twin_row("intersection-multi-agent-v1", 1, 5.0), "ego": e} for e in (0, 1)]
    rows.append(_twin_row("merge-v0", 1, 20.0))  # a single-ego row: no ego column, ego 0
    assert [r.get("ego", 0) for r in report.select(rows, {"ego": "1"})] == [1]
    assert len(report.select(rows, {"ego": "0"})) == 2
