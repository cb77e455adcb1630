"""Measurement CSV files: layout, units, round trip and one test per defect."""

import re
from contextlib import contextmanager

import numpy as np
import pytest

from redyn.errors import MeasurementError
from redyn.io.measurement import Measurement, read_measurement, write_measurement

HEADER = ("t [s], u_lift [V], u_horizontal [V], d_lift [m], d_horizontal [m], "
          "p_cap_lift [Pa], p_rod_lift [Pa], p_cap_horizontal [Pa], p_rod_horizontal [Pa]")
N = 12


def good_lines():
    """Three metadata lines, the header on line 4, data on lines 5 to 16."""
    lines = ["# source: synthetic", "# model: forging_manipulator", "# seed: 1", HEADER]
    for i in range(N):
        t = 0.057 * i
        lines.append(f"{t!r}, -3.8, -2.3, {1.3 + 0.01 * i!r}, {0.9 - 0.01 * i!r}, "
                     f"5e6, 2e6, 4e6, 1e6")
    return lines


def write(tmp_path, lines, name="run.csv"):
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def column_names(header):
    """The column names of a header line, units left out."""
    return [c.split("[")[0].strip() for c in header.split(",")]


def replace_cell(lines, line_no, column, text):
    """Lines with the cell of header column ``column`` on line ``line_no`` replaced."""
    lines = list(lines)
    cells = lines[line_no - 1].split(",")
    cells[column_names(HEADER).index(column)] = f" {text}"
    lines[line_no - 1] = ",".join(cells)
    return lines


def replace_header(lines, old, new):
    lines = list(lines)
    assert old in lines[3]
    lines[3] = lines[3].replace(old, new)
    return lines


def drop_columns(lines, *columns):
    """Lines without the header columns ``columns`` and their cells."""
    names = column_names(lines[3])
    drop = {names.index(column) for column in columns}
    out = lines[:3]
    for line in lines[3:]:
        cells = [c for j, c in enumerate(line.split(",")) if j not in drop]
        out.append(",".join(cells).lstrip())
    return out


@contextmanager
def raises(path, *where, match=None):
    """Expect a MeasurementError naming the file and every location in ``where``."""
    with pytest.raises(MeasurementError) as info:
        yield info
    message = str(info.value)
    assert message.startswith(f"{path}"), message
    for w in where:
        assert w in message, f"{w!r} not in {message!r}"
    if match:
        assert re.search(match, message), f"{match!r} not in {message!r}"


# --- reading good files ---------------------------------------------------------------

def test_read_good_file(tmp_path):
    path = write(tmp_path, good_lines())
    m = read_measurement(path)
    assert m.actuators == ("lift", "horizontal")
    assert m.t.shape == (N,) and m.u.shape == m.d.shape == m.p_cap.shape == (N, 2)
    assert m.v is None
    np.testing.assert_array_equal(m.t, 0.057 * np.arange(N))
    np.testing.assert_array_equal(m.u[0], [-3.8, -2.3])
    np.testing.assert_array_equal(m.d[:, 0], 1.3 + 0.01 * np.arange(N))
    np.testing.assert_array_equal(m.p_cap[0], [5e6, 4e6])
    np.testing.assert_array_equal(m.p_rod[0], [2e6, 1e6])
    assert m.metadata == {"source": "synthetic", "model": "forging_manipulator", "seed": "1"}
    assert m.source == path
    with pytest.raises(ValueError):
        m.d[0, 0] = 0.0                    # arrays are read-only


def test_unit_conversion_to_si(tmp_path):
    lines = ["# free-text comment at 12:30, not metadata", "",
             "t [ms], u_lift [mV], d_lift [mm], p_cap_lift [bar], p_rod_lift [kPa], "
             "v_lift [mm/s]"]
    lines += [f"{57 * i}, 250, {1300 + i}, 150, 2500, 17.5" for i in range(N)]
    m = read_measurement(write(tmp_path, lines))
    assert m.metadata == {}
    np.testing.assert_allclose(m.t, 0.057 * np.arange(N), rtol=1e-15)
    assert m.t[1] == 0.057                 # correctly rounded: 57 / 1000
    np.testing.assert_allclose(m.u, 0.25)
    np.testing.assert_allclose(m.d[:, 0], 1.3 + 0.001 * np.arange(N), rtol=1e-15)
    np.testing.assert_allclose(m.p_cap, 150e5)
    np.testing.assert_allclose(m.p_rod, 2.5e6)
    np.testing.assert_allclose(m.v, 0.0175)


