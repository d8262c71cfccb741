"""A malformed tree or site file exits 2 with one line naming the file, the place and what was expected."""

import subprocess
import sys
import textwrap

from orchestrator.cli.main import main


def _sweep(attrs: str) -> str:
    """A SweepViewpoints element with its required ports wired and ``attrs`` added."""
    wired = 'robot="monitor" target="{t}" observation="{o}" alpha_deg="{a}"'
    return f"      <SweepViewpoints {wired} {attrs}/>"


GOOD_LEAVES = """\
      <DetectTarget robot="monitor" label="bottle" target="{target}"/>
      <ChooseFreeSpot robot="monitor" spots="A;B" spot="{spot}" spot_position="{pos}"/>"""


def _tree(tmp_path, body, name="t.xml"):
    text = textwrap.dedent("""\
        <root BTCPP_format="4" main_tree_to_execute="Main">
          <BehaviorTree ID="Main">
            <Sequence>
        {body}
            </Sequence>
          </BehaviorTree>
        </root>
        """).format(body=body)
    path = tmp_path / name
    path.write_text(text)
    return path


def _validate(capsys, *args):
    code = main(["validate", *map(str, args)])
    err = capsys.readouterr().err
    return code, err


def test_well_formed_tree_validates(tmp_path, capsys):
    code = main(["validate", str(_tree(tmp_path, GOOD_LEAVES))])
    assert code == 0
    assert ": ok" in capsys.readouterr().out


def test_xml_syntax_error_names_the_line(tmp_path, capsys):
    path = _tree(tmp_path, '      <DetectTarget robot="monitor" label="bottle" target="{target}">')
    code, err = _validate(capsys, path)
    assert code == 2
    assert f"{path}:line 5: XML syntax error: mismatched tag" in err


def test_unknown_node_names_the_line_and_the_known_leaves(tmp_path, capsys):
    path = _tree(tmp_path, '      <Dance robot="monitor"/>')
    code, err = _validate(capsys, path)
    assert code == 2
    assert f"{path}:line 4: unknown node <Dance>" in err and "DetectTarget" in err


def test_missing_required_port_names_the_port(tmp_path, capsys):
    path = _tree(tmp_path, '      <DetectTarget robot="monitor" target="{target}"/>')
    code, err = _validate(capsys, path)
    assert code == 2
    assert f"{path}:line 4: <DetectTarget> is missing required port 'label'" in err


def test_wrong_type_names_the_port_and_the_expected_type(tmp_path, capsys):
    path = _tree(
        tmp_path,
        _sweep('n_samples="many"'),
    )
    code, err = _validate(capsys, path)
    assert code == 2
    assert f"{path}:line 4: <SweepViewpoints> port 'n_samples'='many': expected an integer" in err


def test_out_of_range_value_names_the_bounds(tmp_path, capsys):
    path = _tree(
        tmp_path,
        _sweep('radius_m="-1"'),
    )
    code, err = _validate(capsys, path)
    assert code == 2
    assert "port 'radius_m'=-1: expected a value in [0.05, 10]" in err


def test_unknown_port_lists_the_leafs_ports(tmp_path, capsys):
    path = _tree(
        tmp_path, '      <DetectTarget robot="monitor" label="bottle" colour="red" target="{target}"/>'
    )
    code, err = _validate(capsys, path)
    assert code == 2
    assert (
        "<DetectTarget> has no port 'colour' (ports: robot, label, min_score, spot_clearance_m, target)"
        in err
    )


def test_unknown_robot_names_the_sites_robots(tmp_path, capsys):
    path = _tree(tmp_path, '      <DetectTarget robot="scout" label="bottle" target="{target}"/>')
    code, err = _validate(capsys, path)
    assert code == 2
    assert (
        f"{path}:line 4: <DetectTarget> robot 'scout' is not in site 'sim_lab' (robots: manipulator, monitor)"
        in err
    )


def test_robot_of_the_wrong_role_is_refused(tmp_path, capsys):
    path = _tree(tmp_path, '      <DetectTarget robot="manipulator" label="bottle" target="{target}"/>')
    code, err = _validate(capsys, path)
    assert code == 2
    assert "robot 'manipulator' is a manipulator, expected a monitor" in err


