"""Flying the plan as a tour: every chosen view once, from the start, no leg closer than the clearance, never longer than the greedy order."""

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from nbvplan.budget import Budget
from nbvplan.candidates import ShellConfig
from nbvplan.capture.simulated import SimulatedSensor
from nbvplan.cli import app
from nbvplan.houses import generate_house
from nbvplan.mesh import load_mesh
from nbvplan.pipeline import PlanConfig, run_plan
from nbvplan.scene import SceneConfig
from nbvplan.tour import trace_clear

from .conftest import box_mesh

runner = CliRunner()
SMALL = SceneConfig(width=64, height=64, shells=ShellConfig(count=48, shells=3, radii=(1.5, 2.0, 2.5)))


def test_sphere_tracing_is_exact_to_a_millimetre():
    sensor = SimulatedSensor(box_mesh((-1, -1, 0), (1, 1, 1)))
    heights = np.array([1.3, 1.5, 1.5 + 2e-3, 1.7, 3.0])  # segments over the box's top face, 1 = the top
    starts = np.stack([np.full(5, -4.0), np.zeros(5), heights], axis=1)
    ends = starts * [-1, 1, 1]
    clear = trace_clear(starts, ends, sensor.distance, 0.5)
    assert clear.tolist() == [False, False, True, True, True]
    # a leg that ends inside the clearance is blocked too
    assert not trace_clear(np.array([[0, 0, 5.0]]), np.array([[0, 0, 1.2]]), sensor.distance, 0.5)[0]


def _leg_points(a, b, waypoints, step=0.02):
    pts = [np.asarray(a)] + [np.asarray(w) for w in waypoints] + [np.asarray(b)]
    out = []
    for p, q in zip(pts[:-1], pts[1:]):
        n = max(2, int(np.ceil(np.linalg.norm(q - p) / step)) + 1)
        out.append(p + np.linspace(0, 1, n)[:, None] * (q - p))
    return np.concatenate(out)


@pytest.mark.parametrize("seed", [3, 11])
def test_tour_visits_every_view_once_keeps_the_clearance_and_is_no_longer(seed, tmp_path):
    mesh = generate_house(seed)
    start = (0.0, -2.6 * mesh.radius, 2.0)
    cfg = PlanConfig(policy="coverage", max_views=10, scene=SMALL, budget=Budget(clearance_m=1.0), order="tour", start=start)
    out = run_plan(mesh, cfg)
    tour, result, scene = out.tour, out.result, out.scene
    assert sorted(tour.order) == list(range(len(result.steps)))  # every view once
    assert tour.length_m <= tour.greedy_length_m + 1e-9
    pos = scene.candidates.positions
    prev = np.array(start)
    sensor = scene.sensor
    for i, leg in zip(tour.order, tour.legs):  # the first leg starts at the take-off point
        end = pos[result.steps[i].candidate]
        pts = _leg_points(prev, end, leg["waypoints"])
        assert sensor.distance(pts).min() >= 1.0 - 0.02
        assert np.linalg.norm(np.diff(pts, axis=0), axis=1).sum() == pytest.approx(leg["length_m"], rel=1e-6)
        prev = end
    assert tour.length_m == pytest.approx(sum(leg["length_m"] for leg in tour.legs))


def test_cli_plan_flies_a_tour_and_exports_follow_it(tmp_path):
    mesh = tmp_path / "house.obj"
    import trimesh

    h = generate_house(5)
    trimesh.Trimesh(h.vertices, h.faces, process=False).export(str(mesh))
    args = ["plan", str(mesh), "--max-views", "8", "--candidates", "36", "--width", "64", "--height", "64", "--policy", "coverage",
            "--quiet", "--no-html", "--export", "csv"]
    r = runner.invoke(app, [*args, "--out", str(tmp_path / "t"), "--return"])
    assert r.exit_code == 0, r.output
    poses = json.loads((tmp_path / "t" / "poses.json").read_text())
    report = json.loads((tmp_path / "t" / "report.json").read_text())
    assert poses["order"] == "tour" and [v["step"] for v in poses["views"]] == list(range(1, 9))
    assert sorted(v["greedy_step"] for v in poses["views"]) == list(range(1, 9)) and poses["views"][0]["greedy_step"] == 1
    assert report["tour"]["length_m"] <= report["tour"]["greedy_length_m"] and poses["tour"]["return_leg"]["length_m"] > 0
    rows = (tmp_path / "t" / "waypoints.csv").read_text().splitlines()[1:]
    xyz = np.array([[float(x) for x in row.split(",")[1:4]] for row in rows])
    assert np.allclose(xyz, [v["position"] for v in poses["views"]], atol=1e-3)
    assert "flown as a tour" in (tmp_path / "t" / "report.md").read_text()
    r = runner.invoke(app, [*args, "--out", str(tmp_path / "g"), "--order", "greedy"])
    g = json.loads((tmp_path / "g" / "poses.json").read_text())
    assert "order" not in g  # the greedy order's file, as before tours existed
    assert [v["candidate"] for v in g["views"]] == [v["candidate"] for v in sorted(poses["views"], key=lambda v: v["greedy_step"])]
    r = runner.invoke(app, [*args, "--out", str(tmp_path / "bad"), "--order", "greedy", "--return"])
    assert r.exit_code == 2 and "--order greedy" in r.output