def test_other_units(tmp_path):
    lines = ["t [s], u_a [V], d_a [m], p_cap_a [MPa], p_rod_a [Pa], v_a [m/s]"]
    lines += [f"{i}, 1, 2, 3, 4, 5" for i in range(N)]
    m = read_measurement(write(tmp_path, lines))
    assert (m.p_cap[0, 0], m.p_rod[0, 0], m.v[0, 0]) == (3e6, 4.0, 5.0)


def test_expected_actuators_set_the_order(tmp_path):
    m = read_measurement(write(tmp_path, good_lines()), actuators=["horizontal", "lift"])
    assert m.actuators == ("horizontal", "lift")
    np.testing.assert_array_equal(m.u[0], [-2.3, -3.8])
    np.testing.assert_array_equal(m.p_rod[0], [1e6, 2e6])


def test_columns_in_any_order_and_trailing_blank_lines(tmp_path):
    lines = ["d_x [m], t [s], u_x [V]"] + [f"{i}, {i}, 0" for i in range(N)] + ["", "  "]
    m = read_measurement(write(tmp_path, lines))
    np.testing.assert_array_equal(m.t, np.arange(N))
    np.testing.assert_array_equal(m.d[:, 0], np.arange(N))


# --- writing --------------------------------------------------------------------------

def test_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(1)
    t = np.cumsum(rng.uniform(0.05, 0.06, 50))
    m = Measurement(t=t, u=rng.normal(size=(50, 2)), d=rng.uniform(0.5, 2, (50, 2)),
                    actuators=("lift", "horizontal"), p_cap=rng.uniform(0, 2e7, (50, 2)),
                    p_rod=rng.uniform(0, 2e7, (50, 2)), v=rng.normal(0, 0.1, (50, 2)),
                    metadata={"source": "synthetic", "model": "forging_manipulator",
                              "seed": "1"})
    path = write_measurement(tmp_path / "out.csv", m)
    text = path.read_text().splitlines()
    assert text[:3] == ["# source: synthetic", "# model: forging_manipulator", "# seed: 1"]
    assert text[3] == ("t [s], u_lift [V], u_horizontal [V], d_lift [m], "
                       "d_horizontal [m], p_cap_lift [Pa], p_rod_lift [Pa], "
                       "p_cap_horizontal [Pa], p_rod_horizontal [Pa], v_lift [m/s], "
                       "v_horizontal [m/s]")
    back = read_measurement(path)
    for name in ("t", "u", "d", "p_cap", "p_rod", "v"):
        np.testing.assert_array_equal(getattr(back, name), getattr(m, name))
    assert back.actuators == m.actuators and back.metadata == m.metadata


def test_round_trip_without_optional_columns(tmp_path):
    m = read_measurement(write(tmp_path, drop_columns(
        good_lines(), "p_cap_lift", "p_rod_lift", "p_cap_horizontal", "p_rod_horizontal")))
    assert m.p_cap is None and m.p_rod is None
    back = read_measurement(write_measurement(tmp_path / "out.csv", m))
    assert back.p_cap is None and back.v is None
    np.testing.assert_array_equal(back.d, m.d)


def test_write_refuses_to_overwrite(tmp_path):
    m = read_measurement(write(tmp_path, good_lines()))
    path = tmp_path / "out.csv"
    write_measurement(path, m)
    before = path.read_text()
    with raises(path, "exists", "overwrite=True"):
        write_measurement(path, m)
    assert path.read_text() == before
    write_measurement(path, m, overwrite=True)
    np.testing.assert_array_equal(read_measurement(path).d, m.d)


def test_write_rejects_unwritable_metadata(tmp_path):
    m = Measurement(t=[0.0, 1.0], u=[[0.0], [0.0]], d=[[1.0], [1.0]], actuators=("a",),
                    metadata={"two words": "x"})
    path = tmp_path / "out.csv"
    with raises(path, "'two words'"):
        write_measurement(path, m)
    assert not path.exists()


