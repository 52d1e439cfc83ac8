"""A bad arm file: one line naming the file, the element (or key) and its line, exit 2,
for each way a URDF or a DH table can be wrong; and the shipped arms read."""

from __future__ import annotations

import pytest

from pumactl.plant import ARMS, arm_path

LINK = ('<link name="{name}"><inertial><origin xyz="0 0 0.1"/><mass value="{mass}"/>'
        '<inertia ixx="{ixx}" iyy="0.02" izz="0.02"/></inertial></link>')
NO_INERTIAL = '<link name="{name}"/>'


def joint(name, parent, child, kind="revolute", line_break=True):
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><axis xyz="0 0 1"/></joint>' + ("\n" if line_break else ""))


def urdf(links: list[str], joints: list[str]) -> str:
    return '<?xml version="1.0"?>\n<robot name="bad">\n' + "\n".join(links) + "\n" \
        + "".join(joints) + "</robot>\n"


def link(name, mass=1.0, ixx=0.02):
    return LINK.format(name=name, mass=mass, ixx=ixx)


CASES = {
    "a missing inertial": (
        urdf([link("base"), link("a"), NO_INERTIAL.format(name="b")],
             [joint("j1", "base", "a"), joint("j2", "a", "b")]),
        'line 5: <link name="b">: no inertial, and nothing after joint \'j2\' has one'),
    "a tree": (
        urdf([link("base"), link("a"), link("b")],
             [joint("j1", "base", "a"), joint("j2", "base", "b")]),
        "line 7: <joint name=\"j2\">: link 'base' already has child joint 'j1' (line 6): a "
        "tree"),
    "a loop": (
        urdf([link("base"), link("a"), link("b")],
             [joint("j1", "base", "a"), joint("j2", "a", "b"), joint("j3", "base", "b")]),
        "line 8: <joint name=\"j3\">: link 'b' is already the child of joint 'j2' (line 7): "
        "a closed loop"),
    "a negative mass": (
        urdf([link("base"), link("a", mass=-2)], [joint("j1", "base", "a")]),
        'line 4: <mass>: negative mass -2 kg'),
    "an inertia that breaks the triangle inequality": (
        urdf([link("base"), link("a", ixx=0.05)], [joint("j1", "base", "a")]),
        "line 4: <inertia>: the principal moments 0.02, 0.02, 0.05 kg m^2 break the "
        "triangle inequality"),
    "an unknown joint type": (
        urdf([link("base"), link("a")], [joint("j1", "base", "a", kind="ball")]),
        "line 5: <joint name=\"j1\">: unknown joint type 'ball'"),
    "a floating joint": (
        urdf([link("base"), link("a")], [joint("j1", "base", "a", kind="floating")]),
        "line 5: <joint name=\"j1\">: a floating joint; only serial arms"),
    "not XML": ("<robot>\n<link name='a'>\n</robot>\n", "line 3: not XML (mismatched tag)"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_a_bad_urdf_is_one_line_naming_the_file_element_and_line(case, cli, tmp_path):
    text, expected = CASES[case]
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    result = cli("arm", path)
    assert result.returncode == 2, result.stdout
    assert result.stderr.count("\n") == 1 and "Traceback" not in result.stderr
    assert result.stderr.startswith(f"error: {path}: "), result.stderr
    assert expected in result.stderr, result.stderr


@pytest.mark.parametrize("key,value,expected", [
    ("com", [0, 0], "links[1].com: a list of 3 numbers is needed, got 2 values"),
    ("inertia", [0.1, 0.1], "links[1].inertia: a list of 6 numbers is needed, got 2 values"),
    ("coulomb", [1, 2, 3], "links[1].coulomb: a list of 2 numbers is needed, got 3 values"),
    ("mass", -1.0, "links[1].mass: negative mass -1 kg"),
    ("colour", "red", "links[1].colour: unknown key"),
])
def test_a_bad_dh_table_names_the_key(key, value, expected, cli, tmp_path):
    import yaml

    table = yaml.safe_load(arm_path("ur5").read_text())
    table["links"][1][key] = value
    path = tmp_path / "arm.yaml"
    path.write_text(yaml.safe_dump(table))
    result = cli("arm", path)
    assert result.returncode == 2 and result.stderr.count("\n") == 1
    assert f"error: {path}: {expected}" in result.stderr, result.stderr


@pytest.mark.parametrize("name", ARMS)
def test_the_shipped_arms_read_and_their_inertia_is_positive_definite(name, cli):
    result = cli("arm", name)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith(f"{name}: 6 moving joints")
    assert result.stdout.count(": positive definite") == 2


def test_the_made_up_arm_merges_its_fixed_flange(cli):
    from tests.test_chain import ARM7

    result = cli("arm", ARM7)
    assert result.returncode == 0 and result.stdout.startswith("arm7: 7 moving joints")
    assert "flange" not in result.stdout
