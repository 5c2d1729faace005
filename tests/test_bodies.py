"""Validation of arm descriptions: every problem reported at once, naming the link and the field."""
import math
from pathlib import Path

import pytest

from coopsym import ArmDescription, Coordinate, Inertia, Joint, Link, ModelError, Origin, Rotor, arm_from_dict, load_arm
from coopsym.models.thesis import thesis_arm

DATA = Path(__file__).resolve().parents[1] / "src" / "coopsym" / "models" / "data"


def _link(name="l1", **kw):
    kw.setdefault("joint", Joint(f"{name}_j"))
    kw.setdefault("mass", 1.0)
    kw.setdefault("inertia", Inertia(0.1, 0.1, 0.1))
    return Link(name, **kw)


def test_valid_description_builds():
    desc = ArmDescription("a", (_link("l1"), _link("l2")))
    assert desc.dof == 2
    assert desc.coordinate_names == ("l1_j", "l2_j")


def test_all_problems_reported_at_once():
    links = (
        _link("l1", mass=-1.0),
        _link("l2", mass=float("nan"), joint=Joint("j2", "helical")),
        _link("l3", inertia=Inertia(1.0, 1.0, 5.0)),                       # triangle inequality
        _link("l4", inertia=Inertia(1.0, 1.0, 1.0, ixy=2.0)),              # not PSD
        _link("l5", joint=Joint("j5", axis=(0.0, 0.0, 0.0))),
    )
    with pytest.raises(ModelError) as exc:
        ArmDescription("bad", links)
    text = str(exc.value)
    problems = exc.value.problems
    assert len(problems) >= 5
    assert "links[0] ('l1').mass: must be >= 0" in text
    assert "links[1] ('l2').mass: expected a finite number" in text
    assert "unknown joint type 'helical'" in text and "revolute, prismatic, fixed" in text
    assert "links[2] ('l3').inertia" in text and "triangle inequality" in text
    assert "links[3] ('l4').inertia: not positive semidefinite" in text
    assert "links[4] ('l5').joint.axis: must be a non-zero vector" in text


def test_empty_and_duplicate_names():
    with pytest.raises(ModelError, match="at least one link"):
        ArmDescription("a", ())
    with pytest.raises(ModelError, match="already used"):
        ArmDescription("a", (_link("l1"), _link("l1", joint=Joint("other"))))


def test_inertia_about_joint_is_shifted_to_the_com_before_validation():
    # izz about the joint = 0.1 but m |c|^2 = 1 * 0.5^2 = 0.25 > 0.1: the CoM inertia would be negative.
    bad = _link("l1", com=(0.5, 0.0, 0.0), inertia=Inertia.planar_z(0.1, about="joint"))
    with pytest.raises(ModelError, match="about the joint it must be at least"):
        ArmDescription("a", (bad,))
    ok = _link("l1", com=(0.5, 0.0, 0.0), inertia=Inertia.planar_z(0.3, about="joint"))
    assert ArmDescription("a", (ok,)).dof == 1


def test_joint_map_rotors_coordinates_checked():
    with pytest.raises(ModelError) as exc:
        ArmDescription(
            "a", (_link("l1"), _link("l2")),
            coordinates=(Coordinate("q1", viscous=-1.0), Coordinate("q2")),
            joint_map=((1.0, 1.0), (1.0, 1.0)),
            rotors=(Rotor("r", 0.1, "q9"),),
        )
    text = str(exc.value)
    assert "viscous: must be >= 0" in text
    assert "joint_map: must be invertible" in text
    assert "unknown coordinate 'q9'" in text


def test_toml_file_equals_python_description():
    assert load_arm(DATA / "thesis_arm.toml") == thesis_arm(1)


def test_toml_unknown_keys_and_bad_values_reported_together():
    data = {
        "name": "x",
        "colour": "red",
        "links": [{"name": "l1", "joint": {"name": "j1", "type": "revolute", "axes": [0, 0, 1]}, "mass": -2.0}],
    }
    with pytest.raises(ModelError) as exc:
        arm_from_dict(data)
    text = str(exc.value)  # keys and types first (the schema), every one at once
    assert "arm: unknown key 'colour'" in text
    assert "arm.links[0].joint: unknown key 'axes' (did you mean 'axis'?)" in text
    data["colour"], data["links"][0]["joint"]["axis"] = "red", data["links"][0]["joint"].pop("axes")
    data.pop("colour")
    with pytest.raises(ModelError) as exc:  # then the values, every one at once
        arm_from_dict(data)
    assert "mass: must be >= 0" in str(exc.value)


def test_missing_or_malformed_file(tmp_path):
    with pytest.raises(ModelError, match="does not exist"):
        load_arm(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[arm\nname=")
    with pytest.raises(ModelError, match="not valid TOML"):
        load_arm(bad)


def test_planar_inertia_on_a_spatial_link_is_rejected():
    from coopsym import derive_arm

    desc = ArmDescription("a", (Link("l1", Joint("j1", axis=(1.0, 0.0, 0.0)), 1.0, inertia=Inertia.planar_z(0.1)),))
    with pytest.raises(ModelError, match="rotates about a non-z axis"):
        derive_arm(desc)


def test_origin_problems():
    with pytest.raises(ModelError, match=r"joint.origin.xyz: expected finite numbers"):
        ArmDescription("a", (_link("l1", joint=Joint("j", origin=Origin((math.inf, 0.0, 0.0)))),))


def test_arm_names_must_make_valid_function_names():
    for bad in ("my__arm", "_arm", "arm_", "2arm"):
        with pytest.raises(ModelError, match="prefixes the generated functions"):
            ArmDescription(bad, (_link("l1"),))
    from coopsym import derive_arm

    derive_arm(ArmDescription("my_arm2", (_link("l1"),))).function("mass_matrix")
