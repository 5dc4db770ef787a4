"""python/examples/plan_and_plot.py against the test server: the PNG and SVG exist and are
valid images, the CSV and the plotted lines are exactly the plan's path."""

from __future__ import annotations

import csv
import importlib.util
import json
import subprocess
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.image  # noqa: E402

from conftest import ROOT  # noqa: E402
from helio_client import Client  # noqa: E402

SCRIPT = ROOT / "python" / "examples" / "plan_and_plot.py"


def load_example():
    spec = importlib.util.spec_from_file_location("plan_and_plot", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_script_writes_png_and_csv_equal_to_the_plan(server, tmp_path):
    png, table = tmp_path / "plan.png", tmp_path / "plan.csv"
    p = subprocess.run([sys.executable, str(SCRIPT), "--connect", server.tcp, "--out", str(png),
                        "--csv", str(table)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = matplotlib.image.imread(str(png))  # decodes: a valid PNG
    assert img.shape[0] > 100 and img.shape[1] > 100
    mod = load_example()
    with Client(server.tcp) as c:
        plan = c.plan(mod.DEFAULT_REQUEST)
    assert p.stdout.startswith(f"found: {len(plan.path)} vertices")
    rows = list(csv.DictReader(table.open()))
    assert len(rows) == len(plan.path) > 2
    assert len({pt.position[2] for pt in plan.path}) > 1  # it climbs: the altitude plot shows it
    for row, pt in zip(rows, plan.path):
        assert (float(row["x_m"]), float(row["y_m"]), float(row["z_m"])) == pt.position
        assert float(row["time_s"]) == pt.time_s and float(row["battery_j"]) == pt.battery_j
        assert row["sunlit"] == str(pt.sunlit)
        assert float(row["solar_power_w"]) == pt.solar_power_w
    assert not list(tmp_path.glob("*.part"))


def test_plotted_lines_are_the_path(server, tmp_path):
    mod = load_example()
    with Client(server.unix) as c:
        result, fig = mod.plan_and_plot(c, mod.DEFAULT_REQUEST, str(tmp_path / "plan.svg"))
    alt, bat = fig.axes
    t = [p.time_s for p in result.path]
    assert list(alt.lines[0].get_xdata()) == t
    assert list(alt.lines[0].get_ydata()) == [p.position[2] for p in result.path]
    assert list(bat.lines[0].get_xdata()) == t
    assert list(bat.lines[0].get_ydata()) == [p.battery_j for p in result.path]
    assert (tmp_path / "plan.svg").read_text().lstrip().startswith("<?xml")


def test_script_refuses_a_bad_request_without_output(server, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"mission": {"start": [0, 0, 40]}}))
    p = subprocess.run([sys.executable, str(SCRIPT), "--connect", server.tcp, "--request",
                        str(bad), "--out", str(tmp_path / "x.png")], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 1 and "-32602" in p.stderr and "goal" in p.stderr
    assert list(tmp_path.iterdir()) == [bad]
