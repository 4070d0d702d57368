import math

import numpy as np
import pytest

from space_ti.config import SimConfig, describe, hot_names, kernel_constant_names, load_config, parse_assignments
from space_ti.errors import SpaceError


def test_defaults_are_valid_and_documented():
    cfg = SimConfig()
    assert SimConfig.from_dict(cfg.to_dict()) == cfg
    for name, default, unit, doc in describe():
        assert unit and doc, name


def test_kernel_parameters_have_one_column_each_by_name():
    from space_ti.kernels.state import C, P

    assert P.names == tuple(hot_names())
    assert set(kernel_constant_names()) <= set(C.names) and not set(hot_names()) & set(C.names)
    row = P.pack({**SimConfig().to_dict(), "w_e": 0.25})
    assert P.unpack(row)["w_e"] == 0.25 and row[P.w_e] == np.float32(0.25)
    with pytest.raises(KeyError, match="w_e"):
        P.pack({name: 0.0 for name in hot_names() if name != "w_e"})


def test_units_convert_at_one_boundary():
    cfg = SimConfig(tick=0.1, field_period=1.0, max_time=1500.0, startup_window=5.0)
    assert (cfg.field_period_ticks, cfg.max_ticks, cfg.startup_ticks) == (10, 15000, 50)


@pytest.mark.parametrize("key,value,match", [
    ("gamma_e", 0.0, "outside"), ("gamma_e", 1.5, "outside"), ("w_n", -1.0, "outside"),
    ("wheel_speed", math.nan, "finite"), ("d_n", 5.0, "exceeds rab_range"), ("robot_radius", "big", "number"),
])
def test_impossible_parameters_are_refused(key, value, match):
    with pytest.raises(SpaceError, match=match):
        SimConfig(**{key: value})


def test_toml_and_overrides(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text("[sim]\nw_e = 0.25\nd_n = 0.4\n")
    cfg = load_config(f, parse_assignments(["d_n=0.3"]))
    assert (cfg.w_e, cfg.d_n) == (0.25, 0.3)
    f.write_text("[sim]\nbogus = 1\n")
    with pytest.raises(SpaceError, match="unknown configuration key 'bogus'"):
        load_config(f)
    f.write_text("[sim\n")
    with pytest.raises(SpaceError, match="invalid TOML"):
        load_config(f)
    with pytest.raises(SpaceError, match="expected key=value"):
        parse_assignments(["w_e"])


def test_a_pure_number_out_of_range_names_no_unit_and_a_length_does():
    with pytest.raises(SpaceError) as pure:
        SimConfig(w_n=-1.0)
    assert str(pure.value) == "parameter w_n: -1.0 is outside [0.0, 100.0]"
    with pytest.raises(SpaceError) as length:
        SimConfig(d_n=20.0)
    assert str(length.value) == "parameter d_n: 20.0 is outside (0.0, 10.0] m"


def test_a_method_declares_its_own_parameters_and_the_listing_names_it(capsys):
    from space_ti.cli import main
    from space_ti.config import owner
    from space_ti.methods import OWN_PARAMETERS

    owned = {name: method for method, table in OWN_PARAMETERS.items() for name in table}
    assert owned == {"w_t": "lane", "lane_base": "lane", "walk_persistence": "random", "alloc_clusters": "alloc",
                     "alloc_base": "alloc"}
    assert all(owner(name) == method for name, method in owned.items()) and owner("w_n") == ""
    assert "w_t" in hot_names() and SimConfig(w_t=0.5).w_t == 0.5
    assert main(["params"]) == 0
    lines = {line.split()[0]: line for line in capsys.readouterr().out.splitlines()[1:]}
    assert "lane: handed tangential" in lines["w_t"] and "alloc: field terms kept" in lines["alloc_base"]


def test_a_choice_parameter_takes_a_name_from_toml_and_set(tmp_path):
    assert parse_assignments(["lane_base=space", "w_t=0.5"]) == {"lane_base": "space", "w_t": 0.5}
    toml = tmp_path / "sim.toml"
    toml.write_text('[sim]\nalloc_base = "space"\n')
    assert load_config(toml, {"lane_base": "density"}).to_dict() == {**SimConfig().to_dict(), "alloc_base": "space",
                                                                     "lane_base": "density"}
    with pytest.raises(SpaceError, match=r"^parameter lane_base: 'sideways' is not one of frontier, density, space$"):
        SimConfig(lane_base="sideways")


def test_params_is_a_table_with_a_header_and_aligned_columns(capsys):
    from space_ti.cli import main

    assert main(["params"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:4] == ["parameter", "default", "unit", "live"]
    assert len(lines) == len(describe()) + 1
    meaning = lines[0].index("meaning")
    docs = {name: doc for name, _, _, doc in describe()}
    assert all(line[meaning:] == docs[line.split()[0]] for line in lines[1:]), "every meaning in one column"
    hot = [line.split()[0] for line in lines[1:] if line[lines[0].index("live"):].startswith("yes")]
    assert "w_e" in hot and "robot_radius" not in hot