def test_measurement_checks_its_arrays():
    with pytest.raises(MeasurementError, match=r"d must have shape \(2, 1\)"):
        Measurement(t=[0.0, 1.0], u=[[0.0], [0.0]], d=[1.0, 1.0], actuators=("a",))
    with pytest.raises(MeasurementError, match="strictly increasing"):
        Measurement(t=[1.0, 1.0], u=[[0.0], [0.0]], d=[[1.0], [1.0]], actuators=("a",))
    with pytest.raises(MeasurementError, match="p_cap and p_rod"):
        Measurement(t=[0.0, 1.0], u=[[0.0], [0.0]], d=[[1.0], [1.0]], actuators=("a",),
                    p_cap=[[1.0], [1.0]])
    with pytest.raises(MeasurementError, match="not finite"):
        Measurement(t=[0.0, 1.0], u=[[0.0], [np.nan]], d=[[1.0], [1.0]], actuators=("a",))


# --- one test per defect --------------------------------------------------------------

def test_missing_file(tmp_path):
    path = tmp_path / "nowhere.csv"
    with raises(path, "file not found"):
        read_measurement(path)


def test_empty_file(tmp_path):
    path = write(tmp_path, ["", "   "])
    with raises(path, "file is empty"):
        read_measurement(path)


def test_only_comments(tmp_path):
    path = write(tmp_path, ["# source: synthetic"])
    with raises(path, "no header line"):
        read_measurement(path)


def test_data_without_header(tmp_path):
    path = write(tmp_path, good_lines()[4:])
    with raises(path, "line 1", "no header line: this line is data"):
        read_measurement(path)


def test_missing_time_column(tmp_path):
    path = write(tmp_path, drop_columns(good_lines(), "t"))
    with raises(path, "line 4", "no time column 't [s]'"):
        read_measurement(path)


@pytest.mark.parametrize("column", ["u_lift", "d_horizontal"])
def test_missing_required_column(tmp_path, column):
    path = write(tmp_path, drop_columns(good_lines(), column))
    actuator = column[2:]
    with raises(path, "line 4", f"no column '{column}' for actuator '{actuator}'"):
        read_measurement(path)


def test_missing_columns_of_an_expected_actuator(tmp_path):
    path = write(tmp_path, good_lines())
    with raises(path, "line 4", "no column 'u_boom' for actuator 'boom'"):
        read_measurement(path, actuators=["lift", "horizontal", "boom"])


def test_column_of_unknown_actuator(tmp_path):
    path = write(tmp_path, good_lines())
    with raises(path, "line 4", "column 'u_horizontal'", "actuator 'horizontal'",
                "expected actuators 'lift'"):
        read_measurement(path, actuators=["lift"])


def test_unknown_column(tmp_path):
    path = write(tmp_path, replace_header(good_lines(), "p_cap_lift [Pa]", "p_lift [Pa]"))
    with raises(path, "line 4", "column 'p_lift'", "unknown column"):
        read_measurement(path)


def test_duplicated_column(tmp_path):
    path = write(tmp_path, replace_header(good_lines(), "d_horizontal [m]", "d_lift [m]"))
    with raises(path, "line 4", "column 'd_lift'", "repeats header cell 4"):
        read_measurement(path)


def test_unparseable_number(tmp_path):
    path = write(tmp_path, replace_cell(good_lines(), 9, "d_lift", "1.3x"))
    with raises(path, "line 9", "column 'd_lift'",
                "cannot read '1.3x' as a number") as info:
        read_measurement(path)
    # The location is also available to programs.
    assert (info.value.path, info.value.line, info.value.column) == (path, 9, "d_lift")


@pytest.mark.parametrize("text", ["nan", "NaN", "inf", "-Infinity"])
def test_non_finite_cell(tmp_path, text):
    path = write(tmp_path, replace_cell(good_lines(), 7, "p_rod_lift", text))
    with raises(path, "line 7", "column 'p_rod_lift'", f"'{text}' is not a finite number"):
        read_measurement(path)


def test_empty_cell_is_a_gap(tmp_path):
    path = write(tmp_path, replace_cell(good_lines(), 12, "u_horizontal", ""))
    with raises(path, "line 12", "column 'u_horizontal'", "empty cell (gap)"):
        read_measurement(path)


def test_blank_line_inside_the_data(tmp_path):
    lines = good_lines()
    lines.insert(8, "")
    path = write(tmp_path, lines)
    with raises(path, "line 9", "blank line inside the data"):
        read_measurement(path)


def test_comment_after_the_header(tmp_path):
    lines = good_lines()
    lines.insert(6, "# late: comment")
    path = write(tmp_path, lines)
    with raises(path, "line 7", "comment after the header"):
        read_measurement(path)


