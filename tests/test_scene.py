"""Scene validation: one clear error naming the field, the rule and the value."""

import math

import pytest

from flexbarrier import Scene, SceneError, assess


def nested(**over):
    d = {"debris": {"volume": 300.0, "density": 1800.0, "velocity": 9.0, "depth": 0.5,
                    "discharge": 13.5},
         "site": {"basal_friction_angle": 11.0, "deposit_angle": 11.0, "path_angle": 0.0}}
    for key, value in over.items():
        table, name = key.split("__")
        if value is None:
            d[table].pop(name, None)
        else:
            d.setdefault(table, {})[name] = value
    return d


def test_a2_from_dict_and_defaults_echoed():
    s = Scene.from_dict(nested())
    assert s.held == "discharge" and s.flow_width == pytest.approx(3.0)
    assert s.ramp_friction_angle == 11.0 and "ramp_friction_angle" in s.defaults
    assert s.pressure_coefficient == 1.0 and "pressure_coefficient" in s.defaults
    assert "wartmann_duration" not in s.defaults       # not asked for: not echoed
    assert s.mechanisms == ("pile-up-lo2000", "pile-up-hubl2009", "run-up")


def test_width_held_derives_discharge():
    s = Scene.from_dict(nested(debris__discharge=None, debris__width=3.0))
    assert s.held == "width" and s.flow_discharge == pytest.approx(13.5)
    assert "discharge" not in s.inputs() and s.inputs()["width"] == 3.0


def test_both_consistent_accepted_and_inconsistent_refused():
    Scene.from_dict(nested(debris__width=3.02))       # 0.7 % off: within 1 %
    with pytest.raises(SceneError, match=r"debris.discharge: must equal velocity x depth x width "
                                         r"within 1 %, got 13.5 \(velocity x depth x width = 14.4"):
        Scene.from_dict(nested(debris__width=3.2))


@pytest.mark.parametrize("key, value, message", [
    ("debris__volume", -5.0, r"debris.volume: must be > 0 m\^3, got -5.0"),
    ("debris__volume", 0, r"debris.volume: must be > 0"),
    ("debris__depth", 0.0, r"debris.depth: must be > 0 m, got 0.0"),
    ("debris__velocity", -1.0, r"debris.velocity: must be >= 0 m/s, got -1.0"),
    ("debris__velocity", 0.0, r"debris.velocity: must be > 0 when the discharge is held"),
    ("debris__density", 1.8, r"debris.density: must be within 500-3000 kg/m\^3, got 1.8 "
                             r"\(the report writes Mg/m\^3: 1.8 Mg/m\^3 = 1800 kg/m\^3\)"),
    ("debris__density", 5000.0, r"debris.density: must be within 500-3000 kg/m\^3, got 5000.0$"),
    ("debris__volume", "lots", r"debris.volume: must be a number, got 'lots'"),
    ("debris__volume", True, r"debris.volume: must be a number, got True"),
    ("site__basal_friction_angle", 95.0, r"site.basal_friction_angle: must be within \[0, 90\) degrees"),
    ("site__path_angle", -3.0, r"site.path_angle: must be within \[0, 90\) degrees, got -3.0"),
    ("barrier__height", -1.0, r"barrier.height: must be > 0, got -1.0"),
    ("model__pressure_coefficient", 0.0, r"model.pressure_coefficient: must be > 0, got 0.0"),
    ("model__mechanisms", ["pile-up"], r"model.mechanisms: unknown mechanism id, got 'pile-up' "
                                       r"\(did you mean 'pile-up-lo2000'\?\)"),
    ("model__mechanisms", [], r"model.mechanisms: must name at least one mechanism"),
    ("model__mechanisms", "run-up", r"model.mechanisms: must be a list of mechanism ids"),
    ("model__mechanisms", ["run-up", "run-up"], r"model.mechanisms: must not repeat"),
    ("debris__velocty", 9.0, r"debris.velocty: unknown key \(did you mean 'velocity'\?\)"),
    ("debris__volume", None, r"debris.volume: is required"),
])
def test_bad_values_refused_with_one_line(key, value, message):
    with pytest.raises(SceneError, match=message) as exc:
        Scene.from_dict(nested(**{key: value}))
    assert "\n" not in str(exc.value)


def test_missing_flow_and_friction():
    with pytest.raises(SceneError, match="debris.width: give debris.width or debris.discharge"):
        Scene.from_dict(nested(debris__discharge=None))
    with pytest.raises(SceneError, match="site.basal_friction_angle: required by mechanism 'pile-up-lo2000'"):
        Scene.from_dict(nested(site__basal_friction_angle=None))


def test_ramp_steeper_than_vertical_refused():
    with pytest.raises(SceneError, match=r"site.deposit_angle: deposit_angle \+ path_angle must be "
                                         r"< 90 degrees, got 95.0"):
        Scene.from_dict(nested(site__deposit_angle=80.0, site__path_angle=15.0))


def test_unknown_table():
    d = nested()
    d["barier"] = {"height": 3.0}
    with pytest.raises(SceneError, match=r"barier: unknown key \(did you mean 'barrier'\?\)"):
        Scene.from_dict(d)


def test_existing_methods_need_no_site():
    # A.1, task 4: the existing methods "do not require the consideration of the basal friction".
    d = nested(model__mechanisms=["lumped-mass", "wartmann-salzmann"])
    del d["site"]
    s = Scene.from_dict(d)
    df = assess(s)
    assert list(df.mechanism) == ["lumped-mass", "wartmann-salzmann"]
    assert df.duration_s.isna()[0] and math.isclose(df.duration_s[1], 4.0)


def test_from_toml_errors(tmp_path):
    with pytest.raises(SceneError, match="file not found"):
        Scene.from_toml(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[debris\nvolume = 3")
    with pytest.raises(SceneError, match="invalid TOML"):
        Scene.from_toml(bad)


def test_assess_computes_only_what_is_asked():
    s = Scene.from_dict(nested(model__mechanisms=["run-up"]))
    df = assess(s)
    assert list(df.mechanism) == ["run-up"] and bool(df.governing[0])


def test_barrier_height_binds_and_is_reported():
    s = Scene.from_dict(nested(barrier__height=1.5))
    row = assess(s).set_index("mechanism").loc["run-up"]
    assert row.limited_by == "barrier-height" and row.runup_height_m == 1.5
