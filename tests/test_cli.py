"""The command line and the examples, in their short modes, from a user's point of view."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import sensorless_admittance as sa
from sensorless_admittance.app import cli, metrics, scenarios

ROOT = Path(__file__).resolve().parents[1]


def run_script(*args, timeout=300):
    res = subprocess.run(
        [sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=timeout
    )
    assert res.returncode == 0, res.stdout + res.stderr
    return res.stdout


def test_help_explains_every_option(capsys):
    for sub in ("panda", "simulate", "identify"):
        with pytest.raises(SystemExit) as info:
            cli.main([sub, "--help"])
        assert info.value.code == 0
        text = capsys.readouterr().out
        subparsers = cli.build_parser()._subparsers._group_actions[0]  # noqa: SLF001 - argparse
        options = subparsers.choices[sub]._actions  # noqa: SLF001 - has no public API for these
        for action in options:
            for flag in action.option_strings:
                assert flag in text
            assert action.help, f"{sub} {action.option_strings} has no help"


def test_every_default_the_help_prints_is_the_default_used():
    subparsers = cli.build_parser()._subparsers._group_actions[0]  # noqa: SLF001 - argparse
    checked = 0
    for sub, parser in subparsers.choices.items():
        for action in parser._actions:  # noqa: SLF001 - argparse has no public API for these
            said = re.search(r"\(default:? ([^()]+?)[),;:]", action.help or "")
            if said is None or action.default is None:  # (None: the help says in words)
                continue
            text = said.group(1).split(" ")[0]
            value = action.default
            if isinstance(value, float):
                assert float(text) == pytest.approx(value), (sub, action.option_strings, text)
            else:
                assert text == str(value), (sub, action.option_strings, text, value)
            checked += 1
    assert checked >= 25


def test_simulate_on_the_planar_urdf(tmp_path, capsys):
    code = cli.main(
        [
            "simulate", "--urdf", str(sa.planar_2dof_urdf()), "--ee-frame", "ee", "--axes", "x,z",
            "--q0", "0.95,-1.27", "--duration", "3", "--out", str(tmp_path), "--no-replay",
        ]
    )  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0, out
    assert "displacement p_c - p_d along the normal" in out
    assert "orientation" not in out  # an x,z task controls no rotation
    for name in ("log.npz", "forces.png", "positions.png", "torques.png", "velocity_error.png",
                 "status.png"):  # fmt: skip
        assert (tmp_path / name).stat().st_size > 0
    log = sa.simulation.SimulationLog.load(tmp_path / "log.npz")
    assert log.axes == ("x", "z")
    assert abs(log.t[-1] - 3.0) < 1e-9
    assert float(log.info["plant_dt"]) == pytest.approx(1e-4)  # (info comes back as text)
    # one integration step per period: the light arm touching the 5000 N/m table is where
    # the integration errs most (4.1e-5 rad measured at touch-down; 1.96e-6 on the Panda demo)
    fast = tmp_path / "fast"
    args = ["--out", str(fast), "--no-replay", "--no-plots", "--substeps", "1"]
    assert cli.main([*PLANAR_ARGS, "--duration", "3", *args]) == 0
    quick = sa.simulation.SimulationLog.load(fast / "log.npz")
    assert float(quick.info["plant_dt"]) == pytest.approx(1e-3)
    assert np.abs(quick.q - log.q).max() < 1e-4  # [rad]


def test_simulate_refuses_singular_start_and_bad_frame(tmp_path, capsys):
    args = [
        "simulate",
        "--urdf",
        str(sa.planar_2dof_urdf()),
        "--axes",
        "x,z",
        "--out",
        str(tmp_path),
    ]
    assert cli.main([*args, "--ee-frame", "ee", "--no-replay"]) == 2  # q0 = 0: arm stretched out
    assert "singular" in capsys.readouterr().err
    assert cli.main([*args, "--ee-frame", "tool0"]) == 2
    assert 'frame "tool0" not in model' in capsys.readouterr().err


def test_contact_demo_physics_on_the_planar_arm():
    robot = sa.RobotModel.from_urdf(sa.planar_2dof_urdf(), "ee", axes=("x", "z"))
    # the physics at the user's damping: the contact-stability mechanism (on by default)
    # doubles it in contact after the touch-down, and the push then yields 9.22 mm of its
    # 10 mm within the plateau (a time constant twice as long)
    scenario = scenarios.contact_demo(
        scenarios.default_controller(robot, contact_stability=None),
        scenarios.planar_ik(0.46, 0.15),
    )
    log = scenario.run()
    s = metrics.contact_summary(scenario, log)
    k_w, k_d = 5000.0, 1000.0
    assert s.contact_force == pytest.approx(k_w * k_d / (k_w + k_d) * 0.01, rel=1e-3)  # [N]
    assert s.displacement == pytest.approx(s.expected_displacement, rel=0.01)
    assert s.push_displacement == pytest.approx(s.expected_push_displacement, rel=0.02)
    assert s.force_error_contact < 0.01 * s.contact_force
    assert s.force_error_free < 0.1  # [N]
    tail = log.t > log.t[-1] - 0.2  # released: back in free space, no force
    assert np.all(log.wrench[tail] == 0) and np.abs(log.wrench_est[tail]).max() < 0.05


def test_panda_example_runs_on_mujoco(tmp_path):
    out = run_script("examples/panda_admittance.py", "--plant", "mujoco", "--duration", "3",
                     "--out", str(tmp_path), "--no-plots")  # fmt: skip
    assert "contact force at rest (true)" in out
    log = sa.simulation.SimulationLog.load(tmp_path / "log.npz")
    assert log.wrench[:, 2].max() > 5.0  # it rested on MuJoCo's table [N]
    assert (tmp_path / "replay.html").stat().st_size > 1_000_000


def test_panda_example_short_mode(tmp_path):
    out = run_script(
        "examples/panda_admittance.py", "--duration", "2", "--out", str(tmp_path), "--no-plots"
    )
    assert "compute time per control step" in out
    assert (tmp_path / "replay.html").stat().st_size > 1_000_000  # meshes inlined
    assert (tmp_path / "log.npz").exists()


def test_paper_example_short_mode(tmp_path):
    out = run_script("examples/paper_2dof.py", "--duration", "0.5", "--out", str(tmp_path))
    for label in ("Proposed", "ESO", "ESMO", "GMO"):
        assert label in out
    for name in (
        "fig3_force_estimation.png",
        "fig4_position_tracking.png",
        "fig5_control_torques.png",
    ):
        assert (tmp_path / name).stat().st_size > 0


def test_benchmark_runs(tmp_path):
    out = run_script("benchmarks/step_time.py", "--repeats", "1", "--no-build")
    # one row per case: compiled, Python-run, plain reference and rigid-body floor medians [us]
    # and the ratios; the numbers are printed, not asserted (shared machines are noisy)
    number = r"\s+([\d.]+)"
    rows = re.findall(r"^(2-DOF, 2 axes|Panda, 3 axes|Panda, 6 axes)" + number * 6 + "$", out, re.M)
    assert [r[0] for r in rows] == ["2-DOF, 2 axes", "Panda, 3 axes", "Panda, 6 axes"], out
    for _, *values in rows:
        assert all(float(v) > 0 for v in values)


def test_simulator_benchmark_runs():
    out = run_script("benchmarks/sim_speed.py", "--repeats", "1", "--duration", "0.3")
    rows = re.findall(r"^(python|compiled)\s+(\d+)\s+([\d.]+)x\s+([\d.]+)x\s+(.+)$", out, re.M)
    assert [(r[0], r[1]) for r in rows] == [
        ("python", "10"), ("compiled", "10"), ("compiled", "5"), ("compiled", "2"),
        ("compiled", "1"),
    ], out  # fmt: skip
    assert rows[0][4].strip() == "(the reference)"
    assert float(rows[1][4]) < 1e-9  # [rad] the same integration, compiled


def test_without_meshcat_the_headless_outputs_still_come(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "meshcat", None)  # import meshcat now raises ImportError
    code = cli.main(["panda", "--duration", "1", "--out", str(tmp_path)])
    captured = capsys.readouterr()
    assert code == 0
    assert 'pip install "sensorless-admittance[viz]"' in captured.err
    assert (tmp_path / "forces.png").exists() and (tmp_path / "log.npz").exists()
    assert not (tmp_path / "replay.html").exists()


def meshcat_servers() -> int:
    res = subprocess.run(
        ["pgrep", "-f", "meshcat.servers.zmqserver"], capture_output=True, text=True
    )
    return len(res.stdout.split())


def test_live_mode_plays_in_real_time_and_cleans_up(tmp_path, capsys):
    before = meshcat_servers()
    args = [
        "simulate", "--urdf", str(sa.planar_2dof_urdf()), "--ee-frame", "ee", "--axes", "x,z",
        "--q0", "0.95,-1.27", "--duration", "0.6", "--out", str(tmp_path), "--no-plots", "--live",
    ]  # fmt: skip
    t0 = time.monotonic()
    assert cli.main(args) == 0
    elapsed = time.monotonic() - t0
    out = capsys.readouterr().out
    assert "live viewer: http://127.0.0.1:" in out
    assert elapsed >= 0.6  # rate-limited to simulated time
    assert (tmp_path / "replay.html").exists()
    assert meshcat_servers() == before  # both servers (live, replay) are gone


def test_a_killed_live_run_leaves_no_server_behind(tmp_path):
    before = meshcat_servers()
    proc = subprocess.Popen(
        [
            sys.executable, "-m", "sensorless_admittance.app.cli", "simulate",
            "--urdf", str(sa.planar_2dof_urdf()), "--ee-frame", "ee", "--axes", "x,z",
            "--q0", "0.95,-1.27", "--duration", "20", "--out", str(tmp_path), "--live",
        ],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        line = ""
        while "live viewer" not in line:
            line = proc.stdout.readline()
            assert line, proc.stderr.read()
        assert meshcat_servers() == before + 1
        time.sleep(0.5)  # it is playing now
        proc.terminate()  # SIGTERM, as a service manager or a closed terminal would
        assert proc.wait(timeout=20) == 128 + 15
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stdout.close()
        proc.stderr.close()
    assert meshcat_servers() == before


def test_panda_example_live_mode_plays_and_stops_its_server(tmp_path):
    before = meshcat_servers()
    out = run_script(
        "examples/panda_admittance.py", "--live", "--duration", "0.3", "--no-plots",
        "--out", str(tmp_path),
    )  # fmt: skip
    assert "live viewer: http://127.0.0.1:" in out
    assert "displacement p_c - p_d along the normal" in out
    assert meshcat_servers() == before


PLANAR_ARGS = [
    "simulate", "--urdf", str(sa.planar_2dof_urdf()), "--ee-frame", "ee", "--axes", "x,z",
    "--q0", "0.95,-1.27",
]  # fmt: skip


def test_bad_arguments_are_refused_before_anything_runs(tmp_path, capsys):
    for bad in (["--duration", "0"], ["--duration", "nan"], ["--dt=-1e-3"], ["--delay=-1"],
                ["--substeps", "0"]):  # fmt: skip
        with pytest.raises(SystemExit) as info:
            cli.main([*PLANAR_ARGS, "--out", str(tmp_path), *bad])
        assert info.value.code == 2
        assert "must be" in capsys.readouterr().err
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    t0 = time.monotonic()
    code = cli.main([*PLANAR_ARGS, "--out", str(blocker / "out"), "--duration", "30"])
    assert code == 2 and time.monotonic() - t0 < 5  # refused before a 30 s run
    assert "--out must be a folder that can be written" in capsys.readouterr().err


def test_simulate_names_a_robot_of_example_robot_data_and_explains_its_push(tmp_path, capsys):
    args = ["--duration", "6", "--out", str(tmp_path), "--no-replay", "--no-plots"]
    assert cli.main(["simulate", "--robot", "ur5", *args]) == 0
    out = capsys.readouterr().out
    assert out.startswith("ur5: 6 joints, axes x,y,z,rx,ry,rz at tool0")
    # the plateau falls short of F/K because the damping was raised: the table says by how
    # much, and what the admittance itself makes of the push (measured: 7.335 vs 7.390 mm)
    said = re.search(r"plateau\)\s+([\d.]+) mm", out)
    own = re.search(r"own response \(damping raised x([\d.]+)\)\s+([\d.]+) mm", out)
    assert said and own, out
    assert float(own.group(1)) == pytest.approx(2.0, abs=0.01)
    assert float(said.group(1)) == pytest.approx(float(own.group(2)), rel=0.02)
    log = sa.simulation.SimulationLog.load(tmp_path / "log.npz")
    push = log.mask(3.0 + 0.3 * 1.2, 4.2 - 0.3 * 1.2)  # the plateau of the 3.0-4.2 s push
    np.testing.assert_allclose(log.wrench_est[push, 1], log.wrench_task[push, 1], rtol=0.02)
    assert "orientation error (max)" in out


def test_a_urdf_needs_its_frame_and_a_robot_name_must_exist(tmp_path, capsys):
    urdf = ["simulate", "--urdf", str(sa.planar_2dof_urdf()), "--out", str(tmp_path)]
    assert cli.main(urdf) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--ee-frame" in err
    with pytest.raises(SystemExit) as info:
        cli.main(["simulate", "--robot", "no-such-arm", "--out", str(tmp_path)])
    assert info.value.code == 2


def test_a_run_that_never_reached_the_table_says_so_and_exits_3(tmp_path, capsys):
    # four times the motion: the 2-DOF arm cannot reach a table 36 cm below its start
    args = [*PLANAR_ARGS, "--size", "4", "--out", str(tmp_path), "--no-replay", "--no-plots"]
    assert cli.main([*args, "--duration", "6"]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "never reached the table" in err and "--q0" in err
    assert cli.main([*args, "--duration", "2"]) == 0  # shorter than the demo: a preview


@pytest.mark.parametrize(("name", "push"), [("so100", 2.0), ("ur5", 10.0), ("panda", 10.0)])
def test_a_named_robot_runs_the_whole_contact_demo_cleanly(name, push, tmp_path, capsys):
    args = ["--duration", "6", "--out", str(tmp_path), "--no-replay", "--no-plots"]
    assert cli.main(["simulate", "--robot", name, *args]) == 0, capsys.readouterr().err
    log = sa.simulation.SimulationLog.load(tmp_path / "log.npz")
    normal = log.axes.index("z")
    rest = log.mask(0.38 * 6 + 0.6 * 0.12 * 6, 0.5 * 6)  # at rest on the table
    # the hand on the table: K_d in series with the table, 1 cm in (1000 and 5000 N/m)
    pressed = np.mean(log.wrench_task[rest, normal])
    assert pressed == pytest.approx(1000.0 * 0.01 * 5 / 6, rel=0.02)
    contact = log.mask(0.38 * 6, 0.78 * 6)  # touch-down, rest, push, rest again
    for flag in (sa.Status.JOINT_LIMIT, sa.Status.NEAR_SINGULAR, sa.Status.FAULT):
        assert not log.flagged(flag)[contact].any(), flag
    plateau = log.mask(3.0 + 0.36, 4.2 - 0.36)
    side = log.axes.index("y")
    assert np.max(np.abs(log.wrench_task[plateau, side])) == pytest.approx(push, rel=1e-6)
    np.testing.assert_allclose(log.wrench_est[plateau, side], log.wrench_task[plateau, side],
                               rtol=0.02)  # fmt: skip


def test_armature_sets_the_robots_rotor_inertia(tmp_path, capsys):
    """The SO-100's touch-down spins its wrist roll (7e-5 kg·m² of link, the jaw 12 mm off
    its axis): 0.76 rad/s without rotor inertia, 0.03 with the default 0.01 kg·m²."""
    peaks = {}
    for given in (None, "0", "0.01,0.01,0.01,0.01,0.01"):
        out = tmp_path / str(given)
        extra = [] if given is None else ["--armature", given]
        args = ["simulate", "--robot", "so100", "--duration", "6", "--out", str(out),
                "--no-replay", "--no-plots", *extra]  # fmt: skip
        assert cli.main(args) == 0, capsys.readouterr().err
        log = sa.simulation.SimulationLog.load(out / "log.npz")
        contact = log.mask(0.38 * 6, 0.78 * 6)
        peaks[given] = float(np.abs(log.v[contact, 4]).max())
    assert peaks["0"] > 10 * peaks[None]  # [rad/s] the wrist's own inertia alone
    assert peaks["0.01,0.01,0.01,0.01,0.01"] == peaks[None]  # the default, given
    capsys.readouterr()
    bad = ["simulate", "--robot", "so100", "--armature", "0,0", "--out", str(tmp_path / "bad")]
    assert cli.main(bad) == 2
    assert "armature must have shape (5,)" in capsys.readouterr().err


def test_a_second_run_into_a_folder_says_it_replaces_the_first(tmp_path, capsys):
    args = [*PLANAR_ARGS, "--duration", "0.1", "--out", str(tmp_path), "--no-replay", "--no-plots"]
    cli.main(args)
    assert "replacing" not in capsys.readouterr().out
    cli.main(args)
    assert f"replacing the previous run's outputs in {tmp_path}" in capsys.readouterr().out
    parser = cli.build_parser()
    assert cli.output_folder(parser.parse_args(["panda", "--realistic"])) == Path(
        "out/panda-realistic"
    )  # not over the plain demo's out/panda
    assert cli.output_folder(parser.parse_args(["panda"])) == Path("out/panda")


def test_status_and_robot_print_what_a_user_reads(panda):
    assert str(sa.Status(8)) == "NEAR_SINGULAR" and str(sa.Status(0)) == "OK"
    assert str(sa.Status.NEAR_SINGULAR | sa.Status.FAULT) == "NEAR_SINGULAR|FAULT"
    text = str(panda)
    assert text.splitlines()[0] == "panda.urdf: 7 joints, axes x,y,z,rx,ry,rz at panda_hand_tcp"
    assert "panda_joint4  [-3.072, -0.070]" in text and "87 N·m" in text
    assert "continuous" in str(sa.RobotModel.from_example_robot_data("kinova"))


def test_the_top_level_help_shows_the_common_options(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    text = capsys.readouterr().out
    for option in ("--observer", "--duration", "--out", "--live", "--delay", "130 interrupted"):
        assert option in text


def test_singular_start_suggests_a_start_for_this_robot(tmp_path, capsys):
    code = cli.main([*PLANAR_ARGS[:-2], "--out", str(tmp_path), "--no-replay"])  # q0 = 0
    err = capsys.readouterr().err
    assert code == 2
    suggested = re.search(r"try (--q0=[-\d.]+(?:,[-\d.]+)*)", err).group(1)
    q = np.array([float(x) for x in suggested.split("=")[1].split(",")])
    robot = sa.RobotModel.from_urdf(sa.planar_2dof_urdf(), "ee", axes=("x", "z"))
    assert robot.compute(q, np.zeros(2)).sigma_min > robot.singularity_threshold
    assert robot.within_limits(q)
    # as printed, it runs (a value that starts with "-" needs the "=" form)
    args = ["--out", str(tmp_path), "--no-replay", "--no-plots", "--duration", "0.2"]
    with pytest.raises(SystemExit):  # the form the suggestion used to print
        cli.main([*PLANAR_ARGS[:-2], "--q0", "-0.5,1.0", *args])
    code = cli.main([*PLANAR_ARGS[:-2], suggested, *args])
    assert code == 0, capsys.readouterr().err


def test_a_diverged_run_exits_3_with_the_message_and_keeps_the_log(tmp_path, capsys):
    # the ESMO does not survive four periods of actuation delay without the contact-stability
    # mechanism: diverged at 0.41 s (at two periods the joints' swings are now a LIMIT_CYCLE,
    # and its controlled stop holds the arm: no divergence)
    code = cli.main([*PLANAR_ARGS, "--out", str(tmp_path), "--no-replay", "--no-plots",
                     "--observer", "esmo", "--delay", "4", "--duration", "2",
                     "--no-contact-stability"])  # fmt: skip
    captured = capsys.readouterr()
    assert code == 3, captured.out + captured.err
    assert "simulation diverged at t = " in captured.err and "lower --k" in captured.err
    assert sa.simulation.SimulationLog.load(tmp_path / "log.npz").t[-1] > 0.1


def test_ctrl_c_saves_what_ran_and_exits_130(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-m", "sensorless_admittance.app.cli", *PLANAR_ARGS,
         "--duration", "20", "--out", str(tmp_path), "--live"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        line = ""
        while "live viewer" not in line:
            line = proc.stdout.readline()
            assert line, proc.stderr.read()
        time.sleep(1.0)  # it is playing now
        proc.send_signal(signal.SIGINT)  # Ctrl-C
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert "interrupted at t = " in err
    log = sa.simulation.SimulationLog.load(tmp_path / "log.npz")
    assert 0.1 < log.t[-1] < 20.0


def test_missing_meshes_fail_before_the_run(tmp_path, capsys):
    text = (
        sa.planar_2dof_urdf()
        .read_text()
        .replace(
            '<geometry><cylinder radius="0.025" length="0.3"/></geometry>',
            '<geometry><mesh filename="package://nowhere/link.stl"/></geometry>',
            1,
        )
    )
    urdf = tmp_path / "meshes.urdf"
    urdf.write_text(text)
    t0 = time.monotonic()
    args = ["simulate", "--urdf", str(urdf), "--ee-frame", "ee", "--axes", "x,z",
            "--q0", "0.95,-1.27", "--duration", "30", "--out", str(tmp_path / "o")]  # fmt: skip
    assert cli.main(args) == 2
    assert time.monotonic() - t0 < 5
    assert "package_dirs" in capsys.readouterr().err


def test_zero_effort_limits_are_an_error_unless_clipping_is_switched_off(tmp_path, capsys):
    text = sa.planar_2dof_urdf().read_text().replace('effort="200"', 'effort="0"')
    urdf = tmp_path / "free.urdf"
    urdf.write_text(text)
    import warnings

    args = ["simulate", "--urdf", str(urdf), "--ee-frame", "ee", "--axes", "x,z",
            "--q0", "0.95,-1.27", "--duration", "1", "--out", str(tmp_path / "o"),
            "--no-replay", "--no-plots"]  # fmt: skip
    assert cli.main(args) == 2  # silently no clipping: no
    err = capsys.readouterr().err
    assert "joint1 (0 N·m)" in err and "--no-torque-limits" in err
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # no division by zero
        code = cli.main([*args, "--no-torque-limits"])
    out = capsys.readouterr().out
    assert code == 0
    assert "inf" not in out and "n/a (no effort limits)" in out


def test_plots_read_at_a_glance(tmp_path):
    import matplotlib.pyplot as plt

    from sensorless_admittance.app import plotting

    robot = sa.RobotModel.from_urdf(sa.planar_2dof_urdf(), "ee", axes=("x", "z"))
    scenario = scenarios.contact_demo(scenarios.default_controller(robot),
                                      scenarios.planar_ik(0.46, 0.15), duration=0.5)  # fmt: skip
    log = scenario.run()
    assert log.info["joint_names"] == "joint1,joint2"
    figures = []
    original = plotting._save  # noqa: SLF001 - look at the figure before it is closed

    def keep(fig, path):
        figures.append(fig)
        fig.savefig(path)
        return path

    plotting._save = keep  # noqa: SLF001
    try:
        plotting.plot_positions({"run": log}, tmp_path / "p.png", scenario.phases)
        plotting.plot_torques({"run": log}, tmp_path / "t.png", scenario.phases)
        plotting.plot_forces({"run": log}, tmp_path / "f.png", scenario.phases)
        plotting.plot_velocity_error({"run": log}, tmp_path / "v.png")
    finally:
        plotting._save = original  # noqa: SLF001
    for fig in figures:
        fig.canvas.draw()
        for ax in fig.axes:
            assert ax.yaxis.get_offset_text().get_text() == ""  # no "1e-5+3.07e-1"
    labels = [ax.get_ylabel() for ax in figures[1].axes]
    assert labels[0].startswith("joint1") and labels[1].startswith("joint2")
    texts = [t.get_text() for ax in figures[1].axes for t in ax.texts]
    assert "limit ±200" in texts
    phase_labels = [t.get_text() for t in figures[0].axes[0].texts]
    assert "push" in phase_labels and "contact" in phase_labels
    # every axis says what it shows in words and its unit
    for fig in figures:
        for ax in fig.axes:
            label = ax.get_ylabel()
            if label:
                assert re.search(r"\[[^\]]+\]$", label), label
                assert "x̂" not in label and "F_" not in label, label
    assert [ax.get_ylabel() for ax in figures[2].axes] == [
        "force along x [N]", "force along z [N]", "force-estimate error [N]"
    ]  # fmt: skip
    assert plotting.wrench_label("rx") == "moment about x [N·m]"
    plt.close("all")


def test_identify_on_a_simulated_panda_then_on_its_log(tmp_path, capsys):
    out = tmp_path / "id"
    assert cli.main(["identify", "--duration", "12", "--out", str(out), "--no-plots"]) == 0
    params = __import__("json").loads((out / "parameters.json").read_text())
    assert params["payload"]["mass"] == pytest.approx(0.5, rel=0.03)  # [kg]
    assert params["friction"]["model"] == "sigmoid"
    assert "held-out samples" in capsys.readouterr().out
    assert "torque RMS after" in (out / "report.txt").read_text()
    again = tmp_path / "again"
    log = str(out / "excitation.npz")
    args = ["identify", "--log", log, "--friction", "viscous_coulomb", "--out", str(again)]
    assert cli.main([*args, "--no-plots"]) == 0
    refit = __import__("json").loads((again / "parameters.json").read_text())
    assert refit["friction"]["model"] == "viscous_coulomb"
    # the same log read as sampled torques, half a period early: a worse fit (measured
    # here with the sigmoid, 12 s: 0.2-4.5 mN·m held, 2.8-35 mN·m sampled)
    early = tmp_path / "early"
    sampled_args = ["identify", "--log", log, "--sampled-torque", "--out", str(early)]
    assert cli.main([*sampled_args, "--no-plots"]) == 0
    sampled = __import__("json").loads((early / "parameters.json").read_text())
    assert max(sampled["report"]["rms_per_joint"]) > 2 * max(params["report"]["rms_per_joint"])
    assert cli.main(["identify", "--sampled-torque", "--out", str(early)]) == 2
    assert "--sampled-torque" in capsys.readouterr().err
    assert cli.main([*sampled_args, "--min-speed", "50", "--no-plots"]) == 2
    assert "min_speed" in capsys.readouterr().err  # (no joint moves that fast)
    assert cli.main(["identify", "--log", str(tmp_path / "missing.npz"), "--out", str(again)]) == 2
    assert "log file" in capsys.readouterr().err


def test_identify_on_mujoco_finds_the_rotor_inertia_no_urdf_has(tmp_path, capsys):
    """--plant mujoco: the joints have rotor inertia 0.1 kg·m² (and dry friction, damping);
    --fit-armature finds it (measured 0.098-0.107 in 12 s) with the payload (+0.10 %)."""
    out = tmp_path / "mj"
    code = cli.main(["identify", "--plant", "mujoco", "--fit-armature", "--friction",
                     "viscous_coulomb", "--duration", "12", "--out", str(out),
                     "--no-plots"])  # fmt: skip
    text = capsys.readouterr().out
    assert code == 0, text
    assert "on MuJoCo, its joints with rotor inertia 0.1 kg·m²" in text and "rotor inertia" in text
    params = __import__("json").loads((out / "parameters.json").read_text())
    np.testing.assert_allclose(params["armature"], 0.1, rtol=0.1)  # [kg·m²]
    assert params["payload"]["mass"] == pytest.approx(0.5, rel=0.03)  # [kg]
    with pytest.raises(SystemExit):  # one source of data
        cli.main(["identify", "--plant", "mujoco", "--log", "x.npz"])
    assert "not allowed with argument" in capsys.readouterr().err


def test_identify_any_arm_by_name_or_urdf(tmp_path, capsys):
    out = tmp_path / "ur5"
    code = cli.main(["identify", "--robot", "ur5", "--duration", "12", "--friction",
                     "viscous_coulomb", "--out", str(out), "--no-plots"])  # fmt: skip
    text = capsys.readouterr().out
    assert code == 0, text
    assert "exciting a simulated ur5 (viscous and Coulomb friction, 0.5 kg payload" in text
    params = __import__("json").loads((out / "parameters.json").read_text())
    assert params["payload"]["frame"] == "tool0"  # the robot's end-effector frame
    assert params["payload"]["mass"] == pytest.approx(0.5, rel=0.05)  # [kg]
    robot = sa.RobotModel.from_example_robot_data("ur5")
    coulomb = 0.01 * robot.effort_limits  # what the simulated plant has, 1 % of the limits
    np.testing.assert_allclose(params["friction"]["coulomb"], coulomb, rtol=0.1, atol=0.05)
    urdf = ["identify", "--urdf", str(robot.source["urdf"]), "--out", str(out)]
    assert cli.main(urdf) == 2
    assert "--ee-frame" in capsys.readouterr().err


def test_panda_realistic_identifies_then_runs_on_the_identified_model(tmp_path, capsys):
    # the command as docs/identification.md gives it (30 s of excitation), and what it printed
    out = tmp_path / "real"
    args = ["panda", "--realistic", "--out", str(out)]
    assert cli.main([*args, "--no-replay", "--no-plots"]) == 0
    text = capsys.readouterr().out
    assert "payload on panda_hand_tcp: mass 0.50" in text
    row = re.search(r"whole run \(RMS\)\s+([\d.]+) N\s+([\d.]+) N", text)
    assert row, text
    before, after = float(row.group(1)), float(row.group(2))
    # what is left is the 20-bit quantisation seen by the observer at omega = 250 rad/s
    assert before > 3.0 and after < before / 4
    page = (ROOT / "docs" / "identification.md").read_text(encoding="utf-8")
    quoted = page.split("identified model. It printed:\n\n```\n", 1)[1].split("```", 1)[0]
    for line in quoted.strip().splitlines():
        assert line in text, (
            f"docs/identification.md quotes a line the command no longer prints: {line}"
        )