def test_time_going_backwards(tmp_path):
    # Line 10 holds sample 5 (t = 0.285 s), line 9 sample 4 (t = 0.228 s).
    path = write(tmp_path, replace_cell(good_lines(), 10, "t", "0.2"))
    with raises(path, "line 10", "column 't'",
                match=r"t = 0\.2 s is earlier than t = 0\.228 s on line 9"):
        read_measurement(path)


def test_duplicated_time(tmp_path):
    path = write(tmp_path, replace_cell(good_lines(), 6, "t", "0.0"))
    with raises(path, "line 6", "column 't'",
                match=r"t = 0\.0 s repeats t = 0\.0 s on line 5"):
        read_measurement(path)


def test_time_in_file_units_in_message(tmp_path):
    lines = ["t [ms], u_a [V], d_a [m]"] + [f"{57 * i}, 0, 1" for i in range(N)]
    lines[5] = "100, 0, 1"                 # line 6, after t = 171 ms on line 5
    path = write(tmp_path, lines)
    with raises(path, "line 6", match=r"t = 100\.0 ms is earlier than t = 171\.0 ms "
                                      r"on line 5"):
        read_measurement(path)


@pytest.mark.parametrize("old, new, column, unit, allowed", [
    ("d_lift [m]", "d_lift [cm]", "d_lift", "cm", "m, mm"),
    ("t [s]", "t [min]", "t", "min", "s, ms"),
    ("p_rod_lift [Pa]", "p_rod_lift [psi]", "p_rod_lift", "psi", "Pa, kPa, MPa, bar"),
    ("u_lift [V]", "u_lift [mm]", "u_lift", "mm", "V, mV"),
    ("p_cap_lift [Pa]", "p_cap_lift [pa]", "p_cap_lift", "pa", "Pa, kPa, MPa, bar"),
])
def test_unknown_unit(tmp_path, old, new, column, unit, allowed):
    path = write(tmp_path, replace_header(good_lines(), old, new))
    with raises(path, "line 4", f"column '{column}'", f"unit '{unit}'",
                f"allowed: {allowed}"):
        read_measurement(path)


@pytest.mark.parametrize("new", ["d_lift", "d_lift []", "d_lift [m"])
def test_missing_unit(tmp_path, new):
    path = write(tmp_path, replace_header(good_lines(), "d_lift [m]", new))
    with raises(path, "line 4", "column 'd_lift'", "no unit"):
        read_measurement(path)


def test_too_few_samples(tmp_path):
    path = write(tmp_path, good_lines()[:10])
    with raises(path, "line 4", "only 6 samples", "at least 10"):
        read_measurement(path)
    assert len(read_measurement(path, min_samples=6).t) == 6


@pytest.mark.parametrize("extra, count", [(", 1.0", 10), ("", 8)])
def test_inconsistent_number_of_cells(tmp_path, extra, count):
    lines = good_lines()
    lines[7] = lines[7] + extra if extra else lines[7].rsplit(",", 1)[0]
    path = write(tmp_path, lines)
    with raises(path, "line 8", f"{count} cells", "header (line 4) has 9 columns"):
        read_measurement(path)


def test_pressure_of_one_chamber_only(tmp_path):
    path = write(tmp_path, drop_columns(good_lines(), "p_rod_horizontal"))
    with raises(path, "line 4", "column 'p_cap_horizontal'", "no 'p_rod_horizontal'",
                "both chambers"):
        read_measurement(path)


def test_pressures_of_some_actuators_only(tmp_path):
    path = write(tmp_path, drop_columns(good_lines(), "p_cap_horizontal", "p_rod_horizontal"))
    with raises(path, "line 4", "pressures are given for lift but not for horizontal"):
        read_measurement(path)


def test_velocities_of_some_actuators_only(tmp_path):
    lines = [line + (", v_lift [m/s]" if i == 3 else ", 0.1") if i >= 3 else line
             for i, line in enumerate(good_lines())]
    path = write(tmp_path, lines)
    with raises(path, "line 4", "velocities are given for lift but not for horizontal"):
        read_measurement(path)


def test_repeated_metadata_key(tmp_path):
    lines = good_lines()
    lines.insert(3, "# seed: 2")
    path = write(tmp_path, lines)
    with raises(path, "line 4", "metadata key 'seed' repeats line 3"):
        read_measurement(path)