def test_example_house_tour_is_much_shorter():
    mesh = load_mesh(Path(__file__).parents[1] / "examples" / "house.obj")
    out = run_plan(mesh, PlanConfig(policy="uniform", max_views=12, scene=SMALL, order="tour"))
    assert out.tour.length_m < 0.8 * out.tour.greedy_length_m


def test_tour_budget_insertion_is_the_cheapest_and_two_opt_never_lengthens():
    from nbvplan.budget import TourBudget

    rng = np.random.default_rng(0)
    pts = rng.uniform(-10, 10, size=(12, 3))
    tb = TourBudget(pts[0])
    for i, p in enumerate(pts[1:], start=1):
        path = np.stack(tb.path)
        added, at = tb.insertion(p[None])
        brute = [np.linalg.norm(path[k - 1] - p) + (np.linalg.norm(p - path[k]) - np.linalg.norm(path[k] - path[k - 1]) if k < len(path) else 0.0)
                 for k in range(1, len(path) + 1)]
        assert added[0] == pytest.approx(min(brute)) and at[0] == 1 + int(np.argmin(brute))
        before = tb.length + added[0]
        tb.insert(p, int(at[0]), i)
        assert tb.length <= before + 1e-9 and tb.ids[0] == 0 and sorted(tb.ids) == list(range(i + 1))


def test_tour_budgets_fit_more_views_in_the_same_time():
    mesh = generate_house(4)
    runs = {}
    for mode in ("leg", "tour"):
        cfg = PlanConfig(policy="coverage", max_views=48, scene=SMALL, order="tour",
                         budget=Budget(time_s=60.0, clearance_m=1.0, mode=mode))
        runs[mode] = run_plan(mesh, cfg)
    tour = runs["tour"]
    assert tour.result.stop_reason.startswith("time budget")
    assert tour.result.tour_length / Budget().speed_mps <= 60.0 + 1e-6  # the plan's own tour fits
    assert tour.tour.length_m <= tour.result.tour_length + 1e-9  # and what is flown is no longer
    assert len(tour.result.steps) > len(runs["leg"].result.steps)


def test_tour_budget_mode_is_refused_where_it_cannot_apply(tmp_path):
    r = runner.invoke(app, ["plan", str(Path(__file__).parents[1] / "examples" / "house.obj"), "--order", "greedy", "--budget-mode", "tour",
                            "--time-budget", "30", "--out", str(tmp_path / "x")])
    assert r.exit_code == 2 and "--order tour" in r.output
    r = runner.invoke(app, ["next", str(tmp_path), "--budget-mode", "tour"])
    assert r.exit_code == 2 and "leg by leg" in r.output


def test_evaluate_compares_leg_and_tour_budgets(tmp_path):
    import trimesh

    from nbvplan.evaluation import EvaluateConfig, evaluate
    from nbvplan.report import evaluate_markdown

    h = generate_house(6)
    trimesh.Trimesh(h.vertices, h.faces, process=False).export(str(tmp_path / "h.obj"))
    cfg = EvaluateConfig(policies=("coverage",), seeds=(0,), scene=SMALL, time_budgets=(40.0,), clearances=(1.0,), budget_modes=("leg", "tour"))
    doc = evaluate([tmp_path / "h.obj"], cfg)
    modes = {e["mode"]: e for e in doc["sweep"]}
    assert set(modes) == {"leg", "tour"} and all(e["flight_s"] <= 40.0 + 1e-6 for e in modes.values())
    assert modes["tour"]["views"] >= modes["leg"]["views"]
    assert "tour budget" in evaluate_markdown(doc)


def test_blocked_legs_detour_through_the_candidate_positions():
    from nbvplan.tour import plan_tour

    sensor = SimulatedSensor(box_mesh((-2, -2, 0), (2, 2, 3)))
    views = np.array([[-5.0, 0, 1], [5.0, 0, 1], [0, -5.0, 1]])  # views 0 and 1: the straight leg crosses the box
    ring = np.array([[6 * np.cos(a), 6 * np.sin(a), 1.5] for a in np.linspace(0, 2 * np.pi, 16, endpoint=False)])
    nodes = np.vstack([views, ring])
    tour = plan_tour([0, 1, 2], nodes, sensor.distance, 1.0)
    assert tour.order[0] == 0 and sorted(tour.order) == [0, 1, 2]
    prev = views[0]
    detours = 0
    for i, leg in zip(tour.order[1:], tour.legs[1:]):
        pts = _leg_points(prev, views[i], leg["waypoints"], step=0.01)
        assert sensor.distance(pts).min() >= 1.0 - 1e-3
        assert np.linalg.norm(np.diff(pts, axis=0), axis=1).sum() == pytest.approx(leg["length_m"], rel=1e-6)
        detours += len(leg["waypoints"]) > 0
        prev = views[i]
    straight = plan_tour([0, 1, 2], nodes)  # without a clearance the legs are straight, through the box
    assert straight.length_m < tour.length_m and not any(len(leg["waypoints"]) for leg in straight.legs)
    assert detours >= 1


def test_report_html_states_the_tour(tmp_path):
    from nbvplan.outputs import write_plan

    out = run_plan(generate_house(2), PlanConfig(policy="coverage", max_views=5, scene=SMALL, order="tour"))
    write_plan(out, tmp_path / "p")
    page = (tmp_path / "p" / "report.html").read_text()
    assert f"flown as a tour: {out.tour.length_m:.1f} m" in page and f"greedy order {out.tour.greedy_length_m:.1f} m" in page