def test_unknown_spot_names_the_sites_spots(tmp_path, capsys):
    path = _tree(
        tmp_path, '      <ChooseFreeSpot robot="monitor" spots="A;C" spot="{s}" spot_position="{p}"/>'
    )
    code, err = _validate(capsys, path)
    assert code == 2
    assert f"{path}:line 4: <ChooseFreeSpot> spot 'C' is not in site 'sim_lab' (spots: A, B)" in err


def test_missing_main_tree_is_named(tmp_path, capsys):
    path = tmp_path / "t.xml"
    path.write_text(
        '<root main_tree_to_execute="Nope">\n  <BehaviorTree ID="Main"><Sequence>'
        '<DetectTarget robot="monitor" label="b" target="{t}"/></Sequence></BehaviorTree>\n</root>\n'
    )
    code, err = _validate(capsys, path)
    assert code == 2
    assert f"{path}:line 1: main_tree_to_execute='Nope' but the BehaviorTrees are: Main" in err


def _site(tmp_path, text):
    path = tmp_path / "site.yaml"
    path.write_text(textwrap.dedent(text))
    return path


def test_site_with_a_bad_role_names_the_key_and_line(tmp_path, capsys):
    site = _site(
        tmp_path,
        """\
        name: lab
        robots:
          monitor:
            role: watcher
        """,
    )
    code, err = _validate(capsys, _tree(tmp_path, GOOD_LEAVES), "--site", site)
    assert code == 2
    assert f"{site}:line 4: robots.monitor.role: Input should be 'monitor' or 'manipulator'" in err


def test_site_with_an_unknown_key_names_it(tmp_path, capsys):
    site = _site(
        tmp_path,
        """\
        name: lab
        robots: {}
        placement_spot: {}
        """,
    )
    code, err = _validate(capsys, _tree(tmp_path, GOOD_LEAVES), "--site", site)
    assert code == 2
    assert f"{site}:line 3: placement_spot: Extra inputs are not permitted" in err


def test_site_with_yaml_syntax_error_names_the_line(tmp_path, capsys):
    site = _site(tmp_path, "name: lab\nrobots: [monitor\n")
    code, err = _validate(capsys, _tree(tmp_path, GOOD_LEAVES), "--site", site)
    assert code == 2
    assert f"{site}:line 3: YAML syntax error" in err


def test_monitor_without_camera_calibration_is_refused(tmp_path, capsys):
    site = _site(
        tmp_path,
        """\
        name: lab
        robots:
          monitor: {role: monitor}
        """,
    )
    code, err = _validate(capsys, _tree(tmp_path, GOOD_LEAVES), "--site", site)
    assert code == 2
    assert f"{site}:line 3: robots.monitor.camera_to_base: required for a monitor" in err


def test_run_of_a_malformed_tree_exits_2_without_a_traceback(tmp_path):
    path = _tree(tmp_path, "      <Dance/>")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "orchestrator.cli",
            "run",
            str(path),
            "--stub",
            "--record",
            str(tmp_path / "rec"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and f"{path}:line 4: unknown node <Dance>" in proc.stderr


def test_run_without_a_world_exits_2(tmp_path, capsys):
    code = main(["run", str(_tree(tmp_path, GOOD_LEAVES))])
    assert code == 2
    assert "give a site file of robots, or --sim / --stub" in capsys.readouterr().err


def test_sim_run_of_a_malformed_tree_exits_2_before_starting_anything(tmp_path, capsys):
    code = main(["run", str(_tree(tmp_path, "      <Dance/>")), "--sim", "--record", str(tmp_path / "rec")])
    assert code == 2
    assert "unknown node <Dance>" in capsys.readouterr().err
    assert not (tmp_path / "rec").exists()


def test_unknown_choice_lists_the_allowed_values(tmp_path, capsys):
    path = _tree(
        tmp_path,
        _sweep('strategy="zigzag"'),
    )
    code, err = _validate(capsys, path)
    assert code == 2
    assert (
        f"{path}:line 4: <SweepViewpoints> port 'strategy'='zigzag': expected one of sweep, symmetric" in err
    )
