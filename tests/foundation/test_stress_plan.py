"""The stress sweep runs each distinct thing once: a shared baseline, no handling that cannot change a result."""

import tomllib

import pytest

from deploy.stress import scenario_for
from deploy.stress_plan import from_file, grid, plan, sweep

from ..integration.conftest import scenario_file


def test_the_wheel_cmd_sweep_runs_settings_times_episodes_plus_one_baseline():
    settings = sweep(["wheel_cmd"], {"delay_ms": [0, 100, 250]})
    runs, answer = plan(settings, ["all", "none"])
    assert len(runs) == 1 + 2 * 2  # the baseline, and 100 / 250 ms with the commands' handling on and off
    assert answer[("wheel_cmd delay_ms=0", "all")] is answer[("wheel_cmd delay_ms=0", "none")] is runs[0]
    on, off = answer[("wheel_cmd delay_ms=250", "all")], answer[("wheel_cmd delay_ms=250", "none")]
    assert on.parts == ("commands",) and off.parts == ()  # the estimator's handling does not act on this link


def test_a_drop_or_an_unhandled_link_is_run_once_whatever_the_handling():
    runs, answer = plan(sweep(["detection"], {"drop": [0.2]}) + sweep(["estimate"], {"delay_ms": [200]}),
                        ["all", "estimator", "commands", "none"])  # fmt: skip
    assert len(runs) == 3  # the baseline, the drop, the late estimate
    assert len({answer[("detection drop=0.2", h)] for h in ("all", "estimator", "commands", "none")}) == 1


def test_each_part_alone_shows_what_it_buys_on_a_combined_setting(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[[setting]]\nname = "late everything"\n[setting.faults."estimator/detection"]\n'
                    'delay_ms = 300\njitter_ms = 50\ndrop = 0.2\n[setting.faults."world/wheel_cmd"]\n'
                    'delay_ms = 100\n[setting.faults."world/arm_cmd"]\ndelay_ms = 100\n')  # fmt: skip
    runs, answer = plan(from_file(path), ["all", "estimator", "commands", "none"])
    assert len(runs) == 1 + 4
    assert answer[("late everything", "all")].parts == ("estimator", "commands")
    bad = tmp_path / "bad.toml"
    bad.write_text('[[setting]]\n[setting.faults."world/wheel_cmd"]\nlag_ms = 1\n')
    with pytest.raises(ValueError, match="lag_ms"):
        from_file(bad)


def test_a_grid_puts_every_combination_on_all_links_at_once():
    settings = grid(["wheel_cmd", "arm_cmd"], {"delay_ms": [0, 100], "drop": [0.0, 0.1]})
    assert len(settings) == 4
    both = next(s for s in settings if s.name.endswith("delay_ms=100 drop=0.1"))
    assert dict(both.faults) == {"world/arm_cmd": (("delay_ms", 100.0), ("drop", 0.1)),
                                 "world/wheel_cmd": (("delay_ms", 100.0), ("drop", 0.1))}  # fmt: skip


def test_a_run_writes_its_faults_and_switches_into_the_scenario(tmp_path):
    base = scenario_file(tmp_path)
    _, answer = plan(sweep(["wheel_cmd"], {"delay_ms": [100]}), ["none"])
    data = tomllib.loads(scenario_for(base, tmp_path / "run", answer[("wheel_cmd delay_ms=100", "none")]).read_text())
    assert data["faults"]["world/wheel_cmd"]["delay_ms"] == 100.0
    assert data["planner"]["command_compensation"] is False and data["capture"]["command_compensation"] is False
    assert data["estimator"]["delay_compensation"] is True  # it cannot act here: left at its default


def _stress_settings(argv):
    from deploy.cli import _parser
    from deploy.stress import settings_of

    return [s.name for s in settings_of(_parser().parse_args(["stress", *argv]))]


