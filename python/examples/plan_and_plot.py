#!/usr/bin/python3
"""Plan a mission against a running `helio serve` and plot altitude and battery along it.

    /usr/bin/python3 python/examples/plan_and_plot.py --connect 127.0.0.1:7531 \\
        --out plan.png --csv plan.csv [--request request.json] [--token-file token.txt]

The request is a mission scenario without its world (docs/protocol.md, plan); the default
is a climb across the Berlin tile (start at 20 m, goal at 60 m). The figure (PNG or SVG, by
the extension of --out) has altitude (m) and battery charge (J) against flight time (s); the
CSV holds the path exactly as planned (time_s, x_m, y_m, z_m, battery_j, sunlit,
solar_power_w), numbers written with repr so that they read back to the same doubles.
Outputs are written to a temporary name and renamed, so a failure leaves no partial file.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import pathlib
import sys

# Run from a source tree without installing: the package is next to this folder.
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from helio_client import Client, HelioError, PlanResult  # noqa: E402

DEFAULT_REQUEST = {
    "name": "kreuzberg climb",
    "vehicle": {"z_min_m": 15, "z_max_m": 70, "battery_capacity_j": 3000, "battery_min_j": 300},
    "planning": {"planner": "astar", "resolution_m": 8},
    "mission": {"start": [-400, -100, 20], "goal": [300, 120, 60],
                "departure": "2026-06-21T16:00:00+02:00"},
}


def path_arrays(result: PlanResult) -> dict:
    """The path as columns: time_s, x_m, y_m, z_m, battery_j, sunlit, solar_power_w."""
    return {
        "time_s": [p.time_s for p in result.path],
        "x_m": [p.position[0] for p in result.path],
        "y_m": [p.position[1] for p in result.path],
        "z_m": [p.position[2] for p in result.path],
        "battery_j": [p.battery_j for p in result.path],
        "sunlit": [p.sunlit for p in result.path],
        "solar_power_w": [p.solar_power_w for p in result.path],
    }


def figure(result: PlanResult, battery_min_j: float | None = None):
    """A matplotlib figure: altitude and battery against time (Agg backend, no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a = path_arrays(result)
    fig, (alt, bat) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    alt.plot(a["time_s"], a["z_m"], color="tab:blue", label="altitude")
    alt.set_ylabel("altitude z (m)")
    alt.set_title(f"{result.scenario}: {result.planner}, {result.status}, "
                  f"{result.summary.path_length_m:.0f} m, departure {result.departure}")
    bat.plot(a["time_s"], a["battery_j"], color="tab:green", label="battery")
    shade = [t for t, lit in zip(a["time_s"], a["sunlit"]) if not lit]
    if shade:  # vertices in shadow
        bat.plot(shade, [b for b, lit in zip(a["battery_j"], a["sunlit"]) if not lit], "k.",
                 label="in shadow")
    if battery_min_j is not None:
        bat.axhline(battery_min_j, color="tab:red", linestyle="--", label="E_min")
    bat.set_xlabel("flight time (s)")
    bat.set_ylabel("battery (J)")
    bat.legend(loc="best")
    for ax in (alt, bat):
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def write_csv(result: PlanResult, path: str) -> None:
    a = path_arrays(result)
    tmp = path + ".part"
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(list(a))
        for row in zip(*a.values()):
            w.writerow([repr(v) if isinstance(v, float) else v for v in row])
    os.replace(tmp, path)


def save_figure(fig, path: str) -> None:
    suffix = pathlib.Path(path).suffix.lower()
    if suffix not in (".png", ".svg"):
        raise ValueError(f"--out: {path}: expected a .png or .svg file name")
    tmp = path + ".part"
    fig.savefig(tmp, format=suffix[1:], dpi=120)
    os.replace(tmp, path)


def plan_and_plot(client: Client, request: dict, out: str, csv_path: str | None = None):
    """Plan ``request`` on the client's server, write the figure (and CSV); the result and
    the figure."""
    result = client.plan(request)
    if not result.path:
        raise RuntimeError(f"plan: {result.status}: {result.reason} (nothing to plot)")
    fig = figure(result, request.get("vehicle", {}).get("battery_min_j"))
    save_figure(fig, out)
    if csv_path:
        write_csv(result, csv_path)
    return result, fig


def main(argv: list | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--connect", required=True, help="server address HOST:PORT or unix:PATH")
    ap.add_argument("--token-file", help="file whose first line is the server's token")
    ap.add_argument("--request", help="plan request JSON (default: the protocol's example)")
    ap.add_argument("--out", required=True, help="figure to write, .png or .svg")
    ap.add_argument("--csv", help="also write the path as CSV")
    args = ap.parse_args(argv)
    try:
        request = DEFAULT_REQUEST
        if args.request:
            with open(args.request, encoding="utf-8") as f:
                request = json.load(f)
        token = None
        if args.token_file:
            with open(args.token_file, encoding="utf-8") as f:
                token = f.readline().strip()
        with Client(args.connect, token=token) as c:
            result, _ = plan_and_plot(c, request, args.out, args.csv)
    except (HelioError, OSError, ValueError, RuntimeError) as e:
        print(f"plan_and_plot: {e}", file=sys.stderr)
        return 1
    s = result.summary
    print(f"{result.status}: {len(result.path)} vertices, {s.path_length_m:.1f} m, "
          f"{s.flight_time_s:.1f} s, battery min {s.battery_min_j:.1f} J -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