def test_a_settings_file_alone_runs_only_its_settings_and_sweep_flags_add_a_sweep(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[[setting]]\nname = "late wheels"\n[setting.faults."world/wheel_cmd"]\ndelay_ms = 100\n')
    assert _stress_settings(["--settings", str(path)]) == ["late wheels"]
    assert _stress_settings(["--settings", str(path), "--links", "wheel_cmd", "--delays", "250"]) == [
        "wheel_cmd delay_ms=250", "late wheels"]  # fmt: skip
    assert _stress_settings([]) == [f"detection delay_ms={d}" for d in (0, 100, 200, 300, 500)]  # the default sweep
    assert _stress_settings(["--drops", "0.2"])[-1] == "detection drop=0.2"


def test_stress_generates_its_scenarios_as_bench_does():
    from deploy.cli import _parser
    from deploy.generator import GENERATORS, ranges_of

    for command in ("bench", "stress"):
        default = ranges_of(_parser().parse_args([command]))
        assert (default.generator, default.time_limit_s) == ("hard", GENERATORS["hard"].time_limit_s)
        classic = ranges_of(_parser().parse_args([command, "--generator", "classic", "--time-limit", "30"]))
        assert (classic.generator, classic.time_limit_s, classic.distance) == ("classic", 30.0, (0.8, 2.0))


def test_the_plot_of_combined_settings_alone_has_the_baseline_and_an_interval_on_every_bar(tmp_path, recwarn):
    from deploy.stress import plot_stress

    def row(setting, rate, ci):
        return {"setting": setting, "handling": "all", "link": None, "parameter": None, "value": None,
                "success_rate": rate, "success_ci95": ci, "optimality_ratio_median": 1.3}  # fmt: skip

    plot_stress([row("baseline", 1.0, [0.89, 1.0]), row("late", 0.9, [0.74, 0.97])], tmp_path / "s.png")
    assert (tmp_path / "s.png").stat().st_size > 5_000
    assert not [w for w in recwarn if "legend" in str(w.message)]  # no empty legend for a plot without curves


def test_the_committed_latency_settings_name_real_edges():
    from ..integration.conftest import ROOT

    names = _stress_settings(["--settings", str(ROOT / "deploy" / "latency_settings.toml")])  # checked on the graph
    assert names == ["wheel_cmd 100 ms", "wheel_cmd 250 ms", "detection 300+-50 ms 20 % drop, wheel+arm 100 ms"]


def test_a_wire_delay_is_answered_by_the_part_whose_inputs_it_makes_late(tmp_path):
    path = tmp_path / "w.toml"
    path.write_text('[[setting]]\nname = "far planner"\n[setting.wire.h3]\ndelay_ms = 50\njitter_ms = 10\n'
                    '[[setting]]\nname = "far estimator"\n[setting.wire.h2]\ndelay_ms = 150\n')  # fmt: skip
    settings = from_file(path) + sweep(["h3"], {"delay_ms": [0, 125]})
    runs, answer = plan(settings, ["all", "none"])
    assert len(runs) == 1 + 3 * 2  # "h3 delay_ms=0" is the baseline
    far = answer[("far planner", "all")]
    assert far.parts == ("commands",) and far.wire == (("h3", (("delay_ms", 50.0), ("jitter_ms", 10.0))),)
    assert far.tag == "wire.h3-delay_ms50-jitter_ms10--commands"
    assert answer[("far estimator", "all")].parts == ("estimator",)
    assert answer[("far estimator", "none")].switches()["estimator.delay_compensation"] is False
    assert answer[("h3 delay_ms=0", "none")] is runs[0]


def test_a_wire_cannot_drop_and_names_only_the_hosts_on_a_wire(tmp_path):
    with pytest.raises(ValueError, match=r"--links h3: wire h3: only .*cannot drop"):
        sweep(["h3"], {"drop": [0.1]})
    with pytest.raises(ValueError, match="wire h2: only"):
        grid(["h2", "wheel_cmd"], {"delay_ms": [50], "drop": [0.1]})
    bad = tmp_path / "bad.toml"
    bad.write_text("[[setting]]\n[setting.wire.h1]\ndelay_ms = 5\n")
    with pytest.raises(ValueError, match=r"setting\[0\]\.wire: unknown host \['h1'\]"):
        from_file(bad)
    bad.write_text("[[setting]]\n[setting.wire.h3]\ndrop = 0.1\n")
    with pytest.raises(ValueError, match=r"wire\.h3: unknown \['drop'\]"):
        from_file(bad)


def test_a_wire_setting_asks_for_the_hosts_and_the_realtime_clock():
    with pytest.raises(ValueError, match="needs --multihost"):
        _stress_settings(["--links", "h3", "--delays", "50", "--clock-mode", "realtime"])
    with pytest.raises(ValueError, match="changes no lockstep result"):
        _stress_settings(["--links", "h3", "--delays", "50", "--multihost"])
    with pytest.raises(ValueError, match=r"unknown link 'h4'.*the wires h2, h3"):
        _stress_settings(["--links", "h4"])


def test_a_multihost_episode_runs_through_the_three_hosts_with_its_wire_flags(tmp_path):
    from deploy.batch import Episode, _run_cmd
    from deploy.multihost import impair_flags, parse_impair

    _, answer = plan(sweep(["h3"], {"delay_ms": [50]}), ["all"])
    flags = impair_flags(answer[("h3 delay_ms=50", "all")].wire)
    assert flags == ("--impair", "h3=50~0") and parse_impair(flags[1]) == (3, (50.0, 0.0))
    cmd = _run_cmd(tmp_path / "s.toml", tmp_path / "out", ("--clock-mode", "realtime"), flags)
    assert cmd[cmd.index("-m", 3) + 1 :][:4] == ["deploy.multihost", "--impair", "h3=50~0", "--scenario"]
    assert Episode(tmp_path / "s.toml", tmp_path / "out").hosts is None  # one host unless asked
    for bad, why in (("h1=5", "unknown host 'h1'"), ("h3=fast", "could not convert"), ("h2=-1", ">= 0")):
        with pytest.raises(ValueError, match=why):
            parse_impair(bad)


def test_only_an_impaired_hosts_services_reach_the_router_through_the_impairer(tmp_path):
    from deploy.multihost import IMPAIRER_PORT, ROUTER_PORT, run_command

    cmd = run_command(["n1", "n2", "n3"], None, tmp_path, {3}, [])
    places = dict(cmd[i + 1].split("=", 1) for i, a in enumerate(cmd) if a == "--place")
    assert places["planner"] == f"n3@tcp/10.201.2.1:{IMPAIRER_PORT}" == places["capture"]
    assert places["perception"] == f"n2@tcp/10.201.1.1:{ROUTER_PORT}" == places["estimator"]
